"""Fit the learned view scorer (nbv.scoring.scorer) to measured IoU gains: ``python -m nbv.learn``.

The training data are nbv.tune's one-step decisions searched with ``--features``: at every decision
of random trajectories, 20 admissible candidates, each one's view features and its true IoU gain
(a Mitsuba capture and the exact IoU). The scorer's columns are each feature's values over the
decision's candidates (``--transform standardise``, the default; ``rank``: their ranks), standardised
within the decision, and the products of every pair of ``--interact`` features; the gains are
standardised within each decision too.
The default objective is listwise: the weights maximise the expected standardised gain of a
softmax pick over each decision's candidates (a smooth stand-in for the gain of the top pick),
minus an L2 penalty; ``--objective listwise-pooled`` centres each decision's gains and divides
them all by one pooled std instead (the expected gain of the pick itself: decisions with more at
stake weigh more); ``--objective ridge`` fits the gains by least squares instead. The penalty's
strength is chosen by object-fold cross validation on the training decisions, scoring what
matters: the mean IoU gain of the pick.

``--test DIR`` (other objects, searched the same way) scores the fitted scorer's pick beside
random, the oracle and each single feature's pick (u_tuned is the preset tuned-3d), with a paired
bootstrap interval over objects of learned minus tuned-3d. Writes ``--out`` (the scorer, usable as
``nbv.run --scorer FILE``; with its fit and test numbers) and prints the tables.

Decisions of a 2D model also hold every candidate's PSNR gain (dB); ``--target psnr`` fits the
scorer to those instead, ``--target both`` to the sum of the two gains standardised per decision
(IoU and PSNR weighted alike; ``both:W`` weighs the IoU gain W times), and the cross validation
then scores the pick by that target. The
tables report the PSNR gain of every pick beside its IoU gain wherever the decisions hold both.

``--evaluate SCORER.json --test DIR`` only scores an existing scorer on other decisions.
``--export FILE.npz`` writes the decisions of ``--train`` (features, gains, objects, steps) to one
compact file instead; ``--train`` and ``--test`` take such files as well as nbv.tune folders, so a
scorer can be refitted from committed decisions without repeating the searches.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from common.cli import command, fail
from common.files import read_json
from common.io import write_json_atomic
from common.stats import paired_bootstrap
from nbv.scoring.scorer import FEATURES, TRANSFORMS, Design, LearnedScorer, ScorerError, load_scorer, standardise

TARGETS = ("iou", "psnr", "both")
ALPHAS = {"ridge": (0.01, 0.1, 1.0, 10.0, 100.0, 1000.0), "listwise": (0.001, 0.01, 0.1, 1.0)}
ALPHAS["listwise-pooled"] = ALPHAS["listwise"]
LISTWISE_STEPS, LISTWISE_LR = 3000, 0.1

DEFAULT_DESIGN = Design()
"""The shipped scorers' design: z-scores within each decision, no interactions."""


def load_decisions(sources: list[Path]) -> dict:
    """Decisions of nbv.tune outputs searched with --features, or of files ``--export`` wrote
    (.npz): ``x`` (D, N, F), ``gains`` (D, N), ``psnr_gains`` (D, N) (dB; NaN where not recorded: 3D
    models, earlier searches), ``objects`` (D,) (source-qualified ids), ``steps`` (D,). Exits with a
    one-line error naming a source that is neither."""
    parts = [load_exported(src) if src.suffix == ".npz" else load_tune_output(src) for src in sources]
    return {k: np.concatenate([p[k] for p in parts]) for k in ("x", "gains", "psnr_gains", "objects", "steps")}


def check_recorded(names, where) -> list[int]:
    """The FEATURES columns a source recorded, given their names: any of FEATURES in its order (a
    leading part for earlier versions; a 3D search records no imagined views but the later features);
    exits with a one-line error naming ``where`` otherwise."""
    names = list(names)
    columns = [FEATURES.index(n) if n in FEATURES else -1 for n in names]
    if not names or -1 in columns or columns != sorted(set(columns)):
        fail(f"{where}: searched without --features (or with other features than {', '.join(FEATURES)})")
    return columns


