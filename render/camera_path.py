"""A hand-held camera path like CO3D's: a ring around the top of the object.

The paper (section 4) describes CO3D's videos: the camera moves "on a small ring around the top of
the object", with "highly variable camera distances". :func:`ring_path` makes such a path for one
sequence, deterministic by seed: the azimuth sweeps most of a circle, the elevation stays in a band
above the object and wanders slowly, the distance swells and shrinks, every frame carries a little
hand-held shake (position and roll), and the look-at point drifts around the object's centre.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from render import camera


@dataclass(frozen=True)
class RingPathConfig:
    """The ranges a sequence's path is drawn from (angles in degrees, lengths in the object's units:
    the object fits the cube [-0.4, 0.4]^3)."""
    frames: int = 100
    sweep: tuple[float, float] = (300.0, 360.0)      # azimuth covered by the whole video
    elevation: tuple[float, float] = (20.0, 45.0)    # the ring's height above the horizon
    elevation_wander: float = 8.0                    # slow up-and-down of the hand
    distance: tuple[float, float] = (1.0, 1.3)      # mean camera distance of a video
    distance_swell: float = 0.15                     # relative, the slow in-and-out
    shake: float = 0.008                             # per-frame position jitter
    roll: float = 2.0                                # per-frame roll jitter
    drift: float = 0.04                              # how far the look-at point wanders


def _smooth_noise(rng: np.random.Generator, n: int, waves: int = 3) -> np.ndarray:
    """(n,) a smooth random curve in about [-1, 1]: a few low-frequency sines of random phase."""
    s = np.linspace(0.0, 1.0, n)
    out = sum(np.sin(2 * np.pi * (k + 1) * s + rng.uniform(0, 2 * np.pi)) / (k + 1) for k in range(waves))
    return out / sum(1.0 / (k + 1) for k in range(waves))


def ring_path(seed: int, cfg: RingPathConfig = RingPathConfig()) -> np.ndarray:
    """(frames, 4, 4) float64 OpenGL camera-to-world matrices of one video, in the object's frame
    (world z up)."""
    rng = np.random.default_rng(seed)
    n = cfg.frames
    start = rng.uniform(0, 2 * np.pi)
    azimuth = start + np.radians(rng.uniform(*cfg.sweep)) * np.linspace(0.0, 1.0, n, endpoint=False)
    elevation = np.radians(rng.uniform(*cfg.elevation) + cfg.elevation_wander * _smooth_noise(rng, n))
    distance = rng.uniform(*cfg.distance) * (1 + cfg.distance_swell * _smooth_noise(rng, n))
    eye = distance[:, None] * np.stack([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                                        np.sin(elevation)], -1)
    eye += rng.normal(scale=cfg.shake, size=eye.shape)
    target = cfg.drift * np.stack([_smooth_noise(rng, n) for _ in range(3)], -1)
    c2w = camera.look_at(torch.as_tensor(eye), torch.as_tensor(target)).numpy()
    roll = np.radians(rng.normal(scale=cfg.roll, size=n))
    spin = np.zeros((n, 4, 4))
    spin[:, 0, 0] = spin[:, 1, 1] = np.cos(roll)
    spin[:, 0, 1], spin[:, 1, 0] = -np.sin(roll), np.sin(roll)
    spin[:, 2, 2] = spin[:, 3, 3] = 1.0
    return c2w @ spin       # roll about the camera's own viewing axis
