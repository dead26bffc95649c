"""Uncertainty-versus-error analysis: true view error on analytic cases, AUSE, calibration, the
true-error gradient (Mitsuba AD + PyTorch) against finite differences, and the CLIs."""
import html
import json
import shutil
from dataclasses import replace

import numpy as np
import pytest
import torch
from conftest import ROOT, assert_same_decisions, run_module

from common.stats import finite_mean, spearman
from eval.calibration import average_calibration_error, beta_table, recalibrate
from nbv.fields.builtin import Field
from nbv.scoring.uncertainty import PRESETS
from nbv.scoring.view_error import ause, error_images, render_prediction, sparsification, true_geometry, view_error
from render import camera

CFG = replace(PRESETS["paper-3d"], resolution=24, samples=128)


class BallField(Field):
    """Occupancy of a ball: sharp (step) or soft (sigmoid of width ``width``)."""

    def __init__(self, radius, width=0.0):
        super().__init__()
        self.radius, self.width = radius, width

    def predict(self, points):
        d = self.radius - points.norm(dim=-1)
        return torch.sigmoid(d / self.width) if self.width else (d > 0).to(points.dtype)


@pytest.fixture(scope="module")
def sphere_mesh(tmp_path_factory):
    import trimesh
    path = tmp_path_factory.mktemp("sphere") / "sphere.ply"
    trimesh.creation.icosphere(subdivisions=5, radius=0.25).export(path)
    return path


def ray_sphere(o, d, r):
    """Independent ray cast: (hit (M,), t (M,)) of unit rays against the centred sphere."""
    b = (o * d).sum(-1)
    disc = b ** 2 - ((o * o).sum(-1) - r ** 2)
    hit = disc > 0
    return hit, np.where(hit, -b - np.sqrt(np.clip(disc, 0, None)), 0.0)


def test_true_view_error_of_a_smaller_ball_matches_the_analytic_one(sphere_mesh):
    from render.capture import Capturer
    cap = Capturer(str(sphere_mesh))
    pos = np.array([0.3, -0.6, 0.43])
    pos = 0.8 * pos / np.linalg.norm(pos)
    view = render_prediction(BallField(0.2), pos, CFG)
    gt = true_geometry(cap, view, CFG.resolution)
    o, d, zt = (x.numpy() for x in (view.origins, view.directions, view.z_per_t))
    hit_gt, t_gt = ray_sphere(o, d, 0.25)
    hit_pred, t_pred = ray_sphere(o, d, 0.2)
    # Mitsuba's cast of the tessellated sphere agrees with the analytic sphere (pixel centres)
    assert (gt["mask"] == hit_gt).mean() > 0.99
    err = error_images(view.silhouette.numpy(), view.depth.numpy(), gt["mask"], gt["depth"])
    expected_sil = (hit_gt != hit_pred).mean()
    assert expected_sil > 0.05                       # the case is not trivial
    assert abs(err["silhouette"].mean() - expected_sil) <= 0.01
    both = err["both_hit"] & hit_gt & hit_pred
    expected_depth = np.abs(t_pred - t_gt)[both] * zt[both]
    step = (camera.FAR - camera.NEAR) / (CFG.samples - 1)
    # volume rendering of a step occupancy terminates at the first sample inside: within one step
    assert np.abs(err["depth"][both] - expected_depth).max() <= step + 2e-3
    s = view_error(err)
    assert s["view_error"] == pytest.approx(err["silhouette"].mean() + err["depth"].mean() / 0.8)
    # the surface variant of a step field is the same rendering
    assert torch.equal(view.surface_hit, view.silhouette > 0.5)


def test_ause_orderings():
    rng = np.random.default_rng(0)
    err = rng.random(500)
    good = ause(err, err)
    assert good["uncertainty"] == pytest.approx(0.0) and good["oracle"] == 0.0
    bad = ause(err, -err)
    assert bad["uncertainty"] > bad["random"] > 0
    noisy = ause(err, err + 0.3 * rng.random(500))
    assert 0 < noisy["uncertainty"] < noisy["random"]
    curve = sparsification(np.array([3.0, 1.0, 2.0]), np.array([0.9, 0.1, 0.5]), np.array([0, 1 / 3, 2 / 3]))
    assert np.allclose(curve, [2.0, 1.5, 1.0])


def test_spearman_edge_cases():
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert np.isnan(spearman([1, 1, 1], [1, 2, 3]))


def test_finite_mean_skips_nan_and_warns_not_where_nothing_is_left():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # numpy's nanmean would warn "Mean of empty slice" on the second row
        rows = finite_mean([[0.5, np.nan, 1.0], [np.nan, np.nan, np.nan]], 1)
        assert np.isclose(rows[0], 0.75) and np.isnan(rows[1])
        assert finite_mean([np.nan, 2.0, np.inf]) == 2.0


def test_calibration_recovers_a_known_exponent():
    rng = np.random.default_rng(0)
    p_true = rng.random(400000)
    labels = rng.random(len(p_true)) < p_true
    assert average_calibration_error(p_true, labels) < 0.01
    # exponent composition: recalibrate(recalibrate(p, a), b) == recalibrate(p, a b)
    assert np.allclose(recalibrate(recalibrate(p_true, 0.7), 2.0), recalibrate(p_true, 1.4))
    over = recalibrate(p_true, 1 / 1.3)            # pushed away from 0.5: over-confident
    table = beta_table(over, labels)
    assert min(table, key=table.get) == pytest.approx(1.3)
    assert table[1.3] < 0.01 < table[1.0]
    assert np.allclose(recalibrate(p_true, 1.0), p_true)


