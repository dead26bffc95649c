"""Exploration: can the reconstruction tell which views look at material hidden behind the part's first layer?

    python scripts/explore_hidden_material.py [--sets NPZ=DATA,...] [--checkpoint checkpoints/cpu3d.pt]
                                              [--episodes N] [--true-view results/true-view-s26.npz] [--out FILE.npz]

``scripts/explore_true_view.py`` found that the share of a true view's material that lies behind
a ray's first exit (``true_hidden``) ranks the measured gains *against* them (views that see the
part's material directly teach the model more). Here the committed decisions are replayed with the
model (candidates and random picks regenerated from the searches' seeds as in
explore_view_intrinsic; each acquired view captured again with Mitsuba, with the searches' capture
seeds) and the same quantity is computed on the *predicted* occupancy along each candidate's rays
(the decision grid; tuned-3d's 32 x 32 rays, 128 samples):

* ``pred_hidden``: inside samples (o > 0.5) after a ray's first inside-to-outside step, over all
  inside samples of the view (``true_hidden`` on the thresholded prediction);
* ``pred_occluded``: sum of o * (1 - T) over sum of o, T the transmittance before the sample (soft:
  predicted material behind predicted material, the first layer's depth included);
* ``pred_layers``: mean number of entries (outside-to-inside steps) per ray that enters.

The replay's fidelity is reported: the recomputed ``u_tuned`` and ``silhouette`` against the
saved ones (captures on another machine differ in float rounding). Each feature is scored, sign
fixed as written before the run (less hidden = better: the negative is the score), beside
``u_tuned``, the shipped scorer (on fresh9, which recorded its features) and the scorer with each
added (within-decision z-scores summed). Nothing is fitted; nothing ships.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from explore_hallucination import SCORER_OF_THE_SAVED_DECISIONS  # noqa: E402
from explore_true_view import DEFAULT_SETS, parse_sets  # noqa: E402
from explore_view_intrinsic import evaluate, regenerate, scorer_scores, zscores  # noqa: E402
from eval.decisions import spearman  # noqa: E402
from nbv.learn import per_object_diffs, pick_gains  # noqa: E402
from nbv.scorer import occluded_share  # noqa: E402
from render.cli import fail  # noqa: E402

NEW = ("pred_hidden", "pred_occluded", "pred_layers")


def hidden_features(occ: torch.Tensor) -> dict[str, float]:
    """The NEW features of one view from its occupancy along the rays, occ (M, S) in [0, 1]."""
    occ = occ.to(torch.float64)
    inside = occ > 0.5
    step_out = inside[:, :-1] & ~inside[:, 1:]                                 # inside -> outside
    step_in = ~inside[:, :-1] & inside[:, 1:]
    exited = torch.cat([torch.zeros_like(inside[:, :1]), step_out.cumsum(1) > 0], 1)
    hidden = (inside & exited).sum() / inside.sum().clamp_min(1)
    entries = step_in.sum(1) + inside[:, 0].long()
    entering = entries > 0
    layers = entries[entering].double().mean() if entering.any() else torch.tensor(0.0)
    return {"pred_hidden": float(hidden), "pred_occluded": occluded_share(occ), "pred_layers": float(layers)}


def print_scorer_plus_each(scores: np.ndarray, new: np.ndarray, names, gains: np.ndarray, objects: np.ndarray,
                           keep: np.ndarray, label: str = "shipped scorer", where: str = "") -> None:
    """For each feature k of ``new`` (D, N, len(names)): the pick of the scorer plus -k (within-decision
    z-scores summed) minus the scorer's pick (``scores`` (D, N)), per decision, with a paired 95 %
    interval over parts, on the ``keep`` (D,) decisions."""
    from nbv.report import paired_bootstrap
    base = pick_gains(scores, gains)
    for i, k in enumerate(names):
        pick = pick_gains(zscores(scores) + zscores(-new[..., i]), gains)
        m, lo, hi = paired_bootstrap(per_object_diffs(pick[keep], base[keep], objects[keep]))
        print(f"{label} + -{k} minus the {label}, per decision{where}: {m:+.4f} [{lo:+.4f}, {hi:+.4f}]")


def replay_sets(sets: dict, field_, episodes: int | None = None):
    """Replay the committed decisions of ``sets`` ({npz: dataset folder}) with the model of ``field_``
    (a CachedField): candidates and random picks regenerated from the searches' seeds
    (explore_view_intrinsic.regenerate), each acquired view captured again with Mitsuba with the
    searches' capture seeds. Yields (npz, the regenerated set, its row) per decision, ``field_``
    then holding that decision's acquired views; at most ``episodes`` episodes per set. Prints progress."""
    from nbv.run import Episode, acquire
    t0 = time.perf_counter()
    for npz, data in sets.items():
        if not Path(npz).is_file() or not (Path(data) / "objects").is_dir():
            fail(f"{npz} or {data}: missing (build the dataset with render.build_abc)")
        part = regenerate(Path(npz))
        starts = [r for r in range(len(part["steps"])) if part["steps"][r] == 2]
        for e, start in enumerate(starts[:episodes]):
            oid, init = part["object_ids"][start], int(part["inits"][start])
            ep = Episode(Path(data) / "objects" / oid, 1)
            field_.reset()
            acquire(ep, field_, init, part["acquired"][start][0])
            row = start
            while row < len(part["steps"]) and part["object_ids"][row] == oid and part["inits"][row] == init:
                yield npz, part, row
                if row + 1 < len(part["steps"]) and part["steps"][row + 1] > part["steps"][row]:
                    acquire(ep, field_, init, part["acquired"][row + 1][-1])
                row += 1
            if (e + 1) % 10 == 0:
                print(f"{npz}: {e + 1} episodes, {time.perf_counter() - t0:.0f} s", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", default=None, help="NPZ=DATA,...: committed decisions and the dataset of their parts")
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/cpu3d.pt"))
    p.add_argument("--scorer", type=Path, default=SCORER_OF_THE_SAVED_DECISIONS,
                   help="the scorer to add the features to (default: the one shipped when the decisions were saved)")
    p.add_argument("--grid", type=int, default=32, help="the searches' decision grid")
    p.add_argument("--episodes", type=int, default=None, help="at most this many episodes per set (a quick look)")
    p.add_argument("--true-view", type=Path, default=Path("results/true-view-s26.npz"),
                   help="explore_true_view's descriptors, to correlate with (skipped when missing)")
    p.add_argument("--out", type=Path, default=None, help="write the features and gains here (.npz)")
    args = p.parse_args(argv)
    from model.checkpoint import CheckpointError, load_model
    from nbv.fields import CachedField, ModelField
    from nbv.scorer import ScorerError, load_scorer
    from nbv.tune import candidate_samples
    from nbv.uncertainty import PRESETS, ray_uncertainty
    sets = parse_sets(args.sets) if args.sets else dict(DEFAULT_SETS)
    try:
        model, _ = load_model(args.checkpoint)
        scorer = load_scorer(args.scorer)
    except (CheckpointError, ScorerError) as exc:
        fail(str(exc))
    torch.set_num_threads(2)
    cfg = PRESETS["tuned-3d"]
    field_ = CachedField(ModelField(model), args.grid)
    rows = {k: [] for k in ("new", "gains", "objects", "steps", "x", "scorer", "u_off", "s_off", "row")}
    t0 = time.perf_counter()
    part, sc = None, None
    for npz, part_now, row in replay_sets(sets, field_, args.episodes):
        if part_now is not part:
            part, sc, names = part_now, scorer_scores(scorer, part_now), part_now["names"]
        occ, t = candidate_samples(field_, part["positions"][row], cfg)
        u = np.array([float(ray_uncertainty(o.to(torch.float64), t, cfg)["u"].mean()) for o in occ])
        s = np.array([float((1 - torch.prod(1 - o.to(torch.float64), -1)).mean()) for o in occ])
        rows["u_off"].append(np.abs(u - part["x"][row][:, names.index("u_tuned")]).max())
        rows["s_off"].append(np.abs(s - part["x"][row][:, names.index("silhouette")]).max())
        rows["new"].append([[hidden_features(o)[k] for k in NEW] for o in occ])
        rows["gains"].append(part["gains"][row])
        rows["objects"].append(part["objects"][row])
        rows["steps"].append(part["steps"][row])
        rows["x"].append(part["x"][row][:, names.index("u_tuned")])
        rows["scorer"].append(sc[row])
        rows["row"].append(f"{npz}:{row}")
    new = np.array(rows["new"])
    gains, objects, steps = np.array(rows["gains"]), np.array(rows["objects"]), np.array(rows["steps"])
    scores = np.array(rows["scorer"])
    D = len(gains)
    print(f"\n{D} decisions replayed in {time.perf_counter() - t0:.0f} s; replay fidelity: |u_tuned - saved| "
          f"max {max(rows['u_off']):.2e} (median {np.median(rows['u_off']):.1e}), |silhouette - saved| max "
          f"{max(rows['s_off']):.2e}")
    everyone = np.ones(D, bool)
    table = [("u_tuned", np.array(rows["x"]), everyone)]
    table += [(f"-{k}", -new[..., i], everyone) for i, k in enumerate(NEW)]
    has = np.isfinite(scores).all(1)
    if has.any():
        filled = np.where(has[:, None], scores, 0)
        table += [("shipped scorer", filled, has)]
        table += [(f"shipped scorer + -{k}", zscores(filled) + zscores(-new[..., i]), has) for i, k in enumerate(NEW)]
        table += [(f"-{k} (scorer's decisions)", -new[..., i], has) for i, k in enumerate(NEW)]
    print(f"{'score':36s} {'decisions':>9s} {'Spearman':>9s} {'gap share':>9s}  pick - random [95 % over parts]   "
          "gap share at steps 2 / 3 / 4 / 5")
    for name, score, keep in table:
        r = evaluate(score, gains, keep, objects)
        per = " / ".join(f"{100 * evaluate(score, gains, keep & (steps == k), objects)['gap_share']:.1f}"
                         for k in sorted(set(steps)))
        print(f"{name:36s} {r['decisions']:9d} {r['spearman']:+9.3f} {100 * r['gap_share']:8.1f}%  "
              f"{r['pick_minus_random']:+.4f} [{r['ci_low']:+.4f}, {r['ci_high']:+.4f}]   {per}")
    if has.any():
        print_scorer_plus_each(filled, new, NEW, gains, objects, has)
    if args.true_view.is_file():
        tv = np.load(args.true_view)
        tv_names = list(tv["names"])
        # the true-view file holds the same sets' decisions in the same order when run on the same --sets
        if len(tv["gains"]) >= D and np.allclose(tv["gains"][:D], gains):
            true_hidden = tv["descriptors"][:D, :, tv_names.index("true_hidden")]
            for i, k in enumerate(NEW):
                rho = np.nanmean([spearman(a, b) for a, b in zip(new[..., i], true_hidden)])
                print(f"Spearman of {k} with true_hidden within decisions: {rho:+.3f}")
        else:
            print(f"{args.true_view}: other decisions than these; not correlated")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_name(args.out.stem + ".tmp.npz")
        np.savez_compressed(tmp, new=new, names=np.array(NEW), gains=gains, objects=objects.astype(str), steps=steps,
                            scorer=scores, rows=np.array(rows["row"]))
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
