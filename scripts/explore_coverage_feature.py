"""Exploration (session 18, not in the tool): would a coverage-gain feature help the listwise scorer?
For every candidate of nbv.tune --features folders, how much nearer a fixed set of 4000 sphere
directions come to an acquired view (mean angle, and mean squared angle; with and without the
acquired views' antipodes); the acquired views are rebuilt by replaying the trajectory's seeds
(checked against the saved candidates and min_dist). Leave-one-set-out listwise fits (alpha 0.01)
of the 15 session-17 features plus each variant; prints each held-out set's gain (all, step 2,
step 5) and the mean.

    python scripts/explore_coverage_feature.py results/tune-probe-s16 results/tune-features-s16 results/tune-fresh5-s17
"""
import json, sys
from pathlib import Path
import numpy as np
from nbv.learn import pick_gains, scores_of
from nbv.policies import admissible_positions
from nbv.run import first_position, policy_rng
from render.camera import RADIUS, sphere_positions
import nbv.learn as L
from nbv.scorer import FEATURES_BEFORE_S18 as FEATURES, standardise

DIRS = sphere_positions(4000, 123, 1.0)

def coverage(views, sym):
    v = views / np.linalg.norm(views, axis=-1, keepdims=True)
    if sym: v = np.vstack([v, -v])
    return np.arccos(np.clip(DIRS @ v.T, -1, 1)).min(1)   # (4000,)

def geo(acq, c):
    out = []
    for sym in (False, True):
        cur = coverage(acq, sym)
        new = np.minimum(cur, coverage(c[None], sym))
        out += [(cur - new).mean(), (cur**2 - new**2).mean()]
    return out

def load(folder):
    xs, gains, objs, steps, extra = [], [], [], [], []
    for f in sorted((folder / "episodes").glob("*.json")):
        e = json.loads(f.read_text()); oid, init = f.stem.rsplit("-", 1); init = int(init)
        rng = policy_rng(oid, init, "tune", e["seed"]); acq = [first_position(oid, init, e["seed"])]
        for d in e["decisions"]:
            c = admissible_positions(rng, np.array(acq), 20)
            assert np.allclose(c, d["candidates"]), f
            md = np.linalg.norm(np.array(acq)[None] - c[:, None], axis=-1).min(1) / RADIUS
            assert np.allclose(md, np.array(d["features"])[:, FEATURES.index("min_dist")]), f
            extra.append([geo(np.array(acq), ci) for ci in c])
            xs.append(d["features"]); gains.append(d["gains"]); objs.append(f"{folder.name}/{oid}"); steps.append(d["step"])
            acq.append(c[int(rng.integers(20))])
    return {"x": np.concatenate([np.array(xs), np.array(extra)], -1), "gains": np.array(gains), "objects": np.array(objs), "steps": np.array(steps)}

sets = [Path(s) for s in sys.argv[1:]]
data = {s: load(s) for s in sets}
F = len(FEATURES)
variants = {"base15": list(range(F)), "+cov": list(range(F)) + [F], "+cov2": list(range(F)) + [F + 1],
            "+covsym": list(range(F)) + [F + 2], "+covsym2": list(range(F)) + [F + 3], "+all4": list(range(F + 4))}
for name, cols in variants.items():
    row = []
    for held in sets:
        rest = [data[s] for s in sets if s != held]
        train = {k: np.concatenate([r[k] for r in rest]) for k in rest[0]}
        w = L.fit_listwise(np.stack([standardise(x) for x in train["x"][..., cols]]), train["gains"], 0.01)
        test = data[held]
        g = pick_gains(scores_of(w, np.stack([standardise(x) for x in test["x"][..., cols]])), test["gains"])
        row.append(g.mean())
        row += [g[test["steps"] == s].mean() for s in (2, 5)]
    print(f"{name:>10}", " ".join(f"{v:+.4f}" for v in row), f"mean {np.mean(row[::3]):+.4f}")
for held in sets:
    t = data[held]; print(held.name, "random", f"{t['gains'].mean():+.4f}", "oracle", f"{t['gains'].max(-1).mean():+.4f}",
        "cov alone", f"{pick_gains(t['x'][..., F], t['gains']).mean():+.4f}", "covsym alone", f"{pick_gains(t['x'][..., F+2], t['gains']).mean():+.4f}")
