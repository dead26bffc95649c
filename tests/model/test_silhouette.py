"""The generalisation levers of the network: silhouette inputs, view-space conditioning, random rotation."""
from dataclasses import replace

import numpy as np
import pytest
import torch

from model.config import PROFILES
from model.data import ObjectData, rotate_cameras, sample_batch, surface_cells
from model.network import OccupancyNetwork
from model.silhouette import SDF_SCALE_PX, silhouette_features, silhouette_maps
from render.camera import look_at, project_points, sphere_positions
from render.shapes import random_rotation
from render.visual_hull import visual_hull

R = 32


def _net(silhouette: bool, world: bool) -> OccupancyNetwork:
    cfg, _ = PROFILES["tiny"]
    torch.manual_seed(0)
    return OccupancyNetwork(replace(cfg, resolution=R, decoder=replace(cfg.decoder, silhouette_input=silhouette,
                                                                       world_inputs=world))).eval()


def _cameras(k: int, seed: int = 1) -> torch.Tensor:
    return torch.stack([look_at(torch.as_tensor(p)) for p in sphere_positions(k, seed)]).float()


def test_signed_distance_of_a_square_by_hand():
    mask = np.zeros((1, R, R), bool)
    mask[0, 10:20, 10:20] = True          # rows and columns 10..19 inside
    maps = silhouette_maps(mask)[0].numpy()
    assert (maps[0] == mask[0]).all()
    # pixel (15, 15): the nearest outside pixels are row 20 and column 20, 5 away; pixel (15, 25): 6
    # columns right of the last inside column 19
    assert maps[1, 15, 15] == pytest.approx(np.tanh(5 / SDF_SCALE_PX), abs=1e-6)
    assert maps[1, 15, 25] == pytest.approx(np.tanh(-6 / SDF_SCALE_PX), abs=1e-6)
    # a mask without a boundary is all one side
    assert (silhouette_maps(np.ones((1, 4, 4), bool))[0, 1].numpy() == 1).all()
    assert (silhouette_maps(np.zeros((1, 4, 4), bool))[0, 1].numpy() == -1).all()


def test_hull_features_match_the_visual_hull_carving():
    """The least mask value over the views, sampled at the points, is render.visual_hull's carving
    (an independent implementation: nearest pixel, numpy) wherever the point is not on a mask edge."""
    rng = np.random.default_rng(0)
    c2w = _cameras(4)
    masks = np.zeros((4, R, R), bool)
    masks[:, 8:24, 10:22] = True
    pts = torch.as_tensor(rng.uniform(-0.4, 0.4, size=(4000, 3)), dtype=torch.float32)
    uv, z = project_points(pts[None].expand(4, -1, -1), c2w, R)
    visible = (z > 1e-3) & (uv >= 0).all(-1) & (uv <= R).all(-1)
    # sample the mask the way the network does: bilinear, pixel centres at +0.5
    from model.network import pool_features
    sampled = pool_features([silhouette_maps(masks)], torch.where(visible[..., None], uv, torch.full_like(uv, -10.0 * R)), R)
    feats = silhouette_features(sampled, visible, 1, 4)[0]        # (K, N, 4)
    hard = feats[0, :, 3].numpy()
    share = feats[0, :, 2].numpy()
    carved = visual_hull(masks, c2w.double().numpy(), pts.double().numpy())
    # away from the mask edges (a pixel or more inside or outside in every view) the two agree exactly
    frac = (uv - 0.5) - torch.floor(uv - 0.5)
    clean = ((sampled[..., 0] == 0) | (sampled[..., 0] == 1)).all(0).numpy() & (frac.numpy() > 0).all((0, 2))
    assert clean.sum() > 1000
    assert ((hard[clean] > 0.5) == (carved[clean] > 0.5)).all()
    assert (share[clean] >= hard[clean]).all() and (share <= 1).all()
    # the per-view mask channel is zero where the view does not see the point
    assert (feats[:, :, 0].numpy()[~visible.numpy()] == 0).all()


