"""The numbers of an ``nbv.run`` folder: per-policy tables over objects and inits, paired
differences to random with bootstrap intervals, per-object wins, and summary.json / tables.txt /
per_object.csv.

Arrays are (objects, inits, steps) of a metric (``iou``, and ``psnr`` for a 2D model's runs; only
``psnr`` on recorded sequences, which have no volumetric ground truth).
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from common.files import FileError
from common.formats import FileFormat
from common.io import write_text_atomic
from common.stats import paired_bootstrap, per_object_wins, share_fell
from nbv.episodes.config_file import read_run_config
from nbv.results.figures import plot
from nbv.results.run_folder import load_rows
from render.dataset import read_manifest

SUMMARY = FileFormat("an nbv.run summary.json", 1, writer="nbv.run")
"""summary.json: the tables of a run folder (eval.report reads it back)."""

def metrics_of(rows: list[dict]) -> list[str]:
    """``iou`` (unless the run had no volumetric ground truth: recorded sequences), and ``psnr`` when
    the run measured it (2D models); the first is the one objects are completed and gaps closed on."""
    def measured(key: str) -> bool:
        return bool(rows) and rows[0].get(key) not in (None, "", "nan")
    return (["iou"] if measured("iou") or not measured("psnr") else []) + (["psnr"] if measured("psnr") else [])


def iou_table(rows: list[dict], metric: str | None = None) -> tuple[dict[str, np.ndarray], list[str], list[str], int]:
    """{policy: (objects, inits, steps) array of ``metric`` (default: the run's first, :func:`metrics_of`)},
    object ids, policies, steps (nan where missing)."""
    metric = metric or metrics_of(rows)[0]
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
        data = Path(read_run_config(out)["data"])
        objects = read_manifest(data)["objects"]
        return {k: v.get("family", "") for k, v in objects.items()}
    except (FileError, OSError, KeyError, ValueError, TypeError):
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
    write_text_atomic(out / "summary.json", json.dumps(SUMMARY.stamp(summary), indent=1))
    write_text_atomic(out / "tables.txt", summary["tables"] + "\n")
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
            r_, c_, o_ = (summary["policies"][k][str(s + 1)][f"{metrics[0]}_mean"] for k in ("random", "candidate", "oracle"))
            gap[str(s + 1)] = float((c_ - r_) / (o_ - r_)) if o_ - r_ > 1e-9 else float("nan")
        summary["candidate_gap_closed"] = gap
    summary["tables"] = format_tables(summary, policies, steps)
    return summary, arrays, objects


def policy_width(policies) -> int:
    """Width of a table's policy column: 11, or wider for long policy names."""
    return max(11, max(len(p) for p in policies) + 1)


def summary_tables(summary: dict, policies: list[str], steps: int) -> list[tuple[str, list[str], list[list[str]]]]:
    """The summary's tables as (title, header cells, rows of cells), each cell formatted and padded as
    tables.txt shows it (:func:`format_tables` joins them; the HTML report strips them); a note is a
    title with no header."""
    w = policy_width(policies)
    head = [f"{'policy':<{w}}", *(f"{'step ' + str(s):>10}" for s in range(1, steps + 1))]
    out = []
    if summary.get("objects_left_out"):
        out.append((f"({len(summary['objects_left_out'])} objects left out: not every policy finished them)", [], []))
    for m in summary.get("metrics", ["iou"]):
        name = m.upper() if m == "psnr" else "IoU"
        for key, title in ((f"{m}_mean", f"mean {name}"), (f"{m}_worst", f"{name}: worst case over inits (mean over objects)"),
                           (f"{m}_std", f"{name}: std over inits (mean over objects)")):
            out.append((f"{title} ({summary['objects']} objects x {summary['inits']} inits)", head,
                        [[f"{p:<{w}}", *(f"{summary['policies'][p][str(s)][key]:>10.4f}" for s in range(1, steps + 1))]
                         for p in policies]))
        vs = summary.get("vs_random" if m == "iou" else f"vs_random_{m}")
        if vs:
            wide = [f"{'policy':<{w}}", *(f"{'step ' + str(s):>26}" for s in range(2, steps + 1))]
            def interval(c: dict) -> str:
                return f"{c['diff_mean']:>+9.4f} [{c['ci_low']:+.4f},{c['ci_high']:+.4f}]"
            out.append((f"{name} difference to random, mean [paired bootstrap 95% interval over objects]", wide,
                        [[f"{p:<{w}}", *(interval(d[str(s)]) for s in range(2, steps + 1))] for p, d in vs.items()]))
            out.append(("objects on which the policy beats random over its inits: wins/objects, median per-object "
                        "difference (two-sided sign test p)", wide,
                        [[f"{p:<{w}}", *(f"{d[str(s)]['wins']:>3}/{d[str(s)]['objects']:<3}{d[str(s)]['median']:+.4f} "
                                         f"(p {d[str(s)]['sign_p']:.3f})" for s in range(2, steps + 1))]
                         for p, d in vs.items()]))
        out.append((f"share of episodes whose {name} fell with the view acquired at this step",
                    [f"{'policy':<{w}}", *(f"{'step ' + str(s):>10}" for s in range(2, steps + 1))],
                    [[f"{p:<{w}}", *(f"{summary['policies'][p][str(s)][f'{m}_fell']:>10.1%}" for s in range(2, steps + 1))]
                     for p in policies]))
    if "candidate_gap_closed" in summary:
        out.append(("share of the random-to-oracle gap closed by candidate: " +
                    ", ".join(f"step {k}: {v:.0%}" for k, v in summary["candidate_gap_closed"].items()), [], []))
    out.append(("seconds per decision: " + ", ".join(
        f"{p} {summary['policies'][p]['seconds_per_decision']:.2f}" for p in policies), [], []))
    return out


def format_tables(summary: dict, policies: list[str], steps: int) -> str:
    """tables.txt: :func:`summary_tables` as aligned text."""
    lines = []
    for i, (title, header, rows) in enumerate(summary_tables(summary, policies, steps)):
        left_out_note = i == 0 and title.startswith("(")
        lines.append(title if left_out_note else "\n" + title)
        if header:
            lines += ["".join(header), *("".join(r) for r in rows)]
    return "\n".join(lines)
