"""Exploration: does a signal add to a scorer's pick? A blend of the two, per decision.

    python scripts/imagined_blend.py SIGNALS.npz [--base scorer] [--signal imagined_change]
                                     [--weights 0,0.1,0.2,0.3,0.5,1]

SIGNALS.npz is what scripts/explore_imagined_3d.py (or explore_hallucination.py) writes with
--out: per decision the candidates' ``gains`` and each signal (D, 20). Within each decision both
signals are standardised over the candidates and the pick is the argmax of z(base) + w z(signal);
for each weight w the table gives the pick's mean IoU gain and its difference to the base alone
(w = 0) with a paired bootstrap interval over objects. In sample when the base scorer was fitted
on these decisions (the shipped 3D scorer on the probe searches), which favours w = 0: a gain at
w > 0 is a lower bound of what a refit could find, no gain says little.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from render.cli import fail  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("signals", type=Path)
    p.add_argument("--base", default="scorer")
    p.add_argument("--signal", default="imagined_change")
    p.add_argument("--weights", default="0,0.1,0.2,0.3,0.5,1")
    args = p.parse_args(argv)
    from nbv.learn import per_object_diffs, pick_gains
    from nbv.report import paired_bootstrap
    from nbv.scorer import standardise
    try:
        data = np.load(args.signals, allow_pickle=False)
        gains, base, signal, objects = (data[k] for k in ("gains", args.base, args.signal, "object"))
    except (OSError, ValueError) as exc:
        fail(f"{args.signals}: not a signals file ({type(exc).__name__})")
    except KeyError as exc:
        fail(f"{args.signals}: no {exc} array (has {', '.join(data.files)})")
    try:
        weights = [float(w) for w in args.weights.split(",")]
    except ValueError:
        fail(f"--weights {args.weights!r}: comma-separated numbers expected")
    zb, zs = standardise(base.T).T, standardise(signal.T).T     # each decision over its candidates
    alone = pick_gains(zb, gains)
    print(f"{len(gains)} decisions; random {gains.mean():+.4f}, oracle {gains.max(1).mean():+.4f}; "
          f"pick by z({args.base}) + w z({args.signal})")
    print(f"{'w':>6}{'IoU gain':>10}   minus w = 0 (objects resampled)")
    for w in weights:
        pick = pick_gains(zb + w * zs, gains)
        d, lo, hi = paired_bootstrap(per_object_diffs(pick, alone, objects))
        print(f"{w:>6g}{pick.mean():>+10.4f}   {d:+.4f} [{lo:+.4f}, {hi:+.4f}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
