"""Calibration of predicted occupancy and the paper's exponent re-calibration.

The paper's appendix re-calibrates probabilities with the exponent beta of u(o) = 1 - (2|o - 0.5|)^beta:
the confidence 2|o - 0.5| becomes (2|o - 0.5|)^beta on the same side of 0.5, i.e.

    o_beta = 0.5 + sign(o - 0.5) (2|o - 0.5|)^beta / 2

(the appendix's printed cases are swapped; this is the form that keeps the decision at 0.5).
Average calibration error (ACE) = mean over non-empty bins of |accuracy - confidence|, with 20
equal-width bins of o_beta, accuracy = share of occupied points in the bin and confidence = mean
o_beta in the bin (the paper's choice over ECE because bins are very unevenly filled).

Beside the paper's exponent, :func:`fit_calibration` fits temperature scaling (logit / T, T by the
likelihood), beta calibration (Kull, Silva Filho and Flach 2017: sigmoid(a ln o - b ln(1 - o) + c),
by the likelihood: a smooth map that may bend each side of 0.5 differently) and isotonic regression
(the monotone map of least squared error, scipy), each on validation only, per number of input
views K or pooled, and :func:`calibration_study` reports every method's test ACE per K.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import isotonic_regression, minimize, minimize_scalar
from tqdm import tqdm

from eval.views import view_order
from model.inference import predict_occupancy
from render.capture import Capturer
from render.dataset import load_views, object_dir
from render.occupancy import points_inside, uniform_points

BETAS = tuple(round(0.5 + 0.1 * i, 1) for i in range(10))   # 0.5 .. 1.4, the paper's table


def recalibrate(prob: np.ndarray, beta: float) -> np.ndarray:
    """o_beta = 0.5 + sign(o - 0.5) (2|o - 0.5|)^beta / 2, elementwise."""
    prob = np.asarray(prob, np.float64)
    return 0.5 + np.sign(prob - 0.5) * np.abs(2 * prob - 1) ** beta / 2


def _bin_index(prob: np.ndarray, bins: int) -> np.ndarray:
    """The equal-width bin of each probability in [0, 1] (1 falls in the last bin)."""
    return np.clip((prob * bins).astype(int), 0, bins - 1)


def reliability(prob: np.ndarray, label: np.ndarray, bins: int = 20) -> dict[str, np.ndarray]:
    """Per-bin ``count``, ``confidence`` (mean prob) and ``accuracy`` (mean label); nan in empty bins."""
    prob, label = np.asarray(prob, np.float64).ravel(), np.asarray(label, np.float64).ravel()
    idx = _bin_index(prob, bins)
    count = np.bincount(idx, minlength=bins).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        conf = np.bincount(idx, prob, bins) / count
        acc = np.bincount(idx, label, bins) / count
    return {"count": count, "confidence": conf, "accuracy": acc, "edges": np.linspace(0, 1, bins + 1)}


def average_calibration_error(prob: np.ndarray, label: np.ndarray, bins: int = 20) -> float:
    r = reliability(prob, label, bins)
    full = r["count"] > 0
    return float(np.abs(r["accuracy"][full] - r["confidence"][full]).mean())


def ace_of_draws(prob: np.ndarray, label: np.ndarray, objects: np.ndarray, weights: np.ndarray,
                 bins: int = 20) -> np.ndarray:
    """(D,) :func:`average_calibration_error` of D draws of whole objects: ``weights`` (D, O) says how
    often each of the O objects (``objects`` (M,): an index in 0..O-1 per point) is in a draw; each
    draw's ACE comes from its bins' totals, without copying points."""
    prob, label = np.asarray(prob, np.float64).ravel(), np.asarray(label, np.float64).ravel()
    idx = _bin_index(prob, bins)
    count, conf, acc = (np.zeros((weights.shape[1], bins)) for _ in range(3))
    for total, value in ((count, 1.0), (conf, prob), (acc, label)):
        np.add.at(total, (objects, idx), value)
    c = weights @ count                                                   # (D, bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        gap = np.where(c > 0, np.abs(weights @ acc - weights @ conf) / c, np.nan)
    return np.nanmean(gap, axis=1)


def ace_interval(prob: np.ndarray, label: np.ndarray, objects: np.ndarray, resamples: int = 2000,
                 seed: int = 0) -> list[float]:
    """[lo, hi]: the 95 % bootstrap interval of the ACE over objects (``objects`` (M,), an id per
    point; whole objects drawn with replacement, :func:`ace_of_draws`)."""
    _, index = np.unique(objects, return_inverse=True)
    n = int(index.max()) + 1
    weights = np.random.default_rng(seed).multinomial(n, np.full(n, 1.0 / n), size=resamples).astype(np.float64)
    ace = ace_of_draws(prob, label, index, weights)
    return [float(np.percentile(ace, 2.5)), float(np.percentile(ace, 97.5))]


def beta_table(prob: np.ndarray, label: np.ndarray, betas=BETAS, bins: int = 20) -> dict[float, float]:
    """ACE after re-calibration with each beta."""
    return {float(b): average_calibration_error(recalibrate(prob, b), label, bins) for b in betas}


CALIBRATIONS = ("raw", "beta", "temperature", "beta-calibration", "isotonic")
"""The probability maps :func:`fit_calibration` fits: none, the paper's exponent, temperature scaling,
beta calibration and isotonic regression."""
_CLIP = 1e-6


def _logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(np.asarray(p, np.float64), _CLIP, 1 - _CLIP)
    return np.log(p) - np.log1p(-p)


def fit_temperature(prob: np.ndarray, label: np.ndarray) -> float:
    """The temperature T > 0 minimising the negative log-likelihood of sigmoid(logit(prob) / T)."""
    z, y = _logit(prob), np.asarray(label, np.float64)

    def nll(log_t: float) -> float:
        q = 1 / (1 + np.exp(-z / np.exp(log_t)))
        q = np.clip(q, _CLIP, 1 - _CLIP)
        return float(-(y * np.log(q) + (1 - y) * np.log1p(-q)).mean())
    return float(np.exp(minimize_scalar(nll, bounds=(-4, 4), method="bounded").x))


def _beta_features(prob: np.ndarray) -> np.ndarray:
    """(M, 3) the inputs of beta calibration: ln o, -ln(1 - o), 1."""
    p = np.clip(np.asarray(prob, np.float64), _CLIP, 1 - _CLIP)
    return np.stack([np.log(p), -np.log1p(-p), np.ones_like(p)], 1)


def fit_beta_calibration(prob: np.ndarray, label: np.ndarray) -> np.ndarray:
    """(a, b, c) minimising the negative log-likelihood of sigmoid(a ln o - b ln(1 - o) + c); (1, 1, 0)
    is the identity."""
    x, y = _beta_features(prob), np.asarray(label, np.float64)

    def nll_and_gradient(w: np.ndarray) -> tuple[float, np.ndarray]:
        z = x @ w
        return float(np.mean(np.logaddexp(0, z) - y * z)), x.T @ (1 / (1 + np.exp(-z)) - y) / len(y)
    return minimize(nll_and_gradient, np.array([1.0, 1.0, 0.0]), jac=True, method="L-BFGS-B").x


def fit_isotonic(prob: np.ndarray, label: np.ndarray):
    """(knots, values): the non-decreasing map of least squared error from prob to label, evaluated
    between knots by linear interpolation (apply with ``np.interp(p, knots, values)``)."""
    prob, label = np.asarray(prob, np.float64), np.asarray(label, np.float64)
    knots, inverse = np.unique(prob, return_inverse=True)
    weights = np.bincount(inverse).astype(np.float64)
    means = np.bincount(inverse, label) / weights
    return knots, isotonic_regression(means, weights=weights).x


def fit_calibration(method: str, prob: np.ndarray, label: np.ndarray):
    """``(map, parameter)``: ``map(prob) -> calibrated prob`` fitted on (prob, label) by ``method``
    (one of :data:`CALIBRATIONS`) and its parameter (beta, T, (a, b, c); None otherwise)."""
    if method == "raw":
        return (lambda p: np.asarray(p, np.float64)), None
    if method == "beta":
        table = beta_table(prob, label)
        beta = min(table, key=table.get)
        return (lambda p: recalibrate(p, beta)), beta
    if method == "temperature":
        t = fit_temperature(prob, label)
        return (lambda p: 1 / (1 + np.exp(-_logit(p) / t))), t
    if method == "beta-calibration":
        w = fit_beta_calibration(prob, label)
        return (lambda p: 1 / (1 + np.exp(-_beta_features(p) @ w))), w.tolist()
    if method == "isotonic":
        knots, values = fit_isotonic(prob, label)
        return (lambda p: np.interp(p, knots, values)), None
    raise ValueError(f"calibration {method!r}: choose from {', '.join(CALIBRATIONS)}")


def methods_study(val: tuple, test: tuple) -> dict:
    """Every :data:`CALIBRATIONS` fitted on validation for each K alone (``per_k``: its test ACE at
    that K and its parameter) and on all K pooled (``pooled``: its test ACE at each K), from (prob,
    label, k) triples, the test one with the points' object ids fourth (``per_k_interval`` and
    ``pooled_interval``: the 95 % interval of each test ACE over test objects, :func:`ace_interval`);
    with the test reliability diagram of each per-K fit."""
    (pv, lv, kv), (pt, lt, kt, ot) = val, test
    out = {m: {"per_k": {}, "pooled": {}, "parameter": {}, "per_k_interval": {}, "pooled_interval": {}}
           for m in CALIBRATIONS}
    for m in CALIBRATIONS:
        pooled, _ = fit_calibration(m, pv, lv)
        calibrated = np.empty_like(pt, dtype=np.float64)
        for k in sorted(set(kt.tolist())):
            fit, parameter = fit_calibration(m, pv[kv == k], lv[kv == k])
            here = kt == k
            calibrated[here] = fit(pt[here])
            out[m]["per_k"][str(k)] = average_calibration_error(calibrated[here], lt[here])
            out[m]["per_k_interval"][str(k)] = ace_interval(calibrated[here], lt[here], ot[here])
            pooled_here = pooled(pt[here])
            out[m]["pooled"][str(k)] = average_calibration_error(pooled_here, lt[here])
            out[m]["pooled_interval"][str(k)] = ace_interval(pooled_here, lt[here], ot[here])
            out[m]["parameter"][str(k)] = parameter
        out[m]["reliability"] = {key: v.tolist() for key, v in reliability(calibrated, lt).items()}
    return out


def collect(model, data_root, object_ids: list[str], points: int, max_views: int = 5, progress: bool = True
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Predicted occupancy and exact labels pooled over objects and K = 1..max_views.

    Per object: ``points`` uniform points (seeded by id) labelled by the exact inside test of the
    watertight mesh; the input views are eval.recon's seeded view order (K views = the first K).
    Returns (prob (M,), label (M,) bool, K (M,) int, object index (M,) int: into ``object_ids``).
    """
    probs, labels, ks, objects = [], [], [], []
    for index, oid in enumerate(tqdm(object_ids, desc="calibration", unit="obj", disable=not progress, leave=False)):
        d = object_dir(data_root, oid)
        views = load_views(d)
        pts = uniform_points(oid, points)
        lab = points_inside(Capturer(str(d / "mesh.ply")).scene, pts)
        order = view_order(oid, len(views["c2w"]))
        for k in range(1, max_views + 1):
            v = order[:k]
            probs.append(predict_occupancy(model, views["rgb"][v], views["c2w"][v], pts, masks=views["mask"][v]))
            labels.append(lab)
            ks.append(np.full(len(lab), k))
            objects.append(np.full(len(lab), index))
    return np.concatenate(probs), np.concatenate(labels), np.concatenate(ks), np.concatenate(objects)


def calibration_study(model, data_root, val_ids: list[str], test_ids: list[str], points: int,
                      progress: bool = True) -> dict:
    """The paper's appendix study: ACE per beta on validation, the chosen beta, test before/after,
    with the reliability diagrams (bins) of validation and of test before and after."""
    pv, lv, kv, _ = collect(model, data_root, val_ids, points, progress=progress)
    table = beta_table(pv, lv)
    beta = min(table, key=table.get)
    pt, lt, kt, ot = collect(model, data_root, test_ids, points, progress=progress)

    def bins(p, lab):
        return {k: v.tolist() for k, v in reliability(p, lab).items()}
    return {"beta_table": table, "beta": beta, "val_ace_beta1": table[1.0], "val_ace_best": table[beta],
            "test_ace_before": average_calibration_error(pt, lt),
            "test_ace_after": average_calibration_error(recalibrate(pt, beta), lt),
            "reliability": {"val": bins(pv, lv), "test_before": bins(pt, lt),
                            "test_after": bins(recalibrate(pt, beta), lt)},
            "methods": methods_study((pv, lv, kv), (pt, lt, kt, ot)),
            "points_per_object": points, "val_objects": len(val_ids), "test_objects": len(test_ids)}
