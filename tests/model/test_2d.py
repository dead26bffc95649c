"""The 2D-supervision setting: compositing by hand, the colour head, training, recon PSNR, nbv.run."""
import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from conftest import run_module

from model.config import PROFILES
from model.network import OccupancyNetwork
from model.render2d import psnr, render_rays
from render.volume import composite


def test_composite_by_hand():
    o = torch.tensor([[0.5, 0.0, 1.0]])
    c = torch.tensor([[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]])
    out = composite(o, c, t=torch.tensor([1.0, 2.0, 3.0]))
    # weights: 0.5, 0.5 * 1 * 0, 0.5 * 1 * 1 -> 0.5, 0, 0.5; nothing left for the white background
    assert torch.allclose(out["weights"], torch.tensor([[0.5, 0.0, 0.5]]))
    assert torch.allclose(out["colour"], torch.tensor([[0.5, 0.0, 0.5]]))
    assert torch.allclose(out["depth"], torch.tensor([2.0]))
    empty = composite(torch.zeros(1, 3), c)
    assert torch.allclose(empty["colour"], torch.ones(1, 3))            # white background
    half = composite(torch.tensor([[0.5, 0.0, 0.0]]), c)
    assert torch.allclose(half["colour"], torch.tensor([[1.0, 0.5, 0.5]]))  # 0.5 red + 0.5 white


def test_psnr():
    assert psnr(np.zeros(10), np.full(10, 0.1)) == pytest.approx(20.0)


TINY2D = replace(PROFILES["tiny"][0], resolution=32, colour_head=True)


def test_colour_head_shapes_and_view_permutation_invariance():
    torch.manual_seed(0)
    model = OccupancyNetwork(TINY2D).eval()
    images = torch.randint(0, 255, (1, 3, 32, 32, 3), dtype=torch.uint8)
    from render.camera import camera_rays, look_at
    cams = torch.stack([look_at(torch.tensor(p)) for p in ([0.8, 0, 0], [0, 0.8, 0], [0, 0, 0.8])]).float()[None]
    target = look_at(torch.tensor([0.0, -0.8, 0.0])).float()
    o, d, _ = camera_rays(target, 32)
    with torch.no_grad():
        a = render_rays(model, model.encode_views(images), cams, o[None, :50], d[None, :50], target[None], 16)
        perm = [2, 0, 1]
        b = render_rays(model, model.encode_views(images[:, perm]), cams[:, perm], o[None, :50], d[None, :50],
                        target[None], 16)
    assert a["colour"].shape == (1, 50, 3) and a["occupancy"].shape == (1, 50, 16)
    assert torch.allclose(a["colour"], b["colour"], atol=1e-5)
    assert ((a["colour"] >= 0) & (a["colour"] <= 1)).all()
    # the inference fast path (only in-cube samples) equals the batched path
    with torch.enable_grad():
        c = render_rays(model, model.encode_views(images), cams, o[None, :50], d[None, :50], target[None], 16)
    assert torch.allclose(a["colour"], c["colour"].detach(), atol=1e-5)


def test_render_pixels_fixed_matches_render_pixels_as_views_come_and_go():
    """ModelField.render_pixels_fixed (per-view features of the target rays' samples kept) renders
    what model.inference.render_pixels renders from scratch, after acquisitions, an undo, a new view
    and a reset, for two targets (two cache keys) and a target whose pixels change under one key."""
    from model.inference import render_pixels
    from nbv.fields.builtin import ModelField
    from render.camera import look_at, sphere_positions
    torch.manual_seed(1)
    model = OccupancyNetwork(TINY2D).eval()
    field_ = ModelField(model, chunk=500)             # several chunks, a ragged last one
    rng = np.random.default_rng(4)
    targets = [(look_at(torch.tensor(p)).numpy(), rng.integers(0, 32 * 32, 60)) for p in ([0.0, -0.8, 0.0], [0.5, 0.5, 0.3])]

    def view(k):
        return rng.integers(0, 256, (32, 32, 3), dtype=np.uint8), np.zeros((32, 32), bool), \
            look_at(torch.as_tensor(sphere_positions(1, k)[0])).numpy()

    def check():
        rgb = np.stack([v["rgb"] for v in field_.views])
        c2w = np.stack([v["c2w"] for v in field_.views])
        for i, (t, pix) in enumerate(targets):
            fast = field_.render_pixels_fixed(f"t{i}", t, pix, samples=24)
            slow = render_pixels(model, rgb, c2w, t, pix, samples=24)
            assert fast.shape == slow.shape == (len(pix), 3)
            np.testing.assert_allclose(fast, slow, atol=2e-6)

    for k in range(3):
        field_.add_view(*view(k))
        check()
    field_.pop_view()
    check()
    field_.add_view(*view(5))
    check()
    assert len(field_._fixed["t0"][1]) == 3                  # one cached feature block per current view
    targets[1] = (targets[1][0], rng.integers(0, 32 * 32, 40))  # other pixels under the same key: recomputed
    check()
    field_.reset()
    field_.add_view(*view(8))
    check()