def test_true_error_gradient_matches_finite_differences(sphere_mesh):
    """Mitsuba AD (ground-truth images) + PyTorch (prediction), against central differences."""
    from eval.error_gradients import TrueErrorGradient
    teg = TrueErrorGradient(str(sphere_mesh), resolution=24, spp=128)
    field = BallField(0.18, width=0.02)
    pos = np.array([0.45, -0.5, 0.4])
    pos = 0.8 * pos / np.linalg.norm(pos)
    cfg = replace(CFG, samples=96)
    E, g = teg.value_and_grad(field, pos, cfg)
    fd = teg.finite_difference(field, pos, cfg, eps=0.02, spp=1024)
    assert E > 0 and np.linalg.norm(fd) > 1e-3
    assert np.linalg.norm(g - fd) / np.linalg.norm(fd) <= 0.1, (g, fd)


@pytest.fixture(scope="module")
def nbv_results(small_dataset, tiny_checkpoint, tmp_path_factory):
    out = tmp_path_factory.mktemp("nbv") / "run"
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
                   "--objects", "1", "--inits", "1", "--budget", "2", "--iou-points", "2000", "--grid", "16",
                   "--policies", "candidate,gradient,random", "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    return out


ANALYSE = ["--episodes", "1", "--gradient-episodes", "1", "--iou-points", "1000", "--calibration-points", "500",
           "--calibration-objects", "1"]




def test_analyse_and_report_end_to_end_and_deterministic(nbv_results, small_dataset, tmp_path):
    splits = {v["split"] for v in json.loads((small_dataset / "manifest.json").read_text())["objects"].values()}
    extra = [] if {"val", "test"} <= splits else ["--skip-calibration"]
    copy = tmp_path / "copy"
    shutil.copytree(nbv_results, copy)
    for folder, fresh in ((nbv_results, False), (copy, True)):   # in-process, then a fresh interpreter: the same decisions
        r = run_module("eval.analyse", str(folder), *ANALYSE, *extra, fresh=fresh)
        assert r.returncode == 0, r.stderr[-3000:]
    a = (nbv_results / "analysis" / "decisions.csv").read_text()
    assert_same_decisions(a, (copy / "analysis" / "decisions.csv").read_text())
    assert len(a.strip().splitlines()) == 1 + 20            # one decision, 20 candidates
    summary = json.loads((nbv_results / "analysis" / "analysis.json").read_text())
    assert summary["decisions"]["replay_max_abs_diff"] < 1e-4   # the replay is the run
    assert summary["gradients"]["n"] >= 1
    r = run_module("eval.report", str(nbv_results), fresh=True)   # (one real command line of each tool end to end)
    assert r.returncode == 0, r.stderr[-2000:]
    page = (nbv_results / "report.html").read_text()
    assert "data:image/png;base64" in page and "Does uncertainty predict error" in page
    assert json.loads((nbv_results / "report.json").read_text())["analysis"]["decisions"]["candidates"] == 20
    shipped = [json.loads((ROOT / "reference" / name / "scores.json").read_text())
               for name in ("uncertainty-3d", "uncertainty-2d")]
    assert "answer at test-split scale" in page and "The 2D checkpoint" in page
    assert all(html.escape(line) in page for s in shipped for line in s["answer"])
    answers = json.loads((nbv_results / "report.json").read_text())["answers"]
    assert [a["decisions"] for a in answers] == [s["decisions"] for s in shipped]
    r = run_module("eval.report", str(nbv_results), "--answer", str(tmp_path / "nothing"))
    assert r.returncode == 0 and "nothing/scores.json: missing" in (nbv_results / "report.html").read_text()


@pytest.mark.parametrize("module", ["eval.analyse", "eval.report"])
def test_missing_inputs_are_one_line_errors(module, tmp_path):
    r = run_module(module, str(tmp_path / "nothing"))
    assert r.returncode != 0 and "Traceback" not in r.stderr and r.stderr.strip().count("\n") == 0, r.stderr
    (tmp_path / "half").mkdir()
    r = run_module(module, str(tmp_path / "half"))
    assert r.returncode != 0 and "Traceback" not in r.stderr and "nbv.run" in r.stderr, r.stderr


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="a GPU is visible: a cuda run replays here")
def test_a_run_replays_on_its_own_device(nbv_results, tmp_path):
    """eval.analyse runs the network where the run did (config.json's device; cpu for older runs): a
    run recorded on a GPU, replayed on a machine without one, is a one-line error that names the way
    out (--device cpu), before anything is written."""
    import shutil
    run = tmp_path / "run"
    shutil.copytree(nbv_results, run, ignore=shutil.ignore_patterns("analysis"))
    config = json.loads((run / "config.json").read_text())
    assert config["device"] == "cpu"
    (run / "config.json").write_text(json.dumps({**config, "device": "cuda"}))
    r = run_module("eval.analyse", str(run), *ANALYSE)
    assert r.returncode == 2 and r.stderr.strip().startswith("error: --device cuda:") and "use --device cpu" in r.stderr
    assert not (run / "analysis").exists()
