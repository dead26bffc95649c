"""Next best view: fast path vs direct path, gradients, policies, and the nbv.run CLI."""
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import warnings
from dataclasses import replace

import numpy as np
import pytest
import torch
from conftest import ROOT, run_module

from nbv.fields import CachedField, Field, GridField
from nbv.policies import (
    GradientConfig,
    admissible_positions,
    builtin_policy,
    candidate_policy,
    decide,
    gradient_policy,
    position_uncertainty,
)
from nbv.uncertainty import PRESETS, rays_from_position

CFG = replace(PRESETS["paper-3d"], resolution=16, samples=64)


def load_examples(name: str):
    """examples/NAME.py as a module (the folder is not a package: nbv.run loads it by path, as here)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class SoftBoxField(Field):
    """Analytic, view-independent field: a soft box, uncertain near its faces."""

    def __init__(self, half=(0.25, 0.15, 0.1), width=0.03):
        super().__init__()
        self.half, self.width = torch.tensor(half), width

    def _occupancy(self, points):
        d = (points.abs() - self.half.to(points.dtype)).max(dim=-1).values
        return torch.sigmoid(-d / self.width)


def test_fast_path_matches_direct_path():
    direct = SoftBoxField()
    cached = CachedField(SoftBoxField(), resolution=64)
    rng = np.random.default_rng(0)
    same = 0
    for k in range(10):
        acquired = admissible_positions(rng, np.zeros((0, 3)), 1)
        seed = int(rng.integers(1 << 30))
        a = candidate_policy(direct, acquired, np.random.default_rng(seed), CFG)
        b = candidate_policy(cached, acquired, np.random.default_rng(seed), CFG)
        assert np.allclose(a.candidates, b.candidates)
        assert np.allclose(a.candidate_uncertainty, b.candidate_uncertainty, rtol=0.05, atol=1e-3)
        same += int(np.allclose(a.position, b.position))
    assert same >= 9


class SlabField(Field):
    """A thin occupied slab |x - x0| < half, sharp: thinner than a 32^3 grid cell (0.026)."""

    def __init__(self, x0=0.8 / 31, half=0.004):  # midway between the grid planes x = 0.4/31 and 3 * 0.4/31
        super().__init__()
        self.x0, self.half = x0, half

    def _occupancy(self, points):
        return torch.sigmoid((self.half - (points[:, 0] - self.x0).abs()) / 0.0005)


def test_banded_iou_labels_agree_with_the_field_on_a_smooth_shape():
    field = SoftBoxField()
    pts = torch.as_tensor(np.random.default_rng(0).uniform(-0.4, 0.4, (20000, 3)), dtype=torch.float32)
    exact = field.occupancy(pts) > 0.5
    for margin in (0.5, 0.3, 0.1):
        labels, asked = CachedField(field, resolution=32).occupied(pts, margin)
        assert torch.equal(labels, exact), margin
        if margin == 0.5:
            assert asked == len(pts)
        else:
            assert asked < 0.4 * len(pts), (margin, asked)   # only the band around the faces


def test_banded_iou_misses_a_feature_thinner_than_a_grid_cell_unless_exact():
    field = SlabField()     # between two grid planes: every grid node reads ~0
    pts = torch.as_tensor(np.random.default_rng(1).uniform(-0.4, 0.4, (20000, 3)), dtype=torch.float32)
    exact = field.occupancy(pts) > 0.5
    assert exact.sum() > 100
    banded, _ = CachedField(field, resolution=32).occupied(pts, 0.3)
    assert banded.sum() == 0                                   # the approximation can be wrong ...
    assert torch.equal(CachedField(field, resolution=32).occupied(pts, 0.5)[0], exact)   # ... margin 0.5 is not


def _model_points_views(checkpoint, seed: int, n_points: int, n_views: int):
    """The tiny model, (n_points, 3) random points in the cube and n_views random views
    (rgb, empty mask, c2w on the sphere), all from ``seed``."""
    from model.checkpoint import load_model
    from render import camera
    model, _ = load_model(checkpoint)
    rng = np.random.default_rng(seed)
    pts = torch.as_tensor(rng.uniform(-0.4, 0.4, (n_points, 3)), dtype=torch.float32)
    R = model.cfg.resolution
    views = [(rng.integers(0, 256, (R, R, 3), dtype=np.uint8), np.zeros((R, R), bool),
              camera.look_at(torch.as_tensor(camera.sphere_positions(1, k)[0])).numpy()) for k in range(n_views)]
    return model, pts, views


def test_a_coarser_band_grid_bands_without_building_the_decision_grid(tiny_checkpoint):
    """band_resolution: occupied()/band() answer as a field of that resolution does, the decision
    grid as one of the decision resolution does (bitwise), each built only when it is asked, both
    stale after a view change and both carried by snapshot/restore."""
    from nbv.fields import ModelField
    model, pts, views = _model_points_views(tiny_checkpoint, seed=7, n_points=1200, n_views=2)
    two = CachedField(ModelField(model, chunk=500), resolution=12, band_resolution=6)
    coarse, fine = (CachedField(ModelField(model, chunk=500), resolution=n) for n in (6, 12))
    for k, v in enumerate(views, 1):
        for f in (two, coarse, fine):
            f.add_view(*v)
        labels, asked = two.occupied(pts, 0.3, key="iou")
        assert two.is_fresh(6) and not two.is_fresh()             # the IoU built the band grid only
        want, want_asked = coarse.occupied(pts, 0.3, key="iou")
        assert torch.equal(labels, want) and asked == want_asked
        sure_in, ask = two.band(pts, 0.3)
        assert torch.equal(sure_in, coarse.band(pts, 0.3)[0]) and torch.equal(ask, coarse.band(pts, 0.3)[1])
        assert torch.equal(two.occupancy(pts), fine.occupancy(pts))   # the decision grid is the fine one
        assert two.reads == {12: k, 6: k} and set(two.fresh_grids()) == {6, 12}
    snap = two.snapshot()
    two.pop_view()
    assert two.fresh_grids() == {}                                 # a view change: both stale
    two.restore(snap)
    assert set(two.fresh_grids()) == {6, 12} and torch.equal(two.grid(6), coarse.grid())
    same = CachedField(ModelField(model, chunk=500), resolution=12)  # no band_resolution: one grid
    same.add_view(*views[0])
    same.occupied(pts, 0.3)
    assert set(same.fresh_grids()) == {12} and same.reads == {12: 0}


def test_model_field_feature_cache_matches_direct_queries(tiny_checkpoint):
    """occupancy_fixed reuses per-view features across acquisitions and undos: same answers."""
    from model.checkpoint import load_model
    from nbv.fields import ModelField
    from render import camera
    model, _ = load_model(tiny_checkpoint)
    field = ModelField(model, chunk=700)          # several chunks, a ragged last one
    rng = np.random.default_rng(3)
    pts = torch.as_tensor(rng.uniform(-0.4, 0.4, (2000, 3)), dtype=torch.float32)
    other = torch.as_tensor(rng.uniform(-0.4, 0.4, (500, 3)), dtype=torch.float32)
    R = model.cfg.resolution

    def view(k):
        c2w = camera.look_at(torch.as_tensor(camera.sphere_positions(1, k)[0])).numpy()
        return rng.integers(0, 256, (R, R, 3), dtype=np.uint8), np.zeros((R, R), bool), c2w

    def check():
        for key, p in (("a", pts), ("b", other), ("a", pts)):
            fast, slow = field.occupancy_fixed(key, p), field.occupancy(p)
            assert fast.shape == slow.shape
            assert torch.allclose(fast, slow, atol=1e-5), (len(field.views), (fast - slow).abs().max())
        # subsets by index, overlapping from call to call: the features of each view are filled lazily
        for index in (torch.as_tensor(rng.choice(len(pts), 900, replace=False)), torch.arange(0, 2000, 3)):
            fast, slow = field.occupancy_fixed("c", pts, index), field.occupancy(pts[index])
            assert fast.shape == (len(index),)
            assert torch.allclose(fast, slow, atol=1e-5), (len(field.views), (fast - slow).abs().max())

    for k in range(3):
        field.add_view(*view(k))
        check()
    field.pop_view()
    check()
    field.add_view(*view(7))
    check()
    assert len(field._fixed["a"][1]) == 3            # one cached feature block per current view
    field.reset()
    field.add_view(*view(9))
    check()


def test_snapshot_restore_gives_the_answers_of_a_fresh_field(tiny_checkpoint):
    """Every policy of an (object, init) starts from one snapshot after the first view: restoring it
    (twice, with lazily filled features and views added in between) answers like computing afresh."""
    from nbv.fields import ModelField
    model, pts, views = _model_points_views(tiny_checkpoint, seed=5, n_points=1500, n_views=3)
    field = CachedField(ModelField(model, chunk=400), resolution=8)
    field.add_view(*views[0])
    first = field.occupied(pts, 0.3, key="iou")[0]
    field.field.occupancy_fixed("sub", pts, torch.arange(500))   # view 0's features of 500 rows
    snap = field.snapshot()
    fresh = CachedField(ModelField(model, chunk=400), resolution=8)
    for _ in range(2):
        field.restore(snap)
        assert field.is_fresh() and len(field.views) == 1
        assert torch.equal(field.occupied(pts, 0.3, key="iou")[0], first)
        fresh.reset()
        for v in views[:1]:
            fresh.add_view(*v)
        for v in views[1:]:  # more views: view 0's features for new band points are filled in place
            field.add_view(*v)
            fresh.add_view(*v)
            assert not field.is_fresh()
            assert torch.equal(field.occupied(pts, 0.3, key="iou")[0], fresh.occupied(pts, 0.3, key="iou")[0])
            assert torch.equal(field.grid(), fresh.grid())
            assert torch.equal(field.field.occupancy_fixed("sub", pts), fresh.field.occupancy_fixed("sub", pts))
        assert int(field.field._fixed["sub"][2][0].sum()) == len(pts)   # all rows of view 0 filled here ...
    views_kept, _, fixed = snap[0]
    assert len(views_kept) == 1 and len(fixed["sub"][1]) == 1
    assert int(fixed["sub"][2][0].sum()) == 500                        # ... not in the snapshot


class SoftSphereField(Field):
    def _occupancy(self, points):
        return torch.sigmoid((0.25 - points.norm(dim=-1)) / 0.03)


@pytest.mark.parametrize("field", [SoftSphereField(), SoftBoxField()], ids=["sphere", "box"])
def test_uncertainty_gradient_matches_finite_differences(field):
    """Float64 analytic fields; eps = 1e-4 (the rate-of-change term |do|^0.5 is steep near 0)."""
    p = torch.tensor([0.5, 0.35, 0.5], dtype=torch.float64)
    p = (0.8 * p / p.norm()).requires_grad_(True)
    u = position_uncertainty(field, p, CFG)
    u.backward()
    fd = torch.zeros(3, dtype=torch.float64)
    eps = 1e-4
    with torch.no_grad():
        for k in range(3):
            e = torch.zeros(3, dtype=torch.float64)
            e[k] = eps
            fd[k] = (position_uncertainty(field, p + e, CFG) - position_uncertainty(field, p - e, CFG)) / (2 * eps)
    assert p.grad.norm() > 1e-4
    assert (p.grad - fd).norm() / fd.norm() <= 0.05, (p.grad, fd)


def test_admissible_views_keep_their_distance():
    rng = np.random.default_rng(1)
    acquired = admissible_positions(rng, np.zeros((0, 3)), 1)
    for _ in range(3):
        c = admissible_positions(rng, acquired, 20)
        assert len(c) == 20
        d2 = ((c[:, None] - acquired[None]) ** 2).sum(-1).min(1)
        assert (d2 > 0.7).all()
        acquired = np.vstack([acquired, c[:1]])
    assert np.allclose(np.linalg.norm(c, axis=1), 0.8)


def test_candidate_antipodal_keeps_away_from_acquired_views_and_their_antipodes():
    top = np.array([[0.0, 0.0, 0.8]])
    plain = admissible_positions(np.random.default_rng(5), top, 200)
    near_antipode = ((plain + top) ** 2).sum(-1) <= 0.7
    assert near_antipode.any()  # the plain pool does reach the antipode's cap
    d = decide(builtin_policy("candidate_antipodal"), SoftBoxField(), top, np.random.default_rng(4), CFG)
    assert len(d.candidates) == 20
    for a in (top[0], -top[0]):
        assert (((d.candidates - a) ** 2).sum(-1) > 0.7).all()
    assert np.array_equal(d.position, d.candidates[int(np.argmax(d.candidate_uncertainty))])


def test_gradient_policy_climbs_uncertainty():
    field = SoftBoxField()
    acquired = np.array([[0.0, 0.0, 0.8]])
    d = gradient_policy(field, acquired, np.random.default_rng(3), CFG, GradientConfig(steps=5))
    assert np.isclose(np.linalg.norm(d.position), 0.8)
    assert d.uncertainty >= d.candidate_uncertainty[0]  # best seen >= the start


def test_oracle_grid_field_is_certain_where_gt_is_known():
    grid = np.zeros((32, 32, 32), np.float32)
    grid[8:24, 8:24, 8:24] = 1
    f = GridField(grid)
    pts = torch.tensor([[0.0, 0.0, 0.0], [0.39, 0.39, 0.39], [0.5, 0, 0]])
    assert torch.allclose(f.occupancy(pts), torch.tensor([1.0, 0.0, 0.0]))


RUN = ["--split", "all", "--objects", "2", "--inits", "2", "--budget", "3", "--iou-points", "4000",
       "--oracle-points", "1000", "--grid", "16"]


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_run_and_resume_after_kill(small_dataset, tiny_checkpoint, tmp_path):
    full = tmp_path / "full"
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN,
            "--policies", "candidate,random,even,odd,gradient,oracle", "--threads", "1",
            "--oracle-screen", "0.3", "--oracle-finalists", "2", "--band-grid", "8"]
    r = run_module("nbv.run", *args, "--out", str(full))
    assert r.returncode == 0, r.stderr[-3000:]
    config = json.loads((full / "config.json").read_text())
    assert (config["oracle_screen"], config["oracle_finalists"], config["band_grid"]) == (0.3, 2, 8)
    oracle_scores = [json.loads(row["candidate_uncertainty"]) for row in read_csv(full / "episodes.csv")
                     if row["policy"] == "oracle" and row["step"] != "1"]
    assert oracle_scores and all(np.isfinite(s).sum() == 2 for s in oracle_scores)   # only the finalists scored
    rows = read_csv(full / "episodes.csv")
    assert len(rows) == 2 * 2 * 6 * 3
    first = {}
    for row in rows:
        if row["step"] == "1":
            first.setdefault((row["object"], row["init"]), set()).add((row["x"], row["y"], row["z"]))
    assert all(len(v) == 1 for v in first.values()), "first view differs between policies"
    assert len({next(iter(v)) for v in first.values()}) == 4, "first views collide across objects/inits"
    summary = json.loads((full / "summary.json").read_text())
    for key in ("iou_mean", "iou_worst", "iou_std"):
        assert key in summary["policies"]["candidate"]["2"]
    assert {"diff_mean", "ci_low", "ci_high"} <= set(summary["vs_random"]["candidate"]["2"])
    assert (full / "iou_vs_views.png").is_file() and (full / "improvement_over_random.png").is_file()

    # the killed run uses two worker processes (the parent is killed; its workers die with it)
    killed = tmp_path / "killed"
    args = [*args, "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "nbv.run", *args, "--out", str(killed)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline:
        if (killed / "episodes.csv").is_file() and len(read_csv(killed / "episodes.csv")) >= 9:
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    r = run_module("nbv.run", *args, "--out", str(killed))
    assert r.returncode == 0, r.stderr[-3000:]
    key = lambda row: (row["object"], row["init"], row["policy"], int(row["step"]))
    assert sorted(map(key, read_csv(killed / "episodes.csv"))) == sorted(map(key, rows))
    a = {key(x): (x["iou"], x["x"], x["y"], x["z"]) for x in rows}
    b = {key(x): (x["iou"], x["x"], x["y"], x["z"]) for x in read_csv(killed / "episodes.csv")}
    assert a == b, "one process and two workers (with a kill between) disagree"


def test_chosen_views_figure_rebuilds_the_runs_reconstructions(small_dataset, tiny_checkpoint, tmp_path):
    """chosen_views.png re-captures each acquired view at its recorded pose with the run's capture
    seed: rebuilt that way, every episode of the figure's (object, init) gives back the recorded
    IoU to the row's 6 decimals (the run measured it exactly here, --iou-margin 0.5)."""
    from PIL import Image

    from model.checkpoint import load_model
    from nbv.episode import Episode, acquire
    from nbv.fields import ModelField
    out = tmp_path / "run"
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
                   "--objects", "1", "--inits", "1", "--budget", "3", "--iou-points", "3000", "--grid", "16",
                   "--iou-margin", "0.5", "--policies", "candidate,random", "--threads", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(out / "episodes.csv")
    legend = (out / "chosen_views.txt").read_text()
    assert legend.startswith(f"object {rows[0]['object']}, init 0; rows: candidate, random (each: the acquired view, "
                             "then the reconstruction after it") and legend.rstrip().endswith("columns: steps 1..3")
    width, height = Image.open(out / "chosen_views.png").size
    assert height > width > 300                       # 2 policies x (views, reconstructions) rows, 1 + 3 columns
    model, _ = load_model(tiny_checkpoint)
    ep = Episode(small_dataset / "objects" / rows[0]["object"], 3000)
    for policy in ("candidate", "random"):
        field_ = ModelField(model)
        for row in sorted((x for x in rows if x["policy"] == policy), key=lambda x: int(x["step"])):
            acquire(ep, field_, 0, np.array([float(row[c]) for c in "xyz"]))
            assert round(ep.iou(field_), 6) == float(row["iou"]), (policy, row["step"])
    # nbv.report --views draws it again from the run's config.json: the same figure (up to the rounding of
    # another torch thread count in the reconstructions: the run had one thread)
    figure = np.asarray(Image.open(out / "chosen_views.png"), dtype=float)
    (out / "chosen_views.png").unlink()
    r = run_module("nbv.report", str(out), "--views")
    assert r.returncode == 0, r.stderr[-2000:]
    again = np.asarray(Image.open(out / "chosen_views.png"), dtype=float)
    assert again.shape == figure.shape and np.abs(again - figure).mean() < 0.01   # (4e-6 when written)
    r = run_module("nbv.report", str(out), "--views", "--data", str(tmp_path / "nothing"))
    assert r.returncode == 2 and r.stderr.strip() == f"error: --data {tmp_path / 'nothing'}: no object {rows[0]['object']} (the run's first object)"



