"""Mitsuba camera-position gradients against central finite differences."""
import numpy as np
import pytest

from render.pose_grad import PoseRenderer, finite_difference, mse_to, weighted_sum

POSES = ([0.5, 0.4, 0.45], [0.1, -0.7, 0.3], [-0.6, 0.3, -0.4])


@pytest.fixture(scope="module")
def mesh_ply(small_dataset, tmp_path_factory):
    """A dataset part scaled to 0.6 so it stays inside the 60 degree view: where the object crosses
    the image border the loss has kinks that make finite differences at eps = 0.01 unreliable."""
    import trimesh
    mesh = trimesh.load(sorted((small_dataset / "objects").iterdir())[1] / "mesh.ply", force="mesh")
    mesh.apply_scale(0.6)
    path = tmp_path_factory.mktemp("pose") / "part.ply"
    mesh.export(path)
    return str(path)


@pytest.mark.parametrize("mode", ["silhouette", "depth"])
@pytest.mark.parametrize("pose", POSES)
def test_gradient_matches_finite_differences(mesh_ply, mode, pose):
    p = np.array(pose) * 0.8 / np.linalg.norm(pose)
    r = PoseRenderer(mesh_ply, p, resolution=48, mode=mode)
    target = r.render(p + np.array([0.05, -0.03, 0.04]), spp=128)
    img = r.render(p, spp=16)[..., 0]
    assert img[[0, -1]].sum() + img[:, [0, -1]].sum() == 0, "object touches the image border"
    ramp = np.tile(np.linspace(-1, 1, 48), (48, 1))
    for loss in (mse_to(target), weighted_sum(ramp)):
        fd = finite_difference(r, loss, eps=0.01, spp=768)
        _, g = r.loss_and_grad(loss, spp=512)
        assert np.linalg.norm(g) > 1e-4, "zero gradient"
        assert np.linalg.norm(g - fd) / np.linalg.norm(fd) <= 0.10, (g, fd)


def test_check_pose_grad_bad_mesh(tmp_path):
    from conftest import run_module
    r = run_module("render.check_pose_grad", "--mesh", str(tmp_path / "nope.ply"))
    assert r.returncode != 0 and "Traceback" not in r.stderr and "nope.ply: file not found" in r.stderr
    bad = tmp_path / "bad.obj"
    bad.write_text("not a mesh\n")
    r = run_module("render.check_pose_grad", "--mesh", str(bad))
    assert r.returncode != 0 and "Traceback" not in r.stderr and "bad.obj" in r.stderr


def test_depth_renderer_leaves_no_temporary_mesh(mesh_ply, tmp_path, monkeypatch):
    """The depth mode renders an isotropically remeshed copy; it is gone once the scene holds it."""
    import tempfile
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    p = np.array(POSES[0]) * 0.8 / np.linalg.norm(POSES[0])
    r = PoseRenderer(mesh_ply, p, resolution=16, mode="depth")
    assert list(scratch.iterdir()) == []
    assert np.isfinite(r.render(p, spp=4)).all()
