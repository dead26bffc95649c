"""Does uncertainty predict error? ``python -m eval.analyse RESULTS``.

Reads an nbv.run result folder (its config.json names the dataset, checkpoint, preset and seed)
and writes RESULTS/analysis/:

* decisions.csv: every candidate of every replayed ``candidate`` decision with its view
  uncertainty, true view error (silhouette, depth, combined), the IoU gain of acquiring it and the
  per-pixel AUSE of its uncertainty image (against the random and oracle orderings);
* gradients.csv: along replayed ``gradient`` episodes, the ascent directions of predicted
  uncertainty and of the true error (Mitsuba AD + PyTorch), their cosine on the sphere, and for the
  first position of each episode a central finite-difference check of the true-error gradient;
* calibration.json: reliability diagrams, the beta table on validation, test before/after;
* analysis.json: the summaries (read by ``python -m eval.report``), and error_images.png.

Per-episode results are kept in analysis/episodes/ (written atomically), so an interrupted
analysis resumes where it stopped.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from common.cli import add_cluster_job_args, claim_output_folder, command, fail, positive_int
from common.cluster import ClusterError, connect, ray_map
from common.faults import fault_point
from common.files import read_json
from common.io import write_json_atomic, write_rows_atomic
from common.stats import format_interval, object_interval, too_few_note
from eval.calibration import calibration_study
from eval.plots import analysis_plots
from eval.replays import GRADIENT_FIELDS, Replayer, ReplaySettings
from model.cli import open_checkpoint_and_split
from model.device import device_arg, resolve_or_fail
from nbv.episodes.config_file import read_run_config
from nbv.episodes.decisions import CANDIDATE_FIELDS, summarise_decisions
from nbv.episodes.episode import default_threads
from nbv.results.run_folder import read_episodes
from nbv.scoring.uncertainty import load_preset
from render.dataset import object_ids

ANSWER_AT_SCALE = "reference/uncertainty-3d/scores.json"
"""The shipped answer at test-split scale (eval.scores), which format_summary points to."""
PICTURES = 8   # the chosen views' error images kept for error_images.png


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m eval.analyse", description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="an nbv.run output folder")
    p.add_argument("--episodes", type=positive_int, default=10, help="candidate episodes to replay (first N)")
    p.add_argument("--gradient-episodes", type=positive_int, default=3, help="gradient episodes to replay")
    p.add_argument("--iou-points", type=positive_int, default=20000, help="points for the IoU gain of a candidate")
    p.add_argument("--calibration-points", type=positive_int, default=10000, help="points per object and K")
    p.add_argument("--calibration-objects", type=positive_int, default=21, help="objects per split")
    p.add_argument("--skip-calibration", action="store_true")
    p.add_argument("--data", type=Path, help="override the dataset of config.json")
    p.add_argument("--checkpoint", type=Path, help="override the checkpoint of config.json")
    p.add_argument("--device", type=device_arg, default=None,
                   help="where the network runs (default: the run's, from config.json: cpu for older runs); another "
                        "device than the run's replays it up to float rounding")
    add_cluster_job_args(p, "episode replays (one per task)", "--data and --checkpoint",
                         "time one replay of each kind on the first episode still to replay, then print the replays "
                         "to run and the hours they will take here and per worker")
    return p.parse_args(argv)


def read_run(results: Path) -> tuple[dict, list[dict]]:
    cfg_path, ep_path = results / "config.json", results / "episodes.csv"
    for path in (cfg_path, ep_path):
        if not path.is_file():
            fail(f"{path}: missing; RESULTS must be a folder written by python -m nbv.run")
    cfg = read_run_config(results)
    return cfg, read_episodes(ep_path, int(cfg["budget"]))   # (another command's file: read, never rewritten)


def episodes_of(rows: list[dict], policy: str, limit: int) -> list[tuple[str, int, list[dict]]]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["policy"] == policy:
            groups.setdefault((r["object"], int(r["init"])), []).append(r)
    keys = sorted(groups, key=lambda k: (k[1], k[0]))[:limit]   # spread over objects first
    return [(o, i, groups[(o, i)]) for o, i in keys]


def _episode_file(folder: Path, kind: str, object_id: str, init: int) -> Path:
    return folder / f"{kind}-{object_id}-{init}.json"


def saved_rows(path: Path) -> list[dict] | None:
    """An episode's saved rows; None when there are none (never written whole: recomputed)."""
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        return None


