"""Procedural CAD-like mechanical parts, watertight by construction (manifold3d booleans).

Each family draws its dimensions and features from a numpy Generator, so a part is a pure
function of its seed. Parts are finally rotated at random (ABC parts come in any orientation)
and returned as a ``trimesh.Trimesh``; normalisation into the cube happens in :mod:`render.meshes`.
"""
from __future__ import annotations

from argparse import ArgumentTypeError
from collections.abc import Callable

import numpy as np
import trimesh
from manifold3d import CrossSection, JoinType, Manifold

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


# ----------------------------------------------------------------------------- the wider set
# Families of the operations CAD parts are made of beyond boxes and cylinders: revolved profiles,
# sweeps along curves, lofts between sections, shells and thin walls, fillets and chamfers, blind and
# counterbored holes, patterns, assemblies of fused bodies and large concavities.


def _polygon(points) -> CrossSection:
    return CrossSection([np.asarray(points, dtype=np.float64).tolist()])


def _revolve(profile: list[tuple[float, float]], segments: int = SEGMENTS) -> Manifold:
    """A solid of revolution about z from a closed (r, z) profile with r >= 0."""
    return Manifold.revolve(_polygon(profile), segments)


def _rounded_rect(sx: float, sy: float, r: float) -> CrossSection:
    """A sx x sy rectangle centred at the origin with its corners filleted at radius r."""
    r = min(r, 0.49 * min(sx, sy))
    core = CrossSection.square([sx - 2 * r, sy - 2 * r], True)
    return core.offset(r, JoinType.Round, 2.0, 24) if r > 0 else CrossSection.square([sx, sy], True)


def _extrude(section: CrossSection, h: float, z0: float = 0.0, **kw) -> Manifold:
    return Manifold.extrude(section, h, **kw).translate([0.0, 0.0, z0])


def _chamfered_slab(section: CrossSection, h: float, c: float) -> Manifold:
    """An extruded section whose top and bottom edges are chamfered by c (a hull of three slabs)."""
    inner = section.offset(-c, JoinType.Miter)
    eps = 1e-3
    return Manifold.batch_hull([_extrude(inner, eps, -h / 2), _extrude(section, h - 2 * c, -h / 2 + c),
                                _extrude(inner, eps, h / 2 - eps)])


def revolved_knob(rng: np.random.Generator) -> Manifold:
    """A turned part (knob, spindle, vase): a random stepped and tapered profile revolved, bored through."""
    z, r, prof = 0.0, rng.uniform(0.1, 0.25), [(0.0, 0.0)]
    for _ in range(int(rng.integers(3, 7))):
        prof.append((r, z))
        z += rng.uniform(0.06, 0.2)
        r = float(np.clip(r * rng.uniform(0.6, 1.5), 0.05, 0.35))
        prof.append((r, z))
    prof.append((0.0, z))
    part = _revolve(prof)
    if rng.random() < 0.6:
        part = part - _cyl(3 * z, min(x for x, _ in prof[1:-1]) * rng.uniform(0.3, 0.6), (0, 0, z / 2))
    return part.translate([0, 0, -z / 2])


def deep_cup(rng: np.random.Generator) -> Manifold:
    """A cup, bowl or housing can: a revolved shell with a deep cavity (a large concavity)."""
    R, h, wall = rng.uniform(0.2, 0.4), rng.uniform(0.3, 0.8), rng.uniform(0.02, 0.06)
    taper = rng.uniform(0.7, 1.0)
    outer = [(0.0, 0.0), (R * taper, 0.0), (R, h), (0.0, h)]
    inner = [(0.0, wall * 2), (R * taper - wall, wall * 2), (R - wall, h + 0.01), (0.0, h + 0.01)]
    part = _revolve(outer, 64) - _revolve(inner, 64)
    if rng.random() < 0.6:   # a rim flange
        part = part + (_cyl(wall * 2, R * 1.25, (0, 0, h - wall), segments=64) - _cyl(wall * 5, R - wall, (0, 0, h)))
    if rng.random() < 0.5:   # a handle-like lug
        part = part + (_box(R * 0.5, wall * 3, h * 0.5, (R + R * 0.2, 0, h * 0.5))
                       - _box(R * 0.3, wall * 4, h * 0.3, (R + R * 0.25, 0, h * 0.5)))
    return part.translate([0, 0, -h / 2])


