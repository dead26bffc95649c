"""The occupancy network conditioned on K posed images (the paper's 3D-supervised model).

Shapes: B objects, K views, N query points, R image resolution.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from common.protocol import RADIUS
from model.config import DecoderConfig, EncoderConfig, ModelConfig
from model.silhouette import FEATURES as SILHOUETTE_FEATURES
from model.silhouette import silhouette_features, silhouette_maps
from render.camera import camera_to_pixels, world_to_camera


def positional_encoding(x: torch.Tensor, frequencies: int) -> torch.Tensor:
    """NeRF encoding: (..., D) -> (..., D * (1 + 2F)) = [x, sin(2^k x), cos(2^k x)]_k."""
    scales = 2.0 ** torch.arange(frequencies, dtype=x.dtype, device=x.device)
    xs = x[..., None, :] * scales[:, None]                      # (..., F, D)
    return torch.cat([x, torch.sin(xs).flatten(-2), torch.cos(xs).flatten(-2)], dim=-1)


def rotation_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (..., 4) unit quaternions (w, x, y, z) with w >= 0."""
    w = torch.sqrt((1 + R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]).clamp_min(1e-8)) / 2
    x = torch.sqrt((1 + R[..., 0, 0] - R[..., 1, 1] - R[..., 2, 2]).clamp_min(0)) / 2
    y = torch.sqrt((1 - R[..., 0, 0] + R[..., 1, 1] - R[..., 2, 2]).clamp_min(0)) / 2
    z = torch.sqrt((1 - R[..., 0, 0] - R[..., 1, 1] + R[..., 2, 2]).clamp_min(0)) / 2
    x = torch.copysign(x, R[..., 2, 1] - R[..., 1, 2])
    y = torch.copysign(y, R[..., 0, 2] - R[..., 2, 0])
    z = torch.copysign(z, R[..., 1, 0] - R[..., 0, 1])
    q = torch.stack([w, x, y, z], dim=-1)
    return q / q.norm(dim=-1, keepdim=True)


def camera_code(c2w: torch.Tensor) -> torch.Tensor:
    """(..., 4, 4) camera-to-world -> (..., 7) position + quaternion."""
    return torch.cat([c2w[..., :3, 3], rotation_to_quaternion(c2w[..., :3, :3])], dim=-1)


class ImageEncoder(nn.Module):
    """VGG-like CNN; returns the feature map at the end of each of its 4 stages."""

    def __init__(self, cfg: EncoderConfig):
        super().__init__()
        stages, c_in = [], 3
        for c in cfg.channels:
            layers = []
            for i in range(cfg.layers_per_stage):
                layers += [nn.Conv2d(c_in if i == 0 else c, c, 3, stride=2 if i == 0 else 1, padding=1,
                                     bias=cfg.norm == "none"),
                           *_norm(cfg.norm, c), nn.ReLU(inplace=True)]
            stages.append(nn.Sequential(*layers))
            c_in = c
        self.stages = nn.ModuleList(stages)
        self.pool_image = cfg.pool_image
        self.project = nn.Linear(sum(cfg.channels) + 3 * cfg.pool_image, cfg.feature_dim)

    def forward(self, images: torch.Tensor) -> list[torch.Tensor]:
        """(M, 3, R, R) images in [0, 1] -> maps (M, C_s, R/2^s, R/2^s) of the 4 stages, after the
        image itself (M, 3, R, R) when ``pool_image``."""
        x = images * 2 - 1
        maps = [x] if self.pool_image else []
        for stage in self.stages:
            x = stage(x)
            maps.append(x)
        return maps


