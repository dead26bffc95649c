"""Paired statistics over objects: bootstrap intervals, sign tests, wins and falls.

Arrays are (objects, inits) paired differences, or (objects, inits, steps) metrics; objects are
the unit of resampling, since the inits of one object are not independent.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.stats import spearmanr

BOOTSTRAP = 2000


def per_object_means(diff: np.ndarray) -> np.ndarray:
    """(objects, inits) paired differences -> (n,) mean over each object's finished inits, objects
    with none left out."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # an object with no finished init: nan, dropped
        per_object = np.nanmean(diff, axis=1)
    return per_object[np.isfinite(per_object)]


def paired_bootstrap(diff: np.ndarray, seed: int = 0) -> tuple[float, float, float]:
    """Mean and 95% interval of (objects, inits) paired differences, resampling objects."""
    per_object = per_object_means(diff)
    if len(per_object) == 0:
        return float("nan"), float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    boots = rng.choice(per_object, size=(BOOTSTRAP, len(per_object)), replace=True).mean(1)
    return float(per_object.mean()), float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))


def object_interval(objects, values) -> dict:
    """Mean of per-item ``values`` and its 95 % bootstrap interval over ``objects`` (one per item):
    each object's finite values averaged first, as :func:`paired_bootstrap`. Returns mean, lo, hi
    and n (the finite values)."""
    objects, values = list(objects), np.asarray(values, np.float64)
    names = sorted(set(objects))
    per_object = [values[[o == name for o in objects]] for name in names]
    grid = np.full((len(names), max(map(len, per_object), default=0)), np.nan)
    for i, v in enumerate(per_object):
        grid[i, :len(v)] = v
    mean, lo, hi = paired_bootstrap(grid)
    return {"mean": mean, "lo": lo, "hi": hi, "n": int(np.isfinite(values).sum())}


def format_interval(cell: dict, digits: int = 3, signed: bool = True) -> str:
    """``+m [+lo, +hi]`` of an :func:`object_interval` cell to ``digits`` decimals (``signed``: with
    the sign of positive values too)."""
    sign = "+" if signed else ""
    return f"{cell['mean']:{sign}.{digits}f} [{cell['lo']:{sign}.{digits}f}, {cell['hi']:{sign}.{digits}f}]"


def sign_test(wins: int, n: int) -> float:
    """Two-sided exact sign test: the probability of a split at least as uneven as ``wins`` of ``n``
    under a fair coin (objects with a zero difference are left out of ``n`` by the caller)."""
    if n == 0:
        return float("nan")
    k = min(wins, n - wins)
    return min(1.0, 2.0 * sum(math.comb(n, j) for j in range(k + 1)) / 2 ** n)


def per_object_wins(diff: np.ndarray) -> dict:
    """(objects, inits) paired differences -> how many objects the policy wins on average over
    their inits, the median per-object difference and the sign test of wins against losses: whether
    a mean is carried by most objects or by a few large ones."""
    per_object = per_object_means(diff)
    wins, losses = int((per_object > 0).sum()), int((per_object < 0).sum())
    return {"wins": wins, "losses": losses, "objects": int(len(per_object)),
            "median": float(np.median(per_object)) if len(per_object) else float("nan"),
            "sign_p": sign_test(wins, wins + losses)}


def share_fell(a: np.ndarray) -> list[float]:
    """(objects, inits, steps) metric -> per step 2..steps the share of episodes whose metric is lower
    than at the step before (an acquired view that made the reconstruction worse)."""
    d = a[:, :, 1:] - a[:, :, :-1]
    ok = np.isfinite(d)
    return [float((d[:, :, s][ok[:, :, s]] < 0).mean()) if ok[:, :, s].any() else float("nan")
            for s in range(d.shape[2])]


TOO_FEW_DECISIONS = 20
"""Below this many decisions a mean over per-decision rank correlations means little: per-decision
Spearman values spread with a standard deviation of about 0.4, so the mean of n < 20 has a standard
error above 0.09, the size of the effects being measured."""


def too_few_note(n: int, what: str = "decisions") -> str:
    """'' when ``n`` is enough, else a short warning to print next to a number resting on ``n``."""
    return "" if n >= TOO_FEW_DECISIONS else f"only {n} {what}: too few to mean anything (need {TOO_FEW_DECISIONS}+)"


def spearman(a, b) -> float:
    """Spearman rank correlation; nan when either side is constant or has fewer than 3 values."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    if len(a) < 3 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(spearmanr(a, b).statistic)


def finite_mean(values, axis: int | None = None):
    """Mean over ``axis`` of the finite entries; nan (without numpy's warning) where there are none,
    e.g. the Spearman correlations of decisions whose candidates all scored the same."""
    a = np.asarray(values, np.float64)
    ok = np.isfinite(a)
    total, count = np.where(ok, a, 0.0).sum(axis), ok.sum(axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return total / count
