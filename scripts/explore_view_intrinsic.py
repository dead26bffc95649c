"""Exploration: is a view's IoU gain a property of the object's direction, or of the views acquired so far?

    python scripts/explore_view_intrinsic.py [NPZ ...] [--widths 10,20,30,45] [--out TABLE.json]

Every committed nbv.tune --features search (``docs/results/decisions-*/tune-*.npz``: per decision
its 20 candidates' features and measured IoU gains) is replayed *without rendering*: the candidate
positions and random picks come from the same seeded streams as the search's
(:func:`nbv.run.policy_rng`, :func:`nbv.run.first_position`, :func:`nbv.policies.admissible_positions`),
and are checked against the saved position-only features (``min_dist``, ``mean_dist``,
``min_antipode_dist``, ``elevation``) to 1e-9; a mismatch stops the script.

Then each decision's gains are predicted from *other* decisions of the same object, by a kernel
average over the sphere of their within-decision z-scored gains (Nadaraya-Watson, a Gaussian of
the angle between camera directions, width sigma):

* ``other init, same step``: the object's other trajectory (other first view, other acquired views)
  at the same step;
* ``other init, every step``: the other trajectory's four decisions pooled;
* ``same init, other steps``: this trajectory's other decisions (they share acquired views);
* ``other objects, same step``: every other object's decisions at that step (a prior over
  directions common to all parts, e.g. from their being modelled axis-aligned);
* each also on the *axis* (the angle between p and +-q: a view and its antipode see mirrored
  silhouettes).

If the gain were a property of the object's direction alone (which views show it best), the other
trajectory would predict it; if it depends on what was acquired, only the same trajectory would.
Reported as mean Spearman within decisions and as the share of the random-to-oracle gap closed by
picking the largest prediction, beside the shipped scorer's strongest single features. Nothing is
fitted to the evaluated decision; nothing ships.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from eval.decisions import spearman  # noqa: E402
from explore_hallucination import SCORER_OF_THE_SAVED_DECISIONS  # noqa: E402
from nbv.learn import per_object_diffs, pick_gains  # noqa: E402
from nbv.policies import admissible_positions  # noqa: E402
from nbv.report import paired_bootstrap  # noqa: E402
from nbv.scorer import FEATURES, ScorerError, load_scorer  # noqa: E402
from nbv.run import first_position, policy_rng  # noqa: E402
from render.camera import RADIUS  # noqa: E402
from render.cli import fail, positive_int_list  # noqa: E402

DEFAULT_SETS = ("docs/results/decisions-s17/tune-probe-s16.npz", "docs/results/decisions-s17/tune-features-s16.npz",
                "docs/results/decisions-s17/tune-fresh5-s17.npz", "docs/results/decisions-s24/tune-fresh9-s24.npz")
POSITION_FEATURES = ("min_dist", "mean_dist", "min_antipode_dist", "elevation")
CANDIDATES = 20
TOLERANCE = 1e-9
SINGLE_FEATURES = ("u_tuned", "silhouette", "surface", "hull")


def position_features(p: np.ndarray, acquired: np.ndarray) -> np.ndarray:
    """(4,) the POSITION_FEATURES of camera p (3,) against acquired (K, 3), as nbv.scorer.view_features."""
    d = np.linalg.norm(acquired - p, axis=-1) / RADIUS
    da = np.linalg.norm(-acquired - p, axis=-1) / RADIUS
    return np.array([d.min(), d.mean(), da.min(), abs(p[2]) / RADIUS])


def regenerate(path: Path, seed: int = 0) -> dict:
    """Replay one exported search's trajectories from their seeds. Returns its arrays plus
    ``positions`` (D, 20, 3), ``inits`` (D,) and ``object_ids`` (D,) (without the set prefix).
    ``acquired`` (D,) object array of each decision's acquired cameras (K, 3).
    Rows are episodes in file-name order (object, then init), each its decisions by step."""
    z = np.load(path)
    names = [str(n) for n in z["feature_names"]]
    cols = [names.index(n) for n in POSITION_FEATURES]
    objects, steps, x = z["objects"].astype(str), z["steps"], z["x"]
    ids = np.array([o.split("/", 1)[1] for o in objects])
    budget = int(steps.max())
    per_episode = budget - 1
    positions = np.zeros((len(steps), CANDIDATES, 3))
    inits = np.zeros(len(steps), np.int64)
    acquired_at = np.empty(len(steps), object)
    row = 0
    while row < len(steps):
        oid = ids[row]
        init = 0 if row == 0 or ids[row - 1] != oid else inits[row - 1] + 1
        rng = policy_rng(oid, int(init), "tune", seed)
        acquired = [first_position(oid, int(init), seed)]
        for step in range(2, budget + 1):
            if ids[row] != oid or steps[row] != step:
                fail(f"{path}: row {row}: expected {oid} step {step}, found {ids[row]} step {steps[row]}")
            cands = admissible_positions(rng, np.array(acquired), CANDIDATES)
            mine = np.stack([position_features(c, np.array(acquired)) for c in cands])
            off = np.abs(mine - x[row][:, cols]).max()
            if off > TOLERANCE:
                fail(f"{path}: {oid} init {init} step {step}: regenerated candidates differ from the saved ones "
                     f"(position features off by {off:.2e})")
            positions[row], inits[row], acquired_at[row] = cands, init, np.array(acquired)
            acquired.append(cands[int(rng.integers(len(cands)))])
            row += 1
        if row % per_episode:
            fail(f"{path}: episode of {oid} is incomplete")
    return {"x": x, "gains": z["gains"], "steps": steps, "objects": objects, "object_ids": ids, "names": names,
            "positions": positions, "inits": inits, "acquired": acquired_at}


def zscores(g: np.ndarray) -> np.ndarray:
    """(D, N) gains -> z-scores within each decision (0 where a decision's gains are all equal)."""
    sd = g.std(1, keepdims=True)
    return np.where(sd > 0, (g - g.mean(1, keepdims=True)) / np.where(sd > 0, sd, 1), 0.0)


def kernel_prediction(target: np.ndarray, donors: np.ndarray, values: np.ndarray, sigma_deg: float,
                      axis: bool) -> np.ndarray:
    """(N,) Nadaraya-Watson average at target (N, 3) of values (M,) at donors (M, 3): Gaussian of
    the angle between directions (between axes, +-, when ``axis``), width sigma_deg."""
    a = target / np.linalg.norm(target, axis=1, keepdims=True)
    b = donors / np.linalg.norm(donors, axis=1, keepdims=True)
    c = a @ b.T
    if axis:
        c = np.abs(c)
    ang = np.degrees(np.arccos(np.clip(c, -1, 1)))
    w = np.exp(-0.5 * (ang / sigma_deg) ** 2)
    return (w @ values) / np.maximum(w.sum(1), 1e-300)


def donor_rows(data: dict, d: int, kind: str) -> np.ndarray:
    """Indices of the decisions whose gains predict decision d's under ``kind``."""
    same_obj = data["objects"] == data["objects"][d]
    same_init = data["inits"] == data["inits"][d]
    same_step = data["steps"] == data["steps"][d]
    if kind == "other init, same step":
        m = same_obj & ~same_init & same_step
    elif kind == "other init, every step":
        m = same_obj & ~same_init
    elif kind == "same init, other steps":
        m = same_obj & same_init & ~same_step
    elif kind == "other objects, same step":
        m = ~same_obj & same_step
    else:
        raise ValueError(kind)
    return np.nonzero(m)[0]


KINDS = ("other init, same step", "other init, every step", "same init, other steps", "other objects, same step")


def evaluate(scores: np.ndarray, gains: np.ndarray, valid: np.ndarray, objects: np.ndarray) -> dict:
    """Over the valid decisions: the mean within-decision Spearman, the gap share of picking the top
    score, and its gain over a random pick with a 95 % interval resampling objects
    (nbv.report.paired_bootstrap). scores, gains (D, N); valid, objects (D,)."""
    s, g, objects = scores[valid], gains[valid], objects[valid]
    rho = [spearman(a, b) for a, b in zip(s, g)]
    pick = pick_gains(s, g)
    share = (pick - g.mean(1)).sum() / (g.max(1) - g.mean(1)).sum()
    m, lo, hi = paired_bootstrap(per_object_diffs(pick, g.mean(1), objects))
    return {"decisions": int(valid.sum()), "spearman": float(np.nanmean(rho)), "gap_share": float(share),
            "pick_minus_random": m, "ci_low": lo, "ci_high": hi}


BESIDE_WIDTH = 20
"""The kernel width (degrees) of the other-trajectory prediction compared with the scorer."""


def kernel_predictions(data: dict, z: np.ndarray, kind: str, sigma: float, axis: bool) -> tuple[np.ndarray, np.ndarray]:
    """(D, N) kernel predictions of every decision's z-scored gains from its ``kind`` donors, and
    (D,) whether it has any."""
    pred, valid = np.zeros_like(z), np.zeros(len(z), bool)
    for d in range(len(z)):
        donors = donor_rows(data, d, kind)
        if len(donors):
            pred[d] = kernel_prediction(data["positions"][d], data["positions"][donors].reshape(-1, 3),
                                        z[donors].reshape(-1), sigma, axis)
            valid[d] = True
    return pred, valid


def scorer_scores(scorer, part: dict) -> np.ndarray:
    """(D, N) the scorer's scores of one regenerated set's decisions, NaN where the set did not
    record a feature the scorer uses."""
    x = part["x"]
    full = np.full(x.shape[:2] + (len(FEATURES),), np.nan)
    for j, n in enumerate(part["names"]):
        full[..., FEATURES.index(n)] = x[..., j]
    try:
        return np.stack([scorer.score(f) for f in full])
    except ValueError:
        return np.full(x.shape[:2], np.nan)


def print_rows(rows: list[dict], width: int) -> None:
    """The table of :func:`evaluate` rows (each with its ``predictor``), predictor names ``width`` wide."""
    print(f"{'predictor':{width}s} {'decisions':>9s} {'Spearman':>9s} {'gap share':>9s}  pick - random [95 % over objects]")
    for r in rows:
        print(f"{r['predictor']:{width}s} {r['decisions']:9d} {r['spearman']:+9.3f} {100 * r['gap_share']:8.1f}%"
              f"  {r['pick_minus_random']:+.4f} [{r['ci_low']:+.4f}, {r['ci_high']:+.4f}]")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sets", nargs="*", type=Path, default=[Path(s) for s in DEFAULT_SETS])
    p.add_argument("--widths", type=positive_int_list, default=[10, 20, 30, 45], help="kernel widths in degrees")
    p.add_argument("--scorer", type=Path, default=SCORER_OF_THE_SAVED_DECISIONS,
                   help="a 3D scorer to score beside the kernels, on the sets that recorded its features "
                        "(default: the one shipped when the decisions were saved)")
    p.add_argument("--out", type=Path, default=None, help="write the table as JSON here")
    args = p.parse_args(argv)
    for s in args.sets:
        if not s.is_file():
            fail(f"{s}: no such decisions file")
    try:
        scorer = load_scorer(args.scorer)
    except ScorerError as exc:
        fail(str(exc))
    parts = [regenerate(s) for s in args.sets]
    for s, part in zip(args.sets, parts):
        print(f"{s}: {len(part['steps'])} decisions regenerated, candidates checked", flush=True)
    data = {k: np.concatenate([q[k] for q in parts]) for k in ("gains", "steps", "objects", "positions", "inits")}
    data["x"] = {n: np.concatenate([q["x"][..., q["names"].index(n)] for q in parts]) for n in SINGLE_FEATURES}
    data["scorer"] = np.concatenate([scorer_scores(scorer, q) for q in parts])
    z = zscores(data["gains"])
    D = len(z)
    rows, kept = [], {}
    for kind in KINDS:
        for axis in (False, True):
            for sigma in args.widths:
                pred, valid = kernel_predictions(data, z, kind, sigma, axis)
                kept[(kind, axis, sigma)] = pred, valid
                rows.append({"predictor": f"{kind}, {'axis' if axis else 'direction'}, {sigma} deg",
                             **evaluate(pred, data["gains"], valid, data["objects"])})
    # beside the scorer, on the decisions that recorded its features and have a second init
    pred, valid = kept[(KINDS[1], True, BESIDE_WIDTH)]
    has = np.isfinite(data["scorer"]).all(1) & valid
    if has.any():
        other = f"{KINDS[1]}, axis, {BESIDE_WIDTH} deg"
        both = zscores(np.where(has[:, None], data["scorer"], 0)) + zscores(pred)
        for name, score in ((f"shipped scorer ({args.scorer.name})", data["scorer"]), (other, pred),
                            (f"shipped scorer + {other} (z-scores summed)", both)):
            rows.append({"predictor": name + " [scorer's decisions]", **evaluate(score, data["gains"], has, data["objects"])})
            for step in sorted(set(data["steps"])):
                at = has & (data["steps"] == step)
                rows.append({"predictor": f"  step {step}", **evaluate(score, data["gains"], at, data["objects"])})
        rho = [spearman(a, b) for a, b in zip(data["scorer"][has], pred[has])]
        print(f"Spearman of the shipped scorer with {other}, within decisions: {np.nanmean(rho):+.3f}")
    everyone = np.ones(D, bool)
    two_inits = np.array([len(donor_rows(data, d, KINDS[0])) > 0 for d in range(D)])
    for n in SINGLE_FEATURES:
        rows.append({"predictor": f"feature {n} (all decisions)",
                     **evaluate(data["x"][n], data["gains"], everyone, data["objects"])})
        rows.append({"predictor": f"feature {n} (decisions with a second init)",
                     **evaluate(data["x"][n], data["gains"], two_inits, data["objects"])})
    print(f"\n{D} decisions of {len(set(data['objects']))} objects; gap share = sum(pick - mean) / sum(max - mean)")
    print_rows(rows, 58)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(".tmp")
        tmp.write_text(json.dumps(rows, indent=1))
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
