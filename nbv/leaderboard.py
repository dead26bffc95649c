"""One table of policies from several nbv.run folders: ``python -m nbv.leaderboard RUN[:SPEC] ... --out DIR``.

Runs of the same dataset and split give every policy the same first view and capture seeds per (object,
init), so policies run at different times (a built-in run, a scorer run, a policy of one's own) pair
episode by episode. Each entry is a run folder, all its policies, or ``RUN:POLICY[=LABEL],...``: some of
them, optionally renamed (two runs' ``candidate`` with and without a scorer need different labels). One
entry must hold ``random``, the reference.

Only the (object, init) episodes that every entry finished, to the same budget, are used. Refused in one
line: runs of another split or budget (config.json), entries whose first views differ from random's (other
seeds), entries of the same reconstruction whose first views' IoU differ (other objects under the same ids),
a label given twice. Dataset checksums may differ (the same dataset rebuilt on another CPU): noted.

``--published 3d`` (or ``2d``) adds the committed test-split runs of the shipped checkpoints, so
``python -m nbv.leaderboard results/my-run --published 3d`` says where a new policy stands.

Prints the ranking (mean over steps 2..budget of each policy's paired difference to random in IoU, or
with ``--metric psnr`` in a 2D model's PSNR); writes into
DIR (replaced whole, written aside first): ``leaderboard.md`` (the ranking with mean IoU, the difference
to random with its paired bootstrap 95% interval over objects at each step, the share of the
random-to-oracle gap closed when an entry holds ``oracle``, seconds per decision and where each policy's
rows came from), ``leaderboard.csv`` (a row per policy and step), ``tables.txt`` (nbv.run's tables of
the pooled episodes) and the plots ``iou_vs_views.png`` and ``improvement_over_random.png``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from common.cli import command, fail
from nbv.results.leaderboard import PUBLISHED, build


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m nbv.leaderboard", description=__doc__.splitlines()[0])
    p.add_argument("entries", nargs="*", metavar="RUN[:POLICY[=LABEL],...]",
                   help="an nbv.run folder, or some of its policies, optionally renamed")
    p.add_argument("--published", choices=sorted(PUBLISHED),
                   help="add the committed test-split runs of the shipped 3d or 2d checkpoint (a policy you ran "
                        "yourself, random too, stands for theirs)")
    p.add_argument("--metric", default="iou", choices=("iou", "psnr"), help="what ranks (psnr: 2D runs)")
    p.add_argument("--out", type=Path, help="folder for leaderboard.md/.csv, tables.txt and the plots (replaced)")
    args = p.parse_args(argv)
    if not args.entries and not args.published:
        fail("no run given (RUN[:POLICY[=LABEL],...] ..., or --published 3d|2d)")
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        fail(f"--out {args.out}: exists and is not a folder")
    print(build(args.entries, args.out, args.metric, args.published))
    if args.out is not None:
        print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
