"""Tables, paired bootstrap intervals and plots of an ``nbv.run`` result folder."""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from common.plotting import new_axes, save_axes
from common.stats import paired_bootstrap, per_object_wins, share_fell


def load_rows(out: Path) -> list[dict]:
    with open(out / "episodes.csv", newline="") as f:
        return list(csv.DictReader(f))


def metrics_of(rows: list[dict]) -> list[str]:
    """``iou``, and ``psnr`` when the run measured it (2D models)."""
    return ["iou"] + (["psnr"] if rows and rows[0].get("psnr") not in (None, "", "nan") else [])


def iou_table(rows: list[dict], metric: str = "iou") -> tuple[dict[str, np.ndarray], list[str], list[str], int]:
    """{policy: (objects, inits, steps) array of ``metric``}, object ids, policies, steps (nan where missing)."""
    objects = sorted({r["object"] for r in rows})
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    inits = sorted({int(r["init"]) for r in rows})
    steps = max(int(r["step"]) for r in rows)
    oi, ii = {o: k for k, o in enumerate(objects)}, {i: k for k, i in enumerate(inits)}
    arr = {p: np.full((len(objects), len(inits), steps), np.nan) for p in policies}
    for r in rows:
        arr[r["policy"]][oi[r["object"]], ii[int(r["init"])], int(r["step"]) - 1] = float(r[metric])
    return arr, objects, policies, steps


def complete_objects(rows: list[dict]) -> tuple[list[dict], list[str]]:
    """The rows of the objects every policy finished for every init and step, and the ids left out,
    so that every mean and every policy-to-policy comparison is over the same episodes (a folder
    can hold policies run on different numbers of objects). All rows when no object is complete."""
    arr, objects, policies, _ = iou_table(rows)
    keep = {o for k, o in enumerate(objects) if all(np.isfinite(arr[p][k]).all() for p in policies)}
    if not keep:
        return rows, []
    return [r for r in rows if r["object"] in keep], sorted(set(objects) - keep)


def object_families(out: Path) -> dict[str, str]:
    """{object id: family} from the manifest of the dataset the run used (config.json's ``data``),
    empty when the run or the dataset does not say (real meshes have no family)."""
    try:
        data = Path(json.loads((out / "config.json").read_text())["data"])
        objects = json.loads((data / "manifest.json").read_text())["objects"]
        return {k: v.get("family", "") for k, v in objects.items()}
    except (OSError, KeyError, ValueError, TypeError):
        return {}


def write_per_object(out: Path, arrays: dict[str, dict[str, np.ndarray]], objects: list[str]) -> None:
    """per_object.csv: object, its family (procedural parts), policy, step, then per metric the mean
    over inits and its difference to random's (empty without random), to find the objects a
    policy's mean depends on."""
    metrics = list(arrays)
    policies = list(arrays[metrics[0]])
    steps = next(iter(arrays[metrics[0]].values())).shape[2]
    family = object_families(out)
    randoms = {m: arrays[m].get("random") for m in metrics}
    cols = ["object", "family", "policy", "step"] + [c for m in metrics for c in (f"{m}_mean", f"{m}_minus_random")]
    tmp = out / "per_object.csv.tmp"
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for k, o in enumerate(objects):
            for p in policies:
                for s in range(steps):
                    row = [o, family.get(o, ""), p, s + 1]
                    for m in metrics:
                        mean = float(np.nanmean(arrays[m][p][k, :, s]))
                        rand = randoms[m]
                        row += [f"{mean:.6f}", f"{mean - float(np.nanmean(rand[k, :, s])):+.6f}" if rand is not None else ""]
                    w.writerow(row)
    tmp.replace(out / "per_object.csv")


def summarise_run(out: Path, budget: int | None = None) -> dict:
    """summary.json: per policy and step ``{m}_mean``, ``{m}_worst``, ``{m}_std`` for m = iou (and psnr);
    per policy against random ``diff_mean``, ``ci_low``, ``ci_high`` (IoU; ``vs_random_psnr`` for PSNR).
    Also writes tables.txt, per_object.csv and the plots."""
    rows, left_out = complete_objects(load_rows(out))
    summary, arrays, objects = summarise_rows(rows, left_out)
    policies, steps = list(summary["policies"]), max(int(r["step"]) for r in rows)
    write_per_object(out, arrays, objects)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "tables.txt").write_text(summary["tables"] + "\n")
    plot(out, summary, policies, steps)
    return summary


