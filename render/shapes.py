"""Procedural CAD-like mechanical parts, watertight by construction (manifold3d booleans).

Each family draws its dimensions and features from a numpy Generator, so a part is a pure
function of its seed. Parts are finally rotated at random (ABC parts come in any orientation)
and returned as a ``trimesh.Trimesh``; normalisation into the cube happens in :mod:`render.meshes`.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh
from manifold3d import Manifold

SEGMENTS = 48


def _box(sx: float, sy: float, sz: float, at=(0.0, 0.0, 0.0)) -> Manifold:
    return Manifold.cube([sx, sy, sz], True).translate(list(at))


def _cyl(h: float, r: float, at=(0.0, 0.0, 0.0), axis: str = "z", segments: int = SEGMENTS) -> Manifold:
    c = Manifold.cylinder(h, r, r, segments, True)
    if axis == "x":
        c = c.rotate([0.0, 90.0, 0.0])
    elif axis == "y":
        c = c.rotate([90.0, 0.0, 0.0])
    return c.translate(list(at))


def _slot(length: float, r: float, h: float, at=(0.0, 0.0, 0.0), angle: float = 0.0) -> Manifold:
    """Stadium-shaped slot along x (rotated by ``angle`` degrees about z)."""
    ends = _cyl(h, r, (-length / 2, 0, 0)) + _cyl(h, r, (length / 2, 0, 0))
    return (ends + _box(length, 2 * r, h)).rotate([0.0, 0.0, angle]).translate(list(at))


def _union(parts: list[Manifold]) -> Manifold:
    return Manifold.batch_boolean(parts, _OP_ADD) if len(parts) > 1 else parts[0]


try:  # manifold3d exposes its boolean op enum under different names across versions
    from manifold3d import OpType
    _OP_ADD = OpType.Add
except ImportError:  # pragma: no cover
    _OP_ADD = 0


def plate_with_holes(rng: np.random.Generator) -> Manifold:
    sx, sy, t = rng.uniform(0.6, 1.0), rng.uniform(0.3, 0.8), rng.uniform(0.05, 0.15)
    plate = _box(sx, sy, t)
    nx, ny = rng.integers(1, 4), rng.integers(1, 3)
    r = rng.uniform(0.02, min(sx / nx, sy / ny) * 0.3)
    holes = [_cyl(t * 2, r, ((i + 0.5) / nx * sx - sx / 2, (j + 0.5) / ny * sy - sy / 2, 0))
             for i in range(nx) for j in range(ny)]
    part = plate - _union(holes)
    if rng.random() < 0.5:  # chamfer-like corner cut
        part = part - _box(0.2, 0.2, t * 2, (sx / 2, sy / 2, 0)).rotate([0, 0, 0])
    return part


def slotted_plate(rng: np.random.Generator) -> Manifold:
    sx, sy, t = rng.uniform(0.6, 1.0), rng.uniform(0.4, 0.8), rng.uniform(0.06, 0.14)
    part = _box(sx, sy, t)
    for k in range(int(rng.integers(1, 4))):
        r = rng.uniform(0.02, 0.05)
        length = rng.uniform(0.1, sx * 0.5)
        y = (k + 0.5) / 3.0 * sy - sy / 2
        part = part - _slot(length, r, t * 2, (rng.uniform(-0.1, 0.1), y, 0), rng.uniform(-20, 20))
    if rng.random() < 0.6:  # a raised boss
        part = part + _cyl(t * 2, rng.uniform(0.05, 0.12), (sx * 0.3, 0, t))
    return part


def l_bracket(rng: np.random.Generator) -> Manifold:
    a, b, w, t = rng.uniform(0.4, 0.8), rng.uniform(0.3, 0.7), rng.uniform(0.2, 0.5), rng.uniform(0.05, 0.12)
    base = _box(a, w, t, (a / 2, 0, t / 2))
    wall = _box(t, w, b, (t / 2, 0, b / 2))
    part = base + wall
    if rng.random() < 0.7:  # triangular gusset: a rotated box clipped by the corner
        g = rng.uniform(0.1, min(a, b) * 0.6)
        gusset = _box(g * 1.4, t * 0.8, g * 1.4).rotate([0, 45, 0]).translate([t, 0, t])
        part = part + (gusset ^ _box(g, w, g, (t + g / 2, 0, t + g / 2)))
    r = rng.uniform(0.02, 0.05)
    part = part - _cyl(t * 3, r, (a * 0.7, 0, t / 2))
    part = part - _cyl(t * 3, r, (t / 2, 0, b * 0.7), axis="x")
    return part.translate([-a / 2, 0, -b / 2])


def flange(rng: np.random.Generator) -> Manifold:
    R, t = rng.uniform(0.3, 0.5), rng.uniform(0.05, 0.12)
    hub_r, hub_h = R * rng.uniform(0.3, 0.6), rng.uniform(0.1, 0.4)
    part = _cyl(t, R, (0, 0, t / 2)) + _cyl(hub_h, hub_r, (0, 0, t + hub_h / 2 - 0.001))
    part = part - _cyl(3 * (t + hub_h), hub_r * rng.uniform(0.4, 0.8))
    n = int(rng.integers(3, 9))
    rb, hr = (R + hub_r) / 2, rng.uniform(0.015, (R - hub_r) * 0.3)
    holes = [_cyl(3 * t, hr, (rb * np.cos(2 * np.pi * k / n), rb * np.sin(2 * np.pi * k / n), t / 2))
             for k in range(n)]
    return part - _union(holes)


def stepped_shaft(rng: np.random.Generator) -> Manifold:
    steps = int(rng.integers(2, 5))
    z, parts, radii = 0.0, [], []
    for _ in range(steps):
        h, r = rng.uniform(0.15, 0.4), rng.uniform(0.06, 0.2)
        parts.append(_cyl(h + 0.002, r, (0, 0, z + h / 2)))
        radii.append(r)
        z += h
    part = _union(parts)
    if rng.random() < 0.8:  # keyway on the thinnest step
        r = min(radii)
        part = part - _box(r * 0.5, r * 2.5, z * 0.4, (0, r, z * rng.uniform(0.3, 0.7)))
    if rng.random() < 0.5:  # cross hole
        part = part - _cyl(1.0, min(radii) * 0.3, (0, 0, z * 0.2), axis="x")
    return part.translate([0, 0, -z / 2])


def ribbed_housing(rng: np.random.Generator) -> Manifold:
    sx, sy, sz, wall = rng.uniform(0.5, 0.9), rng.uniform(0.4, 0.8), rng.uniform(0.2, 0.5), rng.uniform(0.03, 0.07)
    part = _box(sx, sy, sz) - _box(sx - 2 * wall, sy - 2 * wall, sz, (0, 0, wall))
    n = int(rng.integers(2, 6))
    ribs = [_box(wall * 0.8, sy - wall, sz * rng.uniform(0.4, 0.9), ((k + 1) / (n + 1) * sx - sx / 2, 0, 0))
            for k in range(n)]
    part = part + _union(ribs)
    if rng.random() < 0.6:  # mounting ears with holes
        for s in (-1, 1):
            ear = _box(0.12, 0.12, wall * 1.5, (s * (sx / 2 + 0.05), 0, -sz / 2 + wall))
            part = part + ear - _cyl(0.2, 0.025, (s * (sx / 2 + 0.06), 0, -sz / 2 + wall))
    return part


def spur_gear(rng: np.random.Generator) -> Manifold:
    R, t, teeth = rng.uniform(0.25, 0.45), rng.uniform(0.06, 0.2), int(rng.integers(8, 24))
    tooth_w, tooth_h = 2 * np.pi * R / teeth * 0.5, rng.uniform(0.03, 0.07)
    body = _cyl(t, R, segments=96)
    teeth_m = [_box(tooth_h * 2, tooth_w, t, (R, 0, 0)).rotate([0, 0, 360.0 * k / teeth]) for k in range(teeth)]
    part = body + _union(teeth_m)
    part = part - _cyl(3 * t, R * rng.uniform(0.15, 0.35))
    if rng.random() < 0.5:  # lightening holes
        n, rr = int(rng.integers(3, 7)), R * 0.15
        part = part - _union([_cyl(3 * t, rr, (R * 0.6 * np.cos(2 * np.pi * k / n), R * 0.6 * np.sin(2 * np.pi * k / n), 0))
                              for k in range(n)])
    return part


def pipe_tee(rng: np.random.Generator) -> Manifold:
    L, r, wall = rng.uniform(0.6, 1.0), rng.uniform(0.08, 0.18), rng.uniform(0.02, 0.05)
    branch_l = rng.uniform(0.25, 0.5)
    outer = _cyl(L, r, axis="x") + _cyl(branch_l, r * rng.uniform(0.6, 1.0), (0, 0, branch_l / 2))
    inner = _cyl(L + 0.1, r - wall, axis="x") + _cyl(branch_l + 0.1, r * 0.6 - wall * 0.5, (0, 0, branch_l / 2))
    part = outer - inner
    if rng.random() < 0.7:  # end flanges
        for s in (-1, 1):
            part = part + (_cyl(wall * 2, r * 1.5, (s * (L / 2 - wall), 0, 0), axis="x")
                           - _cyl(wall * 3, r - wall, (s * (L / 2 - wall), 0, 0), axis="x"))
    return part


def u_channel(rng: np.random.Generator) -> Manifold:
    L, w, h, t = rng.uniform(0.6, 1.0), rng.uniform(0.2, 0.5), rng.uniform(0.15, 0.4), rng.uniform(0.03, 0.08)
    part = _box(L, w, h) - _box(L + 0.1, w - 2 * t, h, (0, 0, t))
    for k in range(int(rng.integers(0, 4))):
        part = part - _cyl(2 * t + 0.02, rng.uniform(0.02, 0.04), ((k + 0.5) / 4 * L - L / 2, 0, -h / 2 + t / 2))
    return part


def pillow_block(rng: np.random.Generator) -> Manifold:
    bx, by, bz = rng.uniform(0.6, 0.9), rng.uniform(0.2, 0.35), rng.uniform(0.06, 0.12)
    boss_r = rng.uniform(0.12, 0.22)
    part = _box(bx, by, bz, (0, 0, bz / 2)) + _cyl(by, boss_r, (0, 0, bz + boss_r * 0.6), axis="y")
    part = part + _box(boss_r * 2, by, boss_r * 0.6 + bz, (0, 0, (boss_r * 0.6 + bz) / 2))
    part = part - _cyl(by * 2, boss_r * rng.uniform(0.4, 0.7), (0, 0, bz + boss_r * 0.6), axis="y")
    for s in (-1, 1):
        part = part - _slot(0.06, 0.02, bz * 3, (s * bx * 0.38, 0, bz / 2), 0)
    return part


def hex_nut(rng: np.random.Generator) -> Manifold:
    R, t = rng.uniform(0.25, 0.45), rng.uniform(0.12, 0.35)
    part = Manifold.cylinder(t, R, R, 6, True) - _cyl(2 * t, R * rng.uniform(0.35, 0.6))
    if rng.random() < 0.5:  # washer face
        part = part + (_cyl(t * 0.2, R * 0.85, (0, 0, t / 2 + t * 0.09)) - _cyl(t, R * 0.5))
    return part


FAMILIES: dict[str, Callable[[np.random.Generator], Manifold]] = {
    f.__name__: f for f in (plate_with_holes, slotted_plate, l_bracket, flange, stepped_shaft,
                            ribbed_housing, spur_gear, pipe_tee, u_channel, pillow_block, hex_nut)
}


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """(3, 3) uniformly random rotation (from a normalised quaternion)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return trimesh.transformations.quaternion_matrix(q)[:3, :3]


def make_part(seed: int, family: str | None = None) -> tuple[trimesh.Trimesh, str]:
    """Build one CAD-like part; returns (mesh, family name). Deterministic by seed."""
    rng = np.random.default_rng(seed)
    names = sorted(FAMILIES)
    name = family or names[int(rng.integers(len(names)))]
    solid = FAMILIES[name](rng)
    mesh = solid.to_mesh()
    verts = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    verts = verts @ random_rotation(rng).T
    return trimesh.Trimesh(verts, faces, process=True), name
