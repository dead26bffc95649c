"""Loading real meshes, closing them into watertight manifolds (pymeshlab), normalising.

The cheap paths are here: a mesh that is a solid as it is, or after pymeshlab's clean-up. Whatever
they cannot close becomes a solid through its winding number (``render.winding``, chosen by
``render.dataset.source_mesh``). A mesh that cannot be used raises :class:`MeshRejected` with a
one-line reason; the dataset builder logs it and goes on.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from common.files import FileError
from common.protocol import CUBE_HALF

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")   # (a glTF scene's meshes are merged)
# Largest half-extent after normalisation: slightly inside the cube so no surface lies exactly on
# the cube faces (where ray samples and the occupancy grid are clipped).
FIT_HALF = CUBE_HALF * 0.98
MIN_VOLUME_FRACTION = 1e-5  # of the bounding cube; below this the mesh is degenerate (a sheet)


class MeshRejected(FileError):
    """A source mesh that cannot become a watertight solid; ``str()`` is a one-line reason."""


def find_source_meshes(source: Path) -> list[Path]:
    """Mesh files under ``source`` (recursively; the authors' ``objects/<id>.obj`` layout included).

    Raises:
        FileNotFoundError / ValueError with a one-line message for a missing or empty folder.
    """
    if not source.exists():
        raise FileNotFoundError(f"--source {source}: folder does not exist")
    if not source.is_dir():
        raise ValueError(f"--source {source}: not a folder")
    files = sorted(p for p in source.rglob("*") if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        raise ValueError(f"--source {source}: no mesh files ({', '.join(MESH_SUFFIXES)}) found")
    return files


def object_id_for(path: Path, source: Path) -> str:
    """Stable id from the file's path relative to the source folder (``a/b.obj`` -> ``a__b``)."""
    rel = path.relative_to(source).with_suffix("")
    parts = [p for p in rel.parts if p != "objects"] or [rel.name]
    return "__".join(parts).replace(" ", "_")


def load_mesh(path: Path) -> trimesh.Trimesh:
    """Load any supported file as one triangle mesh (scenes merged), validating the numbers."""
    if not os.access(path, os.R_OK):
        raise MeshRejected(f"{path}: not readable")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise MeshRejected(f"{path}: cannot be parsed ({type(exc).__name__}: {str(exc)[:80]})") from None
    if isinstance(loaded, trimesh.Scene):  # force='mesh' on an empty scene
        loaded = loaded.to_geometry() if loaded.geometry else trimesh.Trimesh()
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0 or len(loaded.vertices) == 0:
        raise MeshRejected(f"{path}: empty mesh (no triangles)")
    v = np.asarray(loaded.vertices, dtype=np.float64)
    if not np.isfinite(v).all():
        raise MeshRejected(f"{path}: NaN or infinite vertex coordinates")
    f = np.asarray(loaded.faces)
    if f.min() < 0 or f.max() >= len(v):
        raise MeshRejected(f"{path}: face indices out of range")
    if np.ptp(v, axis=0).max() <= 0:
        raise MeshRejected(f"{path}: all vertices coincide")
    return trimesh.Trimesh(v, f, process=False)


def _is_solid(mesh: trimesh.Trimesh) -> bool:
    return bool(len(mesh.faces)) and mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0


def _to_meshlab(mesh: trimesh.Trimesh):
    import pymeshlab  # pymeshlab is slow to import: loaded only when used
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(mesh.vertices, np.float64),
                               face_matrix=np.asarray(mesh.faces, np.int32)))
    return ms


