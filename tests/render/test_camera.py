import math

import numpy as np
import torch

from common.hashing import stable_seed
from render import camera


def test_look_at_is_orthonormal_and_looks_at_origin():
    eye = torch.tensor(camera.sphere_positions(50, 3))
    c2w = camera.look_at(eye)
    R = c2w[:, :3, :3]
    assert torch.allclose(R.transpose(1, 2) @ R, torch.eye(3, dtype=R.dtype).expand_as(R), atol=1e-10)
    assert torch.allclose(torch.linalg.det(R), torch.ones(50, dtype=R.dtype))
    forward = -R[:, :, 2]
    assert torch.allclose(forward, -eye / eye.norm(dim=-1, keepdim=True), atol=1e-10)
    assert (R[:, 2, 1] >= -1e-12).all()  # image up has a non-negative world-z component


def test_poles_are_finite():
    eye = torch.tensor([[0, 0, 0.8], [0, 0, -0.8]], dtype=torch.float64, requires_grad=True)
    c2w = camera.look_at(eye)
    assert torch.isfinite(c2w).all()
    c2w.sum().backward()
    assert torch.isfinite(eye.grad).all()


def test_focal_length_matches_protocol():
    assert math.isclose(camera.focal_length(128), 110.85, abs_tol=0.01)


def test_projection_inverts_pixel_rays():
    c2w = camera.look_at(torch.tensor([0.3, -0.5, 0.55], dtype=torch.float64))
    o, d, z_per_t = camera.camera_rays(c2w, 16)
    t = torch.linspace(0.2, 1.0, 256, dtype=torch.float64)[:, None]
    pts = o + t * d
    uv, z = camera.project_points(pts, c2w, 16)
    cols, rows = np.meshgrid(np.arange(16) + 0.5, np.arange(16) + 0.5)
    assert np.allclose(uv[:, 0].numpy(), cols.ravel(), atol=1e-9)
    assert np.allclose(uv[:, 1].numpy(), rows.ravel(), atol=1e-9)
    assert torch.allclose(z, t[:, 0] * z_per_t)


def test_stable_seed_separates_parts():
    seeds = {stable_seed("obj", i, j) for i in range(30) for j in range(30)}
    assert len(seeds) == 900
    assert stable_seed("a", 1) == stable_seed("a", 1)
