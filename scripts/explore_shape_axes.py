"""Exploration: do a part's principal axes tell which directions are worth a view?

    python scripts/explore_shape_axes.py [--sets NPZ=DATA,...] [--out TABLE.json]
    python scripts/explore_shape_axes.py --predicted [--checkpoint checkpoints/cpu3d.pt] [--episodes N] [--out FEATURES.npz]
    python scripts/explore_shape_axes.py --add-to NPZ,... --features FEATURES.npz --out DIR

Session 26 found that a candidate's IoU gain is largely a property of the part and the direction
(another trajectory's gains of the same part predict it: Spearman +0.31, 40 % of the gap) and that
views with little material behind material teach the model more (``-true_hidden``, ``-pred_occluded``:
views along a part's thin directions). Most generated families (plates with holes, slotted plates,
flanges, gears, nuts, L-brackets, U channels) have their holes, bores and profiles along their
thinnest axis. This asks whether the part's principal axes alone rank the gains.

Every committed decision is regenerated as in explore_view_intrinsic (seeded streams, checked
against the saved position features). For each part the second-moment matrix C of its solid
(the dataset's exact 128^3 occupancy, about its centroid: nbv.scorer.occupancy_moments) gives, for a candidate at unit direction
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

Result (session 33, 17 s): ``-var_along`` +0.242, 23.1 % of the gap; ``thin_align`` +0.198, 23.1 %;
the shipped scorer plus ``-var_along`` on fresh9 31.1 % against 26.9 %. H6 holds (narrowly).

``--predicted`` (session 33): the same descriptors from the reconstruction at each decision, the
decisions replayed with the model as in explore_hidden_material (every acquired view captured again),
C the moments of the 32^3 decision grid: ``pred_var_along`` / ``pred_thin_align`` /
``pred_long_align`` weighted by the predicted occupancy o, and ``hard_var_along`` by o > 0.5; the
ground-truth ``var_along`` beside them. Hypothesis and reading, written (and committed) before that run:

* H7a: ``-pred_var_along`` ranks the gains at a mean Spearman of at least +0.15 over the 1200
  decisions (from 1-4 views the reconstruction's moments are rougher than the truth's +0.24).
* H7b: on fresh9 (the only set with every feature of the shipped scorer), the shipped scorer plus
  ``-pred_var_along`` (within-decision z-scores summed) picks better than the scorer alone, the
  paired 95 % interval over parts above 0.
* Reading: both hold -> the held-out refit (scripts/explore_hidden_scorer.py with the shipped 20
  features as the base, each set held out in turn) and, if the mean of its four held-out
  differences is above 0, the test-split rule of session 26 (the refitted scorer's candidate runs
  on the test split; it ships if its mean IoU minus the shipped scorer's, over steps 2-5 on the
  same seeds, is above 0). H7a only -> the scorer's features already carry it; not pursued.
  (A smoke run of the first episode of each set, 16 decisions of 4 parts, was seen before the run;
  it decides nothing.)

Result (session 33, 834 s; docs/results/explore-s33/shape-axes-pred-s33.txt): ``-pred_var_along``
+0.249, **31.1 %** of the gap (39.7 % at step 2), the strongest single feature measured so far
(``-pred_occluded`` 28.8 %); it follows the truth's var_along at +0.955 within decisions. H7a holds.
H7b fails by a hair: scorer + ``-pred_var_along`` minus the scorer on fresh9 +0.0031 [-0.0001, +0.0067].
(The "shipped scorer" of these tables is the one shipped when the decisions were saved, session 18's
19-feature scorer: explore_hallucination.SCORER_OF_THE_SAVED_DECISIONS.)

Amended after that result (so what follows was decided after seeing all 1200 decisions, the held-out
sets among them, as session 26 did for pred_occluded: the held-out test is optimistic; the test split,
in no decision set, is the independent one): the held-out refit is run anyway
(``explore_hidden_scorer.py --hidden results/shape-axes-pred-s33.npz --feature
pred_var_along --base 20``); if the mean of its four held-out differences is above 0,
``pred_var_along`` becomes a feature of nbv.scorer, the 21-feature scorer is fitted on all four sets
and runs ``candidate`` on the test split (20 parts x 10 inits, budget 5); it replaces
checkpoints/view-scorer.json if its mean IoU minus the shipped scorer's on the same seeds
(docs/results/nbv-scorer-occluded-s26), averaged over steps 2-5, is above 0.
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
from eval.decisions import spearman  # noqa: E402
from nbv.scorer import occupancy_moments as second_moments, spread_along  # noqa: E402
from render.cli import fail  # noqa: E402

DESCRIPTORS = ("var_along", "thin_align", "long_align")


PREDICTED = ("pred_var_along", "pred_thin_align", "pred_long_align", "hard_var_along", "var_along")


def axis_descriptors(C: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(N, 3) DESCRIPTORS of candidates at positions (N, 3) for a part of moments C (3, 3)."""
    d = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    w, v = np.linalg.eigh(C)                      # ascending eigenvalues
    return np.stack([spread_along(C, positions), (d @ v[:, 0]) ** 2, (d @ v[:, -1]) ** 2], 1)


