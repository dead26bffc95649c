"""nbv.fields.builtin: the fast path against the direct path, the banded IoU, the feature caches,
snapshots, gradients, the GT and ensemble fields."""

import numpy as np
import pytest
import torch
from conftest import CFG
from fakes import SlabField, SoftBoxField, SoftSphereField

from nbv.fields.builtin import CachedField, sample_grid
from nbv.policies.builtin import (
    admissible_positions,
    candidate_policy,
    position_uncertainty,
)


def test_fast_path_matches_direct_path():
    direct = SoftBoxField()
    cached = CachedField(SoftBoxField(), resolution=64)
    rng = np.random.default_rng(0)
    same = 0
    for _ in range(10):
        acquired = admissible_positions(rng, np.zeros((0, 3)), 1)
        seed = int(rng.integers(1 << 30))
        a = candidate_policy(direct, acquired, np.random.default_rng(seed), CFG)
        b = candidate_policy(cached, acquired, np.random.default_rng(seed), CFG)
        assert np.allclose(a.candidates, b.candidates)
        assert np.allclose(a.candidate_uncertainty, b.candidate_uncertainty, rtol=0.05, atol=1e-3)
        same += int(np.allclose(a.position, b.position))
    assert same >= 9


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
    from nbv.fields.builtin import ModelField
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
    from nbv.fields.builtin import ModelField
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
    from nbv.fields.builtin import ModelField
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


def test_grid_lookup_by_hand():
    """sample_grid: corners at +-0.4 (align_corners), trilinear between them, fading to 0 within one cell
    outside the cube (Field.occupancy zeroes it there); a (C, n, n, n) grid gives (N, C). Values worked
    out by hand on a 3-point grid (nodes at -0.4, 0, 0.4): (0.2, 0.1, 0) is half way in x and a quarter
    of the way in y from the one node that is 1, so 0.5 * 0.75."""
    grid = torch.zeros((3, 3, 3))
    grid[2, 1, 1] = 1.0                                    # the node (0.4, 0, 0)
    pts = torch.tensor([[0.4, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 0.1, 0.0], [0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    assert torch.allclose(sample_grid(grid, pts), torch.tensor([1.0, 0.5, 0.375, 0.0, 0.75]))
    two = torch.stack([grid, 2 * grid])
    assert torch.allclose(sample_grid(two, pts[:2]), torch.tensor([[1.0, 2.0], [0.5, 1.0]]))


def test_ensemble_field_is_the_mean_of_members_that_share_the_views():
    from nbv.fields.builtin import EnsembleField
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


def test_a_model_field_gives_a_silhouette_model_its_masks():
    """A network that takes the views' masks (model.silhouette) answers the same through ModelField
    (per-view maps kept as views arrive) as through model.inference with the masks given at once."""
    from dataclasses import replace as _replace

    from model.config import PROFILES
    from model.inference import predict_occupancy
    from model.network import OccupancyNetwork
    from nbv.fields.builtin import ModelField
    from render.camera import look_at, sphere_positions
    cfg, _ = PROFILES["tiny"]
    torch.manual_seed(0)
    net = OccupancyNetwork(_replace(cfg, resolution=32, decoder=_replace(cfg.decoder, silhouette_input=True))).eval()
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (3, 32, 32, 3), dtype=np.uint8)
    masks = np.zeros((3, 32, 32), bool)
    masks[:, 8:24, 6:20] = True
    c2w = np.stack([look_at(torch.as_tensor(p)).numpy() for p in sphere_positions(3, 2)]).astype(np.float32)
    pts = rng.uniform(-0.4, 0.4, (500, 3)).astype(np.float32)
    field = ModelField(net)
    for i in range(3):
        field.add_view(rgb[i], masks[i], c2w[i])
    via_field = field.occupancy(torch.as_tensor(pts)).numpy()
    np.testing.assert_allclose(via_field, predict_occupancy(net, rgb, c2w, pts, masks=masks), atol=1e-6)
    other = predict_occupancy(net, rgb, c2w, pts, masks=np.ones_like(masks))
    assert np.abs(via_field - other).max() > 1e-4      # the masks are what it was given


def test_a_carved_model_field_is_the_network_times_the_visual_hull():
    """ModelField(carve=True): the network's answer where the masks' visual hull has the point, 0 elsewhere,
    on both paths (fresh points and a recurring point set)."""
    from model.config import PROFILES
    from model.network import OccupancyNetwork
    from nbv.fields.builtin import ModelField
    from render.camera import look_at, sphere_positions
    from render.visual_hull import visual_hull
    cfg, _ = PROFILES["tiny"]
    torch.manual_seed(0)
    from dataclasses import replace as _replace
    net = OccupancyNetwork(_replace(cfg, resolution=32)).eval()
    rng = np.random.default_rng(1)
    rgb = rng.integers(0, 255, (2, 32, 32, 3), dtype=np.uint8)
    masks = np.zeros((2, 32, 32), bool)
    masks[:, 10:22, 9:23] = True
    c2w = np.stack([look_at(torch.as_tensor(p)).numpy() for p in sphere_positions(2, 4)]).astype(np.float32)
    pts = torch.as_tensor(rng.uniform(-0.4, 0.4, (800, 3)), dtype=torch.float32)
    plain, carved = ModelField(net), ModelField(net, carve=True)
    for f in (plain, carved):
        for i in range(2):
            f.add_view(rgb[i], masks[i], c2w[i])
    hull = torch.as_tensor(visual_hull(masks, c2w, pts.numpy()))
    assert 0 < hull.sum() < len(hull)
    expected = plain.occupancy(pts) * hull
    assert torch.allclose(carved.occupancy(pts), expected, atol=1e-6)
    assert torch.allclose(carved.occupancy_fixed("iou", pts), expected, atol=1e-6)
    assert (plain.occupancy(pts)[hull == 0] > 0).all()                 # what the carving removed
