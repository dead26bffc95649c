"""Exact ground-truth occupancy of a watertight mesh on the 128^3 grid over the cube.

A grid point is inside iff a ray from it crosses the surface an odd number of times. We cast one
ray per grid column along an axis (Mitsuba's intersector), collect every crossing, and count the
crossings below each grid point: one ray decides a whole column. Doing so along x, y and z and
taking the majority makes the result robust to a ray grazing an edge or a vertex exactly.
"""
from __future__ import annotations

import numpy as np

from common.files import reading, writing
from common.hashing import stable_seed
from common.protocol import CUBE_HALF
from render.backend import mitsuba

GRID = 128
MAX_CROSSINGS = 64
_STEP = 1e-6


def grid_coords(n: int = GRID) -> np.ndarray:
    """(n,) coordinates of grid cells: k / (n-1) * 0.8 - 0.4."""
    return np.linspace(-CUBE_HALF, CUBE_HALF, n)


def _ray_hits(scene, mi, origins: np.ndarray, axis: int) -> np.ndarray:
    """(M, H) coordinates along ``axis`` of every surface crossing of rays from ``origins`` in the
    +axis direction (inf padding), H <= MAX_CROSSINGS."""
    m = len(origins)
    direction = np.zeros((3, m), dtype=np.float32)
    direction[axis] = 1.0
    d = mi.Vector3f(*direction)
    hits = np.full((MAX_CROSSINGS, m), np.inf)
    pos = origins[:, axis].astype(np.float64).copy()
    o = origins.astype(np.float64).copy()
    active = np.ones(m, dtype=bool)
    for k in range(MAX_CROSSINGS):
        o[:, axis] = pos
        si = scene.ray_intersect(mi.Ray3f(mi.Point3f(*o.T.astype(np.float32)), d))
        valid = np.asarray(si.is_valid(), dtype=bool) & active
        if not valid.any():
            break
        hit_pos = pos + np.asarray(si.t, dtype=np.float64)
        hits[k, valid] = hit_pos[valid]
        pos = np.where(valid, hit_pos + _STEP, pos)
        active = valid
    used = max(1, int(np.isfinite(hits).any(axis=1).sum()))  # rows that saw any crossing
    return hits[:used].T


def _crossings(scene, mi, axis: int, n: int) -> np.ndarray:
    """(n, n, H) crossing coordinates along ``axis`` for the grid columns parallel to it."""
    c = grid_coords(n)
    a, b = np.meshgrid(c, c, indexing="ij")
    other = [k for k in range(3) if k != axis]
    origin = np.zeros((n * n, 3))
    origin[:, other[0]], origin[:, other[1]] = a.ravel(), b.ravel()
    origin[:, axis] = -1.0
    hits = _ray_hits(scene, mi, origin, axis)
    return hits.reshape(n, n, hits.shape[1])


def points_inside(scene, points: np.ndarray) -> np.ndarray:
    """(M,) bool exact inside test of arbitrary points: parity of the crossings of rays from each
    point along +x, +y and +z, majority vote."""
    mi = mitsuba()
    votes = sum((np.isfinite(_ray_hits(scene, mi, points, axis)).sum(1) % 2 == 1).astype(np.uint8)
                for axis in range(3))
    return votes >= 2


def occupancy_grid(scene, n: int = GRID) -> np.ndarray:
    """(n, n, n) bool occupancy indexed [ix, iy, iz] at :func:`grid_coords`, for a Mitsuba scene
    whose only shape is the watertight object."""
    mi = mitsuba()
    c = grid_coords(n)
    votes = np.zeros((n, n, n), dtype=np.uint8)
    for axis in range(3):
        hits = _crossings(scene, mi, axis, n)                       # (n, n, H): columns x other axes
        count = (hits[:, :, None, :] < c[None, None, :, None]).sum(-1)  # (n, n, n): crossings below
        inside = (count % 2 == 1)
        votes += np.moveaxis(inside, 2, axis).astype(np.uint8)      # put the ray axis back in place
    return votes >= 2


def uniform_points(object_id: str, n: int) -> np.ndarray:
    """(n, 3) uniform points in the cube, seeded per object (the same for every method)."""
    rng = np.random.default_rng(stable_seed(object_id, "iou-points"))
    return rng.uniform(-CUBE_HALF, CUBE_HALF, size=(n, 3))


def save_occupancy(path, occ: np.ndarray) -> None:
    """Bit-packed, compressed .npz with the grid's shape and bounds."""
    with writing(path):
        np.savez_compressed(path, bits=np.packbits(occ.ravel()), shape=np.array(occ.shape),
                            bounds=np.array([-CUBE_HALF, CUBE_HALF]))


def load_occupancy(path) -> np.ndarray:
    """(n, n, n) bool grid written by :func:`save_occupancy`; a ``FileError`` naming ``path`` when it is
    missing, truncated or not such a grid."""
    with reading(path, "an occupancy grid (.npz)"), np.load(path) as z:
        shape = tuple(int(s) for s in z["shape"])
        return np.unpackbits(z["bits"], count=int(np.prod(shape))).reshape(shape).astype(bool)