def test_export_writes_the_views_the_episodes_acquired(small_dataset, tiny_checkpoint, tmp_path):
    """nbv.export: each episode's folder opens with the dataset's own reader; its cameras are the
    recorded poses, its masks and depths agree, and its images are the ones the run acquired (fed
    to a fresh reconstruction in order they give back every recorded IoU to 6 decimals); one
    reconstruction mesh per step, the ground-truth mesh copied; a re-run skips what is complete and
    redoes an episode whose export was cut off; bad selections are one-line errors."""
    import trimesh

    from model.checkpoint import load_model
    from nbv.episode import Episode
    from nbv.fields import ModelField
    from render import camera
    from render.dataset import load_views
    out, exp = tmp_path / "run", tmp_path / "export"
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
                   "--objects", "1", "--inits", "1", "--budget", "3", "--iou-points", "3000", "--grid", "16",
                   "--iou-margin", "0.5", "--policies", "candidate,random", "--threads", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    r = run_module("nbv.export", str(out), "--out", str(exp), "--meshes", "--mesh-resolution", "16")
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(out / "episodes.csv")
    oid = rows[0]["object"]
    model, _ = load_model(tiny_checkpoint)
    ep = Episode(small_dataset / "objects" / oid, 3000)
    for policy in ("candidate", "random"):
        folder = exp / oid / f"init0-{policy}"
        mine = sorted((x for x in rows if x["policy"] == policy), key=lambda x: int(x["step"]))
        views = load_views(folder)
        assert len(views["rgb"]) == len(mine) == 3
        field_ = ModelField(model)
        for k, row in enumerate(mine):
            pos = np.array([float(row[c]) for c in "xyz"])
            assert np.allclose(views["c2w"][k], camera.look_at(torch.as_tensor(pos)).numpy(), atol=1e-6)
            assert views["mask"][k].any() and np.array_equal(views["depth"][k] > 0, views["mask"][k])
            field_.add_view(views["rgb"][k], views["mask"][k], views["c2w"][k])
            assert round(ep.iou(field_), 6) == float(row["iou"]), (policy, row["step"])
            mesh = trimesh.load(folder / "recon" / f"step{k + 1}.ply")
            assert len(mesh.faces) > 0 and np.abs(mesh.vertices).max() <= 0.5 + 1e-6
        frames = json.loads((folder / "transforms.json").read_text())["frames"]
        assert [f["iou"] for f in frames] == [float(x["iou"]) for x in mine] and [f["step"] for f in frames] == [1, 2, 3]
    assert (exp / oid / "ground_truth.ply").read_bytes() == (small_dataset / "objects" / oid / "mesh.ply").read_bytes()
    index = read_csv(exp / "episodes.csv")
    assert sorted(x["policy"] for x in index) == ["candidate", "random"] and all(x["meshes"] == "True" for x in index)
    # a re-run skips complete episodes; an export cut off (its .partial left, its folder missing) is redone
    kept = (exp / oid / "init0-random" / "rgb" / "step2.png").stat().st_mtime_ns
    shutil.rmtree(exp / oid / "init0-candidate")
    (exp / oid / ".partial-init0-candidate" / "rgb").mkdir(parents=True)
    r = run_module("nbv.export", str(out), "--out", str(exp), "--meshes", "--mesh-resolution", "16")
    assert r.returncode == 0 and "2 episodes (1 already exported)" in r.stdout, r.stdout + r.stderr[-2000:]
    assert (exp / oid / "init0-random" / "rgb" / "step2.png").stat().st_mtime_ns == kept
    assert len(load_views(exp / oid / "init0-candidate")["rgb"]) == 3 and not list((exp / oid).glob(".partial*"))
    for extra, needle in ((["--policies", "bogus"], "--policies: bogus not in the run"),
                          (["--objects", "nope"], "--objects: nope not in the run"),
                          (["--inits", "x"], "--inits x: not comma-separated integers")):
        r = run_module("nbv.export", str(out), "--out", str(tmp_path / "e2"), *extra)
        assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = run_module("nbv.export", str(tmp_path), "--out", str(tmp_path / "e2"))
    assert r.returncode == 2 and "no episodes.csv" in r.stderr
    assert not (tmp_path / "e2").exists()                    # nothing written on a bad selection

