"""Loading real meshes, repairing them into watertight manifolds (pymeshlab), normalising.

A mesh that cannot be used raises :class:`MeshRejected` with a one-line reason; the dataset
builder logs it and goes on.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh

from common.files import FileError
from common.protocol import CUBE_HALF

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off")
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


def _remesh(mesh: trimesh.Trimesh, cell_fraction: float = 0.006) -> trimesh.Trimesh:
    """Fallback: uniform resampling of an offset surface (marching cubes), watertight by design."""
    import pymeshlab  # pymeshlab is slow to import: loaded only when used
    ms = _to_meshlab(mesh)
    ms.generate_resampled_uniform_mesh(cellsize=pymeshlab.PercentageValue(cell_fraction * 100),
                                       offset=pymeshlab.PercentageValue(0.3), mergeclosevert=True,
                                       multisample=True)
    ms.meshing_remove_unreferenced_vertices()
    ms.meshing_re_orient_faces_coherently()
    return _from_meshlab(ms)


def make_watertight(mesh: trimesh.Trimesh, name: str = "mesh") -> tuple[trimesh.Trimesh, str]:
    """Return (watertight solid, how it was obtained: 'as-is', 'cleaned' or 'remeshed')."""
    if _is_solid(mesh):
        return mesh, "as-is"
    try:
        cleaned = _clean(mesh)
        if _is_solid(cleaned):
            return cleaned, "cleaned"
    except Exception:  # pymeshlab filters raise on pathological input; try the fallback
        pass
    try:
        remeshed = _remesh(mesh)
    except Exception as exc:
        raise MeshRejected(f"{name}: cannot be made watertight ({type(exc).__name__})") from None
    if not _is_solid(remeshed):
        raise MeshRejected(f"{name}: not watertight after clean-up and remeshing")
    return remeshed, "remeshed"


def normalise(mesh: trimesh.Trimesh, name: str = "mesh") -> trimesh.Trimesh:
    """Centre the bounding box at the origin and scale the largest extent to fit the cube."""
    lo, hi = mesh.bounds
    scale = 2 * FIT_HALF / float((hi - lo).max())
    out = mesh.copy()
    out.apply_translation(-(lo + hi) / 2)
    out.apply_scale(scale)
    if out.volume < MIN_VOLUME_FRACTION * (2 * CUBE_HALF) ** 3:
        raise MeshRejected(f"{name}: zero volume (a flat or degenerate solid)")
    return out
