"""What an imagined view would change (beyond the paper; models with a colour head).

A 2D-supervised model can render any view itself. For a candidate camera, its own rendering
(conditioned on the acquired views) is added as if it were acquired, and the predicted occupancy
on the decision grid is compared with the occupancy before: a view whose imagined image changes
the reconstruction much is one the model expects to learn from. It ranks a 2D model's candidates
by their true IoU gain far better than the uncertainty (measured on nbv.tune decisions).

Made cheap for a scorer feature: per decision, the pooled decoder features of the grid are
computed once (from the per-view features :class:`nbv.fields.builtin.ModelField` keeps anyway) and a
candidate's rays are rendered through their trilinear interpolation (colour head and occupancy
head on the interpolated features), at a coarse ``resolution`` with ``samples`` per ray, then
upsampled to the capture size; the change is measured only in the grid's uncertain band (points
with ``band`` < o < 1 - ``band``), where one view more can move the occupancy most (elsewhere
the grid is nearly decided). These shortcuts keep the ranking of the exact signal (a full-size
render through the network over the whole grid) on the measured decisions.

Shapes: N grid points (n^3), H hidden features, r the render resolution, R the capture size.
"""
from __future__ import annotations

import numpy as np
import torch

from common.grid import grid_points
from common.protocol import CUBE_HALF
from nbv.fields.builtin import CachedField, ModelField, sample_grid
from render import camera
from render.volume import composite, sample_points

IMAGINED_FEATURES = ("imagined_change", "imagined_flips")
"""``imagined_change``: sum over the band of |o_after - o_before| / N (the mean change over the
whole grid, counting the points outside the band as unchanged); ``imagined_flips``: the share of
the N grid points whose side of 0.5 the imagined view changes (band points only: outside it that
needs a change of more than 0.5 - band)."""

RESOLUTION, SAMPLES, BAND = 16, 64, 0.02
"""The defaults: a 16 x 16 render with 64 samples per ray, the band 0.02 < o < 0.98."""

WHITE = 0.97
"""An imagined pixel whose every channel is above this is background in its mask (the renderer's
background is white)."""


def _is_cached_model(field_) -> bool:
    return isinstance(field_, CachedField) and isinstance(field_.field, ModelField)


def supports_imagined(field_) -> bool:
    """Whether the field can imagine views: a CachedField over a ModelField whose model has a colour head."""
    return _is_cached_model(field_) and bool(getattr(field_.field.model.cfg, "colour_head", False))


