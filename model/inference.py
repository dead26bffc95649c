"""Batched inference helpers shared by training validation, evaluation and next best view."""
from __future__ import annotations

import numpy as np
import torch

from model.network import OccupancyNetwork


@torch.no_grad()
def predict_occupancy(model: OccupancyNetwork, images: np.ndarray, c2w: np.ndarray, points: np.ndarray,
                      chunk: int = 20000) -> np.ndarray:
    """Occupancy probabilities of one object from K views.

    Args:
        images: (K, R, R, 3) uint8; c2w: (K, 4, 4); points: (N, 3).
    Returns:
        (N,) float32 probabilities.
    """
    maps = model.encode_views(torch.as_tensor(images)[None])
    cams = torch.as_tensor(c2w, dtype=torch.float32)[None]
    pts = torch.as_tensor(points, dtype=torch.float32)
    out = [torch.sigmoid(model.occupancy_logits(maps, cams, pts[i:i + chunk][None]))[0]
           for i in range(0, len(pts), chunk)]
    return torch.cat(out).numpy()


def iou(pred: np.ndarray, label: np.ndarray) -> float:
    """IoU of two boolean arrays (1.0 when both are empty)."""
    union = np.logical_or(pred, label).sum()
    return float(np.logical_and(pred, label).sum() / union) if union else 1.0
