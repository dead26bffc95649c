"""Gradients of Mitsuba renderings with respect to the camera position.

Mitsuba 3.9 does not differentiate ``sensor.to_world``. We use the equivalent object motion:
the sensor stays at a reference pose C_ref and the object's vertices are moved by
``C_ref @ inverse(C(p))``, where C(p) is the look-at camera at position p (a Dr.Jit variable).
At p = p_ref the motion is the identity, so the rendering is the ordinary one, and its derivative
with respect to p is the derivative of rendering from camera p. Visibility discontinuities
(silhouettes) are handled by the projective-sampling integrators.

Two renderings are offered, each a real capture of the object:
* ``silhouette``: the object is a uniform emitter on black, the image is its anti-aliased mask;
* ``depth``: the object emits its own camera z-depth (a per-vertex attribute, interpolated, which is
  exact on planar triangles) on black: the image is mask * depth, anti-aliased.
"""
from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from render import camera
from render.backend import mitsuba

MODES = ("silhouette", "depth")


def _scene(mesh_ply: str, c2w_ref: np.ndarray, resolution: int, mode: str) -> dict:
    mi = mitsuba()
    to_world = mi.ScalarTransform4f(camera.opengl_to_mitsuba(c2w_ref).tolist())
    obj = {"type": "ply", "filename": mesh_ply, "face_normals": True}
    if mode == "silhouette":
        obj["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": 1.0}}
        obj["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}}
        extra = {}
    elif mode == "depth":
        # emitted radiance = per-vertex z-depth, interpolated: exact z-depth on planar triangles
        obj["emitter"] = {"type": "area", "radiance": {"type": "mesh_attribute", "name": "vertex_depth"}}
        obj["bsdf"] = {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}}
        extra = {}
    else:
        raise ValueError(f"mode {mode!r}: expected one of {MODES}")
    return {"type": "scene", "integrator": {"type": "direct_projective", "sppi": 0},
            "sensor": {"type": "perspective", "fov": camera.FOV_DEG, "fov_axis": "x", "to_world": to_world,
                       "film": {"type": "hdrfilm", "width": resolution, "height": resolution,
                                "pixel_format": "rgb", "rfilter": {"type": "box"}, "sample_border": True},
                       "sampler": {"type": "independent"}},
            "object": obj, **extra}


def _isotropic_copy(mesh_ply: str, folder: str) -> str:
    """Isotropically remeshed copy (sharp features kept) written into ``folder``; returns its path.

    Mitsuba's interpolation of a vertex attribute returned NaN on the long sliver triangles that
    CAD booleans produce; well-shaped triangles avoid that. The geometry is unchanged to ~1e-3.
    Only positions and faces are written (Mitsuba warns about pymeshlab's per-vertex quality).
    """
    import pymeshlab  # pymeshlab is slow to import: loaded only when used
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(mesh_ply)
    ms.meshing_isotropic_explicit_remeshing(iterations=3, targetlen=pymeshlab.PercentageValue(1.5), featuredeg=30)
    out = str(Path(folder) / "isotropic.ply")
    ms.save_current_mesh(out, save_vertex_quality=False, save_face_quality=False, save_vertex_color=False,
                         save_face_color=False)
    return out