def bent_tube(rng: np.random.Generator) -> Manifold:
    """A tube swept along a circular arc (a bent pipe or handle), with straight legs and end collars."""
    r, wall = rng.uniform(0.04, 0.1), rng.uniform(0.01, 0.03)
    bend_r, angle = rng.uniform(0.2, 0.4), rng.uniform(60.0, 180.0)
    ring = CrossSection.circle(r, 32) - CrossSection.circle(r - wall, 32)
    length = bend_r * np.radians(angle)
    straight = _extrude(ring, length, n_divisions=48)

    def bend(v):   # the z-axis rolled onto an arc of radius bend_r in the xz plane
        theta = v[2] / bend_r
        rad = bend_r + v[0]
        return [rad * np.cos(theta) - bend_r, v[1], rad * np.sin(theta)]
    part = straight.warp(bend)
    leg = rng.uniform(0.05, 0.25)
    part = part + _extrude(ring, leg, -leg + 1e-3)
    if rng.random() < 0.6:
        part = part + (_cyl(wall * 3, r * 1.5, (0, 0, -leg + wall * 1.5)) - _cyl(wall * 8, r - wall, (0, 0, -leg)))
    return part


def twisted_bar(rng: np.random.Generator) -> Manifold:
    """A polygonal bar extruded with a twist and a taper (a drill-like or twisted-rod sweep)."""
    n, R = int(rng.integers(3, 7)), rng.uniform(0.08, 0.2)
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    section = _polygon([(R * np.cos(a), R * np.sin(a)) for a in angles])
    if rng.random() < 0.5:
        section = section.offset(R * 0.15, JoinType.Round, 2.0, 16)
    h = rng.uniform(0.4, 0.9)
    top = float(rng.uniform(0.4, 1.0))
    part = _extrude(section, h, -h / 2, n_divisions=32, twist_degrees=float(rng.uniform(60, 360)), scale_top=(top, top))
    return part + _cyl(rng.uniform(0.05, 0.15), R * 1.2, (0, 0, -h / 2))   # a shank


def lofted_duct(rng: np.random.Generator) -> Manifold:
    """A duct lofted from a rectangle to a circle, shelled to a thin wall, with a mounting flange."""
    sx, sy, R, h = rng.uniform(0.3, 0.6), rng.uniform(0.2, 0.5), rng.uniform(0.08, 0.2), rng.uniform(0.3, 0.7)
    wall = rng.uniform(0.015, 0.04)
    eps = 1e-3

    def loft(grow: float, extra: float) -> Manifold:
        return Manifold.batch_hull([_extrude(CrossSection.square([sx + grow, sy + grow], True), eps, -extra),
                                    _extrude(CrossSection.circle(R + grow / 2, 48), eps, h + extra - eps)])
    part = loft(0.0, 0.0) - loft(-2 * wall, 0.01)
    flange = _rounded_rect(sx + 0.12, sy + 0.12, 0.03) - CrossSection.square([sx - 2 * wall, sy - 2 * wall], True)
    part = part + _extrude(flange, wall * 2)
    for cx in (-1, 1):
        for cy in (-1, 1):
            part = part - _cyl(0.1, 0.012, (cx * (sx / 2 + 0.03), cy * (sy / 2 + 0.03), 0))
    return part.translate([0, 0, -h / 2])


def shelled_enclosure(rng: np.random.Generator) -> Manifold:
    """An electronics enclosure: a filleted box shelled open at the top, screw bosses with blind holes inside."""
    sx, sy, sz = rng.uniform(0.5, 0.9), rng.uniform(0.4, 0.7), rng.uniform(0.15, 0.35)
    wall, fillet = rng.uniform(0.02, 0.05), rng.uniform(0.02, 0.08)
    outer = _extrude(_rounded_rect(sx, sy, fillet), sz)
    inner = _extrude(_rounded_rect(sx - 2 * wall, sy - 2 * wall, max(fillet - wall, 0.0)), sz, wall)
    part = outer - inner
    boss_r = rng.uniform(0.025, 0.045)
    for cx in (-1, 1):
        for cy in (-1, 1):
            at = (cx * (sx / 2 - wall - boss_r * 0.7), cy * (sy / 2 - wall - boss_r * 0.7))   # (fused into the walls)
            boss = _cyl(sz * 0.8, boss_r, (at[0], at[1], sz * 0.4))
            part = part + boss - _cyl(sz * 0.5, boss_r * 0.45, (at[0], at[1], sz * 0.8 - sz * 0.25 + 0.01))
    if rng.random() < 0.6:   # a cable cut-out in one wall
        part = part - _slot(sz * 0.2, sz * 0.1, wall * 4).rotate([0, 90, 0]).translate([sx / 2, 0, sz * 0.6])
    return part.translate([0, 0, -sz / 2])