def predicted(args, sets: dict) -> int:
    """--predicted: the descriptors of the reconstruction at every replayed decision (module doc)."""
    import time

    import torch
    from explore_hidden_material import print_scorer_plus_each, replay_sets
    from model.checkpoint import CheckpointError, load_model
    from nbv.fields import CachedField, ModelField
    from nbv.scorer import ScorerError, load_scorer
    from render.occupancy import load_occupancy
    try:
        model, _ = load_model(args.checkpoint)
        scorer = load_scorer(SCORER_OF_THE_SAVED_DECISIONS)
    except (CheckpointError, ScorerError) as exc:
        fail(str(exc))
    torch.set_num_threads(2)
    field_ = CachedField(ModelField(model), 32)
    rows = {k: [] for k in ("new", "gains", "objects", "steps", "scorer")}
    part, sc, truth = None, None, {}
    t0 = time.perf_counter()
    for npz, part_now, row in replay_sets(sets, field_, args.episodes):
        if part_now is not part:
            part, sc = part_now, scorer_scores(scorer, part_now)
        oid, cands = part["object_ids"][row], part["positions"][row]
        if (npz, oid) not in truth:
            truth[(npz, oid)] = second_moments(load_occupancy(Path(sets[npz]) / "objects" / oid / "occupancy.npz"))
        grid = field_.grid().numpy()
        soft = axis_descriptors(second_moments(grid), cands)
        hard = axis_descriptors(second_moments(grid > 0.5), cands)[:, :1]
        rows["new"].append(np.concatenate([soft, hard, axis_descriptors(truth[(npz, oid)], cands)[:, :1]], 1))
        rows["gains"].append(part["gains"][row])
        rows["objects"].append(part["objects"][row])
        rows["steps"].append(part["steps"][row])
        rows["scorer"].append(sc[row])
    new, gains, objects, steps, scores = (np.array(rows[k]) for k in ("new", "gains", "objects", "steps", "scorer"))
    print(f"\n{len(gains)} decisions replayed in {time.perf_counter() - t0:.0f} s, {len(set(objects))} parts\n")
    everyone = np.ones(len(gains), bool)
    table = [(f"-{k}", -new[..., i], everyone) for i, k in enumerate(PREDICTED)]
    table += [("pred_thin_align", new[..., 1], everyone), ("-pred_long_align", -new[..., 2], everyone)]
    has = np.isfinite(scores).all(1)
    if has.any():
        filled = np.where(has[:, None], scores, 0)
        table += [("shipped scorer", filled, has)]
        table += [(f"shipped scorer + -{k}", zscores(filled) + zscores(-new[..., i]), has)
                  for i, k in enumerate(PREDICTED)]
    print_table(table, gains, objects, steps)
    if has.any():
        print_scorer_plus_each(filled, new, PREDICTED, gains, objects, has, where=" (fresh9)")
    rho = np.nanmean([spearman(a, b) for a, b in zip(new[..., 0], new[..., 4])])
    print(f"Spearman of pred_var_along with the truth's var_along within decisions: {rho:+.3f}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_name(args.out.stem + ".tmp.npz")
        np.savez_compressed(tmp, new=new, names=np.array(PREDICTED), gains=gains, objects=objects.astype(str),
                            steps=steps, scorer=scores)
        tmp.replace(args.out)
    return 0


def add_feature(targets: list[Path], features: Path, out: Path) -> int:
    """--add-to: copies of nbv.learn --export files (the decision sets, in the order --predicted
    replayed them) with ``pred_var_along`` of ``features`` (a --predicted output) appended as a
    column, each checked against its decisions by the gains; written to ``out`` as NAME-var-along.npz."""
    f = np.load(features)
    column = f["new"][..., list(f["names"]).index("pred_var_along")]
    out.mkdir(parents=True, exist_ok=True)
    offset = 0
    for path in targets:
        with np.load(path) as z:
            saved = {k: z[k] for k in z.files}
        n = len(saved["gains"])
        if offset + n > len(f["gains"]) or not np.array_equal(f["gains"][offset:offset + n], saved["gains"]):
            fail(f"{features}: its decisions {offset}..{offset + n} are not {path}'s (gains differ)")
        saved["x"] = np.concatenate([saved["x"], column[offset:offset + n, :, None]], -1)
        saved["feature_names"] = np.append(saved["feature_names"], "pred_var_along")
        target = out / f"{path.stem}-var-along.npz"
        tmp = target.with_name(target.stem + ".tmp.npz")
        np.savez_compressed(tmp, **saved)
        tmp.replace(target)
        offset += n
        print(f"{target}: {n} decisions")
    if offset != len(f["gains"]):
        fail(f"{features}: {len(f['gains'])} decisions, the sets {offset}")
    return 0


def print_table(table: list, gains: np.ndarray, objects: np.ndarray, steps: np.ndarray) -> list[dict]:
    """Print (and return) :func:`evaluate`'s row of every (name, scores (D, N), decisions kept (D,))."""
    out = []
    print(f"{'score':44s} {'decisions':>9s} {'Spearman':>9s} {'gap share':>9s}  pick - random [95 % over parts]   "
          "gap share at steps 2 / 3 / 4 / 5")
    for name, score, keep in table:
        r = evaluate(score, gains, keep, objects)
        per = [100 * evaluate(score, gains, keep & (steps == k), objects)["gap_share"] for k in sorted(set(steps))]
        print(f"{name:44s} {r['decisions']:9d} {r['spearman']:+9.3f} {100 * r['gap_share']:8.1f}%  "
              f"{r['pick_minus_random']:+.4f} [{r['ci_low']:+.4f}, {r['ci_high']:+.4f}]   "
              + " / ".join(f"{v:.1f}" for v in per))
        out.append({"score": name, **r, "gap_share_per_step": per})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", default=None, help="NPZ=DATA,...: committed decisions and the dataset of their parts")
    p.add_argument("--predicted", action="store_true", help="the descriptors of the reconstruction (replayed)")
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/cpu3d.pt"))
    p.add_argument("--episodes", type=int, default=None, help="--predicted: at most this many episodes per set")
    p.add_argument("--add-to", default=None, help="NPZ,...: nbv.learn --export files to add pred_var_along to")
    p.add_argument("--features", type=Path, default=None, help="--add-to: the --predicted output to take it from")
    p.add_argument("--out", type=Path, default=None,
                   help="write the table (.json; --predicted: the features, .npz; --add-to: the new files' folder) here")
    args = p.parse_args(argv)
    if args.add_to:
        if not args.features or not args.out:
            fail("--add-to needs --features and --out")
        return add_feature([Path(t) for t in args.add_to.split(",")], args.features, args.out)
    sets = parse_sets(args.sets) if args.sets else dict(DEFAULT_SETS)
    if args.predicted:
        return predicted(args, sets)
    from nbv.scorer import ScorerError, load_scorer
    from render.occupancy import load_occupancy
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
    print(f"{len(gains)} decisions, {len(set(objects))} parts\n")
    out = print_table(table, gains, objects, steps)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(json.dumps(out, indent=1))
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