def full_width(x: np.ndarray, columns: list[int]) -> np.ndarray:
    """(D, N, f) features recorded in FEATURES ``columns`` -> (D, N, F): NaN in the columns not recorded."""
    out = np.full(x.shape[:-1] + (len(FEATURES),), np.nan)
    out[..., columns] = x
    return out


def available(data: dict) -> list[str]:
    """The features every decision of ``data`` recorded."""
    return [n for j, n in enumerate(FEATURES) if not np.isnan(data["x"][..., j]).any()]


def load_tune_output(folder: Path) -> dict:
    """One nbv.tune output folder's decisions (see load_decisions)."""
    xs, gains, psnr_gains, objects, steps = [], [], [], [], []
    files = sorted((folder / "episodes").glob("*.json"))
    if not files:
        fail(f"{folder}: no episodes/*.json (not an nbv.tune output)")
    for f in files:
        saved = read_json(f, "an nbv.tune episode file")
        columns = check_recorded(saved.get("feature_names") or [], f)
        for d in saved["decisions"]:
            xs.append(full_width(np.array(d["features"], np.float64), columns))
            gains.append(d["gains"])
            psnr_gains.append(d.get("psnr_gains", [np.nan] * len(d["gains"])))
            objects.append(f"{folder.name}/{d['object']}")
            steps.append(d["step"])
    return {"x": np.array(xs, np.float64), "gains": np.array(gains, np.float64),
            "psnr_gains": np.array(psnr_gains, np.float64), "objects": np.array(objects), "steps": np.array(steps, np.int64)}


def export_decisions(data: dict, path: Path) -> None:
    """Write load_decisions' arrays (float64, as nbv.tune recorded them) and the names of the
    features every decision recorded to ``path`` (.npz), atomically: a refit from the file equals
    one from the folders."""
    names = available(data)
    tmp = path.with_name(path.name + ".tmp.npz")
    columns = [FEATURES.index(n) for n in names]
    np.savez_compressed(tmp, x=data["x"][..., columns], gains=data["gains"], psnr_gains=data["psnr_gains"],
                        objects=data["objects"].astype(str), steps=data["steps"], feature_names=np.array(names))
    tmp.replace(path)


def load_exported(path: Path) -> dict:
    """A file export_decisions wrote (see load_decisions)."""
    try:
        with np.load(path, allow_pickle=False) as f:
            saved = {k: f[k] for k in ("x", "gains", "objects", "steps", "feature_names")}
            saved["psnr_gains"] = f["psnr_gains"] if "psnr_gains" in f else np.full(saved["gains"].shape, np.nan)
    except (OSError, ValueError, KeyError) as exc:
        fail(f"{path}: not a decisions file of nbv.learn --export ({exc})")
    columns = check_recorded(saved["feature_names"], path)
    d, n, f = saved["x"].shape
    shapes = (saved["gains"].shape, saved["psnr_gains"].shape, saved["objects"].shape, saved["steps"].shape)
    if f != len(columns) or shapes != ((d, n), (d, n), (d,), (d,)):
        fail(f"{path}: inconsistent array shapes")
    return {"x": full_width(saved["x"].astype(np.float64), columns), "gains": saved["gains"].astype(np.float64),
            "psnr_gains": saved["psnr_gains"].astype(np.float64), "objects": saved["objects"],
            "steps": saved["steps"].astype(np.int64)}


def design_of(x: np.ndarray, design: Design, columns: list[int] | None = None) -> np.ndarray:
    """(D, N, F) raw features -> (D, N, C) the scorer's standardised columns (design.matrix per
    decision), only ``columns`` of them (indices into design.columns; all when None)."""
    z = np.stack([design.matrix(xi) for xi in np.nan_to_num(x, nan=0.0)])   # unrecorded features: constant, 0
    return z if columns is None else z[..., columns]


def has_psnr(data: dict) -> bool:
    """Whether every decision of ``data`` holds PSNR gains (a 2D model's)."""
    return len(data["psnr_gains"]) > 0 and not np.isnan(data["psnr_gains"]).any()


