"""Batched inference helpers shared by training validation, evaluation and next best view."""
from __future__ import annotations

import numpy as np
import torch

from model.device import module_device
from model.network import OccupancyNetwork
from model.render2d import render_rays
from render.camera import camera_rays

# Points per network call: (K, chunk, hidden) activations of ~4 MB per view stay in cache and in the
# allocator's free lists; 8192 was 1.49x faster than 65536 for 100k points
# (`python -m benchmarks.training --iou-chunks 65536,8192`, docs/results.md).
POINT_CHUNK = 8192


@torch.no_grad()
def occupancy_probabilities(model: OccupancyNetwork, images: np.ndarray, c2w: np.ndarray, points: np.ndarray,
                            chunk: int = POINT_CHUNK, masks: np.ndarray | None = None) -> torch.Tensor:
    """:func:`predict_occupancy` as a (N,) float32 tensor on the model's device."""
    dev = module_device(model)
    maps = model.encode_views(torch.as_tensor(images, device=dev)[None], _batched(masks))
    cams = torch.as_tensor(c2w, dtype=torch.float32, device=dev)[None]
    pts = torch.as_tensor(points, dtype=torch.float32, device=dev)
    out = [torch.sigmoid(model.occupancy_logits(maps, cams, pts[i:i + chunk][None]))[0]
           for i in range(0, len(pts), chunk)]
    return torch.cat(out)


def predict_occupancy(model: OccupancyNetwork, images: np.ndarray, c2w: np.ndarray, points: np.ndarray,
                      chunk: int = POINT_CHUNK, masks: np.ndarray | None = None) -> np.ndarray:
    """Occupancy probabilities of one object from K views (the network on its own device).

    Args:
        images: (K, R, R, 3) uint8; c2w: (K, 4, 4); points: (N, 3); masks: (K, R, R) bool, the views'
        masks (needed by a model that takes them, ``model.takes_masks``; ignored by others).
    Returns:
        (N,) float32 probabilities.
    """
    return occupancy_probabilities(model, images, c2w, points, chunk, masks).cpu().numpy()


def _batched(masks: np.ndarray | None) -> torch.Tensor | None:
    """(K, R, R) masks of one object -> (1, K, R, R) bool (the silhouette maps are made on the CPU)."""
    return None if masks is None else torch.as_tensor(np.asarray(masks) > 0.5)[None]


def iou(pred: np.ndarray, label: np.ndarray) -> float:
    """IoU of two boolean arrays (1.0 when both are empty)."""
    union = np.logical_or(pred, label).sum()
    return float(np.logical_and(pred, label).sum() / union) if union else 1.0


@torch.no_grad()
def rendered_colours(model: OccupancyNetwork, images: np.ndarray, c2w: np.ndarray, target_c2w: np.ndarray,
                     pixels: np.ndarray | None, samples: int = 128, chunk: int = 256,
                     masks: np.ndarray | None = None) -> torch.Tensor:
    """:func:`render_pixels` as a (P, 3) float32 tensor on the model's device."""
    R = images.shape[1]
    dev = module_device(model)
    maps = model.encode_views(torch.as_tensor(images, device=dev)[None], _batched(masks))
    cams = torch.as_tensor(c2w, dtype=torch.float32, device=dev)[None]
    target = torch.as_tensor(target_c2w, dtype=torch.float32)
    o, d, _ = camera_rays(target, R)               # on the CPU, then the pixels asked for to the device
    if pixels is not None:
        o, d = o[torch.as_tensor(pixels)], d[torch.as_tensor(pixels)]
    o, d, target = o.to(dev), d.to(dev), target.to(dev)
    out = [render_rays(model, maps, cams, o[i:i + chunk][None], d[i:i + chunk][None], target[None], samples)["colour"][0]
           for i in range(0, len(o), chunk)]
    return torch.cat(out)


def render_pixels(model: OccupancyNetwork, images: np.ndarray, c2w: np.ndarray, target_c2w: np.ndarray,
                  pixels: np.ndarray | None, samples: int = 128, chunk: int = 256,
                  masks: np.ndarray | None = None) -> np.ndarray:
    """Colours of a 2D model at pixels of a target camera (the network on its own device).

    Args:
        images: (K, R, R, 3) uint8 inputs; c2w: (K, 4, 4); target_c2w: (4, 4);
        pixels: (P,) flat pixel indices (row * R + column), or None for the whole image; masks: (K, R, R)
        bool, as :func:`predict_occupancy`.
    Returns:
        (P, 3) float32 colours in [0, 1] ((R*R, 3) for the whole image).
    """
    return rendered_colours(model, images, c2w, target_c2w, pixels, samples, chunk, masks).cpu().numpy()