def summarise_rows(rows: list[dict], left_out: list[str] | None = None) -> tuple[dict, dict, list[str]]:
    """The summary of :func:`summarise_run` (with its ``tables`` text) of episodes.csv rows whose every
    policy has the same episodes; also {metric: :func:`iou_table` arrays} and the object ids."""
    metrics = metrics_of(rows)
    arr, objects, policies, steps = iou_table(rows)
    summary = {"objects": len(objects), "objects_left_out": left_out or [],
               "inits": int(next(iter(arr.values())).shape[1]), "metrics": metrics,
               "policies": {p: {str(s + 1): {} for s in range(steps)} for p in policies}}
    arrays = {}
    for m in metrics:
        arr = arrays[m] = iou_table(rows, m)[0]
        for p in policies:
            a = arr[p]
            for s, fell in enumerate(share_fell(a), start=1):
                summary["policies"][p][str(s + 1)][f"{m}_fell"] = fell
            for s in range(steps):
                summary["policies"][p][str(s + 1)].update({
                    f"{m}_mean": float(np.nanmean(a[:, :, s])),
                    f"{m}_worst": float(np.nanmean(np.nanmin(a[:, :, s], axis=1))),
                    f"{m}_std": float(np.nanmean(np.nanstd(a[:, :, s], axis=1)))})
        vs = {}
        if "random" in arr:
            for p in policies:
                if p != "random":
                    vs[p] = {}
                    for s in range(steps):
                        diff = arr[p][:, :, s] - arr["random"][:, :, s]
                        d, lo, hi = paired_bootstrap(diff)
                        vs[p][str(s + 1)] = {"diff_mean": d, "ci_low": lo, "ci_high": hi, **per_object_wins(diff)}
        summary["vs_random" if m == "iou" else f"vs_random_{m}"] = vs
    for p in policies:
        sec = [float(r["seconds"]) for r in rows if r["policy"] == p and int(r["step"]) > 1]
        summary["policies"][p]["seconds_per_decision"] = float(np.mean(sec)) if sec else 0.0
    if "oracle" in policies and "random" in policies and "candidate" in policies:
        gap = {}
        for s in range(1, steps):
            r_, c_, o_ = (summary["policies"][k][str(s + 1)]["iou_mean"] for k in ("random", "candidate", "oracle"))
            gap[str(s + 1)] = float((c_ - r_) / (o_ - r_)) if o_ - r_ > 1e-9 else float("nan")
        summary["candidate_gap_closed"] = gap
    summary["tables"] = format_tables(summary, policies, steps)
    return summary, arrays, objects


def policy_width(policies) -> int:
    """Width of a table's policy column: 11, or wider for long policy names."""
    return max(11, max(len(p) for p in policies) + 1)