def filleted_bracket(rng: np.random.Generator) -> Manifold:
    """A flat bracket with filleted outline, chamfered edges, a counterbored hole and through slots."""
    sx, sy, t = rng.uniform(0.5, 0.9), rng.uniform(0.3, 0.6), rng.uniform(0.06, 0.14)
    outline = _rounded_rect(sx, sy, rng.uniform(0.03, 0.12))
    if rng.random() < 0.5:   # an L-shaped outline with a filleted inner corner
        cut = _rounded_rect(sx * 0.5, sy * 0.5, 0.02).translate([sx * 0.25 + 0.01, sy * 0.25 + 0.01])
        outline = (outline - cut).offset(-0.01, JoinType.Round).offset(0.01, JoinType.Round)
    part = _chamfered_slab(outline, t, min(t * 0.3, 0.03))
    r = rng.uniform(0.03, 0.06)
    part = part - _cyl(t * 3, r) - _cyl(t * 0.5, r * 1.7, (0, 0, t / 2))   # counterbore
    for s in (-1, 1):
        part = part - _slot(sx * 0.12, 0.018, t * 3, (s * sx * 0.32, -sy * 0.25, 0), 90.0)
    return part


def hole_pattern_block(rng: np.random.Generator) -> Manifold:
    """A manifold block with patterned blind holes (a grid or a bolt circle) and a side port."""
    sx, sy, sz = rng.uniform(0.4, 0.8), rng.uniform(0.3, 0.7), rng.uniform(0.2, 0.45)
    part = _box(sx, sy, sz)
    r = rng.uniform(0.015, 0.035)
    depth = sz * rng.uniform(0.3, 0.8)
    if rng.random() < 0.5:
        nx, ny = int(rng.integers(2, 6)), int(rng.integers(2, 5))
        spots = [((i + 0.5) / nx * sx * 0.8 - sx * 0.4, (j + 0.5) / ny * sy * 0.8 - sy * 0.4)
                 for i in range(nx) for j in range(ny)]
    else:
        n, rb = int(rng.integers(4, 12)), min(sx, sy) * 0.35
        spots = [(rb * np.cos(2 * np.pi * k / n), rb * np.sin(2 * np.pi * k / n)) for k in range(n)]
        part = part - _cyl(depth, min(sx, sy) * 0.15, (0, 0, sz / 2 - depth / 2 + 0.005))
    holes = [_cyl(depth, r, (x, y, sz / 2 - depth / 2 + 0.005)) for x, y in spots]
    part = part - _union(holes)
    if rng.random() < 0.7:   # a blind port from the side
        part = part - _cyl(sx * 0.6, sz * 0.15, (sx / 2, 0, 0), axis="x")
    return part


def heat_sink(rng: np.random.Generator) -> Manifold:
    """A base plate with a row of thin fins (patterned ribs, deep gaps between them)."""
    sx, sy, base = rng.uniform(0.4, 0.8), rng.uniform(0.3, 0.6), rng.uniform(0.03, 0.08)
    n, fin_h = int(rng.integers(4, 12)), rng.uniform(0.15, 0.45)
    fin_t = sx / n * rng.uniform(0.2, 0.45)
    part = _box(sx, sy, base, (0, 0, base / 2))
    fins = [_box(fin_t, sy, fin_h + 0.002, ((k + 0.5) / n * sx - sx / 2, 0, base + fin_h / 2 - 0.001)) for k in range(n)]
    part = part + _union(fins)
    if rng.random() < 0.5:   # a cross cut through the fins
        part = part - _box(sx * 1.1, sy * 0.12, fin_h, (0, 0, base + fin_h / 2 + 0.01))
    return part.translate([0, 0, -(base + fin_h) / 2])


