"""Ordinary broken meshes become solids (render.winding through render.build_abc --source).

The fixtures are made here from the built-in parts: an open part, two bodies that intersect, flipped
faces, a non-manifold fin and a pure open sheet. Each solid is checked against the intact part's
occupancy with trimesh's ray test (independent of the winding number), in the dataset's frame.
"""
import json

import numpy as np
import pytest
import trimesh
from conftest import run_module

from render.meshes import FIT_HALF, fit_to_cube
from render.shapes import make_part
from render.winding import agreement, solid_from_winding, winding_grid, winding_numbers


def _part(seed: int, family: str) -> trimesh.Trimesh:
    return make_part(seed, family)[0]


def _open(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The part without the faces of the plane of its largest face: a missing lid."""
    largest = int(np.argmax(mesh.area_faces))
    normal = mesh.face_normals[largest]
    offset = float(mesh.triangles_center[largest] @ normal)
    on_plane = (mesh.face_normals @ normal > 0.999) & (np.abs(mesh.triangles_center @ normal - offset) < 1e-6)
    keep = ~on_plane
    assert 0 < on_plane.sum() < len(mesh.faces) // 2
    return trimesh.Trimesh(mesh.vertices, mesh.faces[keep], process=False)


def _flipped(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    faces = mesh.faces.copy()
    faces[::3] = faces[::3, ::-1]
    return trimesh.Trimesh(mesh.vertices, faces, process=False)


def _fin(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """A flap standing out of ten faces' first edges, each twice (edges with four faces): the
    duplicated, non-manifold fins a modeller leaves behind."""
    tips = mesh.vertices[mesh.faces[:10, 0]] + 0.05 * np.ptp(mesh.bounds, axis=0).max() * mesh.face_normals[:10]
    first = len(mesh.vertices)
    fins = np.array([[f[0], f[1], first + i] for i, f in enumerate(mesh.faces[:10])])
    return trimesh.Trimesh(np.vstack([mesh.vertices, tips]), np.vstack([mesh.faces, fins, fins]), process=False)


def _sheet() -> trimesh.Trimesh:
    """A thin wavy open sheet: a surface with no inside at all."""
    u, v = np.meshgrid(np.linspace(0, 1, 20), np.linspace(0, 1, 20), indexing="ij")
    verts = np.stack([u, v, 0.05 * np.sin(6 * u)], -1).reshape(-1, 3)
    idx = np.arange(400).reshape(20, 20)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return trimesh.Trimesh(verts, np.vstack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]), process=False)


def _inside_share(solid: trimesh.Trimesh, intact: trimesh.Trimesh, seed: int = 0) -> float:
    """IoU of two solids on 40,000 points in the cube (trimesh's ray containment test)."""
    pts = np.random.default_rng(seed).uniform(-0.4, 0.4, size=(40000, 3))
    a, b = solid.contains(pts), intact.contains(pts)
    return float((a & b).sum() / max((a | b).sum(), 1))


@pytest.fixture(scope="module")
def broken_build(tmp_path_factory):
    """One build of every broken fixture; returns (out folder, {id: the intact solid in the dataset's frame})."""
    src = tmp_path_factory.mktemp("broken") / "src"
    src.mkdir()
    cup = _part(11, "pillow_block")
    intact = {}
    for name, mesh, reference in (("open", _open(cup), cup), ("flipped", _flipped(cup), cup), ("fin", _fin(cup), cup)):
        mesh.export(src / f"{name}.obj")
        intact[name] = reference.copy()
    a, b = _part(3, "flange"), _part(4, "stepped_shaft")
    b.apply_translation([0.3 * np.ptp(a.bounds[:, 0]), 0, 0])
    trimesh.util.concatenate([a, b]).export(src / "two_bodies.obj")      # no boolean: they intersect
    intact["two_bodies"] = a.union(b)
    _sheet().export(src / "sheet.obj")
    (src / "sources.json").write_text(json.dumps({"open.obj": {"origin": "tests/render/test_winding.py", "licence": "CC0"}}))
    out = src.parent / "out"
    proc = run_module("render.build_abc", "--out", str(out), "--source", str(src), "--views", "2",
                      "--resolution", "32", "--spp", "2")
    assert proc.returncode == 0, proc.stderr[-2000:]
    # the same fitting as the build: centre the bounding box of the source, scale it into the cube
    sources = {name: trimesh.load(src / f"{name}.obj", force="mesh", process=False) for name in intact}
    lo_hi = {name: m.bounds for name, m in sources.items()}
    for name, ref in intact.items():
        lo, hi = lo_hi[name]
        ref.apply_translation(-(lo + hi) / 2)
        ref.apply_scale(2 * FIT_HALF / float((hi - lo).max()))
    return out, intact


@pytest.mark.parametrize("name, path", [("open", "cleaned"), ("flipped", ("cleaned", "winding-number")),
                                        ("fin", "winding-number"), ("two_bodies", "winding-number")])
def test_broken_meshes_become_their_solid(broken_build, name, path):
    out, intact = broken_build
    meta = json.loads((out / "objects" / name / "meta.json").read_text())
    assert meta["repair"] in ((path,) if isinstance(path, str) else path)
    solid = trimesh.load(out / "objects" / name / "mesh.ply", force="mesh")
    assert solid.is_watertight and solid.volume > 0
    assert _inside_share(solid, intact[name]) >= 0.95
    if meta["repair"] == "winding-number":
        assert meta["agreement"]["iou"] >= 0.9 and meta["agreement"]["surface_share"] >= 0.5
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["objects"][name]["repair"] == meta["repair"]
    # where a mesh came from, as the source folder's sources.json says, is kept with it
    expected = {"origin": "tests/render/test_winding.py", "licence": "CC0"} if name == "open" else None
    assert meta.get("provenance") == expected == manifest["objects"][name].get("provenance")


def test_an_open_sheet_is_rejected_in_one_line(broken_build):
    out, _ = broken_build
    rejects = dict(line.split("\t") for line in (out / "rejects.log").read_text().splitlines())
    assert list(rejects) == ["sheet"]
    assert "open sheet with no inside" in rejects["sheet"] and "\n" not in rejects["sheet"].strip()


def test_winding_numbers_by_hand():
    """A closed unit cube: 1 inside, 0 outside, 1/2 on a face's centre (the solid angle of a half space)."""
    box = trimesh.creation.box([1.0, 1.0, 1.0])
    w = winding_numbers(box, np.array([[0, 0, 0], [2, 0, 0], [0.5, 0, 0]]))
    assert w == pytest.approx([1.0, 0.0, 0.5], abs=0.02)
    # an open box (no top) still has its inside deep down, and nothing far away
    open_box = trimesh.Trimesh(box.vertices, box.faces[box.face_normals[:, 2] < 0.5], process=False)
    w = winding_numbers(open_box, np.array([[0, 0, -0.4], [0, 0, 3]]))
    assert w[0] > 0.75 and abs(w[1]) < 0.05


def test_the_solid_of_a_sphere_and_its_agreement():
    sphere = fit_to_cube(trimesh.creation.icosphere(4))
    w = winding_grid(sphere, 48)
    solid = solid_from_winding(w)
    assert solid.is_watertight and solid.volume == pytest.approx(sphere.volume, rel=0.03)
    found = agreement(w > 0.5, w, sphere)
    assert found["iou"] == 1.0 and found["surface_share"] > 0.99
    assert solid_from_winding(np.zeros((8, 8, 8), np.float32)) is None


def test_gltf_sources_are_read(tmp_path):
    from render.meshes import find_source_meshes, load_mesh
    scene = trimesh.Scene([trimesh.creation.box([1, 1, 1]), trimesh.creation.icosphere(2).apply_translation([2, 0, 0])])
    scene.export(tmp_path / "two.glb")
    assert find_source_meshes(tmp_path) == [tmp_path / "two.glb"]
    mesh = load_mesh(tmp_path / "two.glb")
    assert len(mesh.faces) == 12 + len(trimesh.creation.icosphere(2).faces)
