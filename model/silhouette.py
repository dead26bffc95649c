"""Silhouette evidence for the network: the views' exact masks as inputs (``silhouette_input``).

Whatever a shape's family, a point that some view sees outside its mask is empty. The network is
given, per view, the mask and the signed distance to the silhouette's boundary at the point's
projection, and over all views the share of them that have the point inside their mask (the soft
visual hull) and the smallest such value (the hard hull). Shapes: M images, R resolution, B objects,
K views, N points.
"""
from __future__ import annotations

import numpy as np
import torch
from scipy import ndimage

# Signed distances in pixels are squashed by tanh(d / SDF_SCALE_PX): a few pixels either side of the
# boundary are resolved, far inside or outside saturate at +-1.
SDF_SCALE_PX = 8.0
CHANNELS = 2     # mask, squashed signed distance
FEATURES = 4     # the view's mask and distance, the share of views inside, the least of the views


def silhouette_maps(masks: torch.Tensor | np.ndarray) -> torch.Tensor:
    """(M, R, R) masks (bool or {0, 1}) -> (M, 2, R, R) float32: the mask, and tanh of the signed distance
    to its boundary in pixels over SDF_SCALE_PX (positive inside, negative outside). On the CPU."""
    m = np.asarray(masks.cpu() if isinstance(masks, torch.Tensor) else masks) > 0.5
    out = np.empty((m.shape[0], CHANNELS, *m.shape[1:]), dtype=np.float32)
    for i, mask in enumerate(m):
        out[i, 0] = mask
        if mask.all() or not mask.any():    # no boundary in the image: everything is one side of it, far
            out[i, 1] = 1.0 if mask.all() else -1.0
            continue
        inside = ndimage.distance_transform_edt(mask)      # distance to the nearest outside pixel
        outside = ndimage.distance_transform_edt(~mask)    # distance to the nearest inside pixel
        out[i, 1] = np.tanh((inside - outside) / SDF_SCALE_PX)
    return torch.from_numpy(out)


def silhouette_features(sampled: torch.Tensor, visible: torch.Tensor, B: int, K: int) -> torch.Tensor:
    """Per-view silhouette inputs with the hull of all views.

    Args:
        sampled: (B*K, N, 2) the silhouette maps bilinearly sampled at the points' projections;
        visible: (B*K, N) bool, whether the point projects into the view's image in front of it.
    Returns:
        (B, K, N, 4): the view's mask and squashed distance (0 where not visible), then, the same for
        every view, the share of views that have the point inside their mask and the least mask value.
        A view that does not see the point does not carve it (it counts as inside), as in
        ``render.visual_hull``.
    """
    N = sampled.shape[1]
    vis = visible[..., None].to(sampled.dtype)
    own = (sampled * vis).reshape(B, K, N, CHANNELS)
    inside = torch.where(visible, sampled[..., 0], torch.ones_like(sampled[..., 0])).reshape(B, K, N)
    hull = torch.stack([inside.mean(1), inside.amin(1)], -1)[:, None].expand(B, K, N, 2)
    return torch.cat([own, hull], -1)
