"""Ray's overhead on nbv.run: ``python -m benchmarks.cluster [--objects N] [--inits I] [nbv.run flags]``.

Runs the same nbv.run twice in fresh processes, each from nothing: in one process (``--workers W``)
and on a Ray cluster it starts itself (``--ray local --workers W``: the cluster's start, the actors'
checkpoint loads and every result's trip through the object store are all timed), at equal
``--threads``. Prints the wall time of each and Ray's overhead as a ratio and in seconds per episode,
and checks that both gave the same episodes.csv rows (seconds aside). The target: at most 5 % more
wall time on Ray. The default is the first 2 objects of the default benchmark (120 episodes of its
six policies, about 8 min per run on two cores); ``--objects 20 --inits 10`` is all of it.
"""
from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from common.cli import command, fail, positive_int

ROOT = Path(__file__).resolve().parents[1]


def timed_run(args: list[str], out: Path) -> float:
    """Seconds of ``python -m nbv.run ARGS --out OUT`` in a fresh process (its errors end this one)."""
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "nbv.run", *args, "--out", str(out)], cwd=ROOT,
                          capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if proc.returncode != 0:
        fail(f"nbv.run {' '.join(args)}: {(proc.stderr.strip().splitlines() or ['failed'])[-1]}")
    return seconds


def episode_rows(folder: Path) -> list[dict]:
    """episodes.csv's rows without their seconds, in a fixed order."""
    with open(folder / "episodes.csv", newline="") as f:
        rows = [{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)]
    return sorted(rows, key=lambda r: (r["object"], int(r["init"]), r["policy"], int(r["step"])))


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.cluster", description=__doc__.splitlines()[0])
    p.add_argument("--objects", type=positive_int, default=2)
    p.add_argument("--inits", type=positive_int, default=10)
    p.add_argument("--workers", type=positive_int, default=1)
    p.add_argument("--threads", type=positive_int, default=2, help="threads per worker, the same in both runs")
    args, run_flags = p.parse_known_args(argv)
    common = ["--objects", str(args.objects), "--inits", str(args.inits), "--workers", str(args.workers),
              "--threads", str(args.threads), *run_flags]
    with tempfile.TemporaryDirectory(prefix="bench-cluster-") as tmp:
        local = timed_run(common, Path(tmp) / "local")
        on_ray = timed_run([*common, "--ray", "local"], Path(tmp) / "ray")
        rows = episode_rows(Path(tmp) / "local")
        same = rows == episode_rows(Path(tmp) / "ray")
    episodes = len({(r["object"], r["init"], r["policy"]) for r in rows})
    print(f"nbv.run {' '.join(common)}: {episodes} episodes, {args.workers} worker(s) of {args.threads} thread(s)")
    print(f"{'how':<34}{'wall s':>9}{'s/episode':>11}{'ratio':>8}")
    print(f"{'one process (--workers)':<34}{local:>9.1f}{local / episodes:>11.3f}{1.0:>8.3f}")
    print(f"{'Ray, a local cluster (--ray local)':<34}{on_ray:>9.1f}{on_ray / episodes:>11.3f}{on_ray / local:>8.3f}")
    overhead = on_ray / local - 1
    print(f"Ray's overhead: {100 * overhead:+.1f} % ({(on_ray - local) / episodes:+.3f} s per episode, the cluster's "
          f"start included); target <= +5 %: {'met' if overhead <= 0.05 else 'missed'}; "
          f"rows {'identical' if same else 'DIFFERENT'} (seconds aside)")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
