"""The grid search over the view uncertainty's weights (``python -m nbv.tune``): the grid, the
uncertainties of every setting for the same candidates, and what each setting's picks gain, in
total, per step, held out over object folds and against the true view error.

A decision is a dict of one candidate pool: ``gains`` (20,) the IoU gain of acquiring each
candidate, ``uncertainty`` (G, 20) each grid setting's view uncertainty of each, and optionally
``psnr_gains``, ``true_error``, ``ablation`` or ``epistemic`` scores (nbv.tune records them).
"""
from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import torch

from common.formats import FileFormat
from common.stats import finite_mean, spearman
from nbv.scoring.uncertainty import PRESETS, TermCache, view_uncertainty

GRID = {"lambda_s": (0.5, 1.0, 2.0, 4.0), "lambda_u": (1.0, 2.0, 4.0, 6.0), "lambda_t": (2.0, 4.0, 8.0),
        "lambda_d": (0.2, 0.5, 2.0, 10.0), "lam": (0.0, 1.0)}


def parse_search(spec: str | None) -> dict:
    """The grid: GRID with the keys ``spec`` names replaced, e.g. ``"lambda_s=4,8,16;lambda_u=0.5,1"``.
    Raises ValueError with a one-line reason."""
    grid = {k: tuple(v) for k, v in GRID.items()}
    for part in filter(None, (x.strip() for x in (spec or "").split(";"))):
        key, _, values = part.partition("=")
        key = key.strip()
        if key not in GRID:
            raise ValueError(f"--search: unknown key {key!r}; choose from {', '.join(GRID)}")
        try:
            grid[key] = tuple(float(v) for v in values.split(","))
        except ValueError:
            raise ValueError(f"--search {part!r}: values must be comma-separated numbers") from None
        if any(v < 0 or v != v for v in grid[key]) or len(set(grid[key])) != len(grid[key]):
            raise ValueError(f"--search {part!r}: values must be distinct and >= 0")
    return grid


def settings(grid: dict | None = None) -> list[dict]:
    grid = GRID if grid is None else grid
    keys = list(grid)
    return [dict(zip(keys, values, strict=False)) for values in itertools.product(*(grid[k] for k in keys))]


def grid_index(grid: list[dict], cfg) -> int | None:
    """Index of the grid setting whose values ``cfg`` holds, None when it lies off the grid."""
    return next((i for i, g in enumerate(grid) if all(getattr(cfg, k) == v for k, v in g.items())), None)


class ReplayError(ValueError):
    """A saved decision that the replay of its trajectory does not reproduce."""


REPLAY_RTOL = 1e-4
"""How far a replayed decision's uncertainties may lie from the saved ones, relative. A replay repeats
the same float32 computation, but not always bit for bit (one CI run under CPU contention failed an
exact-to-1e-6 check); another trajectory, checkpoint or base differs by orders of magnitude more."""


def grid_uncertainties(occ: list[torch.Tensor], t: torch.Tensor, cfgs: list) -> list[list[float]]:
    """(G, N) view uncertainties of N candidates (occupancy (M, S) each along their rays, t (S,)) under
    G settings: each candidate's terms are computed once per distinct exponent (nbv.scoring.uncertainty.TermCache),
    the same numbers as one view_uncertainty per setting and candidate."""
    per_candidate = []
    for o in occ:
        cache = TermCache()
        per_candidate.append([float(view_uncertainty(o, t, cfg, cache)) for cfg in cfgs])
    return [list(row) for row in zip(*per_candidate, strict=False)]


def replay_difference(now: list[list[float]], saved: list[list[float]]) -> float:
    """Largest relative difference |now - saved| / |saved| over the settings both grids hold (0 if none)."""
    if not now:
        return 0.0
    a, b = np.asarray(now, np.float64), np.asarray(saved, np.float64)
    return float((np.abs(a - b) / np.maximum(np.abs(b), 1e-30)).max())


def score(decisions: list[dict], n_settings: int) -> dict:
    gains = np.array([d["gains"] for d in decisions])                  # (D, 20)
    u = np.array([d["uncertainty"] for d in decisions])                # (D, G, 20)
    picks = np.where(np.isnan(u), -np.inf, u).argmax(-1)               # (D, G); NaN (no score) never picked
    chosen = np.take_along_axis(gains[:, None, :].repeat(n_settings, 1), picks[..., None], -1)[..., 0]
    return {"setting_gain": chosen.mean(0).tolist(), "random_gain": float(gains.mean()),
            "oracle_gain": float(gains.max(-1).mean()), "decisions": int(len(decisions))}


def psnr_bounds(decisions: list[dict]) -> dict | None:
    """Mean PSNR gain (dB) of the random pick, of the best candidate by PSNR and of the best by IoU
    (decisions of a 2D model); None when a decision lacks PSNR gains."""
    if not decisions or any("psnr_gains" not in d for d in decisions):
        return None
    psnr = np.array([d["psnr_gains"] for d in decisions])                # (D, 20)
    by_iou = np.argmax(np.array([d["gains"] for d in decisions]), -1)
    return {"random_gain": float(psnr.mean()), "oracle_gain": float(psnr.max(-1).mean()),
            "iou_oracle_gain": float(np.take_along_axis(psnr, by_iou[:, None], -1).mean())}


