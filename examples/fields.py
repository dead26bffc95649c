"""A reconstruction of one's own for nbv.run (nbv.fields.user):

    python -m nbv.run --field examples/fields.py:soft_hull --policies candidate,random,even,oracle \
        --objects 2 --inits 2 --out results/soft-hull

``soft_hull()`` makes a Field whose occupancy is the share of the acquired masks that contain the point's
projection, to the power SHARPNESS. Its surface (occupancy > 0.5: a share above 0.84) is the visual hull's
up to 6 views, so its IoU is the hull's; what differs is what the uncertainty renderer sees: graded values
that say how many views carved a point, where the hull has only 0 and 1. A Field keeps the acquired views
in ``self.views`` (dicts of ``rgb``, ``mask``, ``c2w``); a subclass need only answer ``predict``.
"""
import numpy as np
import torch

from nbv.fields import Field
from render.visual_hull import visual_hull

SHARPNESS = 4.0


class SoftHull(Field):
    def predict(self, points: torch.Tensor) -> torch.Tensor:      # (N, 3) -> (N,)
        pts = points.detach().numpy()
        inside = [visual_hull(v["mask"][None], v["c2w"][None], pts) for v in self.views]   # per view, (N,) in {0, 1}
        return torch.as_tensor(np.mean(inside, 0) ** SHARPNESS, dtype=torch.float32)


def soft_hull():
    return SoftHull()