@pytest.mark.parametrize("extra, needle", [
    (["--policies", "candidate,bogus"], "bogus"),
    (["--budget", "99"], "--budget"),
    (["--iou-margin", "0.7"], "--iou-margin"),
    (["--oracle-screen", "-1"], "--oracle-screen"),
    (["--checkpoint", "/nonexistent.pt"], "not found"),
    (["--scorer", "/nonexistent.json"], "scorer file not found"),
    (["--split", "test", "--data", "EMPTY"], "split 'test'"),
])
def test_run_bad_input(small_dataset, tiny_checkpoint, tmp_path, extra, needle):
    empty = tmp_path / "empty"
    empty.mkdir()
    manifest = json.loads((small_dataset / "manifest.json").read_text())
    (empty / "manifest.json").write_text(json.dumps({**manifest, "objects": {}}))
    extra = [str(empty) if x == "EMPTY" else x for x in extra]
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--out", str(tmp_path / "o"), *extra]
    r = run_module("nbv.run", *args)
    assert r.returncode != 0 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]



OWN_POLICIES = """
import numpy as np
import torch


def antipode(field, acquired, rng, cfg):
    return -3.0 * acquired[-1]          # off the sphere on purpose: nbv.run moves it onto the sphere


def seeded(field, acquired, rng, cfg):
    assert field.occupancy(torch.zeros((4, 3))).shape == (4,)
    return rng.normal(size=3)


def fails(field, acquired, rng, cfg):
    if len(acquired) == 2:
        raise RuntimeError("boom")
    return -acquired[-1]


def not_a_position(field, acquired, rng, cfg):
    return [np.nan, 0.0, 1.0]


def adds_a_view(field, acquired, rng, cfg):
    field.add_view(*field.views[-1].values())
    return -acquired[-1]
"""


def test_policies_of_ones_own_run_beside_the_built_in_ones(small_dataset, tiny_checkpoint, tmp_path):
    """--policies takes [NAME=]FILE.py:FUNCTION: each is called with the reconstruction, the acquired
    positions and its episode's seeded stream; its answer, moved onto the sphere, is the view acquired
    (an antipode policy's poses alternate exactly; a seeded one's first answer is the episode stream's
    first normal draw); the first view is shared; examples/policies.py runs; a re-run repeats it all."""
    from nbv.episode import policy_rng
    mine = tmp_path / "mine.py"
    mine.write_text(OWN_POLICIES)
    example = ROOT / "examples" / "policies.py"
    policies = f"random,{mine}:antipode,rng={mine}:seeded,{example}:max_entropy,{example}:opposite"
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--policies", policies]
    r = run_module("nbv.run", *args, "--out", str(tmp_path / "a"))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(tmp_path / "a" / "episodes.csv")
    assert {x["policy"] for x in rows} == {"random", "antipode", "rng", "max_entropy", "opposite"}
    assert len(rows) == 2 * 2 * 5 * 3
    pose = {(x["object"], int(x["init"]), x["policy"], int(x["step"])): np.array([float(x[c]) for c in "xyz"]) for x in rows}
    for (oid, init, policy, step), p in pose.items():
        assert abs(np.linalg.norm(p) - 0.8) < 1e-12
        assert np.array_equal(pose[oid, init, policy, 1], pose[oid, init, "random", 1])   # the shared first view
        if policy == "antipode" and step > 1:
            assert np.allclose(p, -pose[oid, init, policy, step - 1], atol=1e-15)
        if policy == "rng" and step == 2:
            v = policy_rng(oid, init, "rng", 0).normal(size=3)
            assert np.allclose(p, 0.8 * v / np.linalg.norm(v), atol=1e-15)
    for x in rows:
        if x["policy"] == "max_entropy" and x["step"] != "1":
            scores = json.loads(x["candidate_uncertainty"])
            assert len(scores) == 20 and abs(max(scores) - float(x["uncertainty"])) < 1e-6
    config = json.loads((tmp_path / "a" / "config.json").read_text())
    import hashlib
    assert config["user_policies"]["rng"]["sha256"] == hashlib.sha256(mine.read_bytes()).hexdigest()
    assert set(config["user_policies"]) == {"antipode", "rng", "max_entropy", "opposite"}
    assert "antipode" in (tmp_path / "a" / "tables.txt").read_text()
    r = run_module("nbv.run", *args, "--out", str(tmp_path / "b"))
    assert r.returncode == 0, r.stderr[-3000:]
    key = lambda x: (x["object"], x["init"], x["policy"], x["step"], x["iou"], x["x"], x["y"], x["z"])
    assert sorted(map(key, read_csv(tmp_path / "b" / "episodes.csv"))) == sorted(map(key, rows))