def parse_target(spec: str) -> tuple[str, float]:
    """A target spec -> (name in TARGETS, IoU weight): ``iou``, ``psnr``, ``both`` (weight 1) or
    ``both:W`` (W > 0: the standardised IoU gain counts W times the PSNR gain). ValueError otherwise."""
    name, _, weight = spec.partition(":")
    if name not in TARGETS or (weight and name != "both"):
        raise ValueError(f"unknown target {spec!r}; choose from iou, psnr, both, both:W (W > 0: the weight of IoU)")
    if not weight:
        return name, 1.0
    try:
        w = float(weight)
    except ValueError:
        w = float("nan")
    if not np.isfinite(w) or w <= 0:
        raise ValueError(f"target {spec!r}: W must be a positive number")
    return name, w


def target_of(data: dict, target: str) -> np.ndarray:
    """(D, N) what a scorer fitted to ``target`` (parse_target) should pick the maximum of: the IoU
    gains, the PSNR gains, or (both[:W]) W times the IoU gain plus the PSNR gain, each standardised
    within its decision (W = 1 without ``:W``)."""
    name, w = parse_target(target)
    if name == "iou":
        return data["gains"]
    if name == "psnr":
        return data["psnr_gains"]
    return np.stack([w * standardise(g[:, None])[:, 0] + standardise(p[:, None])[:, 0]
                     for g, p in zip(data["gains"], data["psnr_gains"], strict=False)])


def target_spec(spec: str) -> str:
    """argparse type of ``--target``: the spec itself, checked by parse_target."""
    try:
        parse_target(spec)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return spec


def fit_ridge(z: np.ndarray, gains: np.ndarray, alpha: float) -> np.ndarray:
    """Weights (C,) of the ridge regression of per-decision standardised gains on the design
    columns z (D, N, C) (design_of); gains (D, N)."""
    a = z.reshape(-1, z.shape[-1])                                         # (D*N, C)
    y = np.concatenate([standardise(g[:, None])[:, 0] for g in gains])     # (D*N,)
    return np.linalg.solve(a.T @ a + alpha * len(z) * np.eye(a.shape[1]), a.T @ y)


def fit_listwise(z: np.ndarray, gains: np.ndarray, alpha: float, scale: str = "decision") -> np.ndarray:
    """Weights (C,) maximising mean_d sum_j softmax(z_d w)_j y_dj - alpha |w|^2, z (D, N, C): the
    design columns (design_of), y (D, N): the gains standardised within each decision (``scale``
    "decision": every decision weighs the same) or centred within each and divided by one pooled
    standard deviation ("pooled": the expected gain of the pick itself, up to that constant, so
    decisions with more at stake weigh more). Plain gradient ascent from w = 0 (deterministic)."""
    if scale == "decision":
        y = np.stack([standardise(g[:, None])[:, 0] for g in gains])     # (D, N)
    else:
        y = gains - gains.mean(1, keepdims=True)
        y = y / max(float(y.std()), 1e-12)
    w = np.zeros(z.shape[-1])
    for _ in range(LISTWISE_STEPS):
        s = z @ w
        p = np.exp(s - s.max(1, keepdims=True))
        p /= p.sum(1, keepdims=True)
        expected = (p * y).sum(1, keepdims=True)
        w += LISTWISE_LR * (((p * (y - expected))[..., None] * z).sum(1).mean(0) - 2 * alpha * w)
    return w


def fit_listwise_pooled(z: np.ndarray, gains: np.ndarray, alpha: float) -> np.ndarray:
    """fit_listwise on the pooled scale: every decision's gains centred, all divided by one std."""
    return fit_listwise(z, gains, alpha, scale="pooled")


FITS = {"ridge": fit_ridge, "listwise": fit_listwise, "listwise-pooled": fit_listwise_pooled}