def _from_meshlab(ms) -> trimesh.Trimesh:
    m = ms.current_mesh()
    mesh = trimesh.Trimesh(m.vertex_matrix(), m.face_matrix(), process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """pymeshlab clean-up: duplicates, degenerate and non-manifold parts, holes, orientation."""
    ms = _to_meshlab(mesh)
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_remove_null_faces()
    ms.meshing_remove_unreferenced_vertices()
    ms.meshing_repair_non_manifold_edges(method=0)
    ms.meshing_repair_non_manifold_vertices()
    ms.meshing_close_holes(maxholesize=1000, selfintersection=False)
    ms.meshing_re_orient_faces_coherently()
    return _from_meshlab(ms)


CHECK_GRID = 16   # the coarse grid on which the cheap paths are checked
PAIR_GRID = 10    # points a side in the box two bodies' bounding boxes share
MAX_PAIRS = 45    # beyond this many pairs of bodies, one grid over the whole mesh


def _grid_over(lo: np.ndarray, hi: np.ndarray, n: int) -> np.ndarray:
    """(n^3, 3) points of a grid over the box [lo, hi]."""
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _bodies_overlap(mesh: trimesh.Trimesh) -> bool:
    """Whether two closed bodies of ``mesh`` share volume: the winding number reaches 2 somewhere in the
    box their bounding boxes share (a few bodies: each pair whose boxes meet), or on a grid over the
    whole mesh (many). Their parity inside would be even there (a hole where both are), so the winding
    number's union is the solid. (A cavity, a body wound inwards inside another, never reaches 2.)"""
    from render.winding import winding_numbers
    boxes = [b.bounds for b in mesh.split(only_watertight=False)]
    pairs = [(i, j) for i in range(len(boxes)) for j in range(i + 1, len(boxes))]
    if len(pairs) > MAX_PAIRS:
        return bool((winding_numbers(mesh, _grid_over(*mesh.bounds, CHECK_GRID)) > 1.5).any())
    for i, j in pairs:
        lo, hi = np.maximum(boxes[i][0], boxes[j][0]), np.minimum(boxes[i][1], boxes[j][1])
        if (hi > lo).all() and (winding_numbers(mesh, _grid_over(lo, hi, PAIR_GRID)) > 1.5).any():
            return True
    return False


def _keeps_the_inside(cleaned: trimesh.Trimesh, source: trimesh.Trimesh) -> bool:
    """Whether clean-up closed the source around its own inside: on a coarse grid, the cleaned solid
    and the source's winding number > 1/2 agree to IoU MIN_AGREEMENT_IOU. Closing holes can also
    close what has no inside (the rim of an open sheet, filled) or fill through-holes of a part."""
    from render.winding import INSIDE, MIN_AGREEMENT_IOU, orient_outward, winding_numbers
    pts = _grid_over(*source.bounds, CHECK_GRID)
    wound = source if source.is_winding_consistent else orient_outward(source)
    a = np.abs(winding_numbers(wound, pts)) > INSIDE
    b = winding_numbers(cleaned, pts) > INSIDE
    union = (a | b).sum()
    return bool(union) and (a & b).sum() / union >= MIN_AGREEMENT_IOU


def _is_one_solid(mesh: trimesh.Trimesh) -> bool:
    """A solid whose bodies (if several) do not intersect."""
    return _is_solid(mesh) and (mesh.body_count == 1 or not _bodies_overlap(mesh))


def make_watertight(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, str] | None:
    """(watertight solid, how it was obtained: 'as-is' or 'cleaned'), or None when neither closes it
    or its bodies intersect (then its winding number makes it solid: ``render.winding``)."""
    if _is_solid(mesh):
        return (mesh, "as-is") if _is_one_solid(mesh) else None
    try:
        cleaned = _clean(mesh)
    except Exception:  # pymeshlab filters raise on pathological input: the winding number handles it
        return None
    return (cleaned, "cleaned") if _is_one_solid(cleaned) and _keeps_the_inside(cleaned, mesh) else None


def fit_to_cube(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A copy centred on its bounding box, its largest extent scaled to fit the cube (2 * FIT_HALF)."""
    lo, hi = mesh.bounds
    out = mesh.copy()
    out.apply_translation(-(lo + hi) / 2)
    out.apply_scale(2 * FIT_HALF / float((hi - lo).max()))
    return out


def check_volume(solid: trimesh.Trimesh, name: str = "mesh") -> trimesh.Trimesh:
    """``solid`` itself; MeshRejected when it encloses (almost) no volume: a flat or degenerate one."""
    if solid.volume < MIN_VOLUME_FRACTION * (2 * CUBE_HALF) ** 3:
        raise MeshRejected(f"{name}: zero volume (a flat or degenerate solid)")
    return solid


def normalise(mesh: trimesh.Trimesh, name: str = "mesh") -> trimesh.Trimesh:
    """Centre the bounding box at the origin and scale the largest extent to fit the cube."""
    return check_volume(fit_to_cube(mesh), name)
