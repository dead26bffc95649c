"""The ablation table: ``python -m eval.ablation RUNS VARIANT...`` (``scripts/ablation.sh table``).

Reads each variant's ``RUNS/<variant>/eval-<set>/recon.csv`` (``eval.recon --carve`` on the seen test
split, the held-out families and meshes from outside the generator) and prints, per evaluation set
and K, the network's mean IoU with its 95 % interval over objects, the carved network's and the
visual hull's mean, and at the largest K the objects on which the network is below the hull; for
2D models also their mean PSNR with its interval. Writes
``RUNS/ablation.csv`` (one row per variant, set, method and K) and ``RUNS/ablation.md``.
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from common.cli import command, fail
from common.files import reading
from common.io import write_rows_atomic, write_text_atomic
from common.stats import format_interval, object_interval, paired_bootstrap

SETS = ("test", "holdout", "outside")
SET_NAMES = {"test": "(a) seen test split", "holdout": "(b) held-out families", "outside": "(c) outside meshes"}
METHODS = ("model", "model+carve", "visual_hull")


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m eval.ablation", description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, help="the ablation's folder (scripts/ablation.sh: runs/ablation)")
    p.add_argument("variants", nargs="+", help="variant folders under RUNS, in the table's order")
    return p.parse_args(argv)


def variant_rows(runs: Path, variant: str) -> dict[str, list[dict]]:
    """{set: recon.csv rows} of the sets measured for ``variant`` (sets not measured yet are absent)."""
    out = {}
    for name in SETS:
        path = runs / variant / f"eval-{name}" / "recon.csv"
        if path.is_file():
            with reading(path, "an eval.recon table"), open(path, newline="") as f:
                out[name] = list(csv.DictReader(f))
    return out


def cells(rows: list[dict]) -> list[dict]:
    """Per method and K: mean IoU with its interval over objects, and (network only) the objects below the hull."""
    ks = sorted({int(r["k"]) for r in rows})
    out = []
    for k in ks:
        at_k = [r for r in rows if int(r["k"]) == k]
        iou = {m: {r["object"]: float(r["iou"]) for r in at_k if r["method"] == m} for m in METHODS}
        for method in METHODS:
            if not iou[method]:
                continue
            cell = object_interval(list(iou[method]), list(iou[method].values()))
            below = [o for o, v in iou["model"].items() if v < iou["visual_hull"].get(o, -1)] if method == "model" else []
            out.append({"method": method, "k": k, **cell, "below_hull": len(below)})
    return out


def paired_to(rows: list[dict], reference: list[dict], k: int, metric: str = "iou") -> dict | None:
    """The network's ``metric`` (iou or psnr) at K = ``k`` minus the reference variant's, object by
    object: mean and 95 % bootstrap interval over the objects both measured (None when they share none)."""
    def at_k(rs):
        return {r["object"]: float(r[metric]) for r in rs if r["method"] == "model" and int(r["k"]) == k}
    mine, theirs = at_k(rows), at_k(reference)
    shared = sorted(set(mine) & set(theirs))
    if not shared:
        return None
    mean, lo, hi = paired_bootstrap(np.array([[mine[o] - theirs[o]] for o in shared]))
    return {"mean": mean, "lo": lo, "hi": hi, "n": len(shared)}


def has_psnr(rows: list[dict]) -> bool:
    """Whether the network rows hold a PSNR (eval.recon of a 2D model)."""
    return any(r["method"] == "model" and r.get("psnr") not in (None, "", "nan") for r in rows)


def psnr_cells(rows: list[dict]) -> dict[int, dict]:
    """{K: the network's mean PSNR with its interval over objects}."""
    model = [r for r in rows if r["method"] == "model"]
    out = {}
    for k in sorted({int(r["k"]) for r in model}):
        at_k = {r["object"]: float(r["psnr"]) for r in model if int(r["k"]) == k}
        out[k] = object_interval(list(at_k), list(at_k.values()))
    return out


def iou_section(name: str, measured: dict[str, list[dict]], rows: list[dict]) -> list[str]:
    """The markdown table of one evaluation set's IoU (appending its ablation.csv rows to ``rows``);
    the first variant is the reference of the paired differences."""
    n = len({r["object"] for r in next(iter(measured.values()))})
    reference = next(iter(measured))
    lines = [f"{SET_NAMES[name]}, {n} objects: mean IoU [95 % interval over objects]", "",
             f"| variant | K=1 | K=2 | K=3 | K=4 | K=5 | K=5 - {reference}, paired | K=5 carved | K=5 hull "
             "| below hull at K=5 |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for v, vrows in measured.items():
        cs = cells(vrows)
        rows += [{"variant": v, "set": name, **c} for c in cs]
        net = {c["k"]: c for c in cs if c["method"] == "model"}
        kmax = max(net)
        other = {c["method"]: c for c in cs if c["k"] == kmax}
        diff = paired_to(vrows, measured[reference], kmax) if v != reference else None
        if diff is not None:
            rows.append({"variant": v, "set": name, "method": f"model - {reference}", "k": kmax, **diff,
                         "below_hull": ""})
        lines.append(f"| {v} | " + " | ".join(format_interval(net[k], 3, signed=False) for k in sorted(net))
                     + (f" | {format_interval(diff, 3)}" if diff else " | -")
                     + f" | {other['model+carve']['mean']:.3f} | {other['visual_hull']['mean']:.3f}"
                     + f" | {net[kmax]['below_hull']} of {n} |")
    return lines + [""]


def psnr_section(name: str, measured: dict[str, list[dict]], rows: list[dict]) -> list[str]:
    """The markdown table of one evaluation set's PSNR of the 2D variants (appending their rows)."""
    n = len({r["object"] for r in next(iter(measured.values()))})
    reference = next(iter(measured))
    lines = [f"{SET_NAMES[name]}, {n} objects: mean PSNR (dB) [95 % interval over objects]", "",
             f"| variant | K=1 | K=2 | K=3 | K=4 | K=5 | K=5 - {reference}, paired |", "|---|---|---|---|---|---|---|"]
    for v, vrows in measured.items():
        net = psnr_cells(vrows)
        kmax = max(net)
        rows += [{"variant": v, "set": name, "method": "model psnr", "k": k, **c, "below_hull": ""}
                 for k, c in net.items()]
        diff = paired_to(vrows, measured[reference], kmax, "psnr") if v != reference else None
        if diff is not None:
            rows.append({"variant": v, "set": name, "method": f"model psnr - {reference}", "k": kmax, **diff,
                         "below_hull": ""})
        lines.append(f"| {v} | " + " | ".join(format_interval(net[k], 2, signed=False) for k in sorted(net))
                     + (f" | {format_interval(diff, 2)} |" if diff else " | - |"))
    return lines + [""]


def table(runs: Path, variants: list[str]) -> tuple[list[dict], str]:
    """(rows of ablation.csv, the markdown tables): per evaluation set the IoU of every variant, then
    the PSNR of those that have one (2D models); the first variant of each table is the reference of
    its paired differences."""
    rows, lines = [], []
    for name in SETS:
        measured = {v: variant_rows(runs, v).get(name) for v in variants}
        measured = {v: r for v, r in measured.items() if r}
        if measured:
            lines += iou_section(name, measured, rows)
        two_d = {v: r for v, r in measured.items() if has_psnr(r)}
        if two_d:
            lines += psnr_section(name, two_d, rows)
    return rows, "\n".join(lines)


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    if not args.runs.is_dir():
        fail(f"{args.runs}: no such folder")
    rows, text = table(args.runs, args.variants)
    if not rows:
        fail(f"{args.runs}: no variant of {', '.join(args.variants)} has been measured yet (scripts/ablation.sh evaluate)")
    print(text)
    write_rows_atomic(args.runs / "ablation.csv", rows, list(rows[0]))
    write_text_atomic(args.runs / "ablation.md", text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
