"""The training losses and the modules whose forward() is the training computation (for DistributedDataParallel).

3D supervision: binary cross-entropy plus soft IoU of the occupancy logits at query points against the
exact labels. 2D supervision: MSE of the rendered colour of target rays to the capture, plus (optional)
a BCE term of the rendered silhouette to the exact mask.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from model.network import OccupancyNetwork
from model.render2d import render_rays


def soft_iou_loss(prob: torch.Tensor, label: torch.Tensor) -> torch.Tensor:
    """1 - soft IoU per object, averaged. prob, label: (B, N)."""
    inter = (prob * label).sum(-1)
    union = (prob + label - prob * label).sum(-1).clamp_min(1e-6)
    return (1 - inter / union).mean()


def occupancy_loss(logits: torch.Tensor, labels: torch.Tensor, bce_weight: float, iou_weight: float) -> torch.Tensor:
    """``bce_weight`` * BCE + ``iou_weight`` * (1 - soft IoU). logits, labels: (B, N)."""
    return (bce_weight * F.binary_cross_entropy_with_logits(logits, labels)
            + iou_weight * soft_iou_loss(torch.sigmoid(logits), labels))


class LogitsModule(torch.nn.Module):
    """forward() = occupancy logits, so DistributedDataParallel hooks the training computation."""

    def __init__(self, net: OccupancyNetwork):
        super().__init__()
        self.net = net

    def forward(self, images, c2w, points, masks=None):
        return self.net.occupancy_logits(self.net.encode_views(images, masks), c2w, points)


class RenderModule(torch.nn.Module):
    """forward() = rendered colour and silhouette of target rays (2D supervision), for DDP."""

    def __init__(self, net: OccupancyNetwork, samples: int):
        super().__init__()
        self.net, self.samples = net, samples

    def forward(self, images, c2w, origins, directions, target_c2w, masks=None):
        out = render_rays(self.net, self.net.encode_views(images, masks), c2w, origins, directions, target_c2w,
                          self.samples)
        return out["colour"], out["silhouette"]


def batch_loss(module: torch.nn.Module, batch: dict, two_d: bool, train_cfg) -> torch.Tensor:
    """The training loss of one batch (on the module's device): the rendering loss of the target rays
    (2D) or the occupancy loss of the query points (3D). ``module``: a :class:`RenderModule` or
    :class:`LogitsModule` (or either in DistributedDataParallel)."""
    if two_d:
        colour, sil = module(batch["images"], batch["c2w"], batch["origins"], batch["directions"], batch["target_c2w"],
                             batch.get("masks"))
        return rendering_loss(colour, sil, batch, train_cfg.mask_weight)
    logits = module(batch["images"], batch["c2w"], batch["points"], batch.get("masks"))
    return occupancy_loss(logits, batch["labels"], train_cfg.bce_weight, train_cfg.iou_weight)


def rendering_loss(colour, silhouette, batch, mask_weight: float) -> torch.Tensor:
    """MSE of ``colour`` (B, R, 3) to ``batch["colour"]``, plus ``mask_weight`` * BCE of ``silhouette``
    (B, R) to ``batch["mask"]`` when the weight is not zero."""
    loss = F.mse_loss(colour, batch["colour"])
    if mask_weight:
        loss = loss + mask_weight * F.binary_cross_entropy(silhouette.clamp(1e-6, 1 - 1e-6), batch["mask"])
    return loss