def _norm(kind: str, channels: int) -> list[nn.Module]:
    if kind == "batch":
        return [nn.BatchNorm2d(channels)]
    if kind == "group":
        return [nn.GroupNorm(min(8, channels // 4), channels)]
    if kind == "none":
        return []
    raise ValueError(f"unknown encoder norm {kind!r} (batch, group, none)")


def pool_features(maps: list[torch.Tensor], uv: torch.Tensor, resolution: int) -> torch.Tensor:
    """Perceptual pooling: bilinear samples of every stage at pixel coordinates.

    Args:
        maps: stage maps (M, C_s, H_s, W_s); uv: (M, N, 2) pixel coordinates (column, row).
    Returns:
        (M, N, sum C_s); zero where the projection falls outside the image.
    """
    grid = (uv / resolution * 2 - 1)[:, :, None, :]             # (M, N, 1, 2), align_corners=False
    feats = [F.grid_sample(m, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
             for m in maps]
    return torch.cat(feats, dim=1)[..., 0].transpose(1, 2)


class ResnetBlockFC(nn.Module):
    def __init__(self, width: int):
        super().__init__()
        self.fc0, self.fc1 = nn.Linear(width, width), nn.Linear(width, width)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.fc1(F.relu(self.fc0(F.relu(x))))


class DeepSetLayer(nn.Module):
    """h_k <- relu(W [h_k, max_j h_j]): permutation-equivariant over the view axis.

    W is split as W_self h_k + W_pool max_j h_j so the pooled term is computed once per point.
    """

    def __init__(self, width: int):
        super().__init__()
        self.fc_self = nn.Linear(width, width)
        self.fc_pool = nn.Linear(width, width, bias=False)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        """(B, K, N, W) -> (B, K, N, W)."""
        pooled = h.amax(dim=1, keepdim=True)  # amax, not max(dim).values: no indices to compute
        per_point = F.linear(pooled, self.fc_pool.weight, self.fc_self.bias)   # (B, 1, N, W)
        # in place on the fresh matmul output: one pass less over (B, K, N, W) per op (autograd-safe:
        # the matmul's backward needs its inputs, relu's its output)
        return torch.matmul(h, self.fc_self.weight.t()).add_(per_point).relu_()


class OccupancyNetwork(nn.Module):
    """o(x | K posed images): any K >= 1, invariant to the order of the views."""

    def __init__(self, cfg: ModelConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg if cfg is not None else ModelConfig()
        d: DecoderConfig = cfg.decoder
        self.encoder = ImageEncoder(cfg.encoder)
        point_dim = 3 * (1 + 2 * d.point_frequencies)
        cam_dim = 7 * (1 + 2 * d.camera_frequencies)
        view_dim = 3 * (1 + 2 * d.view_frequencies) if d.view_frequencies else 0
        if not d.world_inputs and not view_dim:
            raise ValueError("decoder: world_inputs False needs view_frequencies > 0 (the point's only position input)")
        # The first layer is one linear map of [features, PE(point), PE(camera), visible], split by
        # input so the point term is computed once per point and the camera term once per view.
        self.in_feat = nn.Linear(cfg.encoder.feature_dim, d.hidden)
        self.in_point = nn.Linear(point_dim, d.hidden, bias=False) if d.world_inputs else None
        self.in_cam = nn.Linear(cam_dim, d.hidden, bias=False) if d.world_inputs else None
        self.in_silhouette = nn.Linear(SILHOUETTE_FEATURES, d.hidden, bias=False) if d.silhouette_input else None
        self.in_view = nn.Linear(view_dim, d.hidden, bias=False) if view_dim else None
        self.in_visible = nn.Parameter(torch.zeros(d.hidden))
        self.blocks = nn.Sequential(*[ResnetBlockFC(d.hidden) for _ in range(d.resnet_blocks)])
        self.deepset = nn.Sequential(*[DeepSetLayer(d.hidden) for _ in range(d.deepset_layers)])
        self.head = nn.Linear(d.hidden, 1)
        if cfg.colour_head:
            # the paper's colour head: pooled features, occupancy, point, viewing direction, target camera
            colour_in = d.hidden + 1 + point_dim + 3 * (1 + 2 * d.direction_frequencies) + cam_dim
            self.colour_head = nn.Sequential(nn.Linear(colour_in, d.hidden), nn.ReLU(inplace=True),
                                             nn.Linear(d.hidden, d.hidden), nn.ReLU(inplace=True),
                                             nn.Linear(d.hidden, 3))

    @property
    def takes_masks(self) -> bool:
        """Whether :meth:`encode_views` needs the views' masks (``silhouette_input``)."""
        return self.cfg.decoder.silhouette_input

    def encode_views(self, images: torch.Tensor, masks: torch.Tensor | None = None) -> list[torch.Tensor]:
        """(B, K, R, R, 3) uint8 or float images -> stage maps over B*K images (cacheable; concatenating
        two calls' maps along their first axis gives the maps of all their views).

        ``masks`` (B, K, R, R) bool: the views' exact masks, needed by a model with ``silhouette_input``
        (whose last map is then the silhouette maps, :func:`model.silhouette.silhouette_maps`), ignored
        by one without."""
        B, K = images.shape[:2]
        x = images.reshape(B * K, *images.shape[2:]).permute(0, 3, 1, 2)
        x = x.float() / 255 if images.dtype == torch.uint8 else x.float()
        maps = self.encoder(x)
        if self.takes_masks:
            if masks is None:
                raise ValueError("this model takes the views' masks as inputs (silhouette_input): pass masks")
            maps.append(silhouette_maps(masks.reshape(B * K, *masks.shape[2:])).to(x.device))
        return maps

    def view_features(self, maps: list[torch.Tensor], c2w: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """Per-view hidden features before pooling.

        Args:
            maps: from :meth:`encode_views` for (B, K) views; c2w: (B, K, 4, 4); points: (B, N, 3).
        Returns:
            (B, K, N, hidden).
        """
        B, K = c2w.shape[:2]
        N = points.shape[1]
        R = self.cfg.resolution
        pts = points[:, None].expand(B, K, N, 3).reshape(B * K, N, 3)
        p_cam = world_to_camera(pts, c2w.reshape(B * K, 4, 4))       # (B*K, N, 3)
        uv, z = camera_to_pixels(p_cam, R)
        # Points behind the camera or outside its image get zero features and visible = 0, so
        # the network knows the view says nothing about them (never sampled from a wrong place).
        visible = (z > 1e-3) & (uv >= 0).all(-1) & (uv <= R).all(-1)
        uv = torch.where(visible[..., None], uv, torch.full_like(uv, -10.0 * R))
        if self.in_silhouette is not None:
            maps, sil_map = maps[:-1], maps[-1]
        feats = self.encoder.project(pool_features(maps, uv, R))  # (B*K, N, feature_dim)
        feats = feats * visible[..., None]
        d = self.cfg.decoder
        H = d.hidden
        x = self.in_feat(feats) + visible[..., None].float() * self.in_visible
        if self.in_silhouette is not None:
            sil = silhouette_features(pool_features([sil_map], uv, R), visible, B, K)       # (B, K, N, 4)
            x = x + self.in_silhouette(sil).reshape(B * K, N, H)
        if self.in_view is not None:
            # The point in the view's own frame (depth centred on the sphere radius): what the view
            # sees at the pixel is then a function of where along the ray the point lies.
            p_view = p_cam + torch.tensor([0.0, 0.0, RADIUS], dtype=p_cam.dtype, device=p_cam.device)
            x = x + self.in_view(positional_encoding(p_view, d.view_frequencies))
        x = x.reshape(B, K, N, H)
        if d.world_inputs:
            x = x + self.in_point(positional_encoding(points, d.point_frequencies))[:, None]            # (B, 1, N, H)
            x = x + self.in_cam(positional_encoding(camera_code(c2w), d.camera_frequencies))[:, :, None]  # (B, K, 1, H)
        return self.blocks(x)

    def pool_views(self, view_feats: torch.Tensor) -> torch.Tensor:
        """(B, K, N, hidden) per-view features -> (B, N, hidden): deep-set layers, then max over views."""
        return self.deepset(view_feats).amax(dim=1)

    def pooled_features(self, maps, c2w: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """(B, N, hidden): deep-set layers, then max over the views."""
        return self.pool_views(self.view_features(maps, c2w, points))

    def occupancy_logits(self, maps, c2w: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """(B, N) logits; sigmoid gives occupancy probability."""
        return self.head(self.pooled_features(maps, c2w, points))[..., 0]

    def occupancy_and_colour(self, maps, c2w: torch.Tensor, points: torch.Tensor, directions: torch.Tensor,
                             target_c2w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Occupancy logits (B, N) and colour (B, N, 3) in (0, 1) of points seen along ``directions``
        (B, N, 3, unit) by the target camera ``target_c2w`` (B, 4, 4). Needs ``colour_head``."""
        return self.occupancy_and_colour_of_pooled(self.pooled_features(maps, c2w, points), points, directions, target_c2w)

    def occupancy_and_colour_of_pooled(self, h: torch.Tensor, points: torch.Tensor, directions: torch.Tensor,
                                       target_c2w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`occupancy_and_colour` from the pooled features h (B, N, hidden) of the points
        (:meth:`pooled_features`, or per-view features cached by the caller and pooled by :meth:`pool_views`)."""
        d = self.cfg.decoder
        logits = self.head(h)
        N = points.shape[1]
        cam = positional_encoding(camera_code(target_c2w), d.camera_frequencies)[:, None].expand(-1, N, -1)
        x = torch.cat([h, logits, positional_encoding(points, d.point_frequencies),
                       positional_encoding(directions, d.direction_frequencies), cam], -1)
        return logits[..., 0], torch.sigmoid(self.colour_head(x))

    def forward(self, images: torch.Tensor, c2w: torch.Tensor, points: torch.Tensor,
                masks: torch.Tensor | None = None) -> torch.Tensor:
        """images (B, K, R, R, 3), c2w (B, K, 4, 4), points (B, N, 3) [, masks (B, K, R, R)] -> occupancy
        (B, N) in (0, 1)."""
        return torch.sigmoid(self.occupancy_logits(self.encode_views(images, masks), c2w, points))
