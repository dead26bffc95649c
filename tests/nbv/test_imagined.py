"""Imagined views (nbv.scoring.imagined): the change measured against an uncached second computation, the
cheap render against the exact one, the field left as it was, and who may use the features."""
import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from conftest import run_module

from common.grid import grid_points
from model.config import PROFILES
from model.inference import predict_occupancy, render_pixels
from model.network import OccupancyNetwork
from nbv.fields.builtin import CachedField, ModelField, sample_grid
from nbv.scoring.imagined import IMAGINED_FEATURES, ImaginedViews, supports_imagined
from nbv.scoring.scorer import FEATURES, IMAGINED, LearnedScorer, candidate_features
from nbv.scoring.uncertainty import PRESETS
from render.camera import look_at, sphere_positions

TINY2D = replace(PROFILES["tiny"][0], resolution=32, colour_head=True)


def _field(model, views: int, grid: int = 12, seed: int = 0) -> CachedField:
    rng = np.random.default_rng(seed)
    field_ = CachedField(ModelField(model, chunk=700), grid)           # several chunks, a ragged last one
    for k in range(views):
        c2w = look_at(torch.as_tensor(sphere_positions(1, 3 * k + seed)[0])).numpy()
        field_.add_view(rng.integers(0, 256, (32, 32, 3), dtype=np.uint8), np.ones((32, 32), bool), c2w)
    return field_


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(2)
    return OccupancyNetwork(TINY2D).eval()


def test_the_scorers_imagined_columns_hold_what_the_imagined_views_compute(model):
    """candidate_features puts each candidate's ImaginedViews.features under the columns of their
    names (and only there: the other columns do not change with the imagined ones switched off)."""
    field_ = _field(model, 2)
    cands = sphere_positions(2, 7)
    acquired = np.array([v["c2w"][:3, 3] for v in field_.views])
    cfg = replace(PRESETS["tuned-3d"], resolution=8, samples=32)
    x = candidate_features(field_, cands, acquired, cfg)
    for row, pos in zip(x, cands, strict=True):
        imagined = ImaginedViews(field_).features(pos)
        assert set(imagined) == set(IMAGINED)
        for name, value in imagined.items():
            assert row[FEATURES.index(name)] == pytest.approx(value, rel=1e-6, abs=1e-9)
        assert any(v != 0 for v in imagined.values())                    # a case that can tell columns apart


def test_multi_channel_grid_lookup_is_the_scalar_lookup_per_channel():
    g = torch.rand(3, 5, 5, 5)
    pts = (torch.rand(40, 3) * 2 - 1) * 0.4
    both = sample_grid(g, pts)
    assert both.shape == (40, 3)
    for c in range(3):
        assert torch.allclose(both[:, c], sample_grid(g[c], pts), atol=1e-6)
    corners = grid_points(5)
    assert torch.allclose(sample_grid(g, corners), g.reshape(3, -1).t(), atol=1e-6)   # [ix, iy, iz] order


@pytest.mark.parametrize("views", [1, 2])
def test_change_equals_an_uncached_recomputation(model, views):
    """imagined_change and imagined_flips from the kept per-view features equal the same numbers
    computed from scratch (predict_occupancy on all views plus the imagined image)."""
    field_ = _field(model, views)
    imagined = ImaginedViews(field_, resolution=8, samples=24, band=0.0)      # band 0: every grid point
    pts = grid_points(12).numpy()
    rgb = np.stack([v["rgb"] for v in field_.views])
    c2w = np.stack([v["c2w"] for v in field_.views])
    before = predict_occupancy(model, rgb, c2w, pts)
    np.testing.assert_allclose(before, imagined.before.numpy(), atol=1e-5)
    for pos in sphere_positions(2, 11):
        f = imagined.features(pos)
        image, _, cam = imagined.image(pos)
        after = predict_occupancy(model, np.concatenate([rgb, image[None]]), np.concatenate([c2w, cam[None]]), pts)
        assert f["imagined_change"] == pytest.approx(float(np.abs(after - before).mean()), abs=1e-6)
        assert f["imagined_flips"] == pytest.approx(float(((after > 0.5) != (before > 0.5)).mean()), abs=1e-9)
        assert f["imagined_change"] > 0


def test_band_counts_only_uncertain_points_over_the_whole_grid(model):
    field_ = _field(model, 1)
    wide = ImaginedViews(field_, resolution=8, samples=24, band=0.0)
    b = 0.5 - float((wide.before - 0.5).abs().median())               # about half the points inside
    narrow = ImaginedViews(field_, resolution=8, samples=24, band=b)
    assert 0 < len(narrow.band) < len(wide.band) == 12 ** 3
    o = narrow.before[narrow.band]
    assert ((o > b) & (o < 1 - b)).all()
    pos = sphere_positions(1, 5)[0]
    # the narrow band's sum is part of the full grid's (the same image, fewer points)
    assert 0 < narrow.features(pos)["imagined_change"] <= wide.features(pos)["imagined_change"] + 1e-9
    assert ImaginedViews(field_, resolution=8, samples=24, band=0.5).features(pos) == dict.fromkeys(IMAGINED_FEATURES, 0.0)