@pytest.fixture(scope="module")
def run2d(small_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("run2d")
    r = run_module("model.train", "--data", str(small_dataset), "--supervision", "2d", "--profile", "tiny",
                   "--out", str(out), "--steps", "40", "--val-every", "20", "--val-split", "train", "--no-progress")
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def test_train_2d_writes_a_2d_checkpoint_with_psnr(run2d):
    from model.checkpoint import load_model
    model, state = load_model(run2d / "best.pt")
    assert state["supervision"] == "2d" and model.cfg.colour_head
    curve = (run2d / "curve.csv").read_text().splitlines()
    assert "val_psnr_mean" in curve[0] and len(curve) == 3
    first, last = (float(x) for x in (curve[1].split(",")[1], curve[2].split(",")[1]))
    assert np.isfinite(first) and np.isfinite(last)


def test_recon_and_nbv_with_a_2d_checkpoint(run2d, small_dataset, tmp_path):
    r = run_module("eval.recon", "--data", str(small_dataset), "--checkpoint", str(run2d / "best.pt"), "--split", "all",
                   "--objects", "1", "--points", "2000", "--meshes", "1", "--psnr-views", "2", "--psnr-pixels", "50",
                   "--psnr-samples", "32", "--max-views", "3", "--out", str(tmp_path / "recon"))
    assert r.returncode == 0, r.stderr[-3000:]
    recon = json.loads((tmp_path / "recon" / "recon.json").read_text())
    assert all(np.isfinite(recon["model"][str(k)]["psnr_mean"]) for k in (1, 2, 3))
    assert (tmp_path / "recon" / "renders.png").is_file()
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(run2d / "best.pt"), "--split", "all",
                   "--objects", "1", "--inits", "1", "--budget", "2", "--iou-points", "1000", "--grid", "16",
                   "--psnr-views", "1", "--psnr-pixels", "50", "--policies", "candidate,random", "--out", str(tmp_path / "nbv"))
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads((tmp_path / "nbv" / "summary.json").read_text())
    assert summary["metrics"] == ["iou", "psnr"]
    assert np.isfinite(summary["policies"]["candidate"]["2"]["psnr_mean"])
    assert "candidate" in summary["vs_random_psnr"]
    assert json.loads((tmp_path / "nbv" / "config.json").read_text())["preset"] == "paper-2d"
    assert (tmp_path / "nbv" / "psnr_vs_views.png").is_file()