def run_replays(items: list[tuple], folder: Path, compute) -> tuple[dict[str, list[dict]], list[dict]]:
    """(per kind the rows of its items in the items' order, the pictures of those computed now): only the items
    not saved yet go to ``compute`` (an iterator of (item, (rows, pictures)) as they finish), each
    saved atomically as it comes back."""
    rows_of = {item[:3]: saved_rows(_episode_file(folder, *item[:3])) for item in items}
    todo = [item for item in items if rows_of[item[:3]] is None]
    pictures = {}
    for item, (rows, pics) in tqdm(compute(todo), total=len(todo), desc="episode replays", unit="ep", dynamic_ncols=True):
        write_json_atomic(_episode_file(folder, *item[:3]), rows)
        fault_point("item")
        rows_of[item[:3]], pictures[item[:3]] = rows, pics
    rows = {kind: [r for item in items if item[0] == kind for r in rows_of[item[:3]]] for kind in ("candidate", "gradient")}
    return rows, [p for item in items for p in pictures.get(item[:3], [])][:PICTURES]


def write_csv(path: Path, rows: list[dict], fields: list[str]) -> None:
    write_rows_atomic(path, [{k: r.get(k) for k in fields} for r in rows], fields)


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    if not args.dry_run:   # claimed before anything is read: never while nbv.run writes the folder
        claim_output_folder(args.results, "RESULTS")
    run_cfg, rows = read_run(args.results)
    data = args.data or Path(run_cfg["data"])
    if run_cfg.get("field") and args.checkpoint is None:
        fail(f"{args.results}: a run of --field {run_cfg['field']['field']}, not of a checkpoint: the analysis replays "
             "the network's uncertainty (pass --checkpoint to analyse a network on the run's episodes)")
    checkpoint = args.checkpoint or Path(run_cfg["checkpoint"])
    model, state, _, manifest = open_checkpoint_and_split(checkpoint, data, run_cfg["split"], None)
    device = resolve_or_fail(args.device or run_cfg.get("device", "cpu"))
    model.to(device)
    if manifest["checksum"] != run_cfg.get("dataset_checksum", manifest["checksum"]):
        fail(f"{data}: dataset checksum differs from the one the run in {args.results} used")
    try:
        load_preset(run_cfg["preset"])
    except ValueError as exc:
        fail(str(exc))
    cand_eps = episodes_of(rows, "candidate", args.episodes)
    if not cand_eps:
        fail(f"{args.results}/episodes.csv: no complete 'candidate' episodes to analyse")
    # the first episodes keep their chosen views' error images (at most PICTURES in all)
    items = [("candidate", o, i, r, k < PICTURES) for k, (o, i, r) in enumerate(cand_eps)]
    items += [("gradient", o, i, r, False) for o, i, r in episodes_of(rows, "gradient", args.gradient_episodes)]
    settings = ReplaySettings(run=run_cfg, data=data, checkpoint=checkpoint, device=str(device),
                              iou_points=args.iou_points,
                              threads=args.threads or default_threads(args.workers if args.ray else 1))
    out = args.results / "analysis"
    if args.dry_run:
        return dry_run(args, settings, model, items, out / "episodes")
    if args.ray is not None:   # before anything is written: a cluster that is not there leaves nothing
        try:
            connect(args.ray, args.workers * settings.threads)
        except ClusterError as exc:
            fail(str(exc))
    (out / "episodes").mkdir(parents=True, exist_ok=True)
    if args.ray is not None:
        def compute(todo):
            return ray_map(partial(Replayer, settings), todo, args.workers, settings.threads)
    else:
        replayer = Replayer(settings, model)

        def compute(todo):
            return ((item, replayer(item)) for item in todo)
    try:
        replayed, pictures = run_replays(items, out / "episodes", compute)
    except ClusterError as exc:
        fail(str(exc))
    decisions, grads = replayed["candidate"], replayed["gradient"]
    write_csv(out / "decisions.csv", decisions, CANDIDATE_FIELDS)
    summary = {"decisions": summarise_decisions(decisions)}
    if grads:
        write_csv(out / "gradients.csv", grads, GRADIENT_FIELDS)
    summary["gradients"] = summarise_gradients(grads)

    if not args.skip_calibration:
        cal_path = out / "calibration.json"
        if cal_path.is_file():
            cal = read_json(cal_path, "a calibration study")
        else:
            cal = calibration_study(model, data, *calibration_objects(args, data), args.calibration_points)
            write_json_atomic(cal_path, cal)
        summary["calibration"] = {k: v for k, v in cal.items() if k != "reliability"}
    summary["source"] = {"results": str(args.results), "checkpoint": str(checkpoint), "data": str(data),
                         "preset": run_cfg["preset"], "episodes": len(cand_eps),
                         "gradient_episodes": sum(item[0] == "gradient" for item in items)}
    analysis_plots(out, summary, decisions, grads, pictures)
    write_json_atomic(out / "analysis.json", summary)
    print(format_summary(summary))
    print(f"analysis in {out}")
    return 0


