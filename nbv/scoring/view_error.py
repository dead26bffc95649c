"""True error of a view: the reconstruction's rendered silhouette and depth against Mitsuba's exact ones.

The prediction is volume rendered through the field's occupancy along exactly the rays of the
uncertainty renderer (pixel-centre rays of the look-at camera, S samples between near and far):
silhouette s = 1 - prod(1 - o), expected termination depth sum_k w_k t_k / sum_k w_k with
w_k = T_k o_k, converted to z-depth. The ground truth is Mitsuba's exact ray cast of the same rays.

Per pixel:
* silhouette error: [s > 0.5] != mask (0 or 1);
* depth error: |z_pred - z_gt| where both hit (0 elsewhere);
* combined error: silhouette error + depth error / CUBE_SIZE (the cube side, 0.8), so a wrong
  silhouette pixel costs as much as a depth error of the whole cube.
The view error is the mean combined error over pixels.

A 2D model's colour error of a view (:func:`colour_error`) is the mean squared error of its rendered
colours against the view's Mitsuba capture at random pixels: the per-view quantity behind PSNR.

With alpha = o at 128 samples (the paper's rendering) a faint haze of occupancy 0.05 already gives
s close to 1, so the volume-rendered silhouette is biased towards "hit". The error of the
thresholded reconstruction (what IoU and marching cubes see: a ray hits where o first exceeds 0.5,
at that depth) is computed beside it as the ``surface`` variant.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from common.protocol import CUBE_HALF
from model.inference import render_pixels
from nbv.scoring.uncertainty import UncertaintyConfig, ray_uncertainty, view_samples
from render.volume import composite

CUBE_SIZE = 2 * CUBE_HALF


@dataclass
class ViewRendering:
    """Per-ray (R*R,) predictions of a field at one camera."""
    silhouette: torch.Tensor
    depth: torch.Tensor          # z-depth of the expected termination (0 where s = 0)
    uncertainty: torch.Tensor    # per-ray view uncertainty (u_sil + lam) * u_depth
    origins: torch.Tensor        # (R*R, 3)
    directions: torch.Tensor     # (R*R, 3)
    z_per_t: torch.Tensor        # (R*R,)
    surface_hit: torch.Tensor    # (R*R,) bool: some sample has o > 0.5
    surface_depth: torch.Tensor  # z-depth of the first such sample (0 where none)


def render_prediction(field_, position, cfg: UncertaintyConfig, resolution: int | None = None) -> ViewRendering:
    """Volume-render the field from the look-at camera at ``position`` (3,): differentiable in it."""
    v = view_samples(field_, torch.as_tensor(position, dtype=torch.float64), cfg, resolution)
    o, d, z_per_t, t, occ = v.origins, v.directions, v.z_per_t, v.t, v.occupancy      # occ (M, S)
    terms = ray_uncertainty(occ, t, cfg)
    rendered = composite(occ, t=t)
    s, depth_t = rendered["silhouette"], rendered["depth"]
    above = occ.detach() > 0.5
    hit = above.any(-1)
    first = torch.where(hit, t[above.to(torch.int8).argmax(-1)], torch.zeros_like(s.detach()))
    return ViewRendering(terms["silhouette"], depth_t * z_per_t, terms["u"], o, d, z_per_t, hit,
                         first * z_per_t.detach())


def true_geometry(capturer, view: ViewRendering, resolution: int) -> dict[str, np.ndarray]:
    """Mitsuba's exact mask (R*R,) bool and z-depth (R*R,) along the rendering's own rays."""
    g = capturer.cast(view.origins.detach().numpy(), view.directions.detach().numpy(),
                      view.z_per_t.detach().numpy(), (resolution * resolution,))
    return {"mask": g["mask"], "depth": g["depth"]}


def colour_error(field_, c2w: np.ndarray, rgb: np.ndarray, pixels: np.ndarray) -> float:
    """Mean squared error (sRGB in [0, 1]) of a 2D model's colours, conditioned on the views ``field_``
    holds (a ModelField), at ``pixels`` (P,) (flat indices) of the camera ``c2w`` (4, 4) against the
    capture ``rgb`` (R, R, 3) uint8 of that camera."""
    images = np.stack([v["rgb"] for v in field_.views])
    cameras = np.stack([v["c2w"] for v in field_.views])
    masks = np.stack([v["mask"] for v in field_.views])
    pred = render_pixels(field_.model, images, cameras, c2w, pixels, masks=masks)
    true = rgb.reshape(-1, 3)[pixels].astype(np.float64) / 255.0
    return float(((pred.astype(np.float64) - true) ** 2).mean())


def error_images(silhouette: np.ndarray, depth: np.ndarray, mask: np.ndarray, gt_depth: np.ndarray
                 ) -> dict[str, np.ndarray]:
    """Per-pixel errors (same shape as the inputs): ``silhouette``, ``depth``, ``combined``, ``both_hit``."""
    pred_hit = silhouette > 0.5
    sil = (pred_hit != mask).astype(np.float64)
    both = pred_hit & mask
    dep = np.where(both, np.abs(depth - gt_depth), 0.0)
    return {"silhouette": sil, "depth": dep, "combined": sil + dep / CUBE_SIZE, "both_hit": both}


def view_error(errors: dict[str, np.ndarray]) -> dict[str, float]:
    """Scalars of a view: silhouette error rate, mean depth error where both hit, mean combined error."""
    both = errors["both_hit"]
    return {"silhouette_error": float(errors["silhouette"].mean()),
            "depth_error": float(errors["depth"][both].mean()) if both.any() else float("nan"),
            "view_error": float(errors["combined"].mean())}


def sparsification(error: np.ndarray, order_by: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Mean error of the pixels left after removing the fraction f with the highest ``order_by``.

    Args:
        error, order_by: (P,) per pixel; fractions: (F,) in [0, 1).
    Returns:
        (F,) mean remaining error (ties in ``order_by`` broken by pixel index: deterministic).
    """
    order = np.lexsort((np.arange(len(order_by)), -order_by))     # most uncertain first
    sorted_err = error[order]
    tail_sum = np.cumsum(sorted_err[::-1])[::-1]                    # tail_sum[i] = sum of sorted_err[i:]
    out = []
    for f in fractions:
        i = min(int(round(f * len(error))), len(error) - 1)
        out.append(tail_sum[i] / (len(error) - i))
    return np.array(out)


def ause(error: np.ndarray, uncertainty: np.ndarray, steps: int = 20) -> dict[str, float]:
    """Area under the sparsification error curve (minus the oracle's) for three orderings.

    ``uncertainty``: pixels removed most uncertain first; ``random``: the expected curve of a random
    order (flat at the mean error); ``oracle``: removed by true error (the lower bound, AUSE 0).
    Areas use the trapezoid rule over removal fractions 0, 1/steps, ..., (steps-1)/steps.
    """
    error = np.asarray(error, np.float64).ravel()
    uncertainty = np.asarray(uncertainty, np.float64).ravel()
    fr = np.arange(steps) / steps
    oracle = sparsification(error, error, fr)
    curves = {"uncertainty": sparsification(error, uncertainty, fr), "random": np.full(steps, error.mean()),
              "oracle": oracle}
    def area(y):  # trapezoid rule (np.trapezoid needs numpy >= 2; the project allows 1.26)
        return float(((y[1:] + y[:-1]) / 2 * np.diff(fr)).sum())
    return {k: area(c - oracle) for k, c in curves.items()}
