"""Volume rendering through an occupancy field with alpha = occupancy (the paper's rendering).

Shapes: M rays, S samples per ray. Shared by the 2D-supervised model (colour), the uncertainty
renderer (transmittance) and the true-error renderer (silhouette and depth).
"""
from __future__ import annotations

import torch

from render import camera


def sample_points(origins: torch.Tensor, directions: torch.Tensor, samples: int,
                  near: float = camera.NEAR, far: float = camera.FAR) -> tuple[torch.Tensor, torch.Tensor]:
    """Evenly spaced samples between near and far. origins, directions (..., 3) -> points (..., S, 3), t (S,)."""
    t = torch.linspace(near, far, samples, dtype=origins.dtype, device=origins.device)
    return origins[..., None, :] + t[:, None] * directions[..., None, :], t


def transmittance(o: torch.Tensor) -> torch.Tensor:
    """Exclusive transmittance with alpha = o: T_k = prod_{j<k} (1 - o_j). (..., S) -> (..., S)."""
    ones = torch.ones_like(o[..., :1])
    return torch.cumprod(torch.cat([ones, 1 - o[..., :-1]], -1), -1)


def composite(o: torch.Tensor, colour: torch.Tensor | None = None, t: torch.Tensor | None = None,
              background: float = 1.0) -> dict[str, torch.Tensor]:
    """Weights w = T o and what they render.

    Args:
        o: (..., S) occupancy (alpha); colour: (..., S, 3) or None; t: (S,) sample distances or None.
    Returns:
        ``weights`` (..., S); ``silhouette`` (...) = sum w = 1 - prod(1 - o); with colour, ``colour``
        (..., 3) = sum w c + (1 - sum w) * background; with t, ``depth`` (...) = sum w t / sum w
        (the expected termination distance along the ray; 0 where nothing is hit).
    """
    w = transmittance(o) * o
    s = w.sum(-1)
    out = {"weights": w, "silhouette": s}
    if colour is not None:
        out["colour"] = (w[..., None] * colour).sum(-2) + (1 - s)[..., None] * background
    if t is not None:
        out["depth"] = (w * t).sum(-1) / s.clamp_min(1e-9)
    return out
