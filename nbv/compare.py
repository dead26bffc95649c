"""Compare two nbv.run folders episode by episode: ``python -m nbv.compare RUN_A RUN_B``.

For the (object, init, policy, step) rows both folders hold (``--policies``: of those policies
only), prints per step how far the IoUs and the chosen poses differ — whether a run is reproduced
on another machine, with another IoU evaluation (``--iou-margin``), another oracle screen
(``--oracle-screen``) or another thread count — and, for runs that differ on purpose (another
preset, another checkpoint), the mean IoU difference with a paired bootstrap 95% interval over
objects and the objects on which B beats A. ``--a-policy random`` pairs B's rows of
``--policies`` with A's rows of that policy instead (e.g. a new candidate run against an
earlier run's random episodes: same seeds, same first views). ``RUN_A1,RUN_A2 RUN_B1,RUN_B2``
pools pairs of runs on different datasets (the i-th A with the i-th B; objects qualified by their
pair, since generated sets reuse object ids): one interval over the objects of every set. Writes
nothing.
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from common.cli import command, fail
from common.stats import paired_bootstrap, per_object_wins


def load(run: Path) -> dict[tuple, dict]:
    """(object, init, policy, step) -> row of ``run``/episodes.csv."""
    path = run / "episodes.csv"
    if not path.is_file():
        fail(f"{run}: no episodes.csv (not an nbv.run folder)")
    with open(path, newline="") as f:
        return {(r["object"], r["init"], r["policy"], int(r["step"])): r for r in csv.DictReader(f)}


def load_pooled(runs: list[Path]) -> dict[tuple, dict]:
    """The rows of one run keyed as ``load`` does; of several (one per dataset), every object id
    prefixed by its run's position (``"0:part00003"``), so equal ids of different sets stay apart."""
    if len(runs) == 1:
        return load(runs[0])
    return {(f"{i}:{k[0]}",) + k[1:]: row for i, run in enumerate(runs) for k, row in load(run).items()}


def by_object(keys: list[tuple], d: np.ndarray) -> np.ndarray:
    """(objects, rows) matrix of the differences ``d`` (one per key), each object's row padded with
    nan: the layout nbv.report's per-object statistics take."""
    objects = sorted({k[0] for k in keys})
    rows = {o: [x for k, x in zip(keys, d, strict=False) if k[0] == o] for o in objects}
    out = np.full((len(objects), max(len(r) for r in rows.values())), np.nan)
    for i, o in enumerate(objects):
        out[i, :len(rows[o])] = rows[o]
    return out


def as_policy(a: dict[tuple, dict], source: str, policies: list[str]) -> dict[tuple, dict]:
    """``a``'s rows of policy ``source``, keyed as rows of each of ``policies`` (to pair them with another run's)."""
    return {(o, i, p, s): row for (o, i, pol, s), row in a.items() if pol == source for p in policies}


def compare(a: dict[tuple, dict], b: dict[tuple, dict], policies: list[str] | None = None,
            metric: str = "iou") -> list[dict]:
    """Per step over the shared rows (of ``policies`` only, when given): n, mean and max |difference|
    of ``metric`` (the episodes.csv column: iou,
                   or psnr for 2D runs), share of equal values, max pose difference (largest coordinate), share of equal
    poses (to 1e-6), mean IoU difference (b - a) with its paired bootstrap 95% interval over
    objects (``ci_low``, ``ci_high``), and the objects on which B wins over their rows (``wins``
    of ``objects``)."""
    shared = sorted(k for k in set(a) & set(b) if (policies is None or k[2] in policies)
                    and a[k].get(metric, "") != "" and b[k].get(metric, "") != "")
    out = []
    for step in sorted({k[3] for k in shared}):
        keys = [k for k in shared if k[3] == step]
        d = np.array([float(b[k][metric]) - float(a[k][metric]) for k in keys])
        pose = np.array([max(abs(float(b[k][c]) - float(a[k][c])) for c in "xyz") for k in keys])
        per_object = by_object(keys, d)
        _, low, high = paired_bootstrap(per_object)
        wins = per_object_wins(per_object)
        out.append({"step": step, "n": len(keys), "mean_abs": float(np.abs(d).mean()), "max_abs": float(np.abs(d).max()),
                    "equal": float((d == 0).mean()), "max_pose": float(pose.max()),
                    "same_pose": float((pose < 1e-6).mean()), "mean_diff": float(d.mean()),
                    "ci_low": low, "ci_high": high, "wins": wins["wins"], "objects": wins["objects"]})
    return out


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m nbv.compare", description=__doc__.splitlines()[0])
    p.add_argument("run_a", help="an nbv.run folder, or comma-separated folders of different datasets (pooled)")
    p.add_argument("run_b", help="the same, one per folder of RUN_A, in the same order")
    p.add_argument("--policies", help="comma-separated: compare these policies' rows only")
    p.add_argument("--metric", default="iou", choices=("iou", "psnr"), help="the column compared (psnr: 2D runs)")
    p.add_argument("--a-policy", metavar="POLICY",
                   help="pair B's rows of --policies with RUN_A's rows of this policy (e.g. random)")
    args = p.parse_args(argv)
    runs_a, runs_b = ([Path(x) for x in arg.split(",")] for arg in (args.run_a, args.run_b))
    if len(runs_a) != len(runs_b):
        fail(f"RUN_A names {len(runs_a)} folders and RUN_B {len(runs_b)}: pooling pairs them one by one")
    a, b = load_pooled(runs_a), load_pooled(runs_b)
    policies = [x.strip() for x in args.policies.split(",")] if args.policies else None
    if args.a_policy is not None:
        if policies is None:
            fail("--a-policy needs --policies (the policies of RUN_B to pair with it)")
        a = as_policy(a, args.a_policy, policies)
    rows = compare(a, b, policies, args.metric)
    if not rows:
        fail(f"{args.run_a} and {args.run_b} share no episodes" + (f" of {args.policies}" if policies else "")
             + (f" with {args.metric} values" if args.metric != "iou" else ""))
    what_a = f"{args.run_a}" + (f" (its {args.a_policy} rows as {', '.join(policies)})" if args.a_policy else "")
    print(f"{sum(r['n'] for r in rows)} shared rows ({len(a)} in {what_a}, {len(b)} in {args.run_b}); "
          f"{'IoU' if args.metric == 'iou' else 'PSNR'} differences are B - A")
    m = "dIoU" if args.metric == "iou" else "dPSNR"
    print(f"{'step':>4}{'n':>6}{'mean |' + m + '|':>13}{'max |' + m + '|':>12}{'equal':>8}{'max |dpose|':>13}{'same pose':>11}"
          f"{'mean ' + m:>11}{'95% interval':>24}{'B wins':>9}")
    for r in rows:
        print(f"{r['step']:>4}{r['n']:>6}{r['mean_abs']:>13.2e}{r['max_abs']:>12.2e}{r['equal']:>8.0%}"
              f"{r['max_pose']:>13.2e}{r['same_pose']:>11.0%}{r['mean_diff']:>+11.2e}"
              f"{'[' + format(r['ci_low'], '+.4f') + ', ' + format(r['ci_high'], '+.4f') + ']':>24}"
              f"{str(r['wins']) + '/' + str(r['objects']):>9}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