def held_out(decisions: list[dict], n_settings: int, folds: int) -> dict:
    """How much of the tuned gain carries over to objects the search did not see: the objects are
    dealt into ``folds`` groups (sorted ids, round robin); for each group the best setting on the
    other groups picks that group's views. Returns the held-out mean gain of those picks over all
    decisions, random's and the oracle's on the same decisions, and the setting chosen per fold.
    With fewer than 2 objects there is nothing to hold out: None."""
    objects = sorted({d["object"] for d in decisions})
    folds = min(folds, len(objects))
    if folds < 2:
        return None
    fold_of = {o: i % folds for i, o in enumerate(objects)}
    chosen_gains, chosen = [], []
    for f in range(folds):
        inside = [d for d in decisions if fold_of[d["object"]] != f]
        outside = [d for d in decisions if fold_of[d["object"]] == f]
        pick = int(np.argmax(score(inside, n_settings)["setting_gain"]))
        chosen.append(pick)
        chosen_gains += [score(outside, n_settings)["setting_gain"][pick]] * len(outside)
    s = score(decisions, n_settings)
    return {"folds": folds, "held_out_gain": float(np.mean(chosen_gains)), "random_gain": s["random_gain"],
            "oracle_gain": s["oracle_gain"], "chosen_per_fold": chosen}


def named_presets(grid: list[dict], base_cfg, setting_gain: list[float]) -> dict:
    """The gain of every named preset that lies on the grid (one lambda_d for all selections, the
    other fields equal to the base's)."""
    out = {}
    for name, cfg in PRESETS.items():
        if isinstance(cfg.lambda_d, (tuple, list)):
            continue
        if replace(cfg, **{k: getattr(base_cfg, k) for k in GRID}) != base_cfg:
            continue
        index = grid_index(grid, cfg)
        if index is not None:
            out[name] = setting_gain[index]
    return out


def per_selection(decisions: list[dict], grid: list[dict], chosen: int) -> list[dict]:
    """Per step: the bounds, the chosen setting's gain and the best setting's at that step alone, and
    how well view uncertainty ranks the candidates by IoU gain (Spearman per decision, averaged):
    the chosen setting's and the best any setting reaches at that step."""
    rows = []
    for step in sorted({d["step"] for d in decisions}):
        ds = [d for d in decisions if d["step"] == step]
        s = score(ds, len(grid))
        rho = finite_mean([[spearman(d["uncertainty"][g], d["gains"]) for d in ds] for g in range(len(grid))], 1)
        rows.append({"step": step, "decisions": len(ds), "random_gain": s["random_gain"], "oracle_gain": s["oracle_gain"],
                     "chosen_gain": s["setting_gain"][chosen], "best_gain_here": max(s["setting_gain"]),
                     "chosen_spearman": float(rho[chosen]),
                     "best_spearman_here": float(np.nanmax(rho)) if np.isfinite(rho).any() else float("nan")})
    return rows


def variant_table(decisions: list[dict], key: str) -> dict | None:
    """Per variant of the decisions' ``key`` scores ("epistemic" with --ensemble, "ablation" with
    --ablations): the mean IoU gain of its pick and, per step, that gain and its Spearman with the
    gains (as :func:`per_selection`). None when a decision lacks them."""
    if not decisions or any(key not in d for d in decisions):
        return None
    out = {}
    for variant in decisions[0][key]:
        as_setting = [{**d, "uncertainty": [d[key][variant]]} for d in decisions]
        out[variant] = {"gain": score(as_setting, 1)["setting_gain"][0],
                        "per_selection": [{"step": r["step"], "gain": r["chosen_gain"], "spearman": r["chosen_spearman"]}
                                          for r in per_selection(as_setting, [{}], 0)]}
    return out


def error_chain(decisions: list[dict], grid: list[dict], settings_: dict[str, int]) -> list[dict] | None:
    """Why a ranking by uncertainty gains what it gains (decisions searched with --true-error): per
    step, the mean Spearman per decision of each named setting's uncertainty (``settings_``: name ->
    grid index) with the true view error, and of the true view error with the IoU gain. None without."""
    if not decisions or any("true_error" not in d for d in decisions):
        return None
    rows = []
    for step in sorted({d["step"] for d in decisions}):
        ds = [d for d in decisions if d["step"] == step]
        error_vs_gain = [spearman(d["true_error"]["view_error"], d["gains"]) for d in ds]
        row = {"step": step, "error_vs_gain": float(finite_mean(error_vs_gain))}
        for name, index in settings_.items():
            vs_error = [spearman(d["uncertainty"][index], d["true_error"]["view_error"]) for d in ds]
            row[f"{name}_vs_error"] = float(finite_mean(vs_error))
        rows.append(row)
    return rows


SEARCH_DEFAULTS = {"seed": 0, "base": None, "true_error": False, "feature_names": None, "psnr_targets": None,
                   "baselines": False, "colour_error": False}
"""What an episode file of format 1 (written before a key existed) searched with; its base is not
known (None: the replay check decides whether its gains can be reused)."""


TUNE_EPISODE = FileFormat("a saved nbv.tune episode", 2, lambda episode, found: {**SEARCH_DEFAULTS, **episode},
                          "nbv.tune")
"""OUT/episodes/OBJECT-INIT.json: the search's settings and its decisions (format 1: keys missing)."""
