"""Exploration: do a part's principal axes tell which directions are worth a view?

    python scripts/explore_shape_axes.py [--sets NPZ=DATA,...] [--out TABLE.json]

Session 26 found that a candidate's IoU gain is largely a property of the part and the direction
(another trajectory's gains of the same part predict it: Spearman +0.31, 40 % of the gap) and that
views with little material behind material teach the model more (``-true_hidden``, ``-pred_occluded``:
views along a part's thin directions). Most generated families (plates with holes, slotted plates,
flanges, gears, nuts, L-brackets, U channels) have their holes, bores and profiles along their
thinnest axis. This asks whether the part's principal axes alone rank the gains.

Every committed decision is regenerated as in explore_view_intrinsic (seeded streams, checked
against the saved position features). For each part the second-moment matrix C of its solid
(the dataset's exact 128^3 occupancy, about its centroid) gives, for a candidate at unit direction
d from the origin:

* ``var_along`` = d^T C d / tr(C): the part's spread along the viewing direction (small: looking
  along a thin direction);
* ``thin_align`` = (d . e_min)^2, e_min the eigenvector of C's smallest eigenvalue;
* ``long_align`` = (d . e_max)^2, e_max that of the largest.

Each is scored like a policy (mean within-decision Spearman with the measured gains, share of the
random-to-oracle gap closed by its largest value, both signs printed) beside the other-trajectory
kernel (``other init, every step, axis, 20 deg``) on the same decisions, and added to the shipped
scorer on fresh9 (within-decision z-scores summed). Nothing is fitted; nothing ships.

Hypothesis and reading, written (and committed) before the run:

* H6: ``-var_along`` or ``thin_align`` ranks the gains at a mean Spearman of at least +0.24 over
  the 1200 decisions (the strongest ground-truth descriptor of session 26, ``-true_hidden``, has
  +0.24).
* Reading: if it does, the same quantities from the *predicted* occupancy (moments of the decision
  grid) are the next feature to test, held out by set as in session 26; if not, principal axes
  are not pursued (the gain's part-specific component is finer than the part's overall shape).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from explore_hallucination import SCORER_OF_THE_SAVED_DECISIONS  # noqa: E402
from explore_true_view import DEFAULT_SETS, parse_sets  # noqa: E402
from explore_view_intrinsic import (BESIDE_WIDTH, evaluate, kernel_predictions, regenerate,  # noqa: E402
                                    scorer_scores, zscores)
from render.cli import fail  # noqa: E402

DESCRIPTORS = ("var_along", "thin_align", "long_align")


def second_moments(occupancy: np.ndarray) -> np.ndarray:
    """(3, 3) second-moment matrix about the centroid of the occupied cells of an (n, n, n) grid
    at k / (n - 1) * 0.8 - 0.4 (render.occupancy's layout; the scale does not matter here)."""
    n = occupancy.shape[0]
    idx = np.argwhere(occupancy).astype(np.float64)
    if len(idx) < 2:
        raise ValueError("empty occupancy")
    p = idx / (n - 1) * 0.8 - 0.4
    p -= p.mean(0)
    return p.T @ p / len(p)


def axis_descriptors(C: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(N, 3) DESCRIPTORS of candidates at positions (N, 3) for a part of moments C (3, 3)."""
    d = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    w, v = np.linalg.eigh(C)                      # ascending eigenvalues
    var_along = np.einsum("ni,ij,nj->n", d, C, d) / np.trace(C)
    return np.stack([var_along, (d @ v[:, 0]) ** 2, (d @ v[:, -1]) ** 2], 1)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", default=None, help="NPZ=DATA,...: committed decisions and the dataset of their parts")
    p.add_argument("--out", type=Path, default=None, help="write the table here (.json)")
    args = p.parse_args(argv)
    from nbv.scorer import ScorerError, load_scorer
    from render.occupancy import load_occupancy
    sets = parse_sets(args.sets) if args.sets else dict(DEFAULT_SETS)
    try:
        scorer = load_scorer(SCORER_OF_THE_SAVED_DECISIONS)
    except ScorerError as exc:
        fail(str(exc))
    parts, desc, sc = [], [], []
    for npz, data in sets.items():
        if not Path(npz).is_file() or not (Path(data) / "objects").is_dir():
            fail(f"{npz} or {data}: missing (build the dataset with render.build_abc)")
        part = regenerate(Path(npz))
        moments = {}
        for oid in sorted(set(part["object_ids"])):
            moments[oid] = second_moments(load_occupancy(Path(data) / "objects" / oid / "occupancy.npz"))
        desc.append(np.stack([axis_descriptors(moments[o], x) for o, x in zip(part["object_ids"], part["positions"])]))
        sc.append(scorer_scores(scorer, part))
        parts.append(part)
    data = {k: np.concatenate([q[k] for q in parts]) for k in ("gains", "steps", "objects", "positions", "inits")}
    desc, scores = np.concatenate(desc), np.concatenate(sc)
    gains, objects, steps = data["gains"], data["objects"], data["steps"]
    z = zscores(gains)
    kernel, has_other = kernel_predictions(data, z, "other init, every step", BESIDE_WIDTH, True)
    everyone = np.ones(len(gains), bool)
    table = [("other trajectory's gains (axis, 20 deg)", kernel, has_other)]
    for i, k in enumerate(DESCRIPTORS):
        table += [(k, desc[..., i], everyone), (f"-{k}", -desc[..., i], everyone)]
    has = np.isfinite(scores).all(1)
    filled = np.where(has[:, None], scores, 0)
    table += [("shipped scorer (fresh9)", filled, has)]
    for i, k in enumerate(DESCRIPTORS):
        for sign, name in ((1, k), (-1, f"-{k}")):
            table += [(f"shipped scorer + {name} (fresh9)", zscores(filled) + zscores(sign * desc[..., i]), has)]
    out = []
    print(f"{len(gains)} decisions, {len(set(objects))} parts\n")
    print(f"{'score':44s} {'decisions':>9s} {'Spearman':>9s} {'gap share':>9s}  pick - random [95 % over parts]   "
          "gap share at steps 2 / 3 / 4 / 5")
    for name, score, keep in table:
        r = evaluate(score, gains, keep, objects)
        per = [100 * evaluate(score, gains, keep & (steps == k), objects)["gap_share"] for k in sorted(set(steps))]
        print(f"{name:44s} {r['decisions']:9d} {r['spearman']:+9.3f} {100 * r['gap_share']:8.1f}%  "
              f"{r['pick_minus_random']:+.4f} [{r['ci_low']:+.4f}, {r['ci_high']:+.4f}]   "
              + " / ".join(f"{v:.1f}" for v in per))
        out.append({"score": name, **r, "gap_share_per_step": per})
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps(out, indent=1))
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
