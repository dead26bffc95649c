"""The 2D-supervised model's rendering: colour and silhouette of rays through a target camera.

Alpha = occupancy (no density * delta), white background (../shared/REFERENCE.md). Samples outside
the cube have occupancy 0 by protocol. Shapes: B objects, M rays, S samples per ray.
"""
from __future__ import annotations

import torch

from common.protocol import CUBE_HALF
from render.volume import composite, sample_points


def render_rays(model, maps, c2w: torch.Tensor, origins: torch.Tensor, directions: torch.Tensor,
                target_c2w: torch.Tensor, samples: int) -> dict[str, torch.Tensor]:
    """Render rays of the target camera through the field conditioned on K input views.

    Args:
        maps, c2w: input views (from ``model.encode_views``) and their (B, K, 4, 4) cameras;
        origins, directions: (B, M, 3) rays of the target camera (unit directions);
        target_c2w: (B, 4, 4); samples: S.
    Returns:
        ``colour`` (B, M, 3), ``silhouette`` (B, M), ``occupancy`` (B, M, S), ``t`` (S,).
    """
    pts, t = sample_points(origins, directions, samples)                  # (B, M, S, 3)
    B, M, S, _ = pts.shape
    dirs = directions[:, :, None].expand(B, M, S, 3)
    inside = (pts.abs() <= CUBE_HALF).all(-1)
    if B == 1 and not torch.is_grad_enabled():
        # inference: query the network only where the occupancy is not 0 by protocol
        sel = inside.reshape(-1)
        logits_in, colour_in = model.occupancy_and_colour(maps, c2w, pts.reshape(-1, 3)[sel][None],
                                                          dirs.reshape(-1, 3)[sel][None], target_c2w)
        occ = torch.zeros(M * S, dtype=logits_in.dtype, device=logits_in.device)
        occ[sel] = torch.sigmoid(logits_in[0])
        colour = torch.zeros(M * S, 3, dtype=colour_in.dtype, device=colour_in.device)
        colour[sel] = colour_in[0]
        occ, colour = occ.reshape(B, M, S), colour.reshape(B, M, S, 3)
    else:
        logits, colour = model.occupancy_and_colour(maps, c2w, pts.reshape(B, M * S, 3), dirs.reshape(B, M * S, 3),
                                                    target_c2w)
        occ = torch.sigmoid(logits).reshape(B, M, S) * inside
        colour = colour.reshape(B, M, S, 3)
    out = composite(occ, colour)
    return {"colour": out["colour"], "silhouette": out["silhouette"], "occupancy": occ, "t": t}


def psnr(pred, target) -> float:
    """PSNR in dB of colours in [0, 1] (any matching shapes)."""
    mse = float(((torch.as_tensor(pred, dtype=torch.float64) - torch.as_tensor(target, dtype=torch.float64)) ** 2).mean())
    return float("inf") if mse == 0 else -10.0 * torch.log10(torch.tensor(mse)).item()
