"""Mitsuba 3 captures: path-traced RGB of a specular object, and exact mask / depth / normals.

The scene is plain data (:func:`scene_dict`). RGB is path traced, by one of two integrators with
the same expected image (checked against each other in the tests):

* ``path``: Mitsuba's ``path`` integrator through :func:`mitsuba.render` (max depth 2: direct light
  of the sun and the sky, multiple importance sampled, one emitter chosen per sample);
* ``direct``: the same light transport written as one Dr.Jit kernel over Mitsuba's scene, sensor
  and BSDF — every sample sends a shadow ray to the (delta) sun and samples the BSDF towards the
  constant sky, which a shadow test then accepts or rejects; pixels are box-filtered sample means.
  No MIS and no emitter choice are needed for these two lights, so it does less work per sample
  and has less noise.

Mask, depth and normals come from one ray per pixel through the pixel centre intersected with
:meth:`Scene.ray_intersect`, so they are exact (not averaged over the pixel footprint).
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass

import numpy as np
import torch

from render import camera
from render.backend import mitsuba

BACKGROUND_DEPTH = 0.0  # depth value written where the pixel's centre ray misses the object


@dataclass(frozen=True)
class CaptureConfig:
    resolution: int = 128
    spp: int = 16
    # direct light incl. specular reflection of lights and sky; 3+ adds interreflections at ~1.4x cost
    max_depth: int = 2
    roughness: float = 0.08           # GGX alpha of the rough-plastic coating (specular)
    diffuse: tuple = (0.22, 0.28, 0.40)
    environment: float = 1.0          # constant white environment: the white background
    sun_irradiance: float = 3.0
    sun_direction: tuple = (-0.4, -0.3, -1.0)
    integrator: str = "path"          # "path" (mitsuba.render) or "direct" (same expectation, faster); see module doc


def scene_dict(mesh_ply: str, cfg: CaptureConfig, c2w: np.ndarray | None = None) -> dict:
    """Mitsuba scene description: the object, a specular material, fixed lights, one camera."""
    mi = mitsuba()
    c2w = camera.look_at(torch.tensor([camera.RADIUS, 0.0, 0.0], dtype=torch.float64)).numpy() if c2w is None else c2w
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": cfg.max_depth},
        "sensor": {
            "type": "perspective", "fov": camera.FOV_DEG, "fov_axis": "x",
            "near_clip": 0.01, "far_clip": 10.0,
            "to_world": mi.ScalarTransform4f(camera.opengl_to_mitsuba(c2w).tolist()),
            "film": {"type": "hdrfilm", "width": cfg.resolution, "height": cfg.resolution,
                     "pixel_format": "rgb", "rfilter": {"type": "box"}},
            "sampler": {"type": "independent", "sample_count": cfg.spp},
        },
        "object": {
            "type": "ply", "filename": mesh_ply, "face_normals": True,
            "bsdf": {"type": "roughplastic", "distribution": "ggx", "alpha": cfg.roughness,
                     "diffuse_reflectance": {"type": "rgb", "value": list(cfg.diffuse)}},
        },
        "environment": {"type": "constant", "radiance": {"type": "rgb", "value": cfg.environment}},
        "sun": {"type": "directional", "direction": list(cfg.sun_direction),
                "irradiance": {"type": "rgb", "value": cfg.sun_irradiance}},
    }


def linear_to_srgb8(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) linear radiance -> uint8 sRGB (clipped)."""
    x = np.clip(rgb, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(s * 255).astype(np.uint8)


class Capturer:
    """Renders views of one object; the scene is loaded once and only the camera moves."""

    def __init__(self, mesh_ply: str, cfg: CaptureConfig = CaptureConfig()):
        if cfg.integrator not in ("path", "direct"):
            raise ValueError(f"integrator {cfg.integrator!r}: expected 'path' or 'direct'")
        if cfg.integrator == "direct" and cfg.max_depth != 2:
            raise ValueError(f"integrator 'direct' is the max_depth=2 light transport; max_depth={cfg.max_depth} needs 'path'")
        self.mi = mitsuba()
        self.cfg = cfg
        self.scene = self.mi.load_dict(scene_dict(mesh_ply, cfg))
        self.params = self.mi.traverse(self.scene)

    def rgb(self, c2w: np.ndarray, seed: int, spp: int | None = None) -> np.ndarray:
        """(R, R, 3) float32 linear RGB for an OpenGL camera-to-world, with ``spp`` samples per pixel
        (default: the config's; fewer give a noisier image of the same expectation, faster)."""
        spp = self.cfg.spp if spp is None else spp
        if spp < 1:
            raise ValueError(f"spp {spp}: expected at least 1")
        self.params["sensor.to_world"] = self.mi.Transform4f(camera.opengl_to_mitsuba(c2w).tolist())
        self.params.update()
        if self.cfg.integrator == "direct":
            return self._direct(seed % (2 ** 31), spp)
        img = self.mi.render(self.scene, spp=spp, seed=seed % (2 ** 31))
        return np.asarray(img, dtype=np.float32)[..., :3]

    def _direct(self, seed: int, spp: int) -> np.ndarray:
        """The ``direct`` integrator (module doc): (R, R, 3) float32 linear RGB of the current sensor."""
        mi, cfg = self.mi, self.cfg
        import drjit as dr  # Dr.Jit is slow to import: loaded only when used
        R = cfg.resolution
        sensor = self.scene.sensors()[0]
        n = R * R * spp
        pixel = dr.arange(mi.UInt32, n) // spp                  # spp consecutive samples per pixel
        sampler = sensor.sampler().clone()
        sampler.seed(seed, n)
        film_pos = mi.Point2f((mi.Float(pixel % R) + sampler.next_1d()) / R,
                              (mi.Float(pixel // R) + sampler.next_1d()) / R)
        ray, _ = sensor.sample_ray(0.0, 0.5, film_pos, mi.Point2f(0.5))  # pinhole: the aperture sample is unused
        si = self.scene.ray_intersect(ray)
        hit = si.is_valid()
        bsdf, ctx = si.bsdf(ray), mi.BSDFContext()
        sun = np.asarray(cfg.sun_direction, np.float64)
        to_sun = mi.Vector3f(*[float(v) for v in -sun / np.linalg.norm(sun)])
        sun_f = bsdf.eval(ctx, si, si.to_local(to_sun), hit)     # BSDF x cosine
        facing = hit & dr.any(sun_f > 0)                         # no shadow ray where the BSDF is 0 anyway
        sunlit = facing & ~self.scene.ray_test(si.spawn_ray(to_sun), facing)
        radiance = dr.select(sunlit, sun_f * cfg.sun_irradiance, 0.0)
        bs, weight = bsdf.sample(ctx, si, sampler.next_1d(), sampler.next_2d(), hit)  # BSDF x cosine / pdf
        towards = hit & dr.any(weight > 0)
        sky = towards & ~self.scene.ray_test(si.spawn_ray(si.to_world(bs.wo)), towards)
        radiance += dr.select(sky, weight * cfg.environment, 0.0)
        radiance = dr.select(hit, radiance, mi.Color3f(cfg.environment))
        dr.eval(radiance)                                        # one kernel for all three channels
        img = np.stack([np.asarray(dr.block_sum(c, spp)) for c in (radiance.x, radiance.y, radiance.z)], -1) / spp
        return img.reshape(R, R, 3).astype(np.float32)

    def geometry(self, c2ws: np.ndarray) -> dict[str, np.ndarray]:
        """Exact per-pixel geometry of V cameras from their pixel-centre rays.

        Args:
            c2ws: (V, 4, 4) OpenGL camera-to-world.
        Returns:
            mask (V, R, R) bool, depth (V, R, R) float32 z-depth (BACKGROUND_DEPTH off the object),
            normal (V, R, R, 3) float32 world-space geometric normals (0 off the object).
        """
        R = self.cfg.resolution
        o, d, z_per_t = camera.camera_rays(torch.as_tensor(np.asarray(c2ws), dtype=torch.float64), R)
        return self.cast(o.reshape(-1, 3).numpy(), d.reshape(-1, 3).numpy(), z_per_t.reshape(-1).numpy(),
                         (len(c2ws), R, R))

    def cast(self, o: np.ndarray, d: np.ndarray, z_per_t: np.ndarray, shape: tuple) -> dict[str, np.ndarray]:
        mi = self.mi
        ray = mi.Ray3f(mi.Point3f(*o.T.astype(np.float32)), mi.Vector3f(*d.T.astype(np.float32)))
        import drjit as dr  # Dr.Jit is slow to import: loaded only when used
        si = self.scene.ray_intersect(ray, mi.RayFlags.Minimal, False)  # t, position, geometric normal
        valid = si.is_valid()
        dr.eval(valid, si.t, si.n)                               # one intersection kernel, not one per output
        hit = np.asarray(valid, dtype=bool)
        t = np.where(hit, np.asarray(si.t, dtype=np.float64), 0.0)
        depth = np.where(hit, t * z_per_t, BACKGROUND_DEPTH).astype(np.float32)
        n = np.stack([np.asarray(c) for c in (si.n.x, si.n.y, si.n.z)], -1) * hit[:, None]
        return {"mask": hit.reshape(shape), "depth": depth.reshape(shape),
                "normal": n.astype(np.float32).reshape(*shape, 3)}


def mesh_image(mesh, cfg: CaptureConfig, c2w: np.ndarray, seed: int = 0) -> np.ndarray:
    """(R, R, 3) uint8 sRGB capture of a ``trimesh.Trimesh`` (e.g. a reconstruction's marching-cubes
    mesh) under the dataset's material and light, for figures."""
    with tempfile.TemporaryDirectory() as tmp:
        ply = os.path.join(tmp, "mesh.ply")
        mesh.export(ply)
        return linear_to_srgb8(Capturer(ply, cfg).rgb(c2w, seed))