def t_slot_profile(rng: np.random.Generator) -> Manifold:
    """A length of aluminium extrusion: a square section with T-slots on its sides and a bore."""
    a, L = rng.uniform(0.15, 0.3), rng.uniform(0.4, 0.9)
    section = _rounded_rect(a, a, a * 0.06)
    slot_w, slot_d = a * 0.25, a * 0.3
    for k in range(4):
        neck = CrossSection.square([slot_w, slot_d], True).translate([0, a / 2 - slot_d / 2 + 0.001])
        head = CrossSection.square([slot_w * 2.2, slot_d * 0.45], True).translate([0, a / 2 - slot_d * 0.75])
        section = section - (neck + head).rotate(90.0 * k)
    section = section - CrossSection.circle(a * 0.12, 24)
    return _extrude(section, L, -L / 2)


def bolt_and_washer(rng: np.random.Generator) -> Manifold:
    """An assembly of fused bodies: a hex-head bolt with a ridged shank, a washer and a nut on it."""
    r, L = rng.uniform(0.04, 0.08), rng.uniform(0.4, 0.8)
    head_r, head_h = r * rng.uniform(1.6, 2.0), r * rng.uniform(0.7, 1.1)
    part = Manifold.cylinder(head_h, head_r, head_r, 6, True).translate([0, 0, head_h / 2])
    part = part + _cyl(L, r, (0, 0, -L / 2 + 0.001))
    pitch = r * 0.5
    ridges = [_cyl(pitch * 0.5, r * 1.08, (0, 0, -L + (k + 0.5) * pitch)) for k in range(int(L * 0.5 / pitch))]
    part = part + _union(ridges)
    washer_z = -rng.uniform(0.05, 0.2)
    part = part + (_cyl(r * 0.4, head_r * 1.3, (0, 0, washer_z)) - _cyl(r, r * 1.1, (0, 0, washer_z)))
    if rng.random() < 0.7:   # a nut further down
        z = -L * rng.uniform(0.5, 0.8)
        part = part + Manifold.cylinder(head_h * 0.9, head_r, head_r, 6, True).rotate([0, 0, 30]).translate([0, 0, z])
    return part.translate([0, 0, L / 2 - head_h / 2])


def clamp_jaw(rng: np.random.Generator) -> Manifold:
    """A C-clamp or hook body: a thick ring with a wide opening cut out (a large concavity), a screw boss."""
    R, t, w = rng.uniform(0.25, 0.4), rng.uniform(0.06, 0.12), rng.uniform(0.08, 0.2)
    ring = _cyl(w, R, segments=64) - _cyl(w * 2, R - t, segments=64)
    gap = rng.uniform(0.2, 0.6) * R
    part = ring - _box(R, gap, w * 2, (R * 0.6, 0, 0))
    for s in (-1, 1):   # pads at the jaw ends
        part = part + _box(t * 1.2, t * 0.8, w, (R * 0.75, s * (gap / 2 + t * 0.4), 0))
    if rng.random() < 0.7:
        boss = _cyl(t * 2.5, t * 0.8, (R * 0.75, -gap / 2 - t, 0), axis="y")
        part = part + boss - _cyl(t * 6, t * 0.35, (R * 0.75, -gap / 2 - t, 0), axis="y")
    return part


def gear_on_shaft(rng: np.random.Generator) -> Manifold:
    """A second assembly: a spur gear fused to a stepped shaft with a hub and a key."""
    gear = spur_gear(rng)
    r, L = rng.uniform(0.04, 0.08), rng.uniform(0.4, 0.8)
    shaft = _cyl(L, r) + _cyl(L * 0.3, r * 1.6, (0, 0, L * 0.1))
    key = _box(r * 0.6, r * 0.6, L * 0.2, (0, r * 1.5, 0))
    return gear + shaft + key


