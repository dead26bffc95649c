"""Replay the decisions of ``candidate`` episodes of an nbv.run and measure, for every candidate,
its view uncertainty, its true view error and the IoU gain its acquisition would give.

The replay is exact: the same first view, the same policy random stream (so the same 20
candidates) and the same Mitsuba captures as the run; the candidate uncertainties recomputed here
are checked against the ones recorded in episodes.csv (a mismatch is reported, never hidden).
"""
from __future__ import annotations

import json
import math

import numpy as np
import torch

from common.faults import fault_point
from common.stats import spearman
from nbv.episodes.acquisition import acquire, first_position
from nbv.episodes.episode import iou_after_each, policy_rng
from nbv.policies.builtin import builtin_policy, decide
from nbv.scoring.view_error import ause, error_images, render_prediction, true_geometry, view_error

CANDIDATE_FIELDS = ["object", "init", "step", "candidate", "x", "y", "z", "chosen", "uncertainty",
                    "recorded_uncertainty", "view_error", "silhouette_error", "depth_error", "view_error_surface",
                    "silhouette_error_surface", "depth_error_surface", "iou_before",
                    "iou_after", "iou_gain", "ause_uncertainty", "ause_random", "ause_oracle"]


def evaluate_candidate(ep, field_, position, cfg, resolution: int) -> tuple[dict, dict]:
    """(scalars, images) of the true error of the view at ``position`` for the current field."""
    with torch.no_grad():
        view = render_prediction(field_, position, cfg, resolution)
    gt = true_geometry(ep.capturer, view, resolution)
    err = error_images(view.silhouette.numpy(), view.depth.numpy(), gt["mask"], gt["depth"])
    scalars = view_error(err)
    surface = error_images(view.surface_hit.numpy().astype(np.float64), view.surface_depth.numpy(),
                           gt["mask"], gt["depth"])
    scalars.update({f"{k}_surface": v for k, v in view_error(surface).items()})
    a = ause(err["combined"], view.uncertainty.numpy())
    scalars.update(uncertainty=float(view.uncertainty.mean()), ause_uncertainty=a["uncertainty"],
                   ause_random=a["random"], ause_oracle=a["oracle"])
    images = {"uncertainty": view.uncertainty.numpy().reshape(resolution, resolution),
              "error": err["combined"].reshape(resolution, resolution),
              "silhouette": view.silhouette.numpy().reshape(resolution, resolution),
              "mask": gt["mask"].reshape(resolution, resolution)}
    return scalars, images


def replay_episode(ep, init: int, episode_rows: list[dict], base_field, decision_field, cfg_base, run_cfg: dict,
                   iou_points: int, keep_images: bool = False) -> tuple[list[dict], list[dict]]:
    """Rows (one per candidate and decision) of one candidate episode, and optionally images.

    Args:
        episode_rows: the episode's rows from episodes.csv (steps 1..budget, policy candidate).
    """
    rows_by_step = {int(r["step"]): r for r in episode_rows}
    rng = policy_rng(ep.object_id, init, "candidate", run_cfg["seed"])
    first = first_position(ep.object_id, init, run_cfg["seed"])
    decision_field.reset()
    acquire(ep, decision_field, init, first)
    acquired = [first]
    out, pictures = [], []
    resolution = cfg_base.resolution
    for step in range(2, run_cfg["budget"] + 1):
        cfg = cfg_base.for_selection(step - 1)
        d = decide(builtin_policy("candidate"), decision_field, np.array(acquired), rng, cfg)
        recorded = json.loads(rows_by_step[step]["candidate_uncertainty"])
        iou_before = ep.iou(base_field, iou_points)
        # all error renderings first: they share the decision's cached occupancy grid, which the
        # trial acquisitions below invalidate
        evaluated = [evaluate_candidate(ep, decision_field, pos, cfg, resolution) for pos in d.candidates]
        after = iou_after_each(ep, decision_field, base_field, init, d.candidates, iou_points)
        for j, (pos, (scalars, images), iou_after) in enumerate(zip(d.candidates, evaluated, after, strict=False)):
            chosen = bool(np.allclose(pos, d.position))
            out.append({"object": ep.object_id, "init": init, "step": step, "candidate": j,
                        "x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2]), "chosen": int(chosen),
                        "recorded_uncertainty": float(recorded[j]) if j < len(recorded) else float("nan"),
                        "iou_before": iou_before, "iou_after": iou_after, "iou_gain": iou_after - iou_before,
                        **scalars})
            if keep_images and chosen:
                pictures.append({"object": ep.object_id, "init": init, "step": step, **images})
        acquire(ep, decision_field, init, d.position)
        acquired.append(d.position)
        fault_point("work")
    return out, pictures


def summarise_decisions(rows: list[dict]) -> dict:
    """Per step: Spearman(uncertainty, true error) and Spearman(uncertainty, IoU gain) over the
    candidates of each decision (their mean, median, quartiles, n); AUSE comparisons over views;
    agreement of the replayed uncertainties with the recorded ones."""
    by_decision: dict[tuple, list[dict]] = {}
    for r in rows:
        by_decision.setdefault((r["object"], r["init"], r["step"]), []).append(r)
    per_step: dict[int, dict[str, list[float]]] = {}
    for (_, _, step), cands in sorted(by_decision.items(), key=lambda kv: kv[0][2]):
        u = [c["uncertainty"] for c in cands]
        s = per_step.setdefault(int(step), {"error": [], "error_surface": [], "gain": []})
        s["error"].append(spearman(u, [c["view_error"] for c in cands]))
        s["error_surface"].append(spearman(u, [c["view_error_surface"] for c in cands]))
        s["gain"].append(spearman(u, [c["iou_gain"] for c in cands]))

    def describe(values):
        v = np.array([x for x in values if math.isfinite(x)])
        if not len(v):
            return {"n": 0}
        return {"n": int(len(v)), "mean": float(v.mean()), "median": float(np.median(v)),
                "q25": float(np.quantile(v, 0.25)), "q75": float(np.quantile(v, 0.75))}

    au = np.array([r["ause_uncertainty"] for r in rows])
    ar = np.array([r["ause_random"] for r in rows])
    rec = np.array([r["recorded_uncertainty"] for r in rows])
    rep = np.array([r["uncertainty"] for r in rows])
    ok = np.isfinite(rec)
    return {
        "decisions": len(by_decision), "candidates": len(rows),
        "spearman_uncertainty_error": {str(k): describe(v["error"]) for k, v in per_step.items()},
        "spearman_uncertainty_error_surface": {str(k): describe(v["error_surface"]) for k, v in per_step.items()},
        "spearman_uncertainty_gain": {str(k): describe(v["gain"]) for k, v in per_step.items()},
        "spearman_values": {str(k): v for k, v in per_step.items()},
        "ause": {"uncertainty_mean": float(au.mean()) if len(au) else float("nan"),
                 "random_mean": float(ar.mean()) if len(ar) else float("nan"),
                 "share_below_random": float((au < ar).mean()) if len(au) else float("nan"), "views": int(len(au))},
        "replay_max_abs_diff": float(np.abs(rec[ok] - rep[ok]).max()) if ok.any() else float("nan"),
    }