def test_example_visible_entropy_by_hand():
    """examples/policies.py's visible_entropy on a field that is 0.5 everywhere: every ray's score is
    sum_i ln2 * 0.5^i over its samples (entropy ln2, reached with probability 0.5^i), so every candidate
    scores ln2 * (1 - 0.5^S) / 0.5; a field that is 0.9 in front of the camera's half-way point and 0.5
    behind scores less (the nearer samples hide the farther ones)."""
    examples = load_examples("policies")

    class Half:
        def occupancy(self, points):
            return torch.full(points.shape[:-1], 0.5, dtype=torch.float64)

    S = 16
    d = examples.visible_entropy(Half(), np.array([[0.0, 0.0, 0.8]]), np.random.default_rng(0), None, rays=4, samples=S)
    expected = np.log(2) * (1 - 0.5 ** S) / 0.5
    assert len(d.candidate_uncertainty) == 20 and np.allclose(d.candidate_uncertainty, expected, rtol=0, atol=1e-9)

    class Front:
        def occupancy(self, points):
            p = torch.full(points.shape[:-1], 0.5, dtype=torch.float64)
            p[..., : S // 2] = 0.9
            return p

    d = examples.visible_entropy(Front(), np.array([[0.0, 0.0, 0.8]]), np.random.default_rng(0), None, rays=4, samples=S)
    h = lambda q: -(q * np.log(q) + (1 - q) * np.log(1 - q))
    reach = np.cumprod([1.0] + [0.1] * (S // 2) + [0.5] * (S // 2 - 1))
    by_hand = sum(reach[i] * (h(0.9) if i < S // 2 else h(0.5)) for i in range(S))
    assert np.allclose(d.candidate_uncertainty, by_hand, rtol=0, atol=1e-9) and by_hand < expected


def test_example_coverage_gain_against_a_ball_by_hand():
    """examples/policies.py's coverage_gain on a solid ball seen from two acquired cameras: each candidate's
    score is the share of its rays that hit the ball where neither acquired camera sees it; by hand, each
    ray meets the sphere at its first analytic intersection x, which camera a sees when (a - x) . x > 0. The
    sampled rule counts a thin band past the terminator as seen (the traced segment grazes the ball between
    its samples), so the score is a little below the analytic share and converges to it as the samples
    shrink."""
    from render import camera
    examples = load_examples("policies")
    radius, rays = 0.25, 24
    acquired = np.array([[0.0, 0.0, 0.8], [0.8, 0.0, 0.0]])

    class Ball:
        views = [{"c2w": camera.look_at(torch.as_tensor(a)).numpy(), "mask": np.zeros((64, 64), bool)}
                 for a in acquired]

        def occupancy(self, points):
            return (points.norm(dim=-1) < radius).to(points.dtype)

    def unseen_share(position):
        o, d = (v.double() for v in rays_from_position(torch.as_tensor(position), rays))
        b = (o * d).sum(1)
        disc = b ** 2 - (o * o).sum(1) + radius ** 2
        x = o + (-b - disc.clamp_min(0).sqrt())[:, None] * d
        seen = torch.stack([((torch.as_tensor(a) - x) * x).sum(1) > 0 for a in acquired]).any(0)
        return float(((disc > 0) & ~seen).sum()) / len(x)

    errors = {}
    for samples in (128, 512):
        d = examples.coverage_gain(Ball(), acquired, np.random.default_rng(3), None, rays=rays, samples=samples)
        by_hand = np.array([unseen_share(c) for c in d.candidates])
        assert len(d.candidates) == 20 and by_hand.max() > 0.15 and by_hand.min() < 0.12
        errors[samples] = by_hand - d.candidate_uncertainty
        assert d.uncertainty == max(d.candidate_uncertainty)
    assert (errors[128] >= -1 / rays ** 2).all() and np.abs(errors[128]).max() < 0.06
    assert np.abs(errors[512]).max() < 0.03 and errors[512].mean() < 0.5 * errors[128].mean()


@pytest.mark.parametrize("entry, needle", [
    ("NOFILE.py:antipode", "no such file"),
    ("MINE:nothere", "has no function 'nothere'"),
    ("random=MINE:antipode", "built-in policy's name"),
    ("9x=MINE:antipode", "name '9x'"),
    ("MINE:antipode,MINE:antipode", "antipode given twice"),
    ("BROKEN:antipode", "importing"),
    ("MINE", "unknown"),
])
def test_own_policy_bad_spec_one_line(small_dataset, tiny_checkpoint, tmp_path, entry, needle):
    mine, broken = tmp_path / "mine.py", tmp_path / "broken.py"
    mine.write_text(OWN_POLICIES)
    broken.write_text("raise ImportError('needs a package this machine lacks')\n")
    entry = entry.replace("NOFILE", str(tmp_path / "none")).replace("MINE", str(mine)).replace("BROKEN", str(broken))
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN,
                   "--policies", f"random,{entry}", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "o").exists()


def test_own_policy_that_fails_stops_the_run_in_one_line_and_keeps_the_finished_episodes(small_dataset, tiny_checkpoint,
                                                                                          tmp_path):
    """A policy that raises (or answers no position) ends the run with one line naming it; the episodes
    finished before stay, and the folder is not resumed with changed code for a policy it ran."""
    mine = tmp_path / "mine.py"
    mine.write_text(OWN_POLICIES)
    out = tmp_path / "o"
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--out", str(out)]
    r = run_module("nbv.run", *args, "--policies", f"random,{mine}:fails")
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert r.stderr.strip().splitlines()[-1].endswith("policy fails (%s:fails) failed after 2 acquired views: "
                                                      "RuntimeError: boom" % mine), r.stderr[-2000:]
    done = read_csv(out / "episodes.csv")
    assert [x["policy"] for x in done] == ["random"] * 3       # the first episode, whole; none of the failing one
    r = run_module("nbv.run", *args, "--policies", f"random,{mine}:not_a_position")
    assert r.returncode != 0 and "expected a finite, non-zero (3,) camera position" in r.stderr, r.stderr[-2000:]
    r = run_module("nbv.run", *args, "--policies", f"random,{mine}:adds_a_view")
    assert r.returncode != 0 and "changed the field's views (1 -> 2)" in r.stderr, r.stderr[-2000:]
    mine.write_text(OWN_POLICIES.replace("boom", "fixed"))
    r = run_module("nbv.run", *args, "--policies", f"random,{mine}:fails")
    assert r.returncode != 0 and "policy fails ran there with other code" in r.stderr, r.stderr[-2000:]
    assert read_csv(out / "episodes.csv")[:3] == done


OWN_FIELDS = """
import torch

from nbv.fields import Field


class Ball(Field):
    def _occupancy(self, points):
        return (points.norm(dim=-1) < RADIUS).float()


RADIUS = 0.25


def ball():
    return Ball()


def not_a_field():
    return 3
"""


def test_run_drives_a_field_other_than_the_network(small_dataset, tmp_path):
    """--field visual-hull and --field FILE.py:FACTORY replace the network (no checkpoint is opened):
    every recorded IoU equals the IoU computed here of the same field on the same captures (a fixed
    ball: the same at every step; the visual hull: rebuilt from the views re-captured at the recorded
    poses), and the report redraws the run's views with its field."""
    from model.inference import iou
    from nbv.episode import Episode, capture_at
    from nbv.fields import VisualHullField
    own = tmp_path / "own.py"
    own.write_text(OWN_FIELDS)
    common = ["--data", str(small_dataset), "--checkpoint", str(tmp_path / "none.pt"), *RUN, "--iou-margin", "0.5"]
    r = run_module("nbv.run", *common, "--field", f"{own}:ball", "--policies", "random,even,oracle", "--out", str(tmp_path / "ball"))
    assert r.returncode == 0, r.stderr[-3000:]
    config = json.loads((tmp_path / "ball" / "config.json").read_text())
    assert config["field"]["function"] == "ball" and config["checkpoint"] is None
    rows = read_csv(tmp_path / "ball" / "episodes.csv")
    assert len(rows) == 2 * 2 * 3 * 3
    for oid in {x["object"] for x in rows}:
        ep = Episode(small_dataset / "objects" / oid, 4000)
        expected = iou((ep.points.norm(dim=-1) < 0.25).numpy(), ep.labels)
        assert {float(x["iou"]) for x in rows if x["object"] == oid} == {round(expected, 6)}
    r = run_module("nbv.run", *common, "--field", "visual-hull", "--policies", "random,candidate", "--out", str(tmp_path / "vh"))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(tmp_path / "vh" / "episodes.csv")
    assert len(rows) == 2 * 2 * 2 * 3 and len({x["iou"] for x in rows}) > 4
    episodes = {}
    for x in rows:
        episodes.setdefault((x["object"], int(x["init"]), x["policy"]), []).append(x)
    for (oid, init, _), steps in episodes.items():
        ep, hull = Episode(small_dataset / "objects" / oid, 4000), VisualHullField()
        for x in sorted(steps, key=lambda x: int(x["step"])):
            hull.add_view(*capture_at(ep, init, [float(x[c]) for c in "xyz"]))
            assert round(ep.iou(hull), 6) == float(x["iou"]), (oid, init, x["policy"], x["step"])
    (tmp_path / "vh" / "chosen_views.png").unlink()
    r = run_module("nbv.report", str(tmp_path / "vh"), "--views")
    assert r.returncode == 0 and (tmp_path / "vh" / "chosen_views.png").is_file(), r.stderr[-2000:]
    r = run_module("eval.analyse", str(tmp_path / "vh"))
    assert r.returncode == 2 and "a run of --field visual-hull" in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    own.write_text(OWN_FIELDS.replace("RADIUS = 0.25", "RADIUS = 0.3"))
    r = run_module("nbv.run", *common, "--field", f"{own}:ball", "--policies", "random", "--out", str(tmp_path / "ball"))
    assert r.returncode == 2 and "holds a run with different field" in r.stderr, r.stderr[-2000:]


@pytest.mark.parametrize("field, needle", [
    ("bogus", "choose model or visual-hull"),
    ("OWN:nothere", "has no function 'nothere'"),
    ("OWN:not_a_field", "not_a_field() returned a int, not an nbv.fields.Field"),
    ("visual-hull --direct --policies gradient", "the gradient policy needs the occupancy's gradient"),
])
def test_run_bad_field_one_line(small_dataset, tmp_path, field, needle):
    own = tmp_path / "own.py"
    own.write_text(OWN_FIELDS)
    r = run_module("nbv.run", "--data", str(small_dataset), *RUN, "--policies", "random", "--field",
                   *field.replace("OWN", str(own)).split(), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("module", ["benchmarks.decision", "benchmarks.iou", "benchmarks.psnr", "benchmarks.oracle",
                                    "benchmarks.features"])
def test_benchmarks_bad_input_one_line(small_dataset, tiny_checkpoint, tmp_path, module):
    """Every nbv benchmark names a missing checkpoint, a folder without a dataset and a dataset
    without the test split in one line, before any work (no traceback)."""
    from conftest import run_in_process
    empty = tmp_path / "empty"
    empty.mkdir()
    manifest = json.loads((small_dataset / "manifest.json").read_text())
    (empty / "manifest.json").write_text(json.dumps({**manifest, "objects": {}}))
    cases = [(["--checkpoint", str(tmp_path / "none.pt"), "--data", str(small_dataset)], f"error: {tmp_path / 'none.pt'}: checkpoint not found"),
             (["--checkpoint", str(tiny_checkpoint), "--data", str(tmp_path / "nodata")], f"error: {tmp_path / 'nodata'}: no manifest.json"),
             (["--checkpoint", str(tiny_checkpoint), "--data", str(empty)], "no objects in split 'test'")]
    if module == "benchmarks.oracle":
        cases.append((["--spin", "--checkpoint", str(tiny_checkpoint), "--data", str(tmp_path / "nodata")], "no manifest.json"))
    for args, needle in cases:
        r = run_in_process(module, args)
        assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr[-2000:])

def test_tune_score_picks_by_uncertainty():
    from nbv.tune import score
    decisions = [{"gains": [0.1, 0.5, 0.0], "uncertainty": [[1, 2, 0], [3, 0, 0]]},
                 {"gains": [0.2, 0.0, 0.4], "uncertainty": [[0, 0, 1], [0, 5, 0]]}]
    s = score(decisions, 2)
    assert np.allclose(s["setting_gain"], [(0.5 + 0.4) / 2, (0.1 + 0.0) / 2])
    assert np.isclose(s["oracle_gain"], 0.45) and np.isclose(s["random_gain"], 1.2 / 6)


def test_tune_per_selection_table_by_hand():
    from nbv.tune import per_selection
    decisions = [{"step": 2, "gains": [0.1, 0.5, 0.0], "uncertainty": [[1, 2, 0], [3, 0, 1]]},   # rho +1, -0.5
                 {"step": 3, "gains": [0.2, 0.0, 0.4], "uncertainty": [[0, 1, 2], [0, 5, 1]]}]   # rho +0.5, -0.5
    two, three = per_selection(decisions, [{}, {}], chosen=1)
    assert (two["step"], two["decisions"]) == (2, 1) and np.isclose(two["random_gain"], 0.2)
    assert np.isclose(two["oracle_gain"], 0.5) and np.isclose(two["chosen_gain"], 0.1) and np.isclose(two["best_gain_here"], 0.5)
    assert np.isclose(two["chosen_spearman"], -0.5) and np.isclose(two["best_spearman_here"], 1.0)
    assert np.isclose(three["chosen_gain"], 0.0) and np.isclose(three["best_gain_here"], 0.4)
    assert np.isclose(three["chosen_spearman"], -0.5) and np.isclose(three["best_spearman_here"], 0.5)
    flat = [dict(d, uncertainty=[[1, 1, 1], [2, 2, 2]]) for d in decisions]   # no setting ranks: nan, not a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows = per_selection(flat, [{}, {}], chosen=1)
    assert all(np.isnan(r["chosen_spearman"]) and np.isnan(r["best_spearman_here"]) for r in rows)


def test_tune_held_out_picks_each_fold_by_the_other_folds():
    from nbv.tune import held_out
    # setting 0 wins on objects a and c, setting 1 on b; three objects -> three folds of one object each
    decisions = [{"object": "a", "gains": [0.1, 0.5], "uncertainty": [[0, 1], [1, 0]]},   # s0 -> 0.5, s1 -> 0.1
                 {"object": "b", "gains": [0.2, 0.0], "uncertainty": [[0, 1], [1, 0]]},   # s0 -> 0.0, s1 -> 0.2
                 {"object": "c", "gains": [0.3, 0.6], "uncertainty": [[0, 1], [1, 0]]}]   # s0 -> 0.6, s1 -> 0.3
    h = held_out(decisions, 2, folds=5)
    # fold a: b+c say s0 (0.6 vs 0.5) -> 0.5; fold b: a+c say s0 -> 0.0; fold c: a+b say s0 (0.5 vs 0.3) -> 0.6
    assert h["folds"] == 3 and h["chosen_per_fold"] == [0, 0, 0]
    assert np.isclose(h["held_out_gain"], (0.5 + 0.0 + 0.6) / 3) and np.isclose(h["oracle_gain"], (0.5 + 0.2 + 0.6) / 3)
    decisions[2]["gains"] = [0.3, 0.0]                                                   # now c prefers s1 too
    h = held_out(decisions, 2, folds=2)                                                 # folds {a, c} and {b}
    assert h["chosen_per_fold"] == [1, 0] and np.isclose(h["held_out_gain"], (0.1 + 0.3 + 0.0) / 3)
    assert held_out(decisions[:1], 2, folds=5) is None


def test_tune_cli_writes_a_usable_preset(small_dataset, tiny_checkpoint, tmp_path):
    from nbv.uncertainty import PRESETS, load_preset
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
            "--objects", "1", "--budget", "2", "--iou-points", "1000", "--grid", "16", "--out", str(tmp_path / "t")]
    r = run_module("nbv.tune", *args)
    assert r.returncode == 0, r.stderr[-3000:]
    result = json.loads((tmp_path / "t" / "tune.json").read_text())
    (episode,) = (tmp_path / "t" / "episodes").glob("*.json")
    written = episode.stat().st_mtime_ns
    r = run_module("nbv.tune", *args)                      # resumes: the saved episode is reused, not recomputed
    assert r.returncode == 0 and episode.stat().st_mtime_ns == written, r.stderr[-3000:]
    assert json.loads((tmp_path / "t" / "tune.json").read_text()) == result
    assert result["decisions"] == 1 and len(result["table"]) == 384
    assert result["oracle_gain"] >= result["best_gain"] >= min(row["mean_gain"] for row in result["table"])
    assert result["held_out"] is None                       # one object: nothing to hold out
    tuned = next(row["mean_gain"] for row in result["table"]
                 if all(row[k] == getattr(PRESETS["tuned-3d"], k) for k in ("lambda_s", "lambda_u", "lambda_t", "lambda_d", "lam")))
    assert set(result["named"]) == {"paper-3d", "tuned-3d"} and result["named"]["tuned-3d"]["gain"] == tuned
    assert result["named"]["paper-3d"]["gain"] == result["base_gain"]
    cfg = load_preset(str(tmp_path / "t" / "preset.json"))
    assert all(getattr(cfg, k) == v for k, v in result["best"].items())
    with pytest.raises(ValueError, match="unknown"):
        load_preset("no-such-preset")


def test_ensemble_field_is_the_mean_of_members_that_share_the_views():
    from nbv.fields import EnsembleField
    a, b = SoftBoxField(width=0.03), SoftBoxField(width=0.06)
    ens = EnsembleField([a, CachedField(b, resolution=16)])
    pts = torch.as_tensor(np.random.default_rng(0).uniform(-0.45, 0.45, (500, 3)), dtype=torch.float32)
    members = ens.member_occupancy(pts)
    assert members.shape == (2, 500)
    assert torch.equal(members[0], a.occupancy(pts)) and torch.equal(members[1], CachedField(b, resolution=16).occupancy(pts))
    assert torch.allclose(ens.occupancy(pts), members.mean(0))
    assert torch.all(ens.occupancy(torch.full((1, 3), 0.45)) == 0)         # outside the cube: 0 by protocol
    view = (np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), bool), np.eye(4))
    ens.add_view(*view)
    snap = ens.snapshot()
    ens.add_view(*view)
    assert len(ens.views) == len(a.views) == len(b.views) == 2
    ens.pop_view()
    assert len(a.views) == len(b.views) == 1
    ens.add_view(*view)
    ens.restore(snap)
    assert len(a.views) == len(b.views) == 1
    ens.reset()
    assert ens.views == [] and a.views == [] and b.views == []
    with pytest.raises(ValueError, match="no members"):
        EnsembleField([])


def test_tune_ensemble_of_one_checkpoint_twice_has_no_disagreement(small_dataset, tiny_checkpoint, tmp_path):
    from nbv.tune import parse_search, settings
    search = "lambda_s=2;lambda_u=2;lambda_t=4;lambda_d=0.5;lam=1"             # paper-3d alone
    common = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all", "--objects", "1",
              "--budget", "3", "--iou-points", "1000", "--grid", "16", "--search", search]
    r = run_module("nbv.tune", *common, "--ensemble", str(tiny_checkpoint), "--out", str(tmp_path / "t"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "epistemic" in r.stdout
    (episode,) = (tmp_path / "t" / "episodes").glob("*.json")
    saved = json.loads(episode.read_text())
    assert saved["ensemble"] == [str(tiny_checkpoint)] and len(saved["decisions"]) == 2
    assert settings(parse_search(search)) == [dict(lambda_s=2.0, lambda_u=2.0, lambda_t=4.0, lambda_d=0.5, lam=1.0)]
    for d in saved["decisions"]:
        # the same network twice: the members' mean is the base's occupancy, so "mean" is its paper uncertainty
        assert np.allclose(d["epistemic"]["mean"], d["uncertainty"][0], rtol=1e-5, atol=0)
        for k in ("variance", "std", "bald", "silhouette-variance", "variance-unweighted"):
            assert max(abs(x) for x in d["epistemic"][k]) < 1e-6, k
    result = json.loads((tmp_path / "t" / "tune.json").read_text())
    assert result["ensemble"] == [str(tiny_checkpoint)]
    assert np.isclose(result["epistemic"]["mean"]["gain"], result["table"][0]["mean_gain"])
    assert [r["step"] for r in result["epistemic"]["variance"]["per_selection"]] == [2, 3]
    # without --ensemble the saved episode (searched with one) is not reused: searched again, no epistemic part
    r = run_module("nbv.tune", *common, "--out", str(tmp_path / "t"))
    assert r.returncode == 0 and json.loads((tmp_path / "t" / "tune.json").read_text())["epistemic"] is None
    paper = json.loads(episode.read_text())
    r = run_module("nbv.tune", *common, "--base", "code-3d", "--out", str(tmp_path / "t"))   # another base: searched again
    again = json.loads(episode.read_text())
    assert r.returncode == 0 and again["base"] == "code-3d" and paper["base"] == "paper-3d", r.stderr[-2000:]
    assert again["decisions"][0]["gains"] == paper["decisions"][0]["gains"]                  # same trajectory, same gains
    assert again["decisions"][0]["uncertainty"] != paper["decisions"][0]["uncertainty"]      # code-3d weights by t^2
    r = run_module("nbv.tune", *common, "--ensemble", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "u"))
    assert r.returncode != 0 and "--ensemble" in r.stderr and "missing.pt" in r.stderr and "Traceback" not in r.stderr


def test_tune_scores_the_papers_ablations_and_the_true_error(small_dataset, tiny_checkpoint, tmp_path):
    search = "lambda_s=4;lambda_u=1;lambda_t=8;lambda_d=0.5;lam=0"              # tuned-3d alone
    common = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all", "--objects", "1",
              "--budget", "3", "--iou-points", "1000", "--grid", "16", "--search", search]
    r = run_module("nbv.tune", *common, "--out", str(tmp_path / "a"))
    assert r.returncode == 0, r.stderr[-3000:]
    r = run_module("nbv.tune", *common, "--ablations", "tuned-3d", "--true-error", "--gains-from", str(tmp_path / "a"),
                   "--out", str(tmp_path / "b"))
    assert r.returncode == 0 and "ablations of tuned-3d" in r.stdout and "true view error" in r.stdout, r.stderr[-3000:]
    (episode,) = (tmp_path / "b" / "episodes").glob("*.json")
    for d in json.loads(episode.read_text())["decisions"]:
        err = d["true_error"]
        assert all(len(v) == 20 for v in err.values())
        for kind in ("silhouette_error", "silhouette_error_surface"):                  # a share of the 32 x 32 pixels
            assert all(0 <= x <= 1 and abs(x * 1024 - round(x * 1024)) < 1e-6 for x in err[kind]), kind
        for a, b, c in zip(err["view_error"], err["silhouette_error"], err["depth_error"]):
            assert a >= b - 1e-12                                                      # combined = silhouette + depth part
            assert c != c or c >= 0                                                    # NaN where no ray hits in both
        assert np.allclose(d["ablation"]["full"], d["uncertainty"][0], rtol=1e-6, atol=0)   # the grid's tuned-3d
        for name in ("no-silhouette", "no-depth", "standard-T", "no-rate-of-change"):
            assert not np.allclose(d["ablation"][name], d["ablation"]["full"]), name        # each switch changes scores
            assert min(d["ablation"][name]) >= 0
    result = json.loads((tmp_path / "b" / "tune.json").read_text())
    assert result["ablations"] == "tuned-3d" and np.isclose(result["ablation"]["full"]["gain"], result["best_gain"])
    decisions = json.loads(episode.read_text())["decisions"]
    by_hand = np.mean([d["gains"][int(np.argmax(d["true_error"]["view_error_surface"]))] for d in decisions])
    assert np.isclose(result["true_error"]["view_error_surface"]["gain"], by_hand)
    from nbv.decisions import spearman
    chain = {r["step"]: r for r in result["error_chain"]}
    assert sorted(chain) == [2, 3] and set(chain[2]) == {"step", "error_vs_gain", "best_vs_error", "tuned-3d_vs_error"}
    d2 = next(d for d in decisions if d["step"] == 2)
    assert np.isclose(chain[2]["error_vs_gain"], spearman(d2["true_error"]["view_error"], d2["gains"]), equal_nan=True)
    assert np.isclose(chain[2]["tuned-3d_vs_error"], spearman(d2["uncertainty"][0], d2["true_error"]["view_error"]), equal_nan=True)
    r = run_module("nbv.tune", *common, "--ablations", "no-such", "--out", str(tmp_path / "c"))
    assert r.returncode != 0 and "--ablations" in r.stderr and "Traceback" not in r.stderr