def test_the_cheap_render_approaches_the_exact_one_as_the_grid_refines(model):
    """The render through interpolated pooled features (the grid) against model.inference.render_pixels
    (the network at every sample) at the same pixels: closer on a finer grid, and close on a fine one.
    The model's heads are scaled up so its colours and occupancy vary (an untrained one renders
    nearly one grey everywhere, where any render would pass)."""
    sharp = OccupancyNetwork(TINY2D).eval()
    sharp.load_state_dict(model.state_dict())
    with torch.no_grad():
        sharp.colour_head[-1].weight.mul_(30)
        sharp.head.weight.mul_(8)
    errors = []
    for grid in (6, 12, 40):
        field_ = _field(sharp, 2, grid=grid)
        imagined = ImaginedViews(field_, resolution=8, samples=32)
        pos = sphere_positions(1, 7)[0]
        rgb, mask, cam = imagined.image(pos)
        assert rgb.shape == (32, 32, 3) and rgb.dtype == np.uint8 and mask.shape == (32, 32)
        centre = np.arange(2, 32, 4)
        pix = (centre[:, None] * 32 + centre[None]).reshape(-1)
        exact = render_pixels(sharp, np.stack([v["rgb"] for v in field_.views]), np.stack([v["c2w"] for v in field_.views]),
                              cam, pix, samples=32)
        errors.append(float(np.abs(rgb.reshape(-1, 3)[pix] / 255 - exact).mean()))
        assert np.array_equal(rgb[::4, ::4], rgb[2::4, 2::4])            # each render pixel repeated 4 x 4
        assert exact.std() > 0.2                                          # colours that differ
    assert errors[0] > errors[1] > errors[2] and errors[2] < 0.004, errors


def test_the_field_is_left_as_it_was(model):
    field_ = _field(model, 2)
    grid = field_.grid().clone()
    n_views, blocks = len(field_.views), len(field_.field._fixed["cached-grid"][1])
    cands = sphere_positions(3, 4)
    acquired = np.array([v["c2w"][:3, 3] for v in field_.views])
    cfg = replace(PRESETS["tuned-3d"], resolution=8, samples=32)
    x = candidate_features(field_, cands, acquired, cfg)
    assert np.isfinite(x).all()
    assert len(field_.views) == n_views and len(field_.field._fixed["cached-grid"][1]) == blocks
    assert field_.is_fresh() and torch.equal(field_.grid(), grid)
    again = candidate_features(field_, cands, acquired, cfg)
    assert np.array_equal(x, again)                                       # deterministic
    skipped = candidate_features(field_, cands, acquired, cfg, imagined=False)
    j = [FEATURES.index(n) for n in IMAGINED]
    assert np.isnan(skipped[:, j]).all() and np.array_equal(np.delete(skipped, j, 1), np.delete(x, j, 1))


def test_fields_that_cannot_imagine_get_nan_and_a_clear_error(model):
    three_d = OccupancyNetwork(replace(TINY2D, colour_head=False)).eval()
    field_ = _field(three_d, 1)
    assert not supports_imagined(field_) and not supports_imagined(field_.field) and supports_imagined(_field(model, 1))
    with pytest.raises(ValueError, match="colour head"):
        ImaginedViews(field_)
    with pytest.raises(ValueError, match="no view"):
        ImaginedViews(_field(model, 0))
    cfg = replace(PRESETS["tuned-3d"], resolution=8, samples=32)
    x = candidate_features(field_, sphere_positions(2, 1), np.zeros((1, 3)), cfg)
    j = [FEATURES.index(n) for n in IMAGINED]
    assert np.isnan(x[:, j]).all() and np.isfinite(np.delete(x, j, 1)).all()


def test_only_a_scorer_that_weights_them_asks_for_them(tmp_path, small_dataset, tiny_checkpoint):
    w = np.zeros(len(FEATURES))
    w[FEATURES.index("u_tuned")] = 1.0
    assert not LearnedScorer(FEATURES, w, {}).uses_imagined
    w[FEATURES.index("imagined_flips")] = 0.5
    scorer = LearnedScorer(FEATURES, w, {})
    assert scorer.uses_imagined and scorer.used_features() == ["u_tuned", "imagined_flips"]
    path = tmp_path / "imagined.json"
    path.write_text(json.dumps(scorer.to_json()))
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
                   "--objects", "1", "--inits", "1", "--budget", "2", "--policies", "candidate", "--scorer", str(path),
                   "--out", str(tmp_path / "run"))
    assert r.returncode == 2 and "colour head" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "run" / "episodes.csv").exists()
