"""Exploration: does the reconstruction's hidden material improve the 3D scorer held out?

    python scripts/explore_hidden_scorer.py [--hidden results/hidden-material-s26.npz] [--feature pred_hidden] [--base 19|20]

The four committed 3D decision sets with every scorer feature (``docs/results/decisions-s21/``'s
three and ``decisions-s24/tune-fresh9-s24.npz``; 1200 decisions) are joined, decision by decision
(checked by their gains), to one of explore_hidden_material's features. Each set is held out in
turn: the shipped design (the 19 features, z-scores within decisions, ``listwise``, penalty
cross-validated over object folds; ``nbv.learn.fit_cross_validated``) is fitted on the other three
with and without the new feature, and both picks are scored on the held-out set. The new feature
rides in the ``imagined_change`` column, which 3D decisions never record (a 3D model has no colour
head), so nbv.learn's fitting code is used unchanged; nothing ships.

``--base 20`` (session 33): the base is the shipped scorer's design since session 26, the 19 and
``pred_occluded``, from the same four sets with that feature added (``docs/results/decisions-s26/``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from nbv.learn import fit_cross_validated, learned_picks, load_decisions, per_object_diffs  # noqa: E402
from nbv.report import paired_bootstrap  # noqa: E402
from nbv.scorer import FEATURES, Design  # noqa: E402
from render.cli import fail  # noqa: E402

SETS = ("docs/results/decisions-s21/tune-probe-s16.npz", "docs/results/decisions-s21/tune-features-s16.npz",
        "docs/results/decisions-s21/tune-fresh5-s17.npz", "docs/results/decisions-s24/tune-fresh9-s24.npz")
SETS_20 = ("docs/results/decisions-s26/tune-probe-s16-occluded.npz", "docs/results/decisions-s26/tune-features-s16-occluded.npz",
           "docs/results/decisions-s26/tune-fresh5-s17-occluded.npz", "docs/results/decisions-s26/tune-fresh9-s24-occluded.npz")
F19 = list(FEATURES[:19])
CARRIER = "imagined_change"
FOLDS = 5


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hidden", type=Path, default=Path("results/hidden-material-s26.npz"))
    p.add_argument("--feature", default="pred_hidden")
    p.add_argument("--base", choices=("19", "20"), default="19",
                   help="the design the feature is added to: the 19 features, or the shipped 20 (with pred_occluded)")
    args = p.parse_args(argv)
    sets, base = (SETS, F19) if args.base == "19" else (SETS_20, F19 + ["pred_occluded"])
    if not args.hidden.is_file():
        fail(f"{args.hidden}: missing (run scripts/explore_hidden_material.py --out {args.hidden})")
    h = np.load(args.hidden)
    names = [str(n) for n in h["names"]]
    if args.feature not in names:
        fail(f"--feature {args.feature}: not in {args.hidden} ({', '.join(names)})")
    parts = [load_decisions([Path(s)]) for s in sets]
    offset = 0
    for s, part in zip(sets, parts):
        n = len(part["gains"])
        if offset + n > len(h["gains"]) or not np.allclose(h["gains"][offset:offset + n], part["gains"]):
            fail(f"{args.hidden}: its decisions {offset}..{offset + n} are not {s}'s (gains differ)")
        part["x"][..., FEATURES.index(CARRIER)] = h["new"][offset:offset + n, :, names.index(args.feature)]
        offset += n
    design = Design()
    b = str(len(base))
    print(f"held out by set; the {b} features with and without {args.feature}; listwise, {FOLDS} object folds")
    print(f"{'held out':34s} {'decisions':>9s} {'random':>8s} {b:>8s} {b + ' + new':>8s} {'oracle':>8s}  "
          f"new - {b} [95 % over parts]   gap {b} -> new")
    diffs = []
    for i, s in enumerate(sets):
        train = {k: np.concatenate([q[k] for j, q in enumerate(parts) if j != i]) for k in parts[0]}
        test = parts[i]
        picks = {}
        for label, feats in (("base", base), ("new", base + [CARRIER])):
            w, _, _ = fit_cross_validated(train, feats, FOLDS, "listwise", design)
            picks[label] = learned_picks(w, design, test)
        g = test["gains"]
        rnd, orc = g.mean(1).mean(), g.max(1).mean()
        m, lo, hi = paired_bootstrap(per_object_diffs(picks["new"], picks["base"], test["objects"]))
        diffs.append(m)
        gap = lambda v: 100 * (v.mean() - rnd) / (orc - rnd)  # noqa: E731
        print(f"{Path(s).stem:34s} {len(g):9d} {rnd:+8.4f} {picks['base'].mean():+8.4f} {picks['new'].mean():+8.4f} "
              f"{orc:+8.4f}  {m:+.4f} [{lo:+.4f}, {hi:+.4f}]   {gap(picks['base']):.1f} % -> {gap(picks['new']):.1f} %")
    print(f"mean over the four held-out sets of ({b} + {args.feature}) - {b}: {np.mean(diffs):+.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