def test_replay_difference_is_relative_over_the_shared_settings():
    from nbv.tune import REPLAY_RTOL, replay_difference
    saved = [[1e-3, 2e-3], [0.5, 0.25]]
    assert replay_difference([], []) == 0.0
    assert replay_difference(saved, saved) == 0.0
    jitter = [[1e-3 * (1 + 3e-6), 2e-3], [0.5, 0.25 * (1 - 2e-6)]]       # float32 rounding of a replay: accepted
    assert 2.9e-6 < replay_difference(jitter, saved) < 3.1e-6 < REPLAY_RTOL
    other = [[2e-3, 1e-3], [0.5, 0.25]]                                    # another trajectory's candidates
    assert replay_difference(other, saved) == pytest.approx(1.0)


def test_tune_widened_grid_reuses_the_measured_gains(small_dataset, tiny_checkpoint, tmp_path):
    from nbv.tune import REPLAY_RTOL, parse_search, settings
    common = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
              "--objects", "1", "--budget", "3", "--iou-points", "1000", "--grid", "16"]
    assert run_module("nbv.tune", *common, "--out", str(tmp_path / "a")).returncode == 0
    (first,) = (tmp_path / "a" / "episodes").glob("*.json")
    search = "lambda_s=4,8;lambda_u=0.5,1;lambda_t=2;lambda_d=0.5;lam=0"
    r = run_module("nbv.tune", *common, "--search", search, "--gains-from", str(tmp_path / "a"), "--out", str(tmp_path / "b"))
    assert r.returncode == 0, r.stderr[-3000:]
    a = json.loads(first.read_text())
    b = json.loads((tmp_path / "b" / "episodes" / first.name).read_text())
    grid_a, grid_b = settings(), settings(parse_search(search))
    assert len(grid_b) == 4 and len(b["decisions"]) == 2
    for da, db in zip(a["decisions"], b["decisions"]):
        assert db["gains"] == da["gains"] and db["step"] == da["step"]
        for j, g in enumerate(grid_b):                  # lambda_s=4, lambda_u=1 is on both grids: recomputed alike
            if g in grid_a:
                assert np.allclose(db["uncertainty"][j], da["uncertainty"][grid_a.index(g)], rtol=REPLAY_RTOL, atol=0)
    result = json.loads((tmp_path / "b" / "tune.json").read_text())
    assert result["gains_from"] == str(tmp_path / "a") and len(result["table"]) == 4
    assert result["measured_not_in_gains_from"] == []
    # a larger set than the earlier search's: its episode reused, the other one measured
    more = [a if a != "1" else "2" for a in common]
    r = run_module("nbv.tune", *more, "--search", search, "--gains-from", str(tmp_path / "a"), "--out", str(tmp_path / "m"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "1 episodes not there, measured" in r.stdout
    episodes = sorted((tmp_path / "m" / "episodes").glob("*.json"))
    assert len(episodes) == 2 and json.loads((tmp_path / "m" / "tune.json").read_text())["measured_not_in_gains_from"] \
        == [p.stem for p in episodes if p.name != first.name]
    assert [d["gains"] for d in json.loads((tmp_path / "m" / "episodes" / first.name).read_text())["decisions"]] \
        == [d["gains"] for d in json.loads(first.read_text())["decisions"]]
    # an earlier search whose uncertainties do not replay is refused, naming the flag; nothing half-written
    a["decisions"][0]["uncertainty"][grid_a.index(grid_b[1])][0] += 1.0
    first.write_text(json.dumps(a))
    r = run_module("nbv.tune", *common, "--search", search, "--gains-from", str(tmp_path / "a"), "--out", str(tmp_path / "c"))
    assert r.returncode != 0 and "--gains-from" in r.stderr and "replay" in r.stderr and "Traceback" not in r.stderr
    assert "relative" in r.stderr and not (tmp_path / "c" / "tune.json").exists()
    r = run_module("nbv.tune", *common, "--base", "code-3d", "--search", search, "--gains-from", str(tmp_path / "b"),
                   "--out", str(tmp_path / "e"))                           # another base: other uncertainties, refused up front
    assert r.returncode != 0 and "base paper-3d" in r.stderr and "code-3d" in r.stderr and "Traceback" not in r.stderr
    for bad, needle in [("lambda_q=1", "unknown key"), ("lambda_s=a", "numbers"), ("lambda_s=1,1", "distinct")]:
        r = run_module("nbv.tune", *common, "--search", bad, "--out", str(tmp_path / "d"))
        assert r.returncode != 0 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]


@pytest.mark.parametrize("write, needle", [
    (lambda out: (out / "config.json").write_text(json.dumps({"grid": 99})), "holds a run with different"),
    (lambda out: (out / "episodes.csv").write_text("object,init,policy,step,iou\n"), "another version"),
])
def test_run_refuses_to_mix_with_another_run(small_dataset, tiny_checkpoint, tmp_path, write, needle):
    out = tmp_path / "o"
    out.mkdir()
    write(out)
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--out", str(out),
                   *RUN)
    assert r.returncode != 0 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]


