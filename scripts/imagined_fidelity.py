"""How far the built-in imagined-view features (nbv.imagined: a 16 x 16 render through the decision
grid's interpolated features, the change in the grid's uncertain band) are from session 21's exact
signal (scripts/explore_hallucination.py: a 32 x 32 render through the network, the whole grid).

    python scripts/imagined_fidelity.py --exact SIGNALS.npz --decisions DECISIONS.npz

SIGNALS.npz: explore_hallucination.py --out (per decision ``change``, ``flips``, ``gains``, ``psnr``,
``object``, ``step``); DECISIONS.npz: nbv.learn --export of the same decisions replayed with the
imagined features. The decisions are matched by object, step and IoU gains. Prints the mean
Spearman, per decision, between the cheap and the exact signal, and for each signal its mean
Spearman with the IoU and PSNR gains and its pick minus random's (paired bootstrap over objects).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from eval.decisions import spearman  # noqa: E402
from nbv.learn import per_object_diffs  # noqa: E402
from nbv.report import paired_bootstrap  # noqa: E402
from render.cli import fail  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--exact", type=Path, required=True)
    p.add_argument("--decisions", type=Path, required=True)
    args = p.parse_args(argv)
    for path in (args.exact, args.decisions):
        if not path.is_file():
            fail(f"{path}: not found")
    exact, dec = np.load(args.exact), np.load(args.decisions)
    names = list(dec["feature_names"])
    if "imagined_change" not in names:
        fail(f"--decisions {args.decisions}: no imagined features (replayed before session 22?)")
    from compare_decisions import part_names
    index = {(o, int(s), tuple(np.round(g, 9))): i for i, (o, s, g) in enumerate(zip(part_names(dec["objects"]), dec["steps"], dec["gains"]))}
    rows = [index.get((o, int(s), tuple(np.round(g, 9)))) for o, s, g in zip(exact["object"], exact["step"], exact["gains"])]
    if any(r is None for r in rows):
        fail(f"{args.exact}: {sum(r is None for r in rows)} of its decisions are not in {args.decisions}")
    x = dec["x"][rows]
    signals = {"exact change": exact["change"], "exact flips": exact["flips"],
               "cheap change": x[..., names.index("imagined_change")], "cheap flips": x[..., names.index("imagined_flips")],
               "u_tuned": x[..., names.index("u_tuned")]}
    gains, psnr, objects = exact["gains"], exact["psnr"], exact["object"]
    print(f"{len(rows)} decisions of {len(set(objects))} objects")
    for a, b in (("cheap change", "exact change"), ("cheap flips", "exact flips"), ("cheap change", "exact flips")):
        rho = [spearman(u, v) for u, v in zip(signals[a], signals[b])]
        print(f"Spearman {a} with {b}, per decision: mean {np.nanmean(rho):+.3f}, median {np.nanmedian(rho):+.3f}")
    print(f"\n{'signal':>13}{'rho IoU':>9}{'rho PSNR':>10}{'IoU pick':>10}{'PSNR pick':>11}   pick minus random, objects resampled")
    print(f"{'random':>13}{'':>19}{gains.mean():>+10.4f}{psnr.mean():>+11.3f}")
    for name, s in signals.items():
        best = np.argmax(s, -1)
        parts = []
        for g in (gains, psnr):
            pick = np.take_along_axis(g, best[:, None], -1)[:, 0]
            d, lo, hi = paired_bootstrap(per_object_diffs(pick, g.mean(-1), objects))
            parts.append(f"{d:+.4f} [{lo:+.4f}, {hi:+.4f}]")
        print(f"{name:>13}{np.nanmean([spearman(u, g) for u, g in zip(s, gains)]):>+9.3f}"
              f"{np.nanmean([spearman(u, g) for u, g in zip(s, psnr)]):>+10.3f}"
              f"{np.take_along_axis(gains, best[:, None], -1).mean():>+10.4f}"
              f"{np.take_along_axis(psnr, best[:, None], -1).mean():>+11.3f}   IoU {parts[0]}, PSNR {parts[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