def test_a_model_without_world_inputs_is_invariant_to_turning_the_scene():
    """View space: turning the object and its cameras together changes nothing the views see, so a
    decoder without world-frame inputs answers the same; one with them does not."""
    rng = np.random.default_rng(3)
    images = torch.randint(0, 255, (1, 3, R, R, 3), dtype=torch.uint8)
    masks = torch.zeros(1, 3, R, R, dtype=torch.bool)
    masks[..., 6:26, 8:24] = True
    c2w = _cameras(3)[None]
    pts = torch.as_tensor(rng.uniform(-0.4, 0.4, size=(1, 500, 3)), dtype=torch.float32)
    turn = random_rotation(rng)
    c2w_t = torch.as_tensor(rotate_cameras(turn, c2w.numpy()))
    pts_t = pts @ torch.as_tensor(turn, dtype=torch.float32).T
    for silhouette in (False, True):
        view_space, world = _net(silhouette, world=False), _net(silhouette, world=True)
        with torch.no_grad():
            a, b = view_space(images, c2w, pts, masks), view_space(images, c2w_t, pts_t, masks)
            c, d = world(images, c2w, pts, masks), world(images, c2w_t, pts_t, masks)
        assert torch.allclose(a, b, atol=2e-5), (a - b).abs().max()
        assert (c - d).abs().max() > 1e-3


def test_a_silhouette_model_needs_masks_and_uses_them():
    net = _net(True, True)
    images = torch.randint(0, 255, (1, 2, R, R, 3), dtype=torch.uint8)
    c2w, pts = _cameras(2)[None], torch.zeros(1, 10, 3)
    with pytest.raises(ValueError, match="masks"):
        net(images, c2w, pts)
    empty, full = torch.zeros(1, 2, R, R, dtype=torch.bool), torch.ones(1, 2, R, R, dtype=torch.bool)
    with torch.no_grad():
        assert (net(images, c2w, pts, empty) - net(images, c2w, pts, full)).abs().max() > 1e-4
    with pytest.raises(ValueError, match="view_frequencies"):
        cfg, _ = PROFILES["tiny"]
        OccupancyNetwork(replace(cfg, decoder=replace(cfg.decoder, world_inputs=False, view_frequencies=0)))


def test_rotated_batches_turn_points_and_cameras_together():
    """A turned batch shows the same thing: every query point projects to the same pixel at the same
    depth in the turned camera as the unturned point in the unturned camera, with the same label."""
    rng = np.random.default_rng(0)
    n = 16
    occ = np.zeros((n, n, n), bool)
    occ[4:12, 5:11, 6:10] = True
    c2w = _cameras(6).numpy()
    obj = ObjectData("box", np.zeros((6, R, R, 3), np.uint8), np.zeros((6, R, R), bool), c2w, occ, surface_cells(occ))
    plain = sample_batch([obj], np.random.default_rng(5), 1, 300, 0.3, 3)
    turned = sample_batch([obj], np.random.default_rng(5), 1, 300, 0.3, 3, rotate=True)
    assert torch.equal(plain["labels"], turned["labels"])
    # the same views and points were drawn (the rotation is drawn after them), in a turned frame
    assert not torch.allclose(plain["points"], turned["points"], atol=1e-3)
    uv0, z0 = project_points(plain["points"][0][None].expand(3, -1, -1).double(), plain["c2w"][0].double(), R)
    uv1, z1 = project_points(turned["points"][0][None].expand(3, -1, -1).double(), turned["c2w"][0].double(), R)
    assert torch.allclose(uv0, uv1, atol=1e-3) and torch.allclose(z0, z1, atol=1e-5)
    turn = random_rotation(rng)
    assert np.allclose(turn @ turn.T, np.eye(3)) and np.linalg.det(turn) == pytest.approx(1.0)