def calibration_objects(args, data: Path) -> tuple[list[str], list[str]]:
    """(validation ids, test ids) of the calibration study: the first --calibration-objects of each."""
    try:
        return tuple(object_ids(data, s)[: args.calibration_objects] for s in ("val", "test"))
    except ValueError as exc:
        fail(f"{exc} (calibration uses the val and test splits; --skip-calibration skips it)")


def dry_run(args, settings: ReplaySettings, model, items: list[tuple], folder: Path) -> int:
    """``--dry-run``: the replays still to run, one of each kind timed on the first such episode, and
    the calibration study timed on one validation object; the hours here and per worker."""
    todo = [item for item in items if saved_rows(_episode_file(folder, *item[:3])) is None]
    replayer, seconds = Replayer(settings, model), {}
    for kind in ("candidate", "gradient"):
        first = next((item for item in todo if item[0] == kind), None)
        if first is not None:
            start = time.perf_counter()
            replayer((*first[:4], False))
            seconds[kind] = time.perf_counter() - start
    lines = [f"{'replay':<12}{'episodes':>9}{'s/episode':>11}{'core-hours':>12}"]
    total = 0.0
    for kind, s in seconds.items():
        n = sum(item[0] == kind for item in todo)
        total += n * s
        lines.append(f"{kind:<12}{n:>9}{s:>11.1f}{n * s / 3600:>12.2f}")
    if not args.skip_calibration and not (folder.parent / "calibration.json").is_file():
        val, test = calibration_objects(args, settings.data)
        start = time.perf_counter()
        calibration_study(model, settings.data, val[:1], val[:1], args.calibration_points, progress=False)
        per_object = (time.perf_counter() - start) / 2
        cal = per_object * (len(val) + len(test))
        total += cal
        lines.append(f"{'calibration':<12}{len(val) + len(test):>9}{per_object:>11.1f}{cal / 3600:>12.2f}")
    print("\n".join(lines))
    hours = total / 3600
    print(f"dry run: {len(todo)} episode replays to run ({len(items) - len(todo)} saved), with {settings.threads} "
          f"thread(s): about {hours:.2f} h in this process, {hours / args.workers:.2f} h on {args.workers} Ray "
          "worker(s) (the calibration runs here); nothing written")
    return 0


def gradient_steps(rows: list[dict]) -> list[dict]:
    """Per step between consecutive iterates of a decision (rows with ``iou_after``): whether it
    raised the view's true error (the ascent the policy hopes for) and whether the IoU after
    acquiring the new iterate's view beats the old one's (the step lowered the reconstruction's error)."""
    by_decision: dict[tuple, list[dict]] = {}
    for r in rows:
        if r.get("iou_after") is not None and np.isfinite(r["iou_after"]):
            by_decision.setdefault((r["object"], r["init"], r["step"]), []).append(r)
    out = []
    for (obj, _, _), its in by_decision.items():
        its = sorted(its, key=lambda r: r["iterate"])
        out += [{"object": obj, "error_rose": float(b["true_error"] > a["true_error"]),
                 "iou_gain": b["iou_after"] - a["iou_after"]} for a, b in zip(its, its[1:], strict=False)]
    return out


