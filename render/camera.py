"""The project's one camera convention, shared by the Mitsuba side and the PyTorch side.

* Camera-to-world 4x4 in the OpenGL convention (nerfstudio / instant-ngp ``transforms.json``):
  the camera looks down its local -z axis, +y is up in the image, +x to the right.
* Cameras sit on a sphere of radius :data:`RADIUS` around the origin, look at the origin, world z up.
  At the poles (forward parallel to z) the up vector falls back to +y, so poses stay finite.
* Pinhole intrinsics ``fl_x, fl_y, cx, cy, w, h`` with a 60 degree field of view; pixel (row i,
  column j) has its centre at image coordinates (j + 0.5, i + 0.5).
* Depth is z-depth along the camera axis (distance along -z in camera space).

Functions take and return torch tensors so that poses are differentiable with respect to the
camera position; numpy callers wrap with ``torch.as_tensor``.
"""
from __future__ import annotations

import math

import numpy as np
import torch

from common.protocol import FOV_DEG, RADIUS

# Where figures show a reconstruction from (a three-quarter view from above, the same for every object)
OVERVIEW_DIRECTION = (0.45, -0.5, 0.45)
NEAR, FAR = RADIUS - 0.72, RADIUS + 0.72
_POLE_EPS = 1e-6


def focal_length(resolution: int, fov_deg: float = FOV_DEG) -> float:
    """Focal length in pixels for a square image (110.85 px at 128 px and 60 degrees)."""
    return 0.5 * resolution / math.tan(math.radians(fov_deg) / 2)


def intrinsics(resolution: int, fov_deg: float = FOV_DEG) -> dict[str, float]:
    """nerfstudio-style intrinsics of a square pinhole camera."""
    f = focal_length(resolution, fov_deg)
    return {"fl_x": f, "fl_y": f, "cx": resolution / 2, "cy": resolution / 2,
            "w": resolution, "h": resolution, "camera_angle_x": math.radians(fov_deg)}


def look_at(eye: torch.Tensor, target: torch.Tensor | None = None) -> torch.Tensor:
    """OpenGL camera-to-world matrices looking from ``eye`` at ``target`` with world z up.

    Args:
        eye: (..., 3) camera positions.
        target: (..., 3) points looked at; the origin when None.
    Returns:
        (..., 4, 4) camera-to-world; columns are right, up, back (= -forward), eye.
    """
    if target is None:
        target = torch.zeros_like(eye)
    forward = target - eye
    forward = forward / forward.norm(dim=-1, keepdim=True)
    z_up = torch.tensor([0.0, 0.0, 1.0], dtype=eye.dtype, device=eye.device).expand_as(forward)
    y_up = torch.tensor([0.0, 1.0, 0.0], dtype=eye.dtype, device=eye.device).expand_as(forward)
    right_z = torch.cross(forward, z_up, dim=-1)
    at_pole = right_z.norm(dim=-1, keepdim=True) < _POLE_EPS
    right = torch.where(at_pole, torch.cross(forward, y_up, dim=-1), right_z)
    right = right / right.norm(dim=-1, keepdim=True)
    up = torch.cross(right, forward, dim=-1)
    c2w = torch.zeros(*eye.shape[:-1], 4, 4, dtype=eye.dtype, device=eye.device)
    c2w[..., :3, 0] = right
    c2w[..., :3, 1] = up
    c2w[..., :3, 2] = -forward
    c2w[..., :3, 3] = eye
    c2w[..., 3, 3] = 1.0
    return c2w