def format_tables(summary: dict, policies: list[str], steps: int) -> str:
    w = policy_width(policies)
    head = f"{'policy':<{w}}" + "".join(f"{'step ' + str(s):>10}" for s in range(1, steps + 1))
    out = []
    if summary.get("objects_left_out"):
        out.append(f"({len(summary['objects_left_out'])} objects left out: not every policy finished them)")
    for m in summary.get("metrics", ["iou"]):
        name = m.upper() if m == "psnr" else "IoU"
        for key, title in ((f"{m}_mean", f"mean {name}"), (f"{m}_worst", f"{name}: worst case over inits (mean over objects)"),
                           (f"{m}_std", f"{name}: std over inits (mean over objects)")):
            out += [f"\n{title} ({summary['objects']} objects x {summary['inits']} inits)", head]
            for p in policies:
                out.append(f"{p:<{w}}" + "".join(f"{summary['policies'][p][str(s)][key]:>10.4f}" for s in range(1, steps + 1)))
        vs = summary.get("vs_random" if m == "iou" else f"vs_random_{m}")
        if vs:
            out += [f"\n{name} difference to random, mean [paired bootstrap 95% interval over objects]",
                    f"{'policy':<{w}}" + "".join(f"{'step ' + str(s):>26}" for s in range(2, steps + 1))]
            for p, d in vs.items():
                out.append(f"{p:<{w}}" + "".join(
                    f"{d[str(s)]['diff_mean']:>+9.4f} [{d[str(s)]['ci_low']:+.4f},{d[str(s)]['ci_high']:+.4f}]"
                    for s in range(2, steps + 1)))
            out += ["\nobjects on which the policy beats random over its inits: wins/objects, median per-object "
                    "difference (two-sided sign test p)", f"{'policy':<{w}}" + "".join(
                        f"{'step ' + str(s):>26}" for s in range(2, steps + 1))]
            for p, d in vs.items():
                out.append(f"{p:<{w}}" + "".join(
                    f"{d[str(s)]['wins']:>3}/{d[str(s)]['objects']:<3}{d[str(s)]['median']:+.4f} (p {d[str(s)]['sign_p']:.3f})"
                    for s in range(2, steps + 1)))
        out += [f"\nshare of episodes whose {name} fell with the view acquired at this step",
                f"{'policy':<{w}}" + "".join(f"{'step ' + str(s):>10}" for s in range(2, steps + 1))]
        for p in policies:
            out.append(f"{p:<{w}}" + "".join(f"{summary['policies'][p][str(s)][f'{m}_fell']:>10.1%}"
                                            for s in range(2, steps + 1)))
    if "candidate_gap_closed" in summary:
        out.append("\nshare of the random-to-oracle gap closed by candidate: " +
                   ", ".join(f"step {k}: {v:.0%}" for k, v in summary["candidate_gap_closed"].items()))
    out.append("\nseconds per decision: " + ", ".join(
        f"{p} {summary['policies'][p]['seconds_per_decision']:.2f}" for p in policies))
    return "\n".join(out)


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


def run_config(results: Path) -> dict:
    """An nbv.run folder's config.json ({} when it is missing or unreadable)."""
    try:
        return json.loads((results / "config.json").read_text())
    except (OSError, ValueError):
        return {}


def run_field_factory(results: Path, config: dict, checkpoint: Path | None):
    """A function making fresh base fields of the run: the network of ``checkpoint``, else of the
    checkpoint the run's ``config`` names, or the run's ``--field`` (nbv.user_field); one-line errors."""
    from common.cli import fail, shipped_path
    from model.checkpoint import CheckpointError, load_model
    from nbv.run import base_field_factory
    from nbv.user_field import FieldError, field_spec_of, make_field
    if config.get("field") and checkpoint is None:
        spec = field_spec_of(config["field"])
        try:
            make_field(spec)   # fails here, in one line, rather than inside the drawing
        except FieldError as exc:
            fail(str(exc))
        return base_field_factory(None, spec)
    ckpt = checkpoint or (shipped_path(config["checkpoint"]) if config.get("checkpoint") else None)
    if ckpt is None:
        fail(f"{results}: no readable config.json naming the checkpoint; pass --checkpoint")
    try:
        return base_field_factory(load_model(ckpt)[0], None)
    except CheckpointError as exc:
        fail(str(exc))


def row_position(row: dict) -> np.ndarray:
    """(3,) float64 camera position of an episodes.csv row (the pose the step acquired)."""
    return np.array([float(row["x"]), float(row["y"]), float(row["z"])])


