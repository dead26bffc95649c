"""Exploration: how much of the random-to-oracle gap can a policy reach that does not see the capture?

    python scripts/explore_gain_ceiling.py [--data data/abc-fresh9] [--decisions results/tune-fresh9-s24]
                                           [--checkpoint checkpoints/cpu3d.pt] [--scorer docs/results/learn-features-s18/view-scorer-s18.json]
                                           [--episodes 80] [--skip 0] [--jitter 5,15] [--out SIGNALS.npz]

The one-step oracle picks the candidate whose actual capture gives the highest IoU, measured on the
IoU points of nbv.tune (the first --iou-points of the object's seeded points). Part of what it gains
can be known by no policy: the capture's Monte Carlo noise, the model's reaction to that very image,
and which IoU points happen to flip. Here every candidate of the replayed decisions (an nbv.tune
--features search, candidates checked against the saved ones) is acquired again in several ways,
each scored on an independent set of as many IoU points (the next --iou-points of the same stream):

* ``points``: the same capture (the oracle's gains on other points: what IoU sampling adds);
* ``reseeded``: the same pose rendered with another Monte Carlo seed (what the noise adds);
* ``jitter-D``: the pose turned by D degrees in a random tangent direction (how far the gain
  landscape is smooth at D degrees).

Each such gain is used to pick, and the pick is scored by the oracle's own gains (the saved ones,
re-measured and checked): a ceiling for any policy whose knowledge of a view stops short of that
kind of detail. Printed beside random, the oracle, u_tuned and the scorer, overall and per step, as
means, shares of the random-to-oracle gap and Spearman with the oracle's gains.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from explore_hallucination import (SCORER_OF_THE_SAVED_DECISIONS, add_replay_args, load_replay,  # noqa: E402
                                   replay_decisions, save_rows, saved_features)
from render.cli import fail  # noqa: E402

GAIN_TOLERANCE = 1e-6
"""Largest |re-measured - saved| IoU gain accepted: the replay must reproduce the search."""


SIGNALS = ("u_tuned", "scorer", "points", "reseeded", "reseeded_same_points")
"""The signals besides the jitters, in print order."""


def load_rows(path: Path) -> list[dict]:
    """The per-decision rows of an earlier --out (a one-line error if it is not one)."""
    try:
        data = np.load(path)
        keys = list(data.files)
        rows = [{k: data[k][i] for k in keys} for i in range(len(data["gains"]))]
    except (OSError, KeyError, ValueError) as exc:
        fail(f"--from {path}: not an explore_gain_ceiling.py --out file ({exc})")
    for r in rows:
        r["step"], r["object"] = int(r["step"]), str(r["object"])
    return rows


def turned(position: np.ndarray, degrees: float, rng: np.random.Generator) -> np.ndarray:
    """(3,) ``position`` turned by ``degrees`` on its sphere towards a random tangent direction."""
    p = np.asarray(position, np.float64)
    r = np.linalg.norm(p)
    u = p / r
    t = rng.normal(size=3)
    t -= t.dot(u) * u
    t /= np.linalg.norm(t)
    a = np.radians(degrees)
    return r * (np.cos(a) * u + np.sin(a) * t)


def ceiling_rows(rows: list[dict], names) -> list[tuple]:
    """(name, step or 'all', mean gain of the pick, share of the gap, mean Spearman) per signal, the
    pick scored by the oracle's gains ``gains``."""
    from eval.decisions import spearman
    out = []
    for step in ["all"] + sorted({r["step"] for r in rows}):
        sel = [r for r in rows if step == "all" or r["step"] == step]
        rand = np.mean([r["gains"].mean() for r in sel])
        orac = np.mean([r["gains"].max() for r in sel])
        for name in names:
            pick = np.mean([r["gains"][int(np.argmax(r[name]))] for r in sel])
            rho = np.nanmean([spearman(r[name], r["gains"]) for r in sel])
            out.append((name, step, pick, (pick - rand) / (orac - rand), rho, rand, orac, len(sel)))
    return out