def sphere_positions(n: int, seed: int, radius: float = RADIUS) -> np.ndarray:
    """(n, 3) float64 camera positions uniformly distributed on the sphere, deterministic by seed."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    return radius * v / np.linalg.norm(v, axis=1, keepdims=True)


def project_to_sphere(x: torch.Tensor, radius: float = RADIUS) -> torch.Tensor:
    """(..., 3) points moved radially onto the camera sphere."""
    return radius * x / x.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def pixel_directions_camera(resolution: int, fov_deg: float = FOV_DEG,
                            dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """(R, R, 3) unnormalised camera-space directions through pixel centres (z = -1)."""
    f = focal_length(resolution, fov_deg)
    c = torch.arange(resolution, dtype=dtype) + 0.5 - resolution / 2
    rows, cols = torch.meshgrid(c, c, indexing="ij")
    return torch.stack([cols / f, -rows / f, -torch.ones_like(rows)], dim=-1)


def camera_rays(c2w: torch.Tensor, resolution: int, fov_deg: float = FOV_DEG
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """World-space rays through the pixel centres of one camera or a batch of cameras.

    Args:
        c2w: (..., 4, 4) OpenGL camera-to-world.
    Returns:
        origins (..., R*R, 3), unit directions (..., R*R, 3), and ``z_per_t`` (..., R*R): the z-depth
        reached per unit of distance along each ray (so z-depth = t * z_per_t).
    """
    d_cam = pixel_directions_camera(resolution, fov_deg, c2w.dtype).reshape(-1, 3)
    norm = d_cam.norm(dim=-1)
    d_world = (d_cam / norm[:, None]) @ c2w[..., :3, :3].transpose(-1, -2)
    origins = c2w[..., None, :3, 3].expand_as(d_world)
    return origins, d_world, (1.0 / norm).expand(d_world.shape[:-1])


def world_to_camera(points: torch.Tensor, c2w: torch.Tensor) -> torch.Tensor:
    """(..., N, 3) world points -> (..., N, 3) in the camera frame (OpenGL: looking down -z)."""
    w2c = torch.linalg.inv(c2w)
    return points @ w2c[..., :3, :3].transpose(-1, -2) + w2c[..., None, :3, 3]


def camera_to_pixels(p: torch.Tensor, resolution: int, fov_deg: float = FOV_DEG
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., N, 3) camera-frame points -> uv (..., N, 2) (column, row) and z-depth (..., N)."""
    z = -p[..., 2]
    f = focal_length(resolution, fov_deg)
    zs = z.clamp_min(1e-6)
    u = f * p[..., 0] / zs + resolution / 2
    v = -f * p[..., 1] / zs + resolution / 2
    return torch.stack([u, v], dim=-1), z


def project_points(points: torch.Tensor, c2w: torch.Tensor, resolution: int,
                   fov_deg: float = FOV_DEG) -> tuple[torch.Tensor, torch.Tensor]:
    """Project world points into a camera.

    Args:
        points: (..., N, 3) world points; c2w: (..., 4, 4) matching leading dims.
    Returns:
        uv (..., N, 2) pixel coordinates (column, row; pixel centres at +0.5) and
        z (..., N) z-depth (positive in front of the camera).
    """
    return camera_to_pixels(world_to_camera(points, c2w), resolution, fov_deg)


# OpenGL camera frame (+x right, +y up, looking down -z) <-> OpenCV / COLMAP's (+x right, +y down, +z forward)
GL_TO_CV = np.diag([1.0, -1.0, -1.0])


def opengl_from_opencv(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(4, 4) float64 OpenGL camera-to-world of an OpenCV world-to-camera pose (COLMAP's
    ``X_cam = R X_world + t``; R (3, 3), t (3,))."""
    rot, t = np.asarray(rotation, np.float64), np.asarray(translation, np.float64)
    c2w = np.eye(4)
    c2w[:3, :3] = rot.T @ GL_TO_CV
    c2w[:3, 3] = -rot.T @ t
    return c2w


def opencv_from_opengl(c2w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`opengl_from_opencv`: (R (3, 3), t (3,)) float64 of an OpenGL camera-to-world
    whose rotation part is a rotation."""
    c2w = np.asarray(c2w, np.float64)
    rot = GL_TO_CV @ c2w[:3, :3].T
    return rot, -rot @ c2w[:3, 3]


def opengl_to_mitsuba(c2w: np.ndarray) -> np.ndarray:
    """Mitsuba's sensor frame looks down +z with +x to the image's left: flip x and z."""
    return c2w @ np.diag([-1.0, 1.0, -1.0, 1.0])


def overview_c2w() -> np.ndarray:
    """(4, 4) float64 camera-to-world at :data:`OVERVIEW_DIRECTION` on the sphere, looking at the origin."""
    return look_at(project_to_sphere(torch.tensor(OVERVIEW_DIRECTION, dtype=torch.float64))).numpy()