def test_another_run_is_moved_aside_only_when_asked(tmp_path, capsys):
    from nbv.run_config import RESUME_KEYS, check_same_run
    run = {k: 1 for k in RESUME_KEYS}
    out = tmp_path / "o"
    out.mkdir()
    (out / "config.json").write_text(json.dumps(run | {"grid": 99}))
    (out / "episodes.csv").write_text("old rows\n")
    with pytest.raises(SystemExit):
        check_same_run(out / "config.json", run)
    assert (out / "episodes.csv").is_file()                               # untouched without the flag
    for k in (1, 2):
        (out / "config.json").write_text(json.dumps(run | {"grid": 99}))
        check_same_run(out / "config.json", run, move_aside=True)
        aside = tmp_path / ("o.old" if k == 1 else "o.old-2")
        assert json.loads((aside / "config.json").read_text())["grid"] == 99 and out.is_dir() and not any(out.iterdir())
    assert "moved it to" in capsys.readouterr().err
    (out / "config.json").write_text(json.dumps(run))
    check_same_run(out / "config.json", run, move_aside=True)          # the same run: resumed in place
    assert (out / "config.json").is_file() and not (tmp_path / "o.old-3").exists()


def test_config_lists_the_policies_of_every_run_into_a_folder(tmp_path):
    from nbv.run_config import policies_so_far
    cfg = tmp_path / "config.json"
    assert policies_so_far(cfg, ["candidate", "random"]) == ["candidate", "random"]
    cfg.write_text(json.dumps({"policies": ["candidate", "random"]}))
    assert policies_so_far(cfg, ["oracle", "random"]) == ["candidate", "random", "oracle"]