class PoseRenderer:
    """Renders an object from camera positions near a reference position, differentiably.

    Args:
        mesh_ply: the object's mesh.
        position_ref: (3,) reference camera position (the sensor is fixed there).
        resolution, mode: image size and rendering (see module docstring).
    """

    def __init__(self, mesh_ply: str, position_ref, resolution: int = 64, mode: str = "silhouette"):
        self.mi = mi = mitsuba()
        import drjit as dr  # Dr.Jit is slow to import: loaded only when used
        self.dr = dr
        self.p_ref = np.asarray(position_ref, dtype=np.float64)
        self.c2w_ref = camera.look_at(torch.as_tensor(self.p_ref)).numpy()
        with tempfile.TemporaryDirectory() as tmp:   # the scene holds the mesh once loaded: no file is left behind
            if mode == "depth":
                mesh_ply = _isotropic_copy(mesh_ply, tmp)
            self.scene = mi.load_dict(_scene(mesh_ply, self.c2w_ref, resolution, mode))
        self.params = mi.traverse(self.scene)
        self.key = "object.vertex_positions"
        self.v0 = dr.unravel(mi.Point3f, self.params[self.key])
        self.mode = mode
        # Same estimator as direct_projective's primal; the projective one sometimes returned NaN
        # pixels in primal-only renders after the vertices moved.
        self.primal_integrator = mi.load_dict({"type": "direct"})
        if mode == "depth":
            shape = self.scene.shapes()[0]
            shape.add_attribute("vertex_depth", 1, dr.zeros(mi.Float, dr.width(self.v0)))
            self.params = mi.traverse(self.scene)
        self.params.keep([self.key] + (["object.vertex_depth"] if mode == "depth" else []))

    def _move_object(self, p) -> None:
        """Vertices <- C_ref @ inverse(C(p)) @ vertices, for a Dr.Jit Array3f position p."""
        dr, mi = self.dr, self.mi
        f = dr.normalize(-p)
        right = dr.cross(f, mi.Vector3f(0, 0, 1))
        # identical pole fallback to render.camera.look_at
        right = dr.select(dr.norm(right) < 1e-6, dr.cross(f, mi.Vector3f(0, 1, 0)), right)
        right = dr.normalize(right)
        up = dr.cross(right, f)
        q = self.v0 - p
        lx, ly, lz = dr.dot(right, q), dr.dot(up, q), dr.dot(-f, q)
        R = self.c2w_ref
        new = mi.Point3f(*(float(R[k, 3]) + lx * float(R[k, 0]) + ly * float(R[k, 1]) + lz * float(R[k, 2])
                           for k in range(3)))
        self.params[self.key] = dr.ravel(new)
        if self.mode == "depth":  # z-depth of the moved vertices seen from the fixed sensor
            forward = -R[:3, 2]
            self.params["object.vertex_depth"] = sum((new[k] - float(R[k, 3])) * float(forward[k]) for k in range(3))
        self.params.update()

    def render(self, position, spp: int, seed: int = 0):
        """Primal rendering (no gradient) from ``position``: (R, R, 3) numpy array."""
        p = self.mi.Point3f(*map(float, position))
        self._move_object(p)
        img = self.mi.render(self.scene, self.params, integrator=self.primal_integrator, spp=spp, seed=seed)
        return np.asarray(img)

    def loss_and_grad(self, loss_fn: Callable, position=None, spp: int = 64, spp_grad: int | None = None,
                      seed: int = 0) -> tuple[float, np.ndarray]:
        """Value and gradient of ``loss_fn(image)`` with respect to the camera position.

        Args:
            loss_fn: maps a Dr.Jit TensorXf (R, R, 3) image to a scalar Float.
            position: (3,) where to differentiate; the reference position by default.
        Returns:
            (loss, (3,) gradient dloss/dposition).
        """
        dr, mi = self.dr, self.mi
        position = self.p_ref if position is None else np.asarray(position, dtype=np.float64)
        p = mi.Point3f(*map(float, position))
        dr.enable_grad(p)
        self._move_object(p)
        img = mi.render(self.scene, self.params, spp=spp, spp_grad=spp_grad or spp, seed=seed)
        loss = loss_fn(img)
        dr.backward(loss)
        g = dr.grad(p)
        return _scalar(loss), np.array([g.x[0], g.y[0], g.z[0]], dtype=np.float64)


def _scalar(x) -> float:
    return float(np.asarray(x).reshape(-1)[0])


def finite_difference(renderer: PoseRenderer, loss_fn: Callable, position=None, eps: float = 0.01,
                      spp: int = 256, seed: int = 0) -> np.ndarray:
    """(3,) central finite differences of the same loss (same seed on both sides)."""
    mi = renderer.mi
    position = renderer.p_ref if position is None else np.asarray(position, dtype=np.float64)
    grad = np.zeros(3)
    for k in range(3):
        vals = []
        for s in (+1, -1):
            q = position.copy()
            q[k] += s * eps
            img = mi.TensorXf(renderer.render(q, spp=spp, seed=seed))
            vals.append(_scalar(loss_fn(img)))
        grad[k] = (vals[0] - vals[1]) / (2 * eps)
    return grad


def mse_to(target: np.ndarray) -> Callable:
    """Loss factory: mean squared difference to a fixed (R, R, 3) target image."""
    def loss(img):
        mi = mitsuba()
        import drjit as dr  # Dr.Jit is slow to import: loaded only when used
        return dr.mean(dr.square(img - mi.TensorXf(np.ascontiguousarray(target, dtype=np.float32))), axis=None)
    return loss


def weighted_sum(weights: np.ndarray) -> Callable:
    """Loss factory: sum over pixels of image * weights (R, R), normalised by pixel count."""
    def loss(img):
        mi = mitsuba()
        import drjit as dr  # Dr.Jit is slow to import: loaded only when used
        w = np.repeat(np.asarray(weights, np.float32)[..., None], 3, -1)
        return dr.mean(img * mi.TensorXf(np.ascontiguousarray(w)), axis=None)
    return loss
