"""The next-best-view tables of docs/results.md, rebuilt from the reference runs.

``python -m benchmarks.report [--check docs/results.md]``

Prints, for the shipped 3D checkpoint (IoU) and the shipped 2D checkpoint (PSNR and IoU), the
leaderboard of every policy in reference/ (``nbv.leaderboard --published``): each policy paired
with random on the same episodes, with the paired bootstrap 95 % interval over objects. With
``--check FILE`` it exits 1 when FILE does not hold each of these tables verbatim (a test runs it, so the
document cannot drift from the runs).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from common.cli import command
from nbv.results.leaderboard import build

TABLES = (("3d", "iou", "Shipped 3D checkpoint (`checkpoints/cpu3d.pt`), IoU"),
          ("2d", "psnr", "Shipped 2D checkpoint (`checkpoints/cpu2d.pt`), PSNR (dB)"),
          ("2d", "iou", "Shipped 2D checkpoint (`checkpoints/cpu2d.pt`), IoU"))


def tables() -> list[str]:
    """The markdown of the three leaderboards, each under a level-4 heading with its command."""
    parts = []
    for which, metric, title in TABLES:
        command = f"python -m nbv.leaderboard --published {which}" + ("" if metric == "iou" else f" --metric {metric}")
        parts.append(f"#### {title}\n\n`{command}`\n\n{build([], None, metric, which).strip()}\n")
    return parts


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.report", description=__doc__.splitlines()[0])
    p.add_argument("--check", type=Path, help="exit 1 unless this file holds the tables verbatim")
    args = p.parse_args(argv)
    parts = tables()
    if args.check is None:
        print("\n".join(parts))
        return 0
    document = args.check.read_text()
    stale = [part.splitlines()[0] for part in parts if part not in document]
    if stale:
        print(f"{args.check}: these next-best-view tables differ from the reference runs: {'; '.join(stale)}; "
              "paste them from python -m benchmarks.report", file=sys.stderr)
        return 1
    print(f"{args.check}: the next-best-view tables match the reference runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