def summarise_gradients(rows: list[dict]) -> dict:
    """The cosines (mean with a 95 % interval over objects, median, share positive), the true-error
    gradient's finite-difference check, the steps (:func:`gradient_steps`) and the step of size 0."""
    finite = [r for r in rows if np.isfinite(r["cosine"])]
    cos = np.array([r["cosine"] for r in finite], np.float64)
    fd = np.array([r["fd_rel_error"] for r in rows], np.float64)
    fd = fd[np.isfinite(fd)]
    if not len(cos):
        return {"n": 0}
    decisions = len({(r["object"], r["init"], r["step"]) for r in rows})
    interval = object_interval([r["object"] for r in finite], cos)
    out = {"n": int(len(cos)), "decisions": decisions, "episodes": len({(r["object"], r["init"]) for r in rows}),
           "cosine_mean": float(cos.mean()), "cosine_lo": interval["lo"], "cosine_hi": interval["hi"],
           "cosine_median": float(np.median(cos)), "share_positive": float((cos > 0).mean()), "cosines": cos.tolist(),
           "fd_checks": int(len(fd)), "fd_rel_error_max": float(fd.max()) if len(fd) else float("nan"),
           "fd_rel_error_median": float(np.median(fd)) if len(fd) else float("nan")}
    steps = gradient_steps(rows)
    if steps:
        gains = np.array([s["iou_gain"] for s in steps])
        moved = gains != 0
        out["steps"] = {"n": len(steps), "share_error_rose": float(np.mean([s["error_rose"] for s in steps])),
                        "moved": int(moved.sum()), "share_lowered_error": float((gains > 0).sum() / max(moved.sum(), 1)),
                        "iou_gain": object_interval([s["object"] for s in steps], gains)}
    zero = [r for r in rows if r.get("zero_step_cosine") is not None and np.isfinite(r["zero_step_cosine"])]
    if zero:
        out["zero_step"] = {"n": len(zero),
                            "max_abs_iou_change": float(max(abs(r["zero_step_iou_change"]) for r in zero)),
                            "max_abs_cosine_change": float(max(abs(r["zero_step_cosine"] - r["cosine"]) for r in zero))}
    return out


def format_summary(s: dict) -> str:
    d = s["decisions"]
    lines = [f"mean Spearman over decisions (n decisions); {d['decisions']} decisions of {d['candidates']} candidates in all",
             "step  u vs error (volume)  u vs error (surface)  u vs IoU gain"]
    for step, e in d["spearman_uncertainty_error"].items():
        cells = [d[k][step] for k in ("spearman_uncertainty_error", "spearman_uncertainty_error_surface",
                                      "spearman_uncertainty_gain")]
        note = too_few_note(e["n"])
        lines.append(f"{step:>4}  " + "  ".join(f"{c.get('mean', float('nan')):+.3f} (n={c['n']})".ljust(20)
                                               for c in cells) + (f"  [{note}]" if note else ""))
    a = d["ause"]
    lines.append(f"AUSE: uncertainty {a['uncertainty_mean']:.4f}, random {a['random_mean']:.4f}; "
                 f"uncertainty below random on {100 * a['share_below_random']:.0f}% of {a['views']} views")
    lines.append(f"replayed vs recorded candidate uncertainty: max |diff| {d['replay_max_abs_diff']:.2e}")
    g = s["gradients"]
    if g.get("n"):
        note = too_few_note(g.get("decisions", 0))
        lines.append(f"gradient cosine(u, true error): mean {g['cosine_mean']:+.3f} [{g.get('cosine_lo', float('nan')):+.3f}, "
                     f"{g.get('cosine_hi', float('nan')):+.3f}], median {g['cosine_median']:+.3f}, "
                     f"positive {100 * g['share_positive']:.0f}% of {g['n']} iterates of {g.get('decisions', '?')} decisions"
                     + (f" [{note}]" if note else "") + "; true-error gradient vs FD: "
                     f"median rel. error {g['fd_rel_error_median']:.3f} over {g['fd_checks']}")
        if "steps" in g:
            st = g["steps"]
            lines.append(f"gradient steps: {st['n']}; the view's true error rose at {100 * st['share_error_rose']:.0f}%; "
                         f"of the {st['moved']} that changed the IoU after acquiring, {100 * st['share_lowered_error']:.0f}% "
                         f"lowered the reconstruction's error (IoU gain per step {format_interval(st['iou_gain'], 4)})")
        if "zero_step" in g:
            z = g["zero_step"]
            lines.append(f"step of size 0 ({z['n']} positions measured twice): IoU change max {z['max_abs_iou_change']:.1e}, "
                         f"cosine change max {z['max_abs_cosine_change']:.1e}")
    c = s.get("calibration")
    if c:
        lines.append(f"calibration: val ACE {c['val_ace_beta1']:.3f} at beta 1 -> {c['val_ace_best']:.3f} at beta "
                     f"{c['beta']}; test {c['test_ace_before']:.3f} -> {c['test_ace_after']:.3f}")
    lines.append(f"this rests on {d['decisions']} decisions; every score at test-split scale: {ANSWER_AT_SCALE} "
                 "(python -m eval.report RESULTS shows it)")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