def test_resume_check_reads_old_configs_and_refuses_other_oracle_points(tmp_path, capsys):
    from nbv.run_config import RESUME_KEYS, check_same_run
    new = {k: 1 for k in RESUME_KEYS} | {"oracle_points": 20000}
    cfg = tmp_path / "config.json"
    cfg.write_text(json.dumps({k: v for k, v in new.items() if k != "oracle_points"}))  # before it was recorded
    check_same_run(cfg, new)                                       # the old default: same run
    with pytest.raises(SystemExit):
        check_same_run(cfg, new | {"oracle_points": 5000})
    assert "oracle_points" in capsys.readouterr().err


def test_resume_check_takes_old_configs_for_the_exact_oracle(tmp_path, capsys):
    from nbv.run_config import RESUME_KEYS, check_same_run
    exact = {k: 1 for k in RESUME_KEYS} | {"oracle_screen": 0.5, "oracle_finalists": None}
    cfg = tmp_path / "config.json"
    cfg.write_text(json.dumps({k: v for k, v in exact.items() if k not in ("oracle_screen", "oracle_finalists")}))  # as written before the oracle screen existed
    check_same_run(cfg, exact)
    with pytest.raises(SystemExit):
        check_same_run(cfg, exact | {"oracle_screen": 0.3, "oracle_finalists": 2})
    assert "oracle_screen" in capsys.readouterr().err


def test_oracle_screening_scores_only_the_finalists_and_keeps_the_best_of_them():
    from nbv.policies import OracleConfig, OracleHooks, admissible_positions, oracle_policy
    truth = lambda pos: float(pos[0] + 2 * pos[1])                        # the "true IoU" of a view
    noisy = lambda pos: truth(pos) + (0.3 if pos[2] > 0.5 else 0.0)       # a screen that is wrong for some views
    acquired = np.array([[0.0, 0.0, 0.8]])
    cands = admissible_positions(np.random.default_rng(5), acquired, 20)
    calls = []

    def score(pos):
        calls.append(pos)
        return truth(pos)
    exact = oracle_policy(None, acquired, np.random.default_rng(5), None, OracleHooks(score))
    assert len(calls) == 20 and np.allclose(exact.position, cands[np.argmax([truth(c) for c in cands])])
    for m in (1, 3, 7):
        calls.clear()
        d = oracle_policy(None, acquired, np.random.default_rng(5), None, OracleHooks(score, noisy), OracleConfig(finalists=m))
        top = np.argsort([-noisy(c) for c in cands], kind="stable")[:m]
        assert len(calls) == m and np.isfinite(d.candidate_uncertainty).sum() == m
        assert np.allclose(d.position, cands[top[np.argmax([truth(cands[k]) for k in top])]])
        assert np.allclose(d.candidate_uncertainty[top], [truth(cands[k]) for k in top])
    calls.clear()
    d = oracle_policy(None, acquired, np.random.default_rng(5), None, OracleHooks(score, noisy), OracleConfig(finalists=20))
    assert len(calls) == 20 and np.allclose(d.position, exact.position)     # as many finalists as candidates: exact


