"""Does one weight vector per step beat pooled weights? Leave-one-set-out over nbv.tune --features
outputs (or nbv.learn --export files): fit the listwise scorer on the other sets, pooled and per
step (penalty by object-fold cross validation each time, as nbv.learn does), and print the mean
IoU gain of each pick on the held-out set.

    python scripts/learn_per_step.py SET SET [SET ...]
"""
import sys
from pathlib import Path

import numpy as np

from nbv.learn import design_of, fit_cross_validated, load_decisions, pick_gains, scores_of
from nbv.scorer import FEATURES, Design

DESIGN = Design()  # session 17's columns: z-scores of the raw features


def fit(train: dict) -> np.ndarray:
    return fit_cross_validated(train, list(FEATURES), 5, "listwise", DESIGN)[0]


def main(sets: list[Path]) -> None:
    if len(sets) < 2:
        sys.exit("usage: python scripts/learn_per_step.py SET SET [SET ...] (at least two sets)")
    data = {s: load_decisions([s]) for s in sets}
    for held in sets:
        rest = [data[s] for s in sets if s != held]
        train = {k: np.concatenate([r[k] for r in rest]) for k in rest[0]}
        test = data[held]
        pooled = pick_gains(scores_of(fit(train), design_of(test["x"], DESIGN)), test["gains"])
        steps = sorted(set(test["steps"]))
        per_step = np.empty(len(test["x"]))
        for step in steps:
            w = fit({k: v[train["steps"] == step] for k, v in train.items()})
            here = test["steps"] == step
            per_step[here] = pick_gains(scores_of(w, design_of(test["x"][here], DESIGN)), test["gains"][here])
        rows = {"random": test["gains"].mean(-1), "oracle": test["gains"].max(-1), "pooled": pooled, "per step": per_step}
        print(f"held out {held} ({len(test['x'])} decisions); mean IoU gain of the pick")
        print(f"{'pick':>10}{'all':>9}" + "".join(f"{f'step{s}':>9}" for s in steps))
        for name, v in rows.items():
            print(f"{name:>10}{v.mean():>+9.4f}" + "".join(f"{v[test['steps'] == s].mean():>+9.4f}" for s in steps))


if __name__ == "__main__":
    main([Path(a) for a in sys.argv[1:]])
