"""Exploration: does a small non-linear scorer pick better than the linear one, held out?

    python scripts/explore_mlp_scorer.py SET_A.npz[,...] SET_B.npz[,...] ... [--features NAMES] [--target iou|both:2]
                                         [--absolute] [--hidden H]

Each set (comma-joined files count as one) held out in turn, both scorers fitted on the others with the same listwise objective
(softmax expected per-decision standardised gain, nbv.learn): the shipped linear design
(nbv.learn.fit_cross_validated, penalty cross-validated) and a one-hidden-layer MLP on the same
standardised columns (score = linear + MLP(16 tanh units); weight decay chosen by the same kind of
object-fold cross validation inside the training sets; Adam, 400 full-batch steps, mean of 3 seeds).
Prints the held-out mean IoU gain of each pick, random's and the oracle's, and MLP minus linear with a
paired bootstrap 95 % interval over objects; for 2D decisions the same for the PSNR gain. An
exploration (no scorer file is written).

``--absolute`` (session 35) gives the MLP, besides the per-decision z-scores, each feature's raw value
standardised over all the training candidates (mean and std of the training sets, applied unchanged to
the held-out set): the per-decision columns hide how uncertain the reconstruction is as a whole, which
a non-linear score can use to weigh the features differently from decision to decision.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nbv.learn import (available, design_of, fit_cross_validated, load_decisions, object_folds,  # noqa: E402
                       per_object_diffs, pick_gains, scores_of, target_of)
from nbv.report import paired_bootstrap  # noqa: E402
from nbv.scorer import FEATURES, Design, standardise  # noqa: E402

DECAYS, STEPS, SEEDS, INNER_FOLDS = (1e-3, 1e-2, 1e-1), 400, 3, 3
HIDDEN = 16


def fit_mlp(z: np.ndarray, gains: np.ndarray, decay: float, seed: int) -> torch.nn.Module:
    """Listwise fit of score(z) = w.z + MLP(z), z (D, N, C), gains (D, N)."""
    torch.manual_seed(seed)
    C = z.shape[-1]
    linear = torch.nn.Linear(C, 1, bias=False)
    torch.nn.init.zeros_(linear.weight)
    mlp = torch.nn.Sequential(torch.nn.Linear(C, HIDDEN), torch.nn.Tanh(), torch.nn.Linear(HIDDEN, 1))
    model = torch.nn.ModuleDict({"linear": linear, "mlp": mlp})
    x = torch.as_tensor(z, dtype=torch.float32)
    y = torch.as_tensor(np.stack([standardise(g[:, None])[:, 0] for g in gains]), dtype=torch.float32)
    opt = torch.optim.Adam(model.parameters(), lr=0.01, weight_decay=decay)
    for _ in range(STEPS):
        s = (model["linear"](x) + model["mlp"](x))[..., 0]
        loss = -(torch.softmax(s, 1) * y).sum(1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return model


def mlp_scores(models, z: np.ndarray) -> np.ndarray:
    x = torch.as_tensor(z, dtype=torch.float32)
    with torch.no_grad():
        return np.mean([(m["linear"](x) + m["mlp"](x))[..., 0].numpy() for m in models], 0)


def fit_mlp_cross_validated(data: dict, z: np.ndarray, y: np.ndarray) -> tuple[list, float]:
    fold = object_folds(data["objects"], INNER_FOLDS)
    cv = {}
    for decay in DECAYS:
        got = np.empty(len(z))
        for f in range(INNER_FOLDS):
            m = fit_mlp(z[fold != f], y[fold != f], decay, 0)
            got[fold == f] = pick_gains(mlp_scores([m], z[fold == f]), y[fold == f])
        cv[decay] = got.mean()
    decay = max(cv, key=cv.get)
    return [fit_mlp(z, y, decay, s) for s in range(SEEDS)], decay


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("sets", nargs="+", help="two or more sets of decisions (.npz, comma-joined files: one set)")
    p.add_argument("--features", default=None, help="comma-separated (default: all the sets recorded)")
    p.add_argument("--target", default="iou")
    p.add_argument("--absolute", action="store_true",
                   help="also give the MLP the raw features standardised over the training candidates")
    p.add_argument("--hidden", type=int, default=16, help="the MLP's hidden units")
    args = p.parse_args(argv)
    if len(args.sets) < 2:
        p.error("at least two sets (each held out in turn)")
    files = [[Path(f) for f in s.split(",") if f] for s in args.sets]
    sets = [load_decisions(f) for f in files]
    features = args.features.split(",") if args.features else sorted(set.intersection(*(set(available(d)) for d in sets)),
                                                                      key=FEATURES.index)
    columns = [FEATURES.index(n) for n in features]
    global HIDDEN
    HIDDEN = args.hidden
    torch.set_num_threads(2)
    print(f"{len(features)} features; target {args.target}; MLP of {HIDDEN} units; its columns: z-scores per decision"
          + (" and z-scores over the training candidates" if args.absolute else ""))
    print(f"{'held out':>28}{'gain':>6}{'random':>9}{'linear':>9}{'MLP':>9}{'oracle':>9}  MLP - linear, 95 % (objects)  decay")
    for i, held in enumerate(files):
        train = load_decisions([f for j, s in enumerate(files) if j != i for f in s])
        test = sets[i]
        w, _, _ = fit_cross_validated(train, features, 5, "listwise", Design(), args.target)
        z_train, z_test = (design_of(d["x"], Design(), columns) for d in (train, test))
        if args.absolute:
            raw = train["x"][..., columns].reshape(-1, len(columns))
            mean, sd = raw.mean(0), np.where(raw.std(0) > 1e-12, raw.std(0), 1.0)
            z_train, z_test = (np.concatenate([z, (d["x"][..., columns] - mean) / sd], -1)
                               for z, d in ((z_train, train), (z_test, test)))
        models, decay = fit_mlp_cross_validated(train, z_train, target_of(train, args.target))
        lin_scores, mlp_scores_ = scores_of(w, design_of(test["x"], Design())), mlp_scores(models, z_test)
        for gain, fmt in (("gains", "+9.4f"), ("psnr_gains", "+9.3f")):
            if np.isnan(test[gain]).all():       # 3D decisions: no PSNR gains
                continue
            g = test[gain]
            lin, mlp = pick_gains(lin_scores, g), pick_gains(mlp_scores_, g)
            d, lo, hi = paired_bootstrap(per_object_diffs(mlp, lin, test["objects"]))
            name = ",".join(f.name for f in held)[-28:]
            print(f"{name:>28}{'IoU' if gain == 'gains' else 'PSNR':>6}{format(g.mean(), fmt)}{format(lin.mean(), fmt)}"
                  f"{format(mlp.mean(), fmt)}{format(g.max(-1).mean(), fmt)}  {d:+.4f} [{lo:+.4f}, {hi:+.4f}]  {decay:g}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
