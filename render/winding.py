"""A solid from any triangle soup: the generalized winding number (Jacobson, Kavan and Sorkine-Hornung,
SIGGRAPH 2013), through libigl's fast approximation.

Open surfaces, several bodies that intersect, non-manifold edges and flipped faces all have a
well-defined inside: where the winding number of the source exceeds 1/2. The solid is that region
sampled on the dataset's occupancy grid and closed by marching cubes, so it is watertight by
construction, and its agreement with the source is measured on the same grid. Shapes: G grid cells a
side, N points.
"""
from __future__ import annotations

import numpy as np
import trimesh
from scipy import ndimage

from render.occupancy import GRID, grid_coords

INSIDE = 0.5                 # the winding number above which a point is inside
NEAR_ONE = 0.75              # a source whose winding number reaches this nowhere has no inside (a sheet)
MIN_AGREEMENT_IOU = 0.90     # the solid's exact occupancy against the source's winding-number occupancy
MIN_SURFACE_SHARE = 0.50     # of the source's surface within one grid cell of the solid's surface (faces
                             # inside another body, which a union must drop, are what a lower share counts)
SURFACE_SAMPLES = 20000


def orient_outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A copy with its vertices merged and each connected body's faces wound consistently, facing out
    (trimesh.repair.fix_normals): flipped faces would otherwise cancel their neighbours' share of the
    winding number. Faces whose edges are shared by more than two keep their own winding."""
    out = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), process=True)
    trimesh.repair.fix_normals(out, multibody=True)
    return out


def winding_numbers(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N,) float64 generalized winding numbers of ``mesh`` at (N, 3) points (1 inside a closed
    outward-facing surface, 0 outside, fractional near an opening)."""
    import igl  # libigl is a large extension: loaded only for meshes that need it
    return igl.fast_winding_number(np.ascontiguousarray(mesh.vertices, np.float64),
                                   np.ascontiguousarray(mesh.faces, np.int64),
                                   np.ascontiguousarray(points, np.float64))


def winding_grid(mesh: trimesh.Trimesh, n: int = GRID) -> np.ndarray:
    """(n, n, n) float32 magnitudes of the winding numbers at the occupancy grid's points, indexed [ix, iy, iz]."""
    c = grid_coords(n)
    pts = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    # (the magnitude: a body wound inside out the whole way round has the same inside, at -1)
    return np.abs(winding_numbers(mesh, pts)).astype(np.float32).reshape(n, n, n)


def solid_from_winding(winding: np.ndarray) -> trimesh.Trimesh | None:
    """The closed surface of {winding > 1/2} on the occupancy grid (marching cubes, padded with an
    outside layer so that it closes at the grid's faces), outward-facing; None if nothing is clearly
    inside (the winding number reaches NEAR_ONE nowhere)."""
    from skimage import measure  # (slow to import)
    if not (winding > NEAR_ONE).any():   # a sheet: |w| hovers about 1/2 beside it, and is 1 nowhere
        return None
    n = winding.shape[0]
    padded = np.pad(winding, 1, constant_values=0.0)
    c = grid_coords(n)
    step = float(c[1] - c[0])
    verts, faces, _, _ = measure.marching_cubes(padded, level=INSIDE, spacing=(step,) * 3)
    verts = verts - step + c[0]        # undo the padding: padded index 1 is grid point 0
    mesh = trimesh.Trimesh(verts, faces[:, ::-1], process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def agreement(solid_occupancy: np.ndarray, winding: np.ndarray, source: trimesh.Trimesh, seed: int = 0) -> dict:
    """How far a solid is from its source, both on the occupancy grid.

    Args:
        solid_occupancy: (G, G, G) bool, the solid's exact occupancy; winding: (G, G, G) the source's
        winding numbers there; source: the source mesh in the same frame.
    Returns:
        ``iou``: of the solid's occupancy and {winding > 1/2}; ``surface_share``: of
        SURFACE_SAMPLES points drawn on the source's surface, the share within one grid cell of the
        solid's surface (a boundary cell of its occupancy, or one of their 26 neighbours).
    """
    inside = winding > INSIDE
    union = np.logical_or(solid_occupancy, inside).sum()
    iou = float(np.logical_and(solid_occupancy, inside).sum() / union) if union else 0.0
    boundary = ndimage.binary_dilation(solid_occupancy) & ~ndimage.binary_erosion(solid_occupancy)
    near = ndimage.binary_dilation(boundary, structure=np.ones((3, 3, 3), bool))
    n = solid_occupancy.shape[0]
    c = grid_coords(n)
    pts, _ = trimesh.sample.sample_surface(source, SURFACE_SAMPLES, seed=seed)
    idx = np.clip(np.rint((pts - c[0]) / (c[1] - c[0])).astype(int), 0, n - 1)
    share = float(near[idx[:, 0], idx[:, 1], idx[:, 2]].mean())
    return {"iou": round(iou, 4), "surface_share": round(share, 4)}


def agreement_problem(found: dict) -> str | None:
    """The one-line reason a solid disagrees too much with its source (:func:`agreement`), or None."""
    if found["iou"] < MIN_AGREEMENT_IOU:
        return (f"its winding-number solid agrees with the source at IoU {found['iou']:.3f} on the grid "
                f"(below {MIN_AGREEMENT_IOU})")
    if found["surface_share"] < MIN_SURFACE_SHARE:
        return (f"only {found['surface_share']:.0%} of the source's surface lies within a grid cell of its "
                f"winding-number solid (below {MIN_SURFACE_SHARE:.0%})")
    return None
