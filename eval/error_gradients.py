"""Gradient of the true view error with respect to camera position: Mitsuba AD for the ground
truth, PyTorch for the prediction.

A differentiable surrogate of the combined view error of :mod:`nbv.scoring.view_error`:

    E(p) = mean_pixels (s(p) - S(p))^2 + mean_pixels (s(p) z(p) - D(p))^2 / CUBE_SIZE^2

with s, z the predicted silhouette and z-depth (volume rendered through the field, PyTorch) and
S, D Mitsuba's anti-aliased silhouette and mask * depth images (``render.pose_grad``, which
differentiates them with respect to the camera position through the equivalent object motion).
The chain rule joins the two: dE/dp = dE/dp|_(S, D fixed) + sum_pixels dE/dS dS/dp + dE/dD dD/dp,
the Mitsuba sums computed as the gradient of sum(w * image) with w = dE/dimage.
"""
from __future__ import annotations

import numpy as np
import torch

from nbv.policies.builtin import position_uncertainty
from nbv.scoring.view_error import CUBE_SIZE, render_prediction
from render.pose_grad import PoseRenderer, weighted_sum


class TrueErrorGradient:
    """E(p) and dE/dp for one object (Mitsuba scenes loaded once, any camera position)."""

    def __init__(self, mesh_ply: str, resolution: int = 32, spp: int = 64):
        ref = np.array([0.0, -0.8, 0.0])
        self.resolution, self.spp = resolution, spp
        self.sil = PoseRenderer(mesh_ply, ref, resolution, "silhouette")
        self.depth = PoseRenderer(mesh_ply, ref, resolution, "depth")

    def _gt(self, position, spp: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        S = self.sil.render(position, spp=spp, seed=seed)[..., 0]
        D = self.depth.render(position, spp=spp, seed=seed)[..., 0]
        return S.reshape(-1).astype(np.float64), D.reshape(-1).astype(np.float64)

    @staticmethod
    def _surrogate(s, z, S, D):
        """Works on torch tensors (prediction side) and numpy arrays alike."""
        return ((s - S) ** 2).mean() + ((s * z - D) ** 2).mean() / CUBE_SIZE ** 2

    def value(self, field_, position, cfg, spp: int | None = None, seed: int = 0) -> float:
        S, D = self._gt(position, spp or 4 * self.spp, seed)
        with torch.no_grad():
            v = render_prediction(field_, position, cfg, self.resolution)
        return float(self._surrogate(v.silhouette.numpy(), v.depth.numpy(), S, D))

    def value_and_grad(self, field_, position, cfg, seed: int = 0) -> tuple[float, np.ndarray]:
        """(E, (3,) dE/dposition)."""
        position = np.asarray(position, np.float64)
        S, D = self._gt(position, self.spp, seed)
        p = torch.tensor(position, requires_grad=True)
        v = render_prediction(field_, p, cfg, self.resolution)
        s, z = v.silhouette, v.depth
        St, Dt = torch.as_tensor(S), torch.as_tensor(D)
        E = self._surrogate(s, z, St, Dt)
        E.backward()
        g_pred = p.grad.numpy().copy()
        P = len(S)
        s_np, z_np = s.detach().numpy(), z.detach().numpy()
        w_S = (-2 * (s_np - S) / P).reshape(self.resolution, self.resolution)
        w_D = (-2 * (s_np * z_np - D) / (P * CUBE_SIZE ** 2)).reshape(self.resolution, self.resolution)
        # weighted_sum averages over pixels: scale the weights by the pixel count to get plain sums
        _, g_S = self.sil.loss_and_grad(weighted_sum(w_S * P), position, spp=self.spp, seed=seed)
        _, g_D = self.depth.loss_and_grad(weighted_sum(w_D * P), position, spp=self.spp, seed=seed)
        return float(E.detach()), g_pred + g_S + g_D

    def finite_difference(self, field_, position, cfg, eps: float = 0.01, spp: int | None = None,
                          seed: int = 0) -> np.ndarray:
        """(3,) central differences of E (same Mitsuba seed on both sides)."""
        position = np.asarray(position, np.float64)
        g = np.zeros(3)
        for k in range(3):
            e = np.zeros(3)
            e[k] = eps
            g[k] = (self.value(field_, position + e, cfg, spp, seed) -
                    self.value(field_, position - e, cfg, spp, seed)) / (2 * eps)
        return g


def tangent(v: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Component of v tangent to the sphere at ``position`` (the directions a view can move)."""
    n = position / np.linalg.norm(position)
    return v - np.dot(v, n) * n


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    return float(np.dot(a, b) / (na * nb)) if na > 0 and nb > 0 else float("nan")


def uncertainty_gradient(field_, position, cfg, resolution: int = 16) -> np.ndarray:
    """(3,) d u / d position of the view uncertainty (the gradient policy's ascent direction)."""
    p = torch.tensor(np.asarray(position, np.float64), requires_grad=True)
    position_uncertainty(field_, p, cfg, resolution).backward()
    return p.grad.numpy().copy()
