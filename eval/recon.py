"""Reconstruction from K = 1..5 views: ``python -m eval.recon --data DIR --checkpoint CKPT --split test --out DIR``.

For each object of the split and each K: IoU on uniform points in the cube (seeded per object,
labels from an exact inside test against the watertight GT mesh, threshold 0.5), Chamfer-L1 and
F-score between marching-cubes meshes and the GT mesh, for the model and for the visual hull of the
same K exact masks. Writes recon.json, recon.csv, iou_vs_k.png, a few meshes and grid.png; the
output folder appears only when complete.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
from tqdm import tqdm

from common.cli import check_writable_dir, command, positive_int
from common.grid import grid_points_np, occupancy_to_mesh
from common.io import write_json_atomic, write_rows_atomic
from common.plotting import new_axes, save_axes
from eval.metrics import surface_distances
from eval.views import psnr_targets, view_order
from model.cli import open_checkpoint_and_split
from model.device import DEVICE_HELP, describe, device_arg, resolve_or_fail
from model.inference import iou, predict_occupancy, render_pixels
from model.render2d import psnr
from render import camera
from render.capture import CaptureConfig, Capturer, linear_to_srgb8, mesh_image
from render.dataset import SPLITS, load_views, object_dir
from render.imageio import write_png
from render.occupancy import points_inside, uniform_points
from render.shapes import family_list
from render.visual_hull import visual_hull

METHODS = ("model", "visual_hull")
CARVED = "model+carve"   # --carve: the network's occupancy set to 0 outside the visual hull of the same masks


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m eval.recon", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--split", default="test", choices=(*SPLITS, "all"))
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--points", type=positive_int, default=100000)
    p.add_argument("--max-views", type=positive_int, default=5)
    p.add_argument("--objects", type=positive_int, help="only the first N objects of the split")
    p.add_argument("--mc-resolution", type=positive_int, default=64, help="marching-cubes grid for meshes")
    p.add_argument("--meshes", type=int, default=3, help="objects whose meshes and images are saved")
    p.add_argument("--psnr-views", type=positive_int, default=20, help="2D models: target views per object")
    p.add_argument("--psnr-pixels", type=positive_int, default=200, help="2D models: random pixels per target view")
    p.add_argument("--psnr-samples", type=positive_int, default=128, help="2D models: samples per ray")
    p.add_argument("--device", type=device_arg, default="auto", help="where the network runs: " + DEVICE_HELP)
    p.add_argument("--iou-only", action="store_true",
                   help="IoU alone: no marching cubes, Chamfer distance or F-score (about 5x faster; --meshes 0)")
    p.add_argument("--carve", action="store_true",
                   help=f"also report '{CARVED}': the network's occupancy set to 0 outside the visual hull of the input "
                        "views' exact masks (a post-process, reported beside the network's own rows)")
    p.add_argument("--holdout-families", type=family_list, default=(),
                   help="F1,F2,...: also report the split's objects of these families and the others apart (e.g. the "
                        "families a checkpoint never trained on against those it did); recon.csv has each object's family")
    args = p.parse_args(argv)
    if args.iou_only:
        args.meshes = 0   # (no meshes are made)
    return args


def evaluate_object(model, obj_dir: Path, args) -> tuple[list[dict], dict]:
    """Rows (one per method and K) and the meshes {(method, K): mesh} of one object.

    For a 2D model (colour head) the model rows also hold ``psnr``: over ``--psnr-views`` dataset
    views that are never inputs (the views after the first ``--max-views`` of the seeded order; all
    of them when the dataset has fewer) x ``--psnr-pixels`` random pixels each, seeded per object.
    """
    import trimesh  # trimesh is slow to import: loaded only when used


    oid = obj_dir.name
    views = load_views(obj_dir)
    gt_mesh = trimesh.load(obj_dir / "mesh.ply", force="mesh")
    pts = uniform_points(oid, args.points)
    labels = points_inside(Capturer(str(obj_dir / "mesh.ply")).scene, pts)
    surfaces = not args.iou_only
    grid = grid_points_np(args.mc_resolution) if surfaces else None
    order = view_order(oid, len(views["c2w"]))
    two_d = model.cfg.colour_head
    targets = psnr_targets(oid, order, args.max_views, args.psnr_views, args.psnr_pixels,
                           views["rgb"].shape[1]) if two_d else []
    rows, meshes = [], {}
    for k in range(1, args.max_views + 1):
        v = order[:k]
        model_occ = model_grid = None
        hull = visual_hull(views["mask"][v], views["c2w"][v], pts)
        for method in METHODS + ((CARVED,) if args.carve else ()):
            if method == "model":
                occ = model_occ = predict_occupancy(model, views["rgb"][v], views["c2w"][v], pts, masks=views["mask"][v])
                occ_grid = model_grid = (predict_occupancy(model, views["rgb"][v], views["c2w"][v], grid,
                                                           masks=views["mask"][v]) if surfaces else None)
            elif method == CARVED:
                occ = model_occ * hull
                occ_grid = model_grid * visual_hull(views["mask"][v], views["c2w"][v], grid) if surfaces else None
            else:
                occ = hull
                occ_grid = visual_hull(views["mask"][v], views["c2w"][v], grid) if surfaces else None
            row = {"object": oid, "method": method, "k": k, "iou": iou(occ > 0.5, labels)}
            if surfaces:
                mesh = meshes[(method, k)] = occupancy_to_mesh(occ_grid.reshape((args.mc_resolution,) * 3))
                row.update(surface_distances(mesh, gt_mesh))
            else:
                row.update(chamfer_l1=float("nan"), fscore=float("nan"))
            if two_d:
                row["psnr"] = object_psnr(model, views, v, targets, args.psnr_samples) if method == "model" else float("nan")
            rows.append(row)
    return rows, meshes


def object_psnr(model, views: dict, inputs: np.ndarray, targets, samples: int) -> float:
    """PSNR (dB) over all target pixels of one object, pooled (one MSE)."""
    pred = [render_pixels(model, views["rgb"][inputs], views["c2w"][inputs], views["c2w"][t], pix, samples,
                          masks=views["mask"][inputs])
            for t, pix in targets]
    gt = [views["rgb"][t].reshape(-1, 3)[pix] / 255.0 for t, pix in targets]
    return psnr(np.concatenate(pred), np.concatenate(gt))


def _finite_mean(values) -> float:
    """Mean over the finite values (Chamfer is nan where marching cubes found no surface); nan if none."""
    v = [x for x in values if np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def summarise(rows: list[dict], max_views: int) -> dict:
    out = {}
    for method in dict.fromkeys(r["method"] for r in rows):
        out[method] = {}
        for k in range(1, max_views + 1):
            sel = [r for r in rows if r["method"] == method and r["k"] == k]
            ious = np.array([r["iou"] for r in sel])
            out[method][str(k)] = {"iou_mean": float(ious.mean()), "iou_worst": float(ious.min()), "n": len(sel),
                                   "chamfer_l1_mean": _finite_mean([r["chamfer_l1"] for r in sel]),
                                   "fscore_mean": float(np.mean([r["fscore"] for r in sel]))}
            if method == "model" and sel and "psnr" in sel[0]:
                out[method][str(k)]["psnr_mean"] = float(np.mean([r["psnr"] for r in sel]))
    return out


def family_groups(rows: list[dict], held: tuple[str, ...], max_views: int) -> dict:
    """The summary (and printed table) of the objects of the ``held`` families and of the others apart."""
    out = {}
    for name, rows_of in (("held-out families", [r for r in rows if r["family"] in held]),
                          ("other families", [r for r in rows if r["family"] not in held])):
        if rows_of:
            print(f"{name} ({', '.join(held)}):" if name.startswith("held") else f"{name}:")
            out[name] = {**summarise(rows_of, max_views), "objects": len({r["object"] for r in rows_of})}
            out[name]["table"] = print_table(out[name], max_views)
    return out


def print_table(summary: dict, max_views: int) -> str:
    lines = [f"{'method':<12}{'K':>3}{'IoU mean':>10}{'IoU worst':>11}{'Chamfer-L1':>12}{'F@1%':>8}{'PSNR':>8}{'n':>5}"]
    for method in _methods_of(summary):
        for k in range(1, max_views + 1):
            s = summary[method][str(k)]
            p = f"{s['psnr_mean']:>8.2f}" if "psnr_mean" in s else f"{'-':>8}"
            lines.append(f"{method:<12}{k:>3}{s['iou_mean']:>10.4f}{s['iou_worst']:>11.4f}"
                         f"{s['chamfer_l1_mean']:>12.4f}{s['fscore_mean']:>8.3f}{p}{s['n']:>5}")
    text = "\n".join(lines)
    print(text)
    return text


def _methods_of(summary: dict) -> list[str]:
    """The methods a summary holds, in the order of the rows (the summary's other keys are not methods)."""
    return [m for m in summary if m in METHODS or m == CARVED]


def plot_iou(summary: dict, max_views: int, path: Path) -> None:
    ks = list(range(1, max_views + 1))
    fig, ax = new_axes((4.5, 3.2))
    for method in _methods_of(summary):
        ax.plot(ks, [summary[method][str(k)]["iou_mean"] for k in ks], "o-", label=f"{method} (mean)")
        ax.plot(ks, [summary[method][str(k)]["iou_worst"] for k in ks], "x--", alpha=0.6, label=f"{method} (worst)")
    save_axes(fig, ax, "input views K", "IoU", ks, path)


def image_grid(saved: list[tuple[Path, dict]], max_views: int, path: Path) -> None:
    """Rows: first input view, GT mesh, model meshes for K = 1, 3, max (Mitsuba renders)."""
    c2w = camera.overview_c2w()
    white = cfg = None
    ks = sorted({1, min(3, max_views), max_views})
    rows = []
    for obj_dir, meshes in saved:
        views = load_views(obj_dir)
        first = views["rgb"][view_order(obj_dir.name, len(views["c2w"]))[0]]
        if cfg is None:  # tiles at the dataset's resolution, so they line up with the input view
            cfg = CaptureConfig(resolution=first.shape[0], spp=16)
            white = np.full_like(first, 255)
        tiles = [first, linear_to_srgb8(Capturer(str(obj_dir / "mesh.ply"), cfg).rgb(c2w, 0))]
        tiles += [white if meshes[("model", k)] is None else mesh_image(meshes[("model", k)], cfg, c2w) for k in ks]
        rows.append(np.concatenate(tiles, 1))
    write_png(path, np.concatenate(rows, 0))


def render_grid(model, obj_dirs: list[Path], args, path: Path) -> None:
    """2D models: per object, a target view's Mitsuba capture then the model's renderings from K = 1, 3, max."""
    ks = sorted({1, min(3, args.max_views), args.max_views})
    rows = []
    for d in obj_dirs:
        views = load_views(d)
        order = view_order(d.name, len(views["c2w"]))
        R = views["rgb"].shape[1]
        t = psnr_targets(d.name, order, args.max_views, 1, 1, R)[0][0]
        tiles = [views["rgb"][t]]
        for k in ks:
            img = render_pixels(model, views["rgb"][order[:k]], views["c2w"][order[:k]], views["c2w"][t], None,
                                args.psnr_samples, masks=views["mask"][order[:k]])
            tiles.append(np.round(np.clip(img, 0, 1) * 255).astype(np.uint8).reshape(R, R, 3))
        rows.append(np.concatenate(tiles, 1))
    write_png(path, np.concatenate(rows, 0))


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    model, state, ids, manifest = open_checkpoint_and_split(args.checkpoint, args.data, args.split, args.objects)
    device = resolve_or_fail(args.device)
    model.to(device)
    check_writable_dir(args.out.parent if args.out.parent != Path("") else Path("."), "--out")
    tmp = Path(tempfile.mkdtemp(prefix=args.out.name + ".partial-", dir=args.out.parent))
    try:
        rows, saved = [], []
        for i, oid in enumerate(tqdm(ids, desc="objects", unit="obj", dynamic_ncols=True)):
            obj_rows, meshes = evaluate_object(model, object_dir(args.data, oid), args)
            rows += obj_rows
            if i < args.meshes:
                (tmp / "meshes").mkdir(exist_ok=True)
                for (method, k), m in meshes.items():
                    if m is not None and method == "model":
                        m.export(tmp / "meshes" / f"{oid}_model_k{k}.ply")
                shutil.copy(object_dir(args.data, oid) / "mesh.ply", tmp / "meshes" / f"{oid}_gt.ply")
                saved.append((object_dir(args.data, oid), meshes))
        family = {oid: manifest["objects"][oid].get("family") or "" for oid in ids}
        for row in rows:
            row["family"] = family[row["object"]]
        summary = summarise(rows, args.max_views)
        table = print_table(summary, args.max_views)
        by_family = family_groups(rows, args.holdout_families, args.max_views) if args.holdout_families else {}
        result = {**summary, "split": args.split, "holdout_families": list(args.holdout_families),
                  "by_family": by_family, "objects": len(ids), "points": args.points,
                  "checkpoint": str(args.checkpoint), "checkpoint_step": state.get("step"),
                  "device": describe(device),
                  "dataset_checksum": manifest["checksum"], "table": table}
        write_json_atomic(tmp / "recon.json", result)
        write_rows_atomic(tmp / "recon.csv", rows, ["object", "family", *(k for k in rows[0] if k not in ("object", "family"))])
        plot_iou(summary, args.max_views, tmp / "iou_vs_k.png")
        if saved:
            image_grid(saved, args.max_views, tmp / "grid.png")
            if model.cfg.colour_head:
                render_grid(model, [d for d, _ in saved], args, tmp / "renders.png")
        if args.out.exists():
            shutil.rmtree(args.out)
        os.replace(tmp, args.out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    print(f"wrote {args.out}/recon.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
