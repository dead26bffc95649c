"""The figures of an ``nbv.run`` folder: the metric against views, the improvement over random, and
chosen_views.png (each policy's acquired views with the reconstruction after each step)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from common.grid import occupancy_to_mesh
from common.io import write_text_atomic
from common.plotting import new_axes, save_axes, save_figure
from nbv.episodes.acquisition import capture_at
from nbv.episodes.episode import Episode
from nbv.fields.builtin import CachedField
from nbv.results.run_folder import load_rows
from render import camera
from render.capture import linear_to_srgb8, mesh_image
from render.dataset import object_dir


def plot(out: Path, summary: dict, policies: list[str], steps: int) -> None:
    """iou_vs_views.png and improvement_over_random.png (psnr_* too when the run measured PSNR)."""
    xs = list(range(1, steps + 1))
    for m in summary.get("metrics", ["iou"]):
        name, prefix = ("PSNR (dB)", "psnr_") if m == "psnr" else ("IoU", "")
        fig, ax = new_axes()
        for p in policies:
            ax.plot(xs, [summary["policies"][p][str(s)][f"{m}_mean"] for s in xs], "o-", label=p)
        save_axes(fig, ax, "views acquired", f"mean {name}", xs, out / f"{m}_vs_views.png")
        vs = summary.get("vs_random" if m == "iou" else f"vs_random_{m}")
        if vs:
            fig, ax = new_axes()
            xs2 = xs[1:]
            for p, d in vs.items():
                mean = np.array([d[str(s)]["diff_mean"] for s in xs2])
                lo = np.array([d[str(s)]["ci_low"] for s in xs2])
                hi = np.array([d[str(s)]["ci_high"] for s in xs2])
                ax.errorbar(xs2, mean, yerr=[mean - lo, hi - mean], marker="o", capsize=3, label=p)
            ax.axhline(0, color="k", lw=0.8)
            save_axes(fig, ax, "views acquired", f"{name} minus random (95% CI)", xs2,
                      out / f"{prefix}improvement_over_random.png")


def row_position(row: dict) -> np.ndarray:
    """(3,) float64 camera position of an episodes.csv row (the pose the step acquired)."""
    return np.array([float(row["x"]), float(row["y"]), float(row["z"])])


def replayed_steps(ep: Episode, init: int, rows: list[dict], make_field, mesh_resolution: int = 32,
                   cache: dict | None = None):
    """One policy's episode replayed from its episodes.csv ``rows`` (one (object, init, policy), any
    order): per step in order, (row, the Mitsuba capture at its recorded pose with the run's capture
    seed, the reconstruction after it), the reconstruction a fresh field of ``make_field()``'s
    marching cubes on a ``mesh_resolution``^3 grid, nbv.run's decision grid (a trimesh, None without a
    surface). With ``cache`` (a dict kept across the policies of one field) a pose sequence seen
    before is not reconstructed again (every policy's shared first view is reconstructed once)."""
    cache = {} if cache is None else cache
    field_, poses = CachedField(make_field(), mesh_resolution), ()
    for r in sorted(rows, key=lambda x: int(x["step"])):
        pos = row_position(r)
        capture = capture_at(ep, init, pos)
        poses += (tuple(pos),)
        field_.add_view(*capture)
        if poses not in cache:
            with torch.no_grad():
                cache[poses] = occupancy_to_mesh(field_.grid().numpy())
        yield r, capture, cache[poses]


def chosen_views_grid(out: Path, data: Path, make_field, rows: list[dict] | None = None,
                      mesh_resolution: int = 32, meshes: dict | None = None) -> Path:
    """chosen_views.png: for the first object and init, each policy's acquired views (columns =
    steps), re-captured with Mitsuba at the recorded poses with the run's capture seeds, and under
    each view the reconstruction after that step by a fresh field of ``make_field()``
    (nbv.episodes.episode.base_field_factory: marching cubes of its occupancy on a ``mesh_resolution``^3
    grid, nbv.run's decision grid, rendered from the overview camera) with the step's recorded IoU;
    the first column shows the ground-truth mesh from the same camera. ``meshes``: the reconstruction
    cache of :func:`replayed_steps`, to share with another figure of the same episodes.
    chosen_views.txt names the object, init, rows and columns."""

    rows = rows or load_rows(out)
    first = (rows[0]["object"], rows[0]["init"])
    sel = [r for r in rows if (r["object"], r["init"]) == first]
    policies = list(dict.fromkeys(r["policy"] for r in sel))
    steps = max(int(r["step"]) for r in sel)
    ep = Episode(object_dir(data, first[0]), 1)
    cfg, R = ep.capturer.cfg, ep.capturer.cfg.resolution
    overview = camera.overview_c2w()
    blank = np.full((R, R, 3), 255, np.uint8)
    gt = linear_to_srgb8(ep.capturer.rgb(overview, 0))
    tiles = {}     # (policy, step) -> (view, reconstruction, IoU)
    images = {}    # a reconstruction (by identity) -> its image: the shared first view's drawn once
    meshes = {} if meshes is None else meshes
    for p in policies:
        for r, (rgb, _, _), mesh in replayed_steps(ep, int(first[1]), [x for x in sel if x["policy"] == p],
                                                   make_field, mesh_resolution, meshes):
            if id(mesh) not in images:
                images[id(mesh)] = blank if mesh is None else mesh_image(mesh, cfg, overview)
            tiles[(p, int(r["step"]))] = (rgb, images[id(mesh)], float(r["iou"]))
    path = out / "chosen_views.png"
    _tile_figure(policies, steps, tiles, gt, blank, first, path)
    write_text_atomic(out / "chosen_views.txt", (
        f"object {first[0]}, init {first[1]}; rows: {', '.join(policies)} (each: the acquired view, then the "
        "reconstruction after it from the overview camera, with the step's IoU; first column: the ground-truth mesh); "
        f"columns: steps 1..{steps}\n"))
    return path


def _tile_figure(policies: list[str], steps: int, tiles: dict, gt: np.ndarray, blank: np.ndarray, first, path: Path) -> None:
    """The labelled grid of :func:`chosen_views_grid`: per policy a row of views and a row of reconstructions."""
    import matplotlib  # matplotlib is slow to import: loaded only when used
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib is slow to import: loaded only when used
    fig, axes = plt.subplots(2 * len(policies), steps + 1, squeeze=False,
                             figsize=(max(1.25 * (steps + 1), 3.2), 2.6 * len(policies) + 0.3))
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_visible(False)
    for i, p in enumerate(policies):
        top, bottom = axes[2 * i], axes[2 * i + 1]
        top[0].text(0.5, 0.5, p, ha="center", va="center", fontsize=9, weight="bold", transform=top[0].transAxes)
        bottom[0].imshow(gt)
        bottom[0].set_xlabel("ground truth", fontsize=6, labelpad=1)
        for s in range(1, steps + 1):
            view, recon, iou = tiles.get((p, s), (blank, blank, float("nan")))
            top[s].imshow(view)
            if i == 0:
                top[s].set_title(f"step {s}", fontsize=8)
            bottom[s].imshow(recon)
            bottom[s].set_xlabel(f"IoU {iou:.3f}", fontsize=6, labelpad=1)
    fig.suptitle(f"{first[0]}, init {first[1]}: the views chosen\nand the reconstruction after each", fontsize=8)
    fig.tight_layout(pad=0.3, h_pad=0.2, w_pad=0.2, rect=(0, 0, 1, 1 - 0.45 / fig.get_figheight()))
    save_figure(fig, path, dpi=110)
    plt.close(fig)