def share_interval(rows: list[dict], name: str, resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % interval of ``name``'s share of the gap, objects resampled (the share of the resampled means)."""
    objects = sorted({r["object"] for r in rows})
    per = {o: [r for r in rows if r["object"] == o] for o in objects}
    sums = np.array([[sum(r["gains"][int(np.argmax(r[name]))] for r in per[o]), sum(r["gains"].mean() for r in per[o]),
                      sum(r["gains"].max() for r in per[o])] for o in objects])            # (O, 3): pick, random, oracle
    rng = np.random.default_rng(seed)
    boot = sums[rng.integers(0, len(objects), size=(resamples, len(objects)))].sum(1)    # (B, 3)
    shares = (boot[:, 0] - boot[:, 1]) / (boot[:, 2] - boot[:, 1])
    return float(np.percentile(shares, 2.5)), float(np.percentile(shares, 97.5))


def print_ceiling(rows: list[dict], names) -> None:
    """The table of :func:`ceiling_rows`, and each pick minus random with a paired bootstrap over objects."""
    from nbv.learn import per_object_diffs
    from nbv.report import paired_bootstrap
    table = ceiling_rows(rows, names)
    steps = sorted({r["step"] for r in rows})
    print(f"\n{len(rows)} decisions; the pick by each signal, scored by the oracle's gains "
          f"(gap share = (pick - random) / (oracle - random))")
    print(f"{'signal':>14}{'all':>9}{'gap':>7}{'rho':>7}" + "".join(f"{'step ' + str(s):>9}{'gap':>7}" for s in steps))
    by = {(n, s): (p, g, rho) for n, s, p, g, rho, *_ in table}
    first = {s: t for n, s, _, _, _, *t in table if n == names[0]}
    print(f"{'random':>14}{first['all'][0]:>+9.4f}{'0%':>7}{'':>7}" + "".join(f"{first[s][0]:>+9.4f}{'0%':>7}" for s in steps))
    print(f"{'oracle':>14}{first['all'][1]:>+9.4f}{'100%':>7}{'':>7}" + "".join(f"{first[s][1]:>+9.4f}{'100%':>7}" for s in steps))
    for n in names:
        p, g, rho = by[(n, "all")]
        print(f"{n:>14}{p:>+9.4f}{100 * g:>6.1f}%{rho:>+7.3f}" + "".join(f"{by[(n, s)][0]:>+9.4f}{100 * by[(n, s)][1]:>6.1f}%" for s in steps))
    if "reseeded" in names:
        share = by[("reseeded", "all")][1]
        lo, hi = share_interval(rows, "reseeded")
        print(f"\nreseeded share of the gap {share:.3f}, 95% interval over objects [{lo:.3f}, {hi:.3f}]"
              f" (sqrt: [{np.sqrt(max(lo, 0.0)):.3f}, {np.sqrt(max(hi, 0.0)):.3f}])")
        print(f"Gaussian model: a pick by one independent realisation closes rho of the gap, the expected gain known "
              f"exactly sqrt(rho): ceiling of a policy that does not see the capture ~ sqrt({share:.3f}) = "
              f"{np.sqrt(max(share, 0.0)):.3f}" + "".join(f"; step {s}: {np.sqrt(max(by[('reseeded', s)][1], 0.0)):.3f}"
                                                        for s in steps))
        pearson = np.nanmean([np.corrcoef(r["gains"], r["reseeded"])[0, 1] for r in rows])
        print(f"the same from the correlation: mean Pearson of the oracle's and the reseeded gains {pearson:.3f}, "
              f"sqrt {np.sqrt(max(pearson, 0.0)):.3f}")
    objects = np.array([r["object"] for r in rows])
    rand = np.array([r["gains"].mean() for r in rows])
    print("\npick minus random, paired bootstrap 95% interval over objects")
    for n in names:
        pick = np.array([r["gains"][int(np.argmax(r[n]))] for r in rows])
        d, lo, hi = paired_bootstrap(per_object_diffs(pick, rand, objects))
        print(f"{n:>14}  {d:+.4f} [{lo:+.4f}, {hi:+.4f}]")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_replay_args(p, "data/abc-fresh9", "results/tune-fresh9-s24", "checkpoints/cpu3d.pt")
    p.set_defaults(episodes=80)
    p.add_argument("--scorer", type=Path, default=SCORER_OF_THE_SAVED_DECISIONS)
    p.add_argument("--jitter", default="5,15", help="comma-separated pose turns in degrees")
    p.add_argument("--iou-points", type=int, default=20000, help="the search's IoU points (nbv.tune --iou-points)")
    p.add_argument("--from", dest="from_npz", type=Path, default=None,
                   help="print the tables of an earlier run's --out instead of measuring")
    args = p.parse_args(argv)
    if args.from_npz is not None:
        rows = load_rows(args.from_npz)
        print_ceiling(rows, [k for k in SIGNALS if k in rows[0]]
                      + sorted((k for k in rows[0] if k.startswith("jitter-")), key=lambda k: float(k[len("jitter-"):])))
        return 0
    try:
        jitters = [float(x) for x in args.jitter.split(",") if x.strip()]
    except ValueError:
        fail(f"--jitter {args.jitter!r}: give degrees, e.g. 5,15")
    from model.inference import iou
    from nbv.run import capture_at
    from nbv.scorer import FEATURES
    from render.camera import stable_seed
    files, model, scorer = load_replay(args, args.scorer)
    n = args.iou_points
    rows = []
    for _, d, field_, cands, ep, init in replay_decisions(files, args.data, model, args.grid, iou_points=2 * n):
        base = field_.field
        other_pts, other_labels = ep.points[n:], ep.labels[n:]

        def both_ious():  # (IoU on the search's points, IoU on the other points)
            with torch.no_grad():
                pred = base.occupancy_fixed("iou-other", other_pts).numpy() > 0.5
            return ep.iou(base, n), iou(pred, other_labels)

        before = both_ious()

        def gains_of(capture, positions=cands):  # (2, 20): the gain on each point set of acquiring capture(position)
            out = []
            for pos in positions:
                field_.add_view(*capture(pos))
                out.append(np.subtract(both_ious(), before))
                field_.pop_view()
            return np.array(out).T

        oracle = gains_of(lambda c: capture_at(ep, init, c))
        off = float(np.abs(oracle[0] - np.asarray(d["gains"])).max())
        if off > GAIN_TOLERANCE:
            fail(f"{d['object']} init {init} step {d['step']}: re-measured gains differ from the saved ones by {off:.1e}")
        reseeded = gains_of(lambda c: ep.capture(c, stable_seed(ep.object_id, init, "capture-reseeded", *np.round(c, 6))))
        x = saved_features(d)
        row = {"gains": oracle[0], "points": oracle[1], "reseeded": reseeded[1], "reseeded_same_points": reseeded[0],
               "u_tuned": x[:, FEATURES.index("u_tuned")], "scorer": scorer.score(x),
               "step": d["step"], "object": d["object"]}
        for deg in jitters:
            rng = np.random.default_rng(stable_seed(ep.object_id, init, d["step"], "jitter", deg))
            row[f"jitter-{deg:g}"] = gains_of(lambda c: capture_at(ep, init, c), [turned(c, deg, rng) for c in cands])[1]
        rows.append(row)
    names = list(SIGNALS) + [f"jitter-{deg:g}" for deg in jitters]
    print_ceiling(rows, names)
    save_rows(rows, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
