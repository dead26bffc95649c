"""Analytic fields shared by the tests: closed-form occupancies whose uncertainty, gradients and
IoU can be computed by hand."""
import torch

from nbv.fields.builtin import Field


class SoftBoxField(Field):
    """Analytic, view-independent field: a soft box, uncertain near its faces."""

    def __init__(self, half=(0.25, 0.15, 0.1), width=0.03):
        super().__init__()
        self.half, self.width = torch.tensor(half), width

    def predict(self, points):
        d = (points.abs() - self.half.to(points.dtype)).max(dim=-1).values
        return torch.sigmoid(-d / self.width)


class SlabField(Field):
    """A thin occupied slab |x - x0| < half, sharp: thinner than a 32^3 grid cell (0.026)."""

    def __init__(self, x0=0.8 / 31, half=0.004):  # midway between the grid planes x = 0.4/31 and 3 * 0.4/31
        super().__init__()
        self.x0, self.half = x0, half

    def predict(self, points):
        return torch.sigmoid((self.half - (points[:, 0] - self.x0).abs()) / 0.0005)


class SoftSphereField(Field):
    def predict(self, points):
        return torch.sigmoid((0.25 - points.norm(dim=-1)) / 0.03)