def test_tune_with_a_2d_checkpoint_measures_each_candidates_psnr_gain(run2d, small_dataset, tmp_path):
    """Every decision holds the 20 candidates' PSNR gains; one of them, recomputed on a fresh field
    (first view, then the candidate), is the same; a replay with --gains-from reuses them."""
    from model.checkpoint import load_model
    from nbv.episodes.acquisition import acquire, first_position
    from nbv.episodes.episode import Episode
    from nbv.fields.builtin import ModelField
    common = ["--data", str(small_dataset), "--checkpoint", str(run2d / "best.pt"), "--split", "all", "--objects", "2",
              "--budget", "2", "--iou-points", "1000", "--grid", "16", "--psnr-views", "2", "--psnr-pixels", "50",
              "--search", "lambda_s=0.5;lambda_u=1;lambda_t=4;lambda_d=0.5;lam=0", "--features", "--folds", "2"]
    r = run_module("nbv.tune", *common, "--out", str(tmp_path / "t"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "mean PSNR gain of the pick (dB)" in r.stdout
    episodes = sorted((tmp_path / "t" / "episodes").glob("*.json"))
    d = json.loads(episodes[0].read_text())["decisions"][0]
    assert len(d["psnr_gains"]) == 20 and np.isfinite(d["psnr_gains"]).all() and np.ptp(d["psnr_gains"]) > 0
    from nbv.scoring.scorer import FEATURES
    x = np.array(d["features"])                                          # a 2D model imagines views: all finite
    assert np.isfinite(x).all() and np.ptp(x[:, FEATURES.index("imagined_change")]) > 0
    # the gain recomputed the direct way: the captures' colours rendered at the target pixels with
    # every view's features computed afresh (not the search's cached path), PSNR = -10 log10(MSE)
    from model.inference import render_pixels
    model, _ = load_model(run2d / "best.pt")
    ep = Episode(small_dataset / "objects" / d["object"], 1000, 2, 50)
    field_ = ModelField(model)

    def direct_psnr():
        rgb, c2w, masks = (np.stack([v[k] for v in field_.views]) for k in ("rgb", "c2w", "mask"))
        pred = np.concatenate([render_pixels(model, rgb, c2w, t, pix, masks=masks) for t, pix, _ in ep.psnr_targets])
        true = np.concatenate([g for _, _, g in ep.psnr_targets])
        return -10 * np.log10(np.mean((pred.astype(np.float64) - true) ** 2))
    acquire(ep, field_, 0, first_position(d["object"], 0, 0))
    before = direct_psnr()
    acquire(ep, field_, 0, np.array(d["candidates"][7]))
    assert direct_psnr() - before == pytest.approx(d["psnr_gains"][7], abs=1e-3)   # PSNRs are rounded to 1e-4
    r = run_module("nbv.tune", *common, "--gains-from", str(tmp_path / "t"), "--out", str(tmp_path / "again"))
    assert r.returncode == 0, r.stderr[-3000:]
    again = json.loads((tmp_path / "again" / "episodes" / episodes[0].name).read_text())["decisions"][0]
    assert again["psnr_gains"] == d["psnr_gains"] and again["features"] == d["features"]
    other = [a if a != "50" else "40" for a in common]                 # other PSNR pixels: measured, not reused
    r = run_module("nbv.tune", *other, "--gains-from", str(tmp_path / "t"), "--out", str(tmp_path / "other"))
    assert r.returncode == 0, r.stderr[-3000:]
    measured = json.loads((tmp_path / "other" / "episodes" / episodes[0].name).read_text())["decisions"][0]
    assert measured["gains"] == d["gains"] and len(measured["psnr_gains"]) == 20 and measured["psnr_gains"] != d["psnr_gains"]
    r = run_module("nbv.learn", "--train", str(tmp_path / "t"), "--target", "both", "--folds", "2",
                   "--out", str(tmp_path / "scorer.json"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "PSNR gain (dB) of the pick" in r.stdout


def test_tune_records_each_candidates_colour_error_and_replays_its_own_folder(run2d, small_dataset, tmp_path):
    """A search into a folder whose episodes lack records replays them, the measured gains kept; a
    2D model's colour error of a candidate is the PSNR path's (a second implementation) error; and
    eval.scores ranks by it."""
    from common.hashing import stable_seed
    from model.checkpoint import load_model
    from nbv.episodes.acquisition import acquire, capture_at, first_position
    from nbv.episodes.episode import Episode, targets_psnr
    from nbv.fields.builtin import ModelField
    common = ["--data", str(small_dataset), "--checkpoint", str(run2d / "best.pt"), "--split", "all", "--objects", "2",
              "--budget", "3", "--iou-points", "1000", "--grid", "16", "--psnr-views", "2", "--psnr-pixels", "50",
              "--search", "lambda_s=0.5,1;lambda_u=4;lambda_t=2;lambda_d=0.5;lam=1", "--features", "--folds", "2",
              "--out", str(tmp_path / "t")]
    r = run_module("nbv.tune", *common)
    assert r.returncode == 0, r.stderr[-3000:]
    path = sorted((tmp_path / "t" / "episodes").glob("*.json"))[0]
    episode = json.loads(path.read_text())
    for d in episode["decisions"]:                    # marked: a replay keeps these, a measurement would not
        d["gains"] = [g + 1.0 for g in d["gains"]]
        d["psnr_gains"] = [g + 1.0 for g in d["psnr_gains"]]
    path.write_text(json.dumps(episode))
    r = run_module("nbv.tune", *common, "--true-error", "--baselines", "--ablations", "paper-2d")
    assert r.returncode == 0, r.stderr[-3000:]
    replayed = json.loads(path.read_text())
    assert replayed["colour_error"] and replayed["true_error"]
    for old, new in zip(episode["decisions"], replayed["decisions"], strict=True):
        assert new["gains"] == old["gains"] and new["psnr_gains"] == old["psnr_gains"]
        assert new["features"] == old["features"] and len(new["true_error"]["colour_error"]) == 20
    d = replayed["decisions"][0]
    model, _ = load_model(run2d / "best.pt")
    ep = Episode(small_dataset / "objects" / d["object"], 1000, 2, 50)
    field_ = ModelField(model)
    acquire(ep, field_, 0, first_position(d["object"], 0, 0))
    position = np.array(d["candidates"][7])
    rgb, _, c2w = capture_at(ep, 0, position)
    rng = np.random.default_rng(stable_seed(d["object"], 0, "colour-error", *np.round(position, 6)))
    pixels = rng.integers(0, rgb.shape[0] * rgb.shape[1], size=100)
    expected = targets_psnr([(c2w, pixels, rgb.reshape(-1, 3)[pixels] / 255.0)], field_)   # the cached-features path
    assert -10 * np.log10(d["true_error"]["colour_error"][7]) == pytest.approx(expected, abs=1e-3)
    r = run_module("eval.scores", str(tmp_path / "t"))
    assert r.returncode == 0, r.stderr[-3000:]
    table = json.loads((tmp_path / "t" / "scores" / "scores.json").read_text())["table"]
    assert table["true colour error (GT)"]["all"]["spearman_error_colour"]["mean"] > 0.99
    assert table["random"]["all"]["spearman_error_colour"]["mean"] == 0.0
    assert "paper-2d against the true colour error" in r.stdout