def test_summary_compares_policies_on_the_objects_all_of_them_finished(tmp_path):
    from nbv.episode import FIELDS
    from nbv.summary import summarise_run
    with (tmp_path / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for obj, policies in (("a", ("candidate", "random", "oracle")), ("b", ("candidate", "random"))):
            for p in policies:
                for s in (1, 2):
                    iou = {"a": 0.2, "b": 0.8}[obj] + 0.1 * (s - 1) * (p != "random")
                    w.writerow({"object": obj, "init": 0, "policy": p, "step": s, "iou": iou, "seconds": 0.1,
                                "x": 0, "y": 0, "z": 0.8, "uncertainty": "nan", "candidate_uncertainty": "[]",
                                "psnr": ""})
    summary = summarise_run(tmp_path, 2)
    assert summary["objects"] == 1 and summary["objects_left_out"] == ["b"]
    assert summary["policies"]["random"]["2"]["iou_mean"] == pytest.approx(0.2)  # object b not mixed in
    assert summary["candidate_gap_closed"]["2"] == pytest.approx(1.0)
    assert "1 objects left out" in summary["tables"]


def test_per_object_wins_sign_test_and_fell_by_hand(tmp_path):
    from common.stats import per_object_wins, share_fell, sign_test
    assert sign_test(16, 20) == pytest.approx(2 * (1 + 20 + 190 + 1140 + 4845) / 2 ** 20)   # 0.0118
    assert sign_test(10, 20) == 1.0 and sign_test(0, 3) == pytest.approx(0.25) and sign_test(3, 3) == pytest.approx(0.25)
    diff = np.array([[0.1, -0.05], [-0.2, -0.2], [0.01, 0.03], [0.0, 0.0], [np.nan, np.nan]])  # 5 objects x 2 inits
    w = per_object_wins(diff)          # per object: +0.025, -0.2, +0.02, 0 (a tie: not counted), nan (dropped)
    assert (w["wins"], w["losses"], w["objects"]) == (2, 1, 4)
    assert w["median"] == pytest.approx(0.01) and w["sign_p"] == pytest.approx(1.0)
    a = np.array([[[0.5, 0.4, 0.6], [0.5, 0.6, np.nan]]])                  # 1 object x 2 inits x 3 steps
    assert share_fell(a) == [0.5, 0.0]                                      # step 3: only the finite episode counts


def test_report_cli_rewrites_the_summary_and_per_object_table(tmp_path):
    from nbv.episode import FIELDS
    with (tmp_path / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for obj in "abc":
            for p in ("candidate", "random"):
                for s in (1, 2):
                    iou = 0.5 + (0.1 * (s - 1) * (1 if obj != "c" else -1) if p == "candidate" else 0.0)
                    w.writerow({"object": obj, "init": 0, "policy": p, "step": s, "iou": iou, "seconds": 0.1,
                                "x": 0, "y": 0, "z": 0.8, "uncertainty": "nan", "candidate_uncertainty": "[]", "psnr": ""})
    data = tmp_path / "data"                       # the run's dataset names each object's family
    data.mkdir()
    (data / "manifest.json").write_text(json.dumps({"objects": {o: {"family": f"fam_{o}"} for o in "abc"}}))
    (tmp_path / "config.json").write_text(json.dumps({"data": str(data)}))
    r = run_module("nbv.report", str(tmp_path), fresh=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    vs = summary["vs_random"]["candidate"]["2"]
    assert (vs["wins"], vs["losses"], vs["objects"]) == (2, 1, 3) and vs["median"] == pytest.approx(0.1)
    assert summary["policies"]["candidate"]["2"]["iou_fell"] == pytest.approx(1 / 3)
    assert "2/3" in r.stdout and "fell" in r.stdout
    rows = list(csv.DictReader((tmp_path / "per_object.csv").open()))
    c2 = {x["object"]: float(x["iou_minus_random"]) for x in rows if x["policy"] == "candidate" and x["step"] == "2"}
    assert c2 == pytest.approx({"a": 0.1, "b": 0.1, "c": -0.1})
    assert {x["object"]: x["family"] for x in rows} == {"a": "fam_a", "b": "fam_b", "c": "fam_c"}
    r = run_module("nbv.report", str(tmp_path / "missing"))
    assert r.returncode != 0 and "episodes.csv" in r.stderr and "Traceback" not in r.stderr


def test_compare_reports_iou_and_pose_differences_per_step():
    from nbv.compare import compare

    def row(iou, x=0.0):
        return {"iou": str(iou), "x": str(x), "y": "0", "z": "1"}
    a = {("o", "0", "random", 1): row(0.5), ("o", "0", "random", 2): row(0.6), ("o", "1", "random", 2): row(0.7),
         ("p", "0", "random", 2): row(0.1)}                          # not in b: left out
    b = {("o", "0", "random", 1): row(0.5), ("o", "0", "random", 2): row(0.61, x=0.25), ("o", "1", "random", 2): row(0.7)}
    one, two = compare(a, b)
    assert (one["step"], one["n"], one["max_abs"], one["equal"], one["max_pose"]) == (1, 1, 0.0, 1.0, 0.0)
    assert two["n"] == 2 and np.isclose(two["max_abs"], 0.01) and np.isclose(two["mean_abs"], 0.005)
    assert two["equal"] == 0.5 and two["max_pose"] == 0.25 and np.isclose(two["mean_diff"], 0.005)
    assert two["same_pose"] == 0.5
    a[("o", "0", "oracle", 2)], b[("o", "0", "oracle", 2)] = row(0.9), row(0.8, x=0.5)
    (oracle,) = compare(a, b, ["oracle"])                                 # one policy's rows only
    assert (oracle["n"], oracle["same_pose"], oracle["max_pose"]) == (1, 0.0, 0.5) and np.isclose(oracle["mean_diff"], -0.1)
    assert compare(a, b, ["random"])[1]["n"] == 2


def test_compare_interval_and_wins_are_per_object():
    from common.stats import paired_bootstrap
    from nbv.compare import by_object, compare

    def row(iou):
        return {"iou": str(iou), "x": "0", "y": "0", "z": "1"}
    # B - A per row: object o +0.1 and -0.3 (mean -0.1, a loss), p +0.2, q +0.05 and +0.15 (a win)
    diffs = {("o", "0"): 0.1, ("o", "1"): -0.3, ("p", "0"): 0.2, ("q", "0"): 0.05, ("q", "1"): 0.15}
    a = {(o, i, "candidate", 2): row(0.5) for o, i in diffs}
    b = {(o, i, "candidate", 2): row(0.5 + d) for (o, i), d in diffs.items()}
    (two,) = compare(a, b)
    assert (two["wins"], two["objects"]) == (2, 3) and np.isclose(two["mean_diff"], 0.04)   # rows, not objects
    matrix = by_object(sorted(a), np.array([diffs[k[:2]] for k in sorted(a)]))
    assert matrix.shape == (3, 2) and np.isnan(matrix[1, 1]) and np.allclose(np.nanmean(matrix, 1), [-0.1, 0.2, 0.1])
    _, low, high = paired_bootstrap(matrix)
    assert np.allclose([two["ci_low"], two["ci_high"]], [low, high]) and -0.1 - 1e-9 <= low < high <= 0.2 + 1e-9


def test_compare_pairs_another_policy_of_run_a():
    from nbv.compare import as_policy, compare

    def row(iou):
        return {"iou": str(iou), "x": "0", "y": "0", "z": "1"}
    a = {("o", "0", "random", 2): row(0.5), ("o", "0", "candidate", 2): row(0.9), ("p", "0", "random", 2): row(0.4)}
    b = {("o", "0", "candidate", 2): row(0.6), ("p", "0", "candidate", 2): row(0.6)}
    paired = as_policy(a, "random", ["candidate"])
    assert set(paired) == {("o", "0", "candidate", 2), ("p", "0", "candidate", 2)}
    (two,) = compare(paired, b)
    assert two["n"] == 2 and np.isclose(two["mean_diff"], 0.15) and (two["wins"], two["objects"]) == (2, 2)


def test_compare_pools_runs_of_different_datasets_keeping_equal_object_ids_apart(tmp_path):
    from nbv.compare import load_pooled

    def write(run, rows):
        run.mkdir()
        lines = ["object,init,policy,step,iou,x,y,z"] + [f"{o},0,candidate,2,{v},0,0,1" for o, v in rows]
        (run / "episodes.csv").write_text("\n".join(lines) + "\n")
    # the same object id in two sets: B - A is +0.2 in set 0 and -0.1 in set 1 (two objects, not one)
    write(tmp_path / "a0", [("part0", 0.5)]), write(tmp_path / "b0", [("part0", 0.7)])
    write(tmp_path / "a1", [("part0", 0.6)]), write(tmp_path / "b1", [("part0", 0.5)])
    pooled = load_pooled([tmp_path / "a0", tmp_path / "a1"])
    assert sorted(k[0] for k in pooled) == ["0:part0", "1:part0"]
    r = run_module("nbv.compare", f"{tmp_path / 'a0'},{tmp_path / 'a1'}", f"{tmp_path / 'b0'},{tmp_path / 'b1'}", fresh=True)
    assert r.returncode == 0, r.stderr
    header, columns, line = r.stdout.splitlines()                       # one step: step 2, two rows
    assert header.startswith("2 shared rows") and line.split()[:2] == ["2", "2"] and "+5.00e-02" in line and line.endswith("1/2")
    r = run_module("nbv.compare", f"{tmp_path / 'a0'},{tmp_path / 'a1'}", str(tmp_path / "b0"))
    assert r.returncode != 0 and "pooling" in r.stderr and "Traceback" not in r.stderr


def test_compare_takes_the_psnr_column_and_skips_rows_without_it():
    from nbv.compare import compare
    a = {("o", "0", "candidate", 2): {"iou": "0.5", "psnr": "20.0", "x": "0", "y": "0", "z": "1"},
         ("p", "0", "candidate", 2): {"iou": "0.5", "psnr": "", "x": "0", "y": "0", "z": "1"}}
    b = {("o", "0", "candidate", 2): {"iou": "0.6", "psnr": "21.5", "x": "0", "y": "0", "z": "1"},
         ("p", "0", "candidate", 2): {"iou": "0.7", "psnr": "", "x": "0", "y": "0", "z": "1"}}
    (psnr,) = compare(a, b, metric="psnr")
    assert psnr["n"] == 1 and np.isclose(psnr["mean_diff"], 1.5)
    (iou,) = compare(a, b)
    assert iou["n"] == 2 and np.isclose(iou["mean_diff"], 0.15)


def test_shipped_defaults_are_found_from_any_directory(tmp_path, monkeypatch, small_dataset):
    from pathlib import Path

    from common.cli import PROJECT_DIR, shipped_path
    from nbv.run import parse_args
    assert PROJECT_DIR == ROOT
    monkeypatch.chdir(ROOT)
    assert parse_args([]).checkpoint == Path("checkpoints/cpu3d.pt")        # as given, in the project's folder
    monkeypatch.chdir(tmp_path)
    assert parse_args([]).checkpoint == ROOT / "checkpoints" / "cpu3d.pt"   # elsewhere: the shipped file
    assert shipped_path("checkpoints/none.pt") == Path("checkpoints/none.pt")  # not shipped: as given
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "cpu3d.pt").write_bytes(b"x")
    assert parse_args([]).checkpoint == Path("checkpoints/cpu3d.pt")        # the working directory's own wins
    # end to end from another directory: the default checkpoint loads, the run gets as far as its output
    other = tmp_path / "elsewhere"
    other.mkdir()
    out = other / "runs"
    (out).write_text("a file where the output folder should be")
    r = subprocess.run([sys.executable, "-m", "nbv.run", "--data", str(small_dataset), "--split", "all", "--out", str(out)],
                       cwd=other,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert "checkpoint not found" not in r.stderr and "--out" in r.stderr, r.stderr
