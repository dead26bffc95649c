"""Exploration (session 18, not in the tool): would a coverage-gain feature help the listwise scorer?
For every candidate of nbv.tune --features folders, how much nearer a fixed set of 4000 sphere
directions come to an acquired view (mean angle, and mean squared angle; with and without the
acquired views' antipodes); the acquired views are rebuilt by replaying the trajectory's seeds
(checked against the saved candidates and min_dist). Leave-one-set-out listwise fits (alpha 0.01)
of the 15 session-17 features plus each variant; prints each held-out set's gain (all, step 2,
step 5) and the mean.

    python scripts/explore_coverage_feature.py results/tune-probe-s16 results/tune-features-s16 results/tune-fresh5-s17
"""
import json
import sys
from pathlib import Path

import numpy as np

from nbv.learn import design_of, fit_listwise, pick_gains, scores_of
from nbv.policies import admissible_positions
from nbv.run import first_position, policy_rng
from nbv.scorer import FEATURES_BEFORE_S18 as FEATURES
from nbv.scorer import Design
from render.camera import RADIUS, sphere_positions

DIRS = sphere_positions(4000, 123, 1.0)
VARIANTS = ("cov", "cov2", "covsym", "covsym2")   # mean angle gained, mean squared angle; the same with antipodes


def coverage(views: np.ndarray, antipodes: bool) -> np.ndarray:
    """(4000,) angle of every direction of DIRS to the nearest of ``views`` (K, 3) (or of their antipodes)."""
    v = views / np.linalg.norm(views, axis=-1, keepdims=True)
    if antipodes:
        v = np.vstack([v, -v])
    return np.arccos(np.clip(DIRS @ v.T, -1, 1)).min(1)


def coverage_gain(acquired: np.ndarray, candidate: np.ndarray) -> list[float]:
    """The four VARIANTS of one candidate (3,) given the acquired views (K, 3)."""
    out = []
    for antipodes in (False, True):
        now = coverage(acquired, antipodes)
        after = np.minimum(now, coverage(candidate[None], antipodes))
        out += [(now - after).mean(), (now ** 2 - after ** 2).mean()]
    return out


def load(folder: Path) -> dict:
    """A search's decisions with the coverage variants appended to the 15 features, x (D, 20, 19);
    the acquired views rebuilt by replaying each trajectory's seeds (as nbv.tune.tune_episode draws them)."""
    xs, gains, objects, steps = [], [], [], []
    for f in sorted((folder / "episodes").glob("*.json")):
        saved = json.loads(f.read_text())
        oid, init = f.stem.rsplit("-", 1)
        rng = policy_rng(oid, int(init), "tune", saved["seed"])
        acquired = [first_position(oid, int(init), saved["seed"])]
        for d in saved["decisions"]:
            cands = admissible_positions(rng, np.array(acquired), 20)
            x = np.array(d["features"])
            min_dist = np.linalg.norm(np.array(acquired)[None] - cands[:, None], axis=-1).min(1) / RADIUS
            if not (np.allclose(cands, d["candidates"]) and np.allclose(min_dist, x[:, FEATURES.index("min_dist")])):
                sys.exit(f"{f}: the replayed trajectory is not the saved one")
            xs.append(np.hstack([x, [coverage_gain(np.array(acquired), c) for c in cands]]))
            gains.append(d["gains"])
            objects.append(f"{folder.name}/{oid}")
            steps.append(d["step"])
            acquired.append(cands[int(rng.integers(20))])
    return {"x": np.array(xs), "gains": np.array(gains), "objects": np.array(objects), "steps": np.array(steps)}


def main(sets: list[Path]) -> None:
    data = {s: load(s) for s in sets}
    f = len(FEATURES)
    columns = {"base15": list(range(f)), **{f"+{v}": list(range(f)) + [f + i] for i, v in enumerate(VARIANTS)},
               "+all4": list(range(f + len(VARIANTS)))}
    for name, cols in columns.items():
        row = []
        for held in sets:
            rest = [data[s] for s in sets if s != held]
            train = {k: np.concatenate([r[k] for r in rest]) for k in rest[0]}
            w = fit_listwise(design_of(train["x"][..., cols], Design()), train["gains"], 0.01)
            test = data[held]
            g = pick_gains(scores_of(w, design_of(test["x"][..., cols], Design())), test["gains"])
            row += [g.mean(), g[test["steps"] == 2].mean(), g[test["steps"] == 5].mean()]
        print(f"{name:>10}", " ".join(f"{v:+.4f}" for v in row), f"mean {np.mean(row[::3]):+.4f}")
    for held in sets:
        t = data[held]
        print(held.name, "random", f"{t['gains'].mean():+.4f}", "oracle", f"{t['gains'].max(-1).mean():+.4f}",
              "cov alone", f"{pick_gains(t['x'][..., f], t['gains']).mean():+.4f}",
              "covsym alone", f"{pick_gains(t['x'][..., f + 2], t['gains']).mean():+.4f}")


if __name__ == "__main__":
    main([Path(a) for a in sys.argv[1:]])