def chosen_views_grid(out: Path, data: Path, make_field, rows: list[dict] | None = None,
                      mesh_resolution: int = 32) -> Path:
    """chosen_views.png: for the first object and init, each policy's acquired views (columns =
    steps), re-captured with Mitsuba at the recorded poses with the run's capture seeds, and under
    each view the reconstruction after that step by a fresh field of ``make_field()`` (nbv.run.base_field_factory:
    marching cubes of its occupancy on a ``mesh_resolution``^3 grid, nbv.run's decision grid, rendered from the overview camera) with the step's
    recorded IoU; the first column shows the ground-truth mesh from the same camera.
    chosen_views.txt names the object, init, rows and columns."""
    import torch

    from common.grid import occupancy_to_mesh
    from nbv.fields import CachedField
    from nbv.run import Episode, capture_at
    from render import camera
    from render.capture import linear_to_srgb8, mesh_image
    rows = rows or load_rows(out)
    first = (rows[0]["object"], rows[0]["init"])
    sel = [r for r in rows if (r["object"], r["init"]) == first]
    policies = list(dict.fromkeys(r["policy"] for r in sel))
    steps = max(int(r["step"]) for r in sel)
    ep = Episode(data / "objects" / first[0], 1)
    cfg, R = ep.capturer.cfg, ep.capturer.cfg.resolution
    overview = camera.overview_c2w()
    blank = np.full((R, R, 3), 255, np.uint8)
    gt = linear_to_srgb8(ep.capturer.rgb(overview, 0))
    tiles = {}     # (policy, step) -> (view, reconstruction, IoU)
    recons = {}    # the poses acquired so far -> reconstruction image (the shared first view's once)
    for p in policies:
        field_, poses = CachedField(make_field(), mesh_resolution), ()
        for r in sorted((x for x in sel if x["policy"] == p), key=lambda x: int(x["step"])):
            pos = row_position(r)
            rgb, mask, c2w = capture_at(ep, int(first[1]), pos)
            poses += (tuple(pos),)
            field_.add_view(rgb, mask, c2w)
            if poses not in recons:
                with torch.no_grad():
                    mesh = occupancy_to_mesh(field_.grid().numpy())
                recons[poses] = blank if mesh is None else mesh_image(mesh, cfg, overview)
            tiles[(p, int(r["step"]))] = (rgb, recons[poses], float(r["iou"]))
    path = out / "chosen_views.png"
    _tile_figure(policies, steps, tiles, gt, blank, first, path)
    (out / "chosen_views.txt").write_text(
        f"object {first[0]}, init {first[1]}; rows: {', '.join(policies)} (each: the acquired view, then the "
        "reconstruction after it from the overview camera, with the step's IoU; first column: the ground-truth mesh); "
        f"columns: steps 1..{steps}\n")
    return path


def _tile_figure(policies: list[str], steps: int, tiles: dict, gt: np.ndarray, blank: np.ndarray, first, path: Path) -> None:
    """The labelled grid of :func:`chosen_views_grid`: per policy a row of views and a row of reconstructions."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    """``python -m nbv.report RESULTS``: summary.json, tables.txt, per_object.csv and the plots again
    from RESULTS/episodes.csv (e.g. for a folder written by an older version); with ``--views`` also
    chosen_views.png, with its reconstructions, from the run's checkpoint and dataset."""
    from common.cli import fail
    p = argparse.ArgumentParser(prog="python -m nbv.report", description=main.__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="an nbv.run --out folder")
    p.add_argument("--views", action="store_true",
                   help="also draw chosen_views.png again (views and reconstructions; needs the run's dataset and checkpoint)")
    p.add_argument("--data", type=Path, help="with --views: the dataset (default: the run's config.json)")
    p.add_argument("--checkpoint", type=Path, help="with --views: the checkpoint (default: the run's config.json)")
    args = p.parse_args(argv)
    if not (args.results / "episodes.csv").is_file():
        fail(f"{args.results}: no episodes.csv (not an nbv.run --out folder)")
    rows = load_rows(args.results)
    if not rows:
        fail(f"{args.results / 'episodes.csv'}: no episodes yet")
    if args.views:   # checked before anything is rewritten
        config = run_config(args.results)
        data = args.data or (Path(config["data"]) if "data" in config else None)
        if data is None or (args.checkpoint or config.get("checkpoint") or config.get("field")) is None:
            fail(f"{args.results}: no readable config.json naming the dataset and checkpoint; pass --data and --checkpoint")
        if not (data / "objects" / rows[0]["object"] / "mesh.ply").is_file():
            fail(f"--data {data}: no object {rows[0]['object']} (the run's first object)")
        make_field = run_field_factory(args.results, config, args.checkpoint)
    print(summarise_run(args.results)["tables"])
    if args.views:
        print(f"wrote {chosen_views_grid(args.results, data, make_field, rows, mesh_resolution=config.get('grid', 32))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
