"""Benchmark: one nbv.tune decision's view uncertainties (20 candidates x the 384-setting grid), three ways, same run.

``python -m benchmarks.tune [--candidates N] [--settings N] [--threads T]``

* ``per setting, glibc defaults``: one view_uncertainty per (setting, candidate), glibc's malloc at
  its defaults (``AVT_DEFAULT_MALLOC=1``): the naive way;
* ``per setting, kept memory``: the same with freed memory kept for reuse (common.cli.keep_freed_memory,
  which every tool now applies);
* ``term cache``: nbv.tune.grid_uncertainties, every term computed once per distinct exponent
  (nbv.scoring.uncertainty.TermCache), kept memory.

Each runs in a child process (the malloc setting is per process) on the same seeded occupancies
(M = 32 x 32 rays, S = 128 samples, float64, as the candidate policy renders them). Prints seconds,
kernel seconds and minor page faults per way, the ratio to the first, and whether every value
equals the first way's.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from common.cli import DEFAULT_MALLOC_ENV, PROJECT_DIR, command, fail, positive_int

CHILD = """
import json, resource, sys, time
from dataclasses import replace
import common.cli
import torch
from nbv.scoring.grid_search import GRID, grid_uncertainties, settings
from nbv.scoring.uncertainty import PRESETS, view_uncertainty
torch.set_num_threads({threads})
g = torch.Generator().manual_seed(0)
occ = [torch.rand(1024, 128, dtype=torch.float64, generator=g) for _ in range({candidates})]
t = torch.linspace(0.4, 1.2, 128, dtype=torch.float64)
cfgs = [replace(PRESETS["paper-3d"], **s) for s in settings(GRID)][:{settings}]
def per_setting():
    return [[float(view_uncertainty(o, t, c)) for o in occ] for c in cfgs]
def cached():
    return grid_uncertainties(occ, t, cfgs)
run = {{"per-setting": per_setting, "cached": cached}}["{mode}"]
view_uncertainty(occ[0], t, cfgs[0])
r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
values = run()
wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF)
print(json.dumps({{"tuned": common.cli.MALLOC_TUNED, "seconds": wall, "sys": r1.ru_stime - r0.ru_stime,
                  "faults": r1.ru_minflt - r0.ru_minflt, "values": values}}))
"""

WAYS = (("per setting, glibc defaults", "per-setting", True), ("per setting, kept memory", "per-setting", False),
        ("term cache, kept memory", "cached", False))


def measure(mode: str, glibc_defaults: bool, candidates: int, settings: int, threads: int) -> dict:
    """One child's timing of (settings x candidates) view uncertainties: seconds, sys, faults, values, tuned."""
    env = {**os.environ, "PYTHONPATH": str(PROJECT_DIR)}
    env.pop(DEFAULT_MALLOC_ENV, None)
    if glibc_defaults:
        env[DEFAULT_MALLOC_ENV] = "1"
    code = CHILD.format(mode=mode, candidates=candidates, settings=settings, threads=threads)
    proc = subprocess.run([sys.executable, "-c", code], cwd=PROJECT_DIR, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"exit {proc.returncode}"
        fail(f"benchmark child ({mode}) failed: {last}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.tune", description=__doc__.splitlines()[0])
    p.add_argument("--candidates", type=positive_int, default=20)
    p.add_argument("--settings", type=positive_int, default=384, help="the first N settings of nbv.tune's grid (384)")
    p.add_argument("--threads", type=positive_int, default=2)
    args = p.parse_args(argv)
    runs = [(name, measure(mode, defaults, args.candidates, args.settings, args.threads)) for name, mode, defaults in WAYS]
    base = runs[0][1]
    n = len(base["values"]) * len(base["values"][0])
    print(f"{n} view uncertainties ({len(base['values'])} settings x {args.candidates} candidates, 1024 rays x 128 samples)")
    print("| way | seconds | kernel seconds | minor page faults | speed-up | values |")
    print("|---|---|---|---|---|---|")
    same_all = True
    for name, r in runs:
        same = r["values"] == base["values"]
        same_all &= same
        print(f"| {name} | {r['seconds']:.2f} | {r['sys']:.2f} | {r['faults']} | {base['seconds'] / r['seconds']:.1f}x | "
              f"{'equal' if same else 'DIFFER'} |")
    if not runs[1][1]["tuned"]:
        print("note: keep_freed_memory did not apply here (not glibc); the kept-memory rows ran with the defaults")
    return 0 if same_all else 1


if __name__ == "__main__":
    sys.exit(main())
