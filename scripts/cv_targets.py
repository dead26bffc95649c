"""What a scorer fitted to each target (nbv.learn --target) picks, held out: object-fold cross
validation on 2D decisions, with the penalty chosen inside each training fold (nested, as
nbv.learn chooses it), scored by both the IoU and the PSNR gain of the pick.

    python scripts/cv_targets.py DECISIONS[,DECISIONS...] [--targets iou,psnr,both,both:2] [--folds 5] [--test DECISIONS]
                                 [--features NAMES]

DECISIONS: .npz files of nbv.learn --export or nbv.tune folders, comma-separated (pooled).
Prints, per pick (random, the oracles by IoU and by PSNR, tuned-3d's uncertainty, the scorer of
each target), the mean IoU and PSNR gain over all decisions and per step, and each target's
scorer minus the IoU one (paired bootstrap over objects). With ``--test``, the same tables for
scorers fitted on all of DECISIONS (penalty cross-validated there, as nbv.learn does) and scored
on the --test decisions (other objects). ``--features`` fits on those features only (default: all
that every decision recorded), e.g. the 19 of before session 21 against all 22 on the same decisions.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nbv.learn import (TARGETS, available, design_of, fit_cross_validated, has_psnr, load_decisions,  # noqa: E402
                       object_folds, parse_target, per_object_diffs, pick_table, scores_of)
from nbv.report import paired_bootstrap  # noqa: E402
from nbv.scorer import FEATURES, Design  # noqa: E402
from render.cli import fail  # noqa: E402


def subset(data: dict, keep: np.ndarray) -> dict:
    return {k: v[keep] for k, v in data.items()}


def held_out_scores(data: dict, folds: int, target: str, features: list[str]) -> np.ndarray:
    """(D, N) scores of each decision's candidates by a scorer of ``features`` fitted to ``target``
    on the other folds."""
    fold = object_folds(data["objects"], folds)
    out = np.empty(data["gains"].shape)
    design = Design()
    for f in range(folds):
        w, _, _ = fit_cross_validated(subset(data, fold != f), features, folds - 1, "listwise", design, target)
        out[fold == f] = scores_of(w, design_of(data["x"][fold == f], design))
    return out


def print_tables(data: dict, scores: dict, targets: list[str]) -> None:
    """The IoU and PSNR gain of each pick (scores: name -> (D, N)) over all decisions and per step,
    then each target's scorer minus the IoU one."""
    scores = {"oracle IoU": data["gains"], "oracle PSNR": data["psnr_gains"],
              "u_tuned": data["x"][..., FEATURES.index("u_tuned")], **scores}
    steps = sorted(set(data["steps"]))
    tables = {m: pick_table(scores, v, data["steps"]) for m, v in (("IoU", data["gains"]), ("PSNR", data["psnr_gains"]))}
    print(f"{'pick':>14}" + "".join(f"{m + ' ' + s:>12}" for m in ("IoU", "PSNR") for s in ["all", *map(str, steps)]))
    for name in ["random", *scores]:
        row = []
        for m, fmt in (("IoU", "+12.4f"), ("PSNR", "+12.3f")):
            means = tables[m][1][name]
            row += [format(means["gain"], fmt)] + [format(means[f"step{s}"], fmt) for s in steps]
        print(f"{name:>14}" + "".join(row))
    print("gap shares, (pick - random) / (oracle - random), of IoU (oracle by IoU) and PSNR (oracle by PSNR):")
    for name in scores:
        if not name.startswith("oracle"):
            print(f"{name:>14}: " + gap_shares(tables["IoU"][1], tables["PSNR"][1], name))
    for t in targets:
        if t == "iou" or "target iou" not in scores:
            continue
        parts = []
        for m in ("IoU", "PSNR"):
            picks = tables[m][0]
            d, lo, hi = paired_bootstrap(per_object_diffs(picks[f"target {t}"], picks["target iou"], data["objects"]))
            parts.append(f"{m} {d:+.4f} [{lo:+.4f}, {hi:+.4f}]")
        print(f"target {t} minus target iou: " + "; ".join(parts))


def gap_shares(iou_means: dict, psnr_means: dict, name: str) -> str:
    """"IoU share a + PSNR share b = sum" of a pick over all decisions (means: pick -> {"gain": ...})."""
    a, b = ((m[name]["gain"] - m["random"]["gain"]) / (m[oracle]["gain"] - m["random"]["gain"])
            for m, oracle in ((iou_means, "oracle IoU"), (psnr_means, "oracle PSNR")))
    return f"IoU share {a:+.4f} + PSNR share {b:+.4f} = {a + b:+.4f}"


def decisions_with_psnr(spec: str, where: str) -> dict:
    data = load_decisions([Path(s) for s in spec.split(",") if s.strip()])
    if not has_psnr(data):
        fail(f"{where} {spec}: no PSNR gains (decisions of a 2D checkpoint searched since session 19)")
    return data


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("decisions", help="comma-separated .npz files (nbv.learn --export) or nbv.tune folders")
    p.add_argument("--targets", default=",".join(TARGETS), help="comma-separated targets (nbv.learn --target)")
    p.add_argument("--folds", type=int, default=5)
    p.add_argument("--test", default=None, help="decisions on other objects to score scorers fitted on all of DECISIONS")
    p.add_argument("--features", default=None, help="comma-separated features to fit on (default: all the decisions recorded)")
    args = p.parse_args(argv)
    targets = [t.strip() for t in args.targets.split(",") if t.strip()]
    for t in targets:
        try:
            parse_target(t)
        except ValueError as exc:
            p.error(f"--targets: {exc}")
    data = decisions_with_psnr(args.decisions, "decisions")
    features = available(data)
    if args.features is not None:
        asked = [n.strip() for n in args.features.split(",") if n.strip()]
        missing = [n for n in asked if n not in features]
        if missing or not asked:
            p.error(f"--features: {', '.join(missing) or 'none named'} not among the decisions' features ({', '.join(features)})")
        features = asked
    print(f"{args.decisions}: {len(data['gains'])} decisions, {len(set(data['objects']))} objects, "
          f"{args.folds} object folds (nested penalty), {len(features)} features")
    print_tables(data, {f"target {t}": held_out_scores(data, args.folds, t, features) for t in targets}, targets)
    if args.test is not None:
        test = decisions_with_psnr(args.test, "--test")
        design = Design()
        scores = {}
        for t in targets:
            w, alpha, _ = fit_cross_validated(data, features, args.folds, "listwise", design, t)
            scores[f"target {t}"] = scores_of(w, design_of(test["x"], design))
            print(f"target {t}: alpha {alpha:g} (cross-validated on the {len(data['gains'])} fitting decisions)")
        print(f"fitted on {args.decisions}, scored on {args.test}: {len(test['gains'])} decisions, "
              f"{len(set(test['objects']))} objects")
        print_tables(test, scores, targets)
    return 0


if __name__ == "__main__":
    sys.exit(main())