def coarse_pixels(size: int, resolution: int) -> tuple[torch.Tensor, int]:
    """The centre pixels (r*r,) (flat, row-major) of an r x r grid of ``step`` x ``step`` blocks over
    an R x R image (R = ``size``, r = ``resolution``), and ``step``."""
    step = size // resolution
    centre = torch.arange(step // 2, size, step)
    return (centre[:, None] * size + centre[None]).reshape(-1), step


def repeat_pixels(small: torch.Tensor, step: int) -> np.ndarray:
    """(r, r, ...) -> (r * step, r * step, ...): each pixel repeated into its block."""
    return small.repeat_interleave(step, 0).repeat_interleave(step, 1).numpy()


class GridChange:
    """How much one more view, whatever made its image, would change the predicted occupancy on a
    decision grid (the field's current views): :data:`IMAGINED_FEATURES` of an image.

    Args:
        field_: a CachedField over a ModelField (the decision field: its grid and its kept
            per-view features are used, and left as they were).
    """

    def __init__(self, field_: CachedField, band: float = BAND):
        if not _is_cached_model(field_):
            raise ValueError("imagined views need a CachedField over a ModelField")
        if not field_.views:
            raise ValueError("imagined views: no view acquired yet")
        self.field, self.model = field_.field, field_.field.model
        self.size = field_.views[0]["rgb"].shape[0]
        self.points = grid_points(field_.resolution)                              # (N, 3)
        self.before = field_.grid().reshape(-1)                                   # (N,)
        self.band = ((self.before > band) & (self.before < 1 - band)).nonzero()[:, 0]   # (B,)

    @torch.no_grad()
    def change(self, rgb: np.ndarray, mask: np.ndarray, c2w: np.ndarray) -> dict[str, float]:
        """:data:`IMAGINED_FEATURES` of adding the view rgb (R, R, 3) uint8, mask (R, R), c2w (4, 4)."""
        N = len(self.points)
        if not len(self.band):
            return dict.fromkeys(IMAGINED_FEATURES, 0.0)
        self.field.add_view(rgb, mask, c2w)
        try:
            after = self.field.pooled_fixed("cached-grid", self.points, self.band, occupancy=True)
        finally:
            self.field.pop_view()
        before = self.before[self.band]
        return {"imagined_change": float((after - before).abs().sum()) / N,
                "imagined_flips": float(((after > 0.5) != (before > 0.5)).sum()) / N}


class ImaginedViews(GridChange):
    """The imagined-view features of one decision: each candidate's image rendered by the model
    itself (its colour head) and measured by :class:`GridChange`.

    Args:
        field_: a CachedField over a ModelField of a model with a colour head.
    """

    def __init__(self, field_: CachedField, resolution: int = RESOLUTION, samples: int = SAMPLES, band: float = BAND):
        if not supports_imagined(field_):
            raise ValueError("imagined views need a CachedField over a ModelField of a model with a colour head "
                             "(a 2D checkpoint)")
        super().__init__(field_, band)
        self.resolution, self.samples = resolution, samples
        if self.size % resolution:
            raise ValueError(f"imagined views: render resolution {resolution} does not divide the capture size {self.size}")
        n = field_.resolution
        h = self.field.pooled_fixed("cached-grid", self.points)                   # (N, H)
        self.volume = h.t().reshape(-1, n, n, n)                                  # (H, n, n, n) [ix, iy, iz]

    @torch.no_grad()
    def image(self, position) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The model's own view from ``position`` (3,): rgb (R, R, 3) uint8 (the r x r render, each
        pixel repeated), mask (R, R) bool (not background), c2w (4, 4) float32."""
        c2w = camera.look_at(torch.as_tensor(np.asarray(position), dtype=torch.float64)).float()
        o, d, _ = camera.camera_rays(c2w, self.size)
        pix, step = coarse_pixels(self.size, self.resolution)                     # (r*r,)
        pts, _ = sample_points(o[pix], d[pix], self.samples)                      # (r*r, S, 3)
        M, S = pts.shape[:2]
        flat = pts.reshape(-1, 3)
        sel = (flat.abs() <= CUBE_HALF).all(-1).nonzero()[:, 0]
        dirs = d[pix][:, None].expand(M, S, 3).reshape(-1, 3)
        dev = self.field.device   # the model's; the grid's features and the rays are on the CPU
        logits, rgb = self.model.occupancy_and_colour_of_pooled(sample_grid(self.volume, flat[sel])[None].to(dev),
                                                                flat[sel][None].to(dev), dirs[sel][None].to(dev),
                                                                c2w[None].to(dev))
        occ, colour = torch.zeros(M * S), torch.zeros(M * S, 3)
        occ[sel], colour[sel] = torch.sigmoid(logits[0]).cpu(), rgb[0].cpu()
        small = composite(occ.reshape(M, S), colour.reshape(M, S, 3))["colour"].reshape(self.resolution, self.resolution, 3)
        big = repeat_pixels(small.clamp(0, 1), step)
        return (big * 255 + 0.5).astype(np.uint8), (big <= WHITE).any(-1), c2w.numpy()

    def features(self, position) -> dict[str, float]:
        """:data:`IMAGINED_FEATURES` of the candidate at ``position`` (3,)."""
        return self.change(*self.image(position))