def _primitive(rng: np.random.Generator, scale: float) -> Manifold:
    """A box, cylinder, sphere or torus of random size (about ``scale``), turned and placed at random."""
    kind = int(rng.integers(4))
    a, b, c = rng.uniform(0.25, 1.0, size=3) * scale
    if kind == 0:
        prim = Manifold.cube([a, b, c], True)
    elif kind == 1:
        prim = Manifold.cylinder(a, b / 2, b / 2, SEGMENTS, True)
    elif kind == 2:
        prim = Manifold.sphere(a / 2, SEGMENTS)
    else:   # a torus: a circle of radius r swept round at radius R > r
        r = min(b, a) / 6
        prim = Manifold.revolve(CrossSection.circle(r, 24).translate([a / 2, 0.0]), SEGMENTS)
    angles = rng.uniform(0.0, 360.0, size=3).tolist()
    return prim.rotate(angles).translate((rng.uniform(-0.5, 0.5, size=3) * scale).tolist())


def random_csg(rng: np.random.Generator) -> Manifold:
    """A generic solid, of no family's look: the union of 2-5 random primitives (boxes, cylinders,
    spheres, tori) minus 0-2 others; the largest piece if the difference splits it."""
    scale = 0.5
    solid = _union([_primitive(rng, scale) for _ in range(int(rng.integers(2, 6)))])
    for _ in range(int(rng.integers(0, 3))):
        cut = solid - _primitive(rng, scale * 0.6)
        if cut.volume() > 0.3 * solid.volume():   # (a cut that takes most of it away is skipped)
            solid = cut
    pieces = solid.decompose()
    return max(pieces, key=lambda m: m.volume()) if len(pieces) > 1 else solid


CLASSIC = (plate_with_holes, slotted_plate, l_bracket, flange, stepped_shaft, ribbed_housing, spur_gear,
           pipe_tee, u_channel, pillow_block, hex_nut)
"""The families of the default dataset (``build_abc --families classic``): the shipped checkpoints'."""

WIDER = (revolved_knob, deep_cup, bent_tube, twisted_bar, lofted_duct, shelled_enclosure, filleted_bracket,
         hole_pattern_block, heat_sink, t_slot_profile, bolt_and_washer, clamp_jaw, gear_on_shaft)
"""The families added for shape diversity (``--families all`` builds both sets)."""

GENERIC = (random_csg,)
"""Solids of no family (``--families broad`` adds them to all 24): what no single family's look dominates."""

FAMILIES: dict[str, Callable[[np.random.Generator], Manifold]] = {f.__name__: f for f in CLASSIC + WIDER + GENERIC}

FAMILY_SETS = {"classic": tuple(f.__name__ for f in CLASSIC), "all": tuple(sorted(f.__name__ for f in CLASSIC + WIDER)),
               "broad": tuple(sorted(f.__name__ for f in CLASSIC + WIDER + GENERIC))}


def family_list(text: str) -> tuple[str, ...]:
    """A command-line list of family names ('hex_nut,flange'), sorted; an argparse error names unknown ones."""
    names = tuple(sorted({t.strip() for t in text.split(",") if t.strip()}))
    unknown = [n for n in names if n not in FAMILIES]
    if unknown or not names:
        raise ArgumentTypeError(f"unknown family {', '.join(unknown) or repr(text)}; "
                                         f"the families: {', '.join(FAMILY_SETS['broad'])}")
    return names


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """(3, 3) uniformly random rotation (from a normalised quaternion)."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return trimesh.transformations.quaternion_matrix(q)[:3, :3]


def make_part(seed: int, family: str | None = None, families: tuple[str, ...] = FAMILY_SETS["classic"],
              ) -> tuple[trimesh.Trimesh, str]:
    """Build one CAD-like part; returns (mesh, family name). Deterministic by seed: the family is
    drawn from ``families`` (unless ``family`` is given), then its parameters."""
    rng = np.random.default_rng(seed)
    names = sorted(families)
    name = family or names[int(rng.integers(len(names)))]
    solid = FAMILIES[name](rng)
    mesh = solid.to_mesh()
    verts = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(mesh.tri_verts, dtype=np.int64)
    verts = verts @ random_rotation(rng).T
    return trimesh.Trimesh(verts, faces, process=True), name


def families_arg(text: str) -> str | tuple[str, ...]:
    """'classic', 'all' or a comma-separated list of family names."""
    return text if text in FAMILY_SETS else family_list(text)