def pick_gains(scores: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """(D,) the IoU gain of each decision's highest-scoring candidate. scores, gains (D, N)."""
    return np.take_along_axis(gains, np.nanargmax(np.where(np.isnan(scores), -np.inf, scores), -1)[:, None], -1)[:, 0]


def scores_of(weights: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(D, N) scores of the design columns z (D, N, C) under weights (C,)."""
    return z @ weights


def object_folds(objects: np.ndarray, folds: int) -> np.ndarray:
    """(D,) fold of each decision: objects dealt round robin over their sorted ids."""
    ids = sorted(set(objects))
    fold_of = {o: i % folds for i, o in enumerate(ids)}
    return np.array([fold_of[o] for o in objects])


def cross_validate(data: dict, z: np.ndarray, folds: int, objective: str, target: str = "iou") -> dict[float, float]:
    """Mean held-out target value (target_of; the IoU gain by default) of the pick per penalty
    strength (object folds); z (D, N, C) the decisions' design columns."""
    fold = object_folds(data["objects"], folds)
    y = target_of(data, target)
    out = {}
    for alpha in ALPHAS[objective]:
        got = np.empty(len(z))
        for f in range(folds):
            w = FITS[objective](z[fold != f], y[fold != f], alpha)
            got[fold == f] = pick_gains(scores_of(w, z[fold == f]), y[fold == f])
        out[alpha] = float(got.mean())
    return out


def fitted_columns(features: list[str], design: Design) -> list[int]:
    """Indices into design.columns that a fit on ``features`` uses: theirs, then every pair column."""
    return [FEATURES.index(n) for n in features] + list(range(len(FEATURES), len(design.columns)))


def fit_at(data: dict, features: list[str], objective: str, design: Design, target: str, alpha: float) -> np.ndarray:
    """Weights over design.columns (0 for FEATURES outside ``features``) fitted to ``target`` on all
    of ``data`` at penalty ``alpha``."""
    columns = fitted_columns(features, design)
    weights = np.zeros(len(design.columns))
    weights[columns] = FITS[objective](design_of(data["x"], design, columns), target_of(data, target), alpha)
    return weights


def fit_cross_validated(data: dict, features: list[str], folds: int, objective: str,
                        design: Design = DEFAULT_DESIGN, target: str = "iou") -> tuple:
    """Weights over design.columns (fit_at) at the penalty with the best cross-validated target
    value of the pick; that penalty and every one's value."""
    z = design_of(data["x"], design, fitted_columns(features, design))
    cv = cross_validate(data, z, folds, objective, target)
    alpha = max(cv, key=cv.get)
    return fit_at(data, features, objective, design, target, alpha), alpha, cv


def per_object_diffs(a: np.ndarray, b: np.ndarray, objects: np.ndarray) -> np.ndarray:
    """(O, max decisions per object) a - b of each object's decisions, nan-padded: the (objects,
    inits) layout common.stats.paired_bootstrap resamples by object. a, b, objects (D,)."""
    ids = sorted(set(objects))
    rows = [(a - b)[objects == o] for o in ids]
    out = np.full((len(ids), max(len(r) for r in rows)), np.nan)
    for i, r in enumerate(rows):
        out[i, :len(r)] = r
    return out


def features_used(weights: np.ndarray, design: Design) -> set[str]:
    """The features that weights over design.columns use, alone or in a pair."""
    return set(LearnedScorer(FEATURES, weights, {}, design).used_features())


def require_features(names, data: dict, where, hint: str = "") -> None:
    """Exit with a one-line error naming ``where`` if one of the features ``names`` was not recorded
    in every decision of ``data`` (decisions of an earlier version)."""
    missing = [n for n in FEATURES if n in names and n not in available(data)]
    if missing:
        fail(f"{where}: the decisions lack features {', '.join(missing)} (recorded before they existed){hint}")


def pick_table(scores: dict[str, np.ndarray], values: np.ndarray, steps: np.ndarray) -> tuple[dict, dict]:
    """Per pick its (D,) values (D, N) and their mean, all steps and per step: the first scored pick
    of ``scores`` ({name: (D, N) scores}), random, the oracle by ``values``, the other scored picks."""
    (first, first_scores), *rest = scores.items()
    picks = {first: pick_gains(first_scores, values), "random": values.mean(-1), "oracle": values.max(-1),
             **{name: pick_gains(sc, values) for name, sc in rest}}
    table = {name: {"gain": float(v.mean()), **{f"step{s}": float(v[steps == s].mean()) for s in sorted(set(steps))}}
             for name, v in picks.items()}
    return picks, table


def learned_minus_tuned(picks: dict, objects: np.ndarray) -> dict:
    """The learned pick's values minus u_tuned's (picks of pick_table): mean and paired bootstrap 95 % interval over objects."""
    diff, lo, hi = paired_bootstrap(per_object_diffs(picks["learned"], picks["u_tuned"], objects))
    return {"mean": diff, "ci_low": lo, "ci_high": hi}


def evaluate(weights: np.ndarray, data: dict, design: Design = DEFAULT_DESIGN) -> dict:
    """The learned pick (weights over design.columns), random, the oracle and every single
    feature's pick (all steps and per step): their IoU gains, and (``psnr``) their PSNR gains where
    the decisions hold them, with the PSNR gain of the best candidate by IoU (``iou_oracle``)."""
    scores = {"learned": scores_of(weights, design_of(data["x"], design)),
              **{name: data["x"][..., FEATURES.index(name)] for name in available(data)}}
    picks, table = pick_table(scores, data["gains"], data["steps"])
    gap = table["oracle"]["gain"] - table["random"]["gain"]
    out = {"decisions": int(len(data["gains"])), "objects": int(len(set(data["objects"]))), "picks": table,
           "learned_minus_tuned": learned_minus_tuned(picks, data["objects"]),
           "gap_closed": {k: (table[k]["gain"] - table["random"]["gain"]) / gap if gap > 0 else float("nan")
                          for k in ("learned", "u_tuned")}}
    if has_psnr(data):
        psnr_picks, psnr_table = pick_table({**scores, "iou_oracle": data["gains"]}, data["psnr_gains"], data["steps"])
        out["psnr"] = {"picks": psnr_table, "learned_minus_tuned": learned_minus_tuned(psnr_picks, data["objects"])}
    return out


def print_evaluation(r: dict, title: str) -> None:
    """The tables of an :func:`evaluate` result: every pick's mean IoU gain (and PSNR gain), all steps and per step."""
    steps = [k for k in r["picks"]["random"] if k.startswith("step")]
    for key, what, fmt, short in (("iou", "IoU gain", "+9.4f", "+.4f"), ("psnr", "PSNR gain (dB)", "+9.3f", "+.3f")):
        part = r if key == "iou" else r.get(key)
        if part is None:
            continue
        print(f"{title}: {r['decisions']} decisions, {r['objects']} objects; mean {what} of the pick")
        print(f"{'pick':>18}{'all':>9}" + "".join(f"{s:>9}" for s in steps))
        for name, row in part["picks"].items():
            print(f"{name:>18}{row['gain']:{fmt}}" + "".join(f"{row[s]:{fmt}}" for s in steps))
        d = part["learned_minus_tuned"]
        print(f"learned - tuned-3d: {d['mean']:{short}} [{d['ci_low']:{short}}, {d['ci_high']:{short}}] "
              f"(95 %, objects resampled)" + (f"; gap closed: learned {r['gap_closed']['learned']:.1%}, "
                                               f"tuned-3d {r['gap_closed']['u_tuned']:.1%}" if key == "iou" else ""))


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m nbv.learn", description=__doc__.splitlines()[0])
    p.add_argument("--train", default=None,
                   help="nbv.tune output folders searched with --features, or --export files (.npz), comma-separated")
    p.add_argument("--test", type=Path, default=None,
                   help="an nbv.tune output (or --export file) on other objects, searched the same way")
    p.add_argument("--evaluate", type=Path, default=None, metavar="SCORER.json",
                   help="fit nothing: score an existing scorer file on --test (e.g. a shipped one on new decisions)")
    p.add_argument("--export", type=Path, default=None, metavar="FILE.npz",
                   help="only write --train's decisions (features, gains) to FILE.npz, a compact copy to refit from")
    p.add_argument("--features", default=None,
                   help="the features the scorer uses, comma-separated (default: every one the training decisions recorded)")
    p.add_argument("--transform", default="standardise", choices=TRANSFORMS,
                   help="the columns: z-scores of each decision's feature values (default) or of their ranks")
    p.add_argument("--interact", default="", metavar="FEATURES",
                   help="comma-separated features whose pairwise products are added as columns")
    p.add_argument("--objective", default="listwise", choices=tuple(FITS),
                   help="listwise: the expected gain of a softmax pick; ridge: least squares on the gains")
    p.add_argument("--target", default="iou", type=target_spec, metavar="iou|psnr|both|both:W",
                   help="what the scorer is fitted to pick: the IoU gain (default), the PSNR gain (2D decisions) "
                        "or both, standardised per decision and summed (both:W: the IoU gain weighted W times)")
    p.add_argument("--folds", type=int, default=5, help="object folds of the cross validation (>= 2)")
    p.add_argument("--out", type=Path, default=None, help="the scorer file (.json) to write")
    args = p.parse_args(argv)
    args.feature_list = None if args.features is None else [s.strip() for s in args.features.split(",") if s.strip()]
    bad = [s for s in args.feature_list or [] if s not in FEATURES]
    if bad or args.feature_list == []:
        p.error(f"--features: unknown {', '.join(bad) or '(empty)'}; choose from {', '.join(FEATURES)}")
    try:
        args.design = Design(args.transform, tuple(s.strip() for s in args.interact.split(",") if s.strip()))
    except ValueError as exc:
        p.error(f"--interact: {exc}")
    if args.folds < 2:
        p.error("--folds: at least 2")
    if args.evaluate is not None:
        if args.test is None or args.train is not None or args.out is not None or args.export is not None:
            p.error("--evaluate takes only --test (the decisions to score the scorer on)")
        return args
    if args.train is None:
        p.error("--train is required (nbv.tune outputs or --export files)")
    if args.export is not None:
        if args.export.suffix != ".npz":
            p.error(f"--export {args.export}: must be a .npz file")
        if args.out is not None or args.test is not None:
            p.error("--export only writes the decisions: no --out or --test with it")
    elif args.out is None:
        p.error("--out is required (the scorer file to write)")
    elif args.out.suffix != ".json":
        p.error(f"--out {args.out}: must be a .json file")
    return args


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    if args.evaluate is not None:
        try:
            scorer = load_scorer(args.evaluate)
        except ScorerError as exc:
            fail(str(exc))
        test = load_decisions([args.test])
        require_features(features_used(scorer.weights, scorer.design), test, args.test)
        print_evaluation(evaluate(scorer.weights, test, scorer.design), f"{args.evaluate} on {args.test}")
        return 0
    train = load_decisions([Path(s) for s in args.train.split(",") if s.strip()])
    if args.export is not None:
        args.export.parent.mkdir(parents=True, exist_ok=True)
        export_decisions(train, args.export)
        print(f"{len(train['x'])} decisions of {len(set(train['objects']))} objects -> {args.export}")
        return 0
    if len(set(train["objects"])) < args.folds:
        fail(f"--train: {len(set(train['objects']))} objects, fewer than --folds {args.folds}")
    design = args.design
    if args.feature_list is None:
        args.feature_list = available(train)
    require_features(args.feature_list + list(design.interacting), train, "--train",
                     "; leave them out of --features and --interact")
    if args.target != "iou" and not has_psnr(train):
        fail(f"--target {args.target}: the --train decisions hold no PSNR gains (those of a 2D checkpoint, searched by "
             "nbv.tune)")
    weights, alpha, cv = fit_cross_validated(train, args.feature_list, args.folds, args.objective, design, args.target)
    info = {"train": args.train, "train_decisions": int(len(train["x"])), "train_objects": int(len(set(train["objects"]))),
            "features_used": args.feature_list, "objective": args.objective, "alpha": alpha,
            "cv_gain": {str(k): v for k, v in cv.items()},
            "train_fit": evaluate(weights, train, design)}
    if args.target != "iou":   # files of the default target stay as before
        info["target"] = args.target
    if args.test is not None:
        info["test_dir"] = str(args.test)
        test = load_decisions([args.test])
        require_features(features_used(weights, design), test, args.test)
        info["test"] = evaluate(weights, test, design)
    scorer = LearnedScorer(FEATURES, weights, info, design)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out, scorer.to_json())
    target = "IoU gain" if args.target == "iou" else f"target ({args.target})"
    print(f"trained on {info['train_decisions']} decisions of {info['train_objects']} objects; {args.objective} alpha {alpha:g} "
          f"(cross-validated {target} of the pick: " + ", ".join(f"{k:g}: {v:+.4f}" for k, v in cv.items()) + ")")
    print(f"weights (columns: {design.transform} of the features, standardised per decision):")
    for n, w in zip(design.columns, weights, strict=False):
        if n in args.feature_list or "*" in n:
            print(f"  {n:>28} {w:+.3f}")
    for key, title in (("train_fit", "training decisions (in sample)"), ("test", f"test decisions ({args.test})")):
        if key in info:
            print_evaluation(info[key], title)
    print(f"scorer: {args.out} (nbv.run --scorer {args.out})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
