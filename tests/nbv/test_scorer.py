"""The learned view scorer: hand-computed features, the ridge fit, the candidate policy with a scorer, nbv.learn."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest
import torch
from conftest import run_module
from fakes import SoftBoxField

from nbv.learn import (
    design_of,
    fit_listwise,
    fit_listwise_pooled,
    fit_ridge,
    pick_gains,
    scores_of,
)
from nbv.policies.builtin import CandidateConfig, candidate_policy
from nbv.scoring.scorer import (
    BASE_FEATURES,
    FEATURES,
    IMAGINED,
    Design,
    LearnedScorer,
    ScorerError,
    average_ranks,
    grid_edges,
    load_scorer,
    occluded_share,
    occupancy_moments,
    spread_along,
    standardise,
    view_features,
)
from nbv.scoring.uncertainty import PRESETS, ray_uncertainty, view_uncertainty


def _two_rays():
    """Two rays of four samples, all inside the cube; t = 0.4, 0.5, 0.6, 0.7."""
    t = torch.tensor([0.4, 0.5, 0.6, 0.7], dtype=torch.float64)
    points = torch.zeros(2, 4, 3, dtype=torch.float64)
    points[..., 0] = t - 0.55                                      # x in [-0.15, 0.15]
    occ = torch.tensor([[0.1, 0.6, 0.2, 0.0], [0.3, 0.3, 0.3, 0.3]], dtype=torch.float64)
    return points, occ, t


def test_view_features_by_hand():
    points, occ, t = _two_rays()
    f = dict(zip(FEATURES, view_features(points, occ, t, [0.8, 0, 0], np.array([[0, 0.8, 0]]), []), strict=True))
    s1, s2 = 1 - 0.9 * 0.4 * 0.8 * 1.0, 1 - 0.7 ** 4                # 0.712, 0.7599
    assert f["silhouette"] == pytest.approx((s1 + s2) / 2)
    assert f["u_sil"] == pytest.approx(((1 - (2 * (s1 - 0.5)) ** 2) + (1 - (2 * (s2 - 0.5)) ** 2)) / 2)
    assert f["boundary"] == 1.0                                      # both s in (0.1, 0.9)
    assert f["surface"] == 0.5                                       # only ray 1 exceeds 0.5
    assert f["haze"] == 0.5                                          # ray 2: s > 0.5, no sample above 0.5
    assert f["hull"] == 1.0 and f["hull_excess"] == 0.5              # no views: the hull is the cube
    assert f["hull_gap"] == pytest.approx(0.1 / 0.8)                 # ray 1: surface one sample behind the hull
    assert f["min_dist"] == pytest.approx(math.sqrt(2)) and f["mean_dist"] == pytest.approx(math.sqrt(2))
    assert f["min_antipode_dist"] == pytest.approx(math.sqrt(2)) and f["elevation"] == 0.0
    # the uncertainty columns are view_uncertainty's (hand-checked in test_uncertainty.py) under their
    # presets: the two differ on these rays, so columns wired to the wrong preset fail here
    tuned, paper = (float(view_uncertainty(occ, t, PRESETS[n])) for n in ("tuned-3d", "paper-3d"))
    assert abs(tuned - paper) > 1e-3
    assert (f["u_tuned"], f["u_paper"]) == (pytest.approx(tuned), pytest.approx(paper))
    u = ray_uncertainty(occ, t, PRESETS["tuned-3d"])["u"]
    assert f["u_q90"] == pytest.approx(float(u.min() + 0.9 * (u.max() - u.min())))   # two rays: interpolated
    assert f["hull_depth"] == pytest.approx(4 * 0.1 / 0.8)           # every sample of both rays in the cube
    assert f["outline"] == 0.0 and f["depth_edges"] == 0.0           # two rays are not a grid
    # occluded share: ray 1's T before its samples 1, 0.9, 0.36, 0.288; ray 2's 1, 0.7, 0.49, 0.343
    behind = 0.6 * 0.1 + 0.2 * 0.64 + 0.3 * (0.3 + 0.51 + 0.657)
    assert f["pred_occluded"] == pytest.approx(behind / (0.9 + 1.2))


def test_occluded_share_by_hand():
    """Material behind material: a thin wall seen face-on is barely occluded, the same wall seen
    along its length mostly; nothing at all is 0."""
    face_on = torch.tensor([[0.0, 1.0, 0.0, 0.0, 0.0]] * 4, dtype=torch.float64)
    along = torch.tensor([[1.0, 1.0, 1.0, 1.0, 0.0]], dtype=torch.float64)
    assert occluded_share(face_on) == 0.0                            # every ray's material is its front
    assert occluded_share(along) == pytest.approx(3 / 4)            # three of its four samples lie behind the first
    assert occluded_share(torch.tensor([[0.5, 0.5, 0.0]])) == pytest.approx(0.25 / 1.0)
    assert occluded_share(torch.zeros(3, 4)) == 0.0


def test_spread_along_a_box_by_hand():
    """A solid box's second moments about its centre are diagonal, each the variance of its grid
    points' coordinates along that axis (computed here one axis at a time); the share of the spread
    along a camera's direction is d^T C d / tr C, wherever the box sits; an empty grid prefers none."""
    c = np.linspace(-1, 1, 81)
    inside = [np.abs(c - 0.2) <= 0.5, np.abs(c) <= 0.3, np.abs(c + 0.1) <= 0.1]       # x, y, z sides of a plate
    box = inside[0][:, None, None] & inside[1][None, :, None] & inside[2][None, None, :]
    var = [np.var(c[m]) for m in inside]
    C = occupancy_moments(box)
    assert np.allclose(C, np.diag(var), atol=1e-12)
    share = spread_along(C, np.array([[0.8, 0, 0], [0, 0, -0.8], [0.5, 0.5, 0]]))
    assert np.allclose(share, [var[0] / sum(var), var[2] / sum(var), (var[0] + var[1]) / 2 / sum(var)])
    assert share[1] < 0.05 < 0.5 < share[0]                # looking along the plate's thin side: little spread
    weighted = occupancy_moments(np.where(box, 0.5, 0.0))    # a uniform weight changes nothing
    assert np.allclose(weighted, C)
    assert np.array_equal(occupancy_moments(np.zeros((4, 4, 4))), np.eye(3))


def test_pred_var_along_comes_from_the_decision_grid():
    """candidate_features takes pred_var_along from a CachedField's decision grid, and for a field
    without one from its occupancy on the same grid's points: the same numbers; a box thin in z
    gives the camera above it the least spread."""
    from common.grid import grid_points
    from nbv.fields.builtin import CachedField
    from nbv.scoring.scorer import candidate_features
    cfg = replace(PRESETS["tuned-3d"], resolution=8, samples=32)
    cands, acquired = np.array([[0.8, 0, 0], [0, 0.8, 0], [0, 0, 0.8]]), np.zeros((0, 3))
    cached = CachedField(SoftBoxField(), 32)
    j = FEATURES.index("pred_var_along")
    with_grid = candidate_features(cached, cands, acquired, cfg, visibility=False)[:, j]
    of_field = spread_along(occupancy_moments(SoftBoxField().occupancy(grid_points(32)).reshape(32, 32, 32).numpy()), cands)
    assert np.allclose(with_grid, of_field, rtol=1e-12)
    direct = candidate_features(SoftBoxField(), cands, acquired, cfg, visibility=False)[:, j]
    assert np.allclose(direct, with_grid, rtol=1e-12)
    assert with_grid[2] < with_grid[1] < with_grid[0]      # half sides 0.1 (z) < 0.15 (y) < 0.25 (x)


def test_grid_edges_by_hand():
    """3 x 3 rays, the top-left 2 x 2 hit; depth 0.1 except 0.5 at (0, 1): 12 neighbour pairs, 4
    across the outline, 2 both hitting with a depth jump of 0.4."""
    hit = torch.tensor([[1, 1, 0], [1, 1, 0], [0, 0, 0]], dtype=torch.bool).reshape(-1)
    depth = torch.tensor([[0.1, 0.5, 9], [0.1, 0.1, 9], [9, 9, 9]], dtype=torch.float64).reshape(-1)
    assert grid_edges(hit, depth) == (pytest.approx(4 / 12), pytest.approx(2 / 12))
    assert grid_edges(hit, torch.full((9,), 0.3, dtype=torch.float64)) == (pytest.approx(4 / 12), 0.0)


def test_hull_features_follow_the_acquired_masks():
    points, occ, t = _two_rays()
    from render import camera
    c2w = camera.look_at(torch.tensor([0.0, 0.0, 0.8], dtype=torch.float64)).numpy()
    for fill, hull in ((True, 1.0), (False, 0.0)):
        views = [{"mask": np.full((16, 16), fill), "c2w": c2w}]
        f = dict(zip(FEATURES, view_features(points, occ, t, [0.8, 0, 0], np.array([[0, 0, 0.8]]), views), strict=True))
        assert f["hull"] == hull                                     # seen by the view: carved or not
        assert f["hull_excess"] == (0.5 if fill else 0.0)


def test_visibility_features_of_a_ball():
    """A ball of radius 0.2 seen from +x: an acquired camera at the same place sees every surface
    point of the candidate, one opposite sees none, one at +y about a third (the half facing it,
    less the perspective); two cameras at the same place with images of 0 and 255 see every point
    twice, with colour std 0.5. No views, or no occupancy to trace: nothing seen, or NaN."""
    from nbv.scoring.uncertainty import rays_from_position, sample_points
    from render import camera
    def ball(x):
        return (x.norm(dim=-1) < 0.2).to(x.dtype)
    pos = torch.tensor([0.8, 0.0, 0.0], dtype=torch.float64)
    points, t = sample_points(*rays_from_position(pos, 16), 128)
    occ = ball(points)

    def view(p, value):
        return {"c2w": camera.look_at(torch.tensor(p, dtype=torch.float64)).numpy(), "mask": np.zeros((32, 32), bool),
                "rgb": np.full((32, 32, 3), value, np.uint8)}

    def features(views, occupancy=ball):
        f = dict(zip(FEATURES, view_features(points, occ, t, pos.numpy(), np.zeros((0, 3)), views, occupancy), strict=True))
        return f["surface"], f["unseen"], f["seen_once"], f["photo_spread"]

    surface = float(occ.amax(-1).mean())
    assert surface > 0.1
    assert features([view([0.8, 0, 0], 0)]) == pytest.approx((surface, 0.0, surface, 0.0))
    assert features([view([-0.8, 0, 0], 0)]) == pytest.approx((surface, surface, 0.0, 0.0))
    assert features([view([0.8, 0, 0], 0), view([0.8, 0, 0], 255)]) == pytest.approx((surface, 0.0, 0.0, 0.5 * surface))
    _, unseen, once, _ = features([view([0.0, 0.8, 0], 0)])
    assert unseen + once == pytest.approx(surface) and 0.2 < once / surface < 0.5
    assert features([]) == pytest.approx((surface, surface, 0.0, 0.0))
    assert all(math.isnan(v) for v in features([view([0.8, 0, 0], 0)], None)[1:])
    no_rgb = [{k: v for k, v in view([0.8, 0, 0], 0).items() if k != "rgb"}]
    assert math.isnan(features(no_rgb)[3]) and features(no_rgb)[2] == pytest.approx(surface)

    # A soft ball (o = 0.2 inside, as a 2D model's haze): a ray's surface is where its opacity passes
    # 0.5, after 4 samples inside (1 - 0.8^3 < 0.5 < 1 - 0.8^4); the camera it came from sees it.
    def soft(x):
        return 0.2 * ball(x)
    occ = soft(points)
    f = dict(zip(FEATURES, view_features(points, occ, t, pos.numpy(), np.zeros((0, 3)), [view([0.8, 0, 0], 0)], soft),
                 strict=True))
    deep = float(((occ > 0).sum(-1) >= 4).double().mean())
    assert deep > 0.1 and f["surface"] == 0.0
    assert (f["unseen"], f["seen_once"]) == pytest.approx((0.0, deep))


def test_standardise_is_per_column_and_zero_for_constants():
    x = np.array([[1.0, 5.0], [3.0, 5.0]])
    assert np.allclose(standardise(x), [[-1, 0], [1, 0]])


@pytest.mark.parametrize("fit, alpha", [(fit_ridge, 0.01), (fit_listwise, 0.001), (fit_listwise_pooled, 0.001)],
                         ids=["ridge", "listwise", "listwise-pooled"])
def test_fits_recover_a_planted_ranking(fit, alpha):
    rng = np.random.default_rng(0)
    w_true = np.zeros(len(FEATURES))
    w_true[[0, 3, 11]] = [1.0, -0.5, 0.8]
    x = rng.normal(size=(200, 20, len(FEATURES))) * rng.uniform(0.5, 2, size=(200, 1, len(FEATURES)))
    gains = np.stack([standardise(xi) @ w_true for xi in x]) * 0.01 + rng.normal(scale=0.002, size=(200, 20))
    z = design_of(x, Design("standardise"))
    w = fit(z, gains, alpha)
    assert np.dot(w, w_true) / np.linalg.norm(w) / np.linalg.norm(w_true) > 0.95
    learned = pick_gains(scores_of(w, z), gains).mean()
    assert learned > 0.9 * gains.max(-1).mean() and learned > gains.mean() + 0.01


def test_pooled_listwise_weighs_the_decisions_with_more_at_stake():
    """Two kinds of decision whose best candidate two different features point to: in 50 the choice
    is worth 0.1 (feature 0 finds it), in 150 worth 0.001 (feature 1 finds it). Per-decision
    z-scores weigh every decision alike, so the 150 win; the pooled scale follows the 50 worth
    more, and its pick gains more IoU in all."""
    rng = np.random.default_rng(1)
    x = rng.normal(size=(200, 20, len(FEATURES)))
    gains = np.zeros((200, 20))
    best = np.argmax(x[:, :, 0], 1), np.argmax(x[:, :, 1], 1)
    gains[np.arange(50), best[0][:50]] = 0.1
    gains[np.arange(50, 200), best[1][50:]] = 0.001
    z = design_of(x, Design("standardise"))
    per_decision, pooled = fit_listwise(z, gains, 0.01), fit_listwise_pooled(z, gains, 0.01)
    assert per_decision[1] > 2 * abs(per_decision[0])                           # the many decisions
    assert pooled[0] > 2 * abs(pooled[1])                                        # the decisions worth 0.1
    raw = pick_gains(scores_of(pooled, z), gains).mean(), pick_gains(scores_of(per_decision, z), gains).mean()
    assert raw[0] > 2 * raw[1]
    # the pooled scale is one constant: scaling every gain changes nothing
    assert np.allclose(fit_listwise_pooled(z, 7 * gains, 0.01), pooled)


def test_average_ranks_by_hand_ties_share_their_mean_rank():
    x = np.array([[3.0, 0.0], [1.0, 0.0], [3.0, 0.0], [0.0, 2.0]])
    assert np.array_equal(average_ranks(x), [[2.5, 1.0], [1.0, 1.0], [2.5, 1.0], [0.0, 3.0]])


def test_rank_design_ignores_monotone_rescaling_and_adds_pair_products():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(20, len(FEATURES)))
    warped = x.copy()
    warped[:, 0] = np.exp(5 * x[:, 0])                         # one outlier-heavy, monotone change of u_tuned
    rank, plain = Design("rank", ("u_tuned", "hull")), Design("standardise", ("u_tuned", "hull"))
    assert np.allclose(rank.matrix(x), rank.matrix(warped))
    assert not np.allclose(plain.matrix(x), plain.matrix(warped))
    m = plain.matrix(x)
    assert plain.columns[-1] == "u_tuned*hull" and m.shape == (20, len(FEATURES) + 1)
    z = standardise(x)
    assert np.allclose(m[:, :-1], z)
    assert np.allclose(m[:, -1], standardise((z[:, 0] * z[:, FEATURES.index("hull")])[:, None])[:, 0])
    with pytest.raises(ValueError, match="nope"):
        Design("rank", ("u_tuned", "nope"))


def test_scorer_with_a_design_round_trips_through_its_file(tmp_path):
    rng = np.random.default_rng(4)
    design = Design("rank", ("u_tuned", "hull", "min_dist"))
    scorer = LearnedScorer(FEATURES, rng.normal(size=len(design.columns)), {"note": 1}, design)
    (tmp_path / "s.json").write_text(json.dumps(scorer.to_json()))
    back = load_scorer(tmp_path / "s.json")
    x = rng.normal(size=(20, len(FEATURES)))
    assert back.design == design and np.allclose(back.score(x), scorer.score(x)) and back.digest() == scorer.digest()
    plain = LearnedScorer(FEATURES, scorer.weights[:len(FEATURES)], {})
    assert "transform" not in plain.to_json()                   # files of the default design are as before
    assert LearnedScorer(FEATURES, plain.weights, {}, Design("rank")).digest() != plain.digest()
    for broken, message in (({"transform": "log"}, "transform 'log'"), ({"pair_weights": [1.0]}, "pair weights")):
        (tmp_path / "b.json").write_text(json.dumps({**scorer.to_json(), **broken}))
        with pytest.raises(ScorerError, match="b.json.*" + message):
            load_scorer(tmp_path / "b.json")


def test_candidate_policy_with_a_scorer_of_u_tuned_picks_what_tuned_3d_picks():
    cfg = replace(PRESETS["tuned-3d"], resolution=16, samples=64)
    weights = np.zeros(len(FEATURES))
    weights[FEATURES.index("u_tuned")] = 1.0
    scorer = LearnedScorer(FEATURES, weights, {})
    acquired = np.array([[0.0, 0.0, 0.8]])
    for seed in range(3):
        a = candidate_policy(SoftBoxField(), acquired, np.random.default_rng(seed), cfg)
        b = candidate_policy(SoftBoxField(), acquired, np.random.default_rng(seed), cfg, CandidateConfig(scorer=scorer))
        assert np.allclose(a.candidates, b.candidates) and np.allclose(a.position, b.position)
        assert np.allclose(standardise(a.candidate_uncertainty[:, None])[:, 0], b.candidate_uncertainty)


def test_visibility_features_are_traced_only_for_a_scorer_that_uses_them():
    """A scorer without weight on them gets the other features unchanged and NaN for the traced
    ones, and scores as with them; one that uses them gets them; a NaN it uses is an error."""
    from nbv.scoring.scorer import VISIBILITY_FEATURES, candidate_features
    from render import camera
    cfg = replace(PRESETS["tuned-3d"], resolution=16, samples=128)
    field_ = SoftBoxField(width=0.01)                   # sharp: its tails add up to no haze beside it
    c2w = camera.look_at(torch.tensor([0.0, 0.0, 0.8], dtype=torch.float64)).numpy()
    field_.add_view(np.full((16, 16, 3), 100, np.uint8), np.ones((16, 16), bool), c2w)
    cands, acquired = np.array([[0.8, 0, 0], [0, 0.8, 0], [0, 0, -0.8]]), np.array([[0.0, 0.0, 0.8]])
    full = candidate_features(field_, cands, acquired, cfg)
    cheap = candidate_features(field_, cands, acquired, cfg, visibility=False)
    j = [FEATURES.index(n) for n in VISIBILITY_FEATURES]
    rest = [i for i in range(len(FEATURES)) if i not in j and FEATURES[i] not in IMAGINED]   # an analytic field imagines nothing
    assert np.isfinite(full[:, j + rest]).all() and np.isnan(cheap[:, j]).all()
    assert np.array_equal(full[:, rest], cheap[:, rest])
    assert full[2, FEATURES.index("seen_once")] == 0.0 < full[0, FEATURES.index("seen_once")]   # opposite sees nothing
    rng = np.random.default_rng(3)
    plain = LearnedScorer(FEATURES, np.where(np.isin(np.arange(len(FEATURES)), rest), rng.normal(size=len(FEATURES)), 0.0), {})
    assert not plain.uses_visibility and np.allclose(plain.score(cheap), plain.score(full))
    seeing = LearnedScorer(FEATURES, plain.weights + np.eye(len(FEATURES))[j[1]], {})
    assert seeing.uses_visibility and "seen_once" in seeing.used_features()
    with pytest.raises(ValueError, match="NaN"):
        seeing.score(cheap)


def test_learn_export_keeps_features_recorded_after_a_gap(tmp_path):
    """A 3D search records no imagined views but the features after them: the file names what was
    recorded, reloads to the same matrix (NaN in the gap), and a scorer of a later feature fits."""
    from nbv.learn import load_decisions
    rng = np.random.default_rng(4)
    k = FEATURES.index("pred_occluded")
    _fake_tune_output(tmp_path / "a", 6, rng, gain_of=lambda x: -0.05 * x[:, k])
    for f in (tmp_path / "a" / "episodes").glob("*.json"):      # as a 3D search writes them: NaN imagined columns
        saved = json.loads(f.read_text())
        for d in saved["decisions"]:
            d["features"] = [[float("nan") if n in IMAGINED else v for n, v in zip(FEATURES, row, strict=True)]
                             for row in d["features"]]
        f.write_text(json.dumps(saved))
    npz = tmp_path / "a.npz"
    assert run_module("nbv.learn", "--train", str(tmp_path / "a"), "--export", str(npz)).returncode == 0
    names = list(np.load(npz)["feature_names"])
    assert names == [n for n in FEATURES if n not in IMAGINED]
    folder, file = load_decisions([tmp_path / "a"]), load_decisions([npz])
    np.testing.assert_array_equal(folder["x"], file["x"])           # NaN where nothing was recorded, both ways
    out = tmp_path / "s.json"
    proc = run_module("nbv.learn", "--train", str(npz), "--features", "u_tuned,pred_occluded", "--folds", "3",
                      "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    w = load_scorer(out).weights
    assert w[k] < 0 and abs(w[k]) > abs(w[FEATURES.index("u_tuned")])
    (tmp_path / "a" / "episodes" / "obj0-0.json").write_text(json.dumps(
        {**saved, "feature_names": ["pred_occluded", "u_tuned"]}))               # out of order: not this version's
    proc = run_module("nbv.learn", "--train", str(tmp_path / "a"), "--export", str(tmp_path / "b.npz"))
    assert proc.returncode == 2 and "obj0-0.json" in proc.stderr and "Traceback" not in proc.stderr


def test_load_scorer_names_the_file_on_bad_input(tmp_path):
    with pytest.raises(ScorerError, match="not found"):
        load_scorer(tmp_path / "missing.json")
    (tmp_path / "other.json").write_text(json.dumps({"kind": "something"}))
    with pytest.raises(ScorerError, match="other.json"):
        load_scorer(tmp_path / "other.json")
    (tmp_path / "old.json").write_text(json.dumps({"kind": "nbv-linear-view-scorer", "features": ["gone"], "weights": [1]}))
    with pytest.raises(ScorerError, match="gone"):
        load_scorer(tmp_path / "old.json")


def _fake_tune_output(folder, objects, rng, with_features=True, gain_of=None, psnr_of=None):
    """An nbv.tune output whose gains follow min_dist (or ``gain_of(x)``, x (20, F)) plus noise;
    with ``psnr_of(x)`` (a 2D model's search) PSNR gains too."""
    (folder / "episodes").mkdir(parents=True)
    j = FEATURES.index("min_dist")
    for o in range(objects):
        decisions = []
        for step in (2, 3):
            x = rng.uniform(size=(20, len(FEATURES)))
            gains = (0.05 * x[:, j] if gain_of is None else gain_of(x)) + rng.normal(scale=0.005, size=20)
            decisions.append({"object": f"obj{o}", "init": 0, "step": step, "gains": gains.tolist(),
                              **({"features": x.tolist()} if with_features else {})})
            if psnr_of is not None:
                decisions[-1]["psnr_gains"] = (psnr_of(x) + rng.normal(scale=0.05, size=20)).tolist()
        saved = {"feature_names": list(FEATURES) if with_features else None, "decisions": decisions}
        (folder / "episodes" / f"obj{o}-0.json").write_text(json.dumps(saved))


def test_learn_cli_fits_tests_and_writes_a_loadable_scorer(tmp_path):
    rng = np.random.default_rng(1)
    _fake_tune_output(tmp_path / "train", 10, rng)
    _fake_tune_output(tmp_path / "test", 6, rng)
    out = tmp_path / "scorer.json"
    proc = run_module("nbv.learn", "--train", str(tmp_path / "train"), "--test", str(tmp_path / "test"), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    scorer = load_scorer(out)
    assert FEATURES[int(np.argmax(np.abs(scorer.weights)))] == "min_dist"
    test = scorer.info["test"]
    assert test["picks"]["learned"]["gain"] > test["picks"]["random"]["gain"] + 0.01
    assert "learned - tuned-3d" in proc.stdout

    _fake_tune_output(tmp_path / "plain", 6, rng, with_features=False)
    proc = run_module("nbv.learn", "--train", str(tmp_path / "plain"), "--out", str(tmp_path / "s2.json"))
    assert proc.returncode == 2 and "searched without --features" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "s2.json").exists()


def test_learn_cli_interactions_fit_a_gain_that_is_a_product(tmp_path):
    """Gains that follow hull * min_dist (centred: a view far from the acquired ones is worth most
    where the hull share is high, least where it is low): the pair column finds it, the main effects
    alone cannot."""
    i, j = FEATURES.index("hull"), FEATURES.index("min_dist")
    rng = np.random.default_rng(5)

    def product(x):
        return 0.05 * (x[:, i] - 0.5) * (x[:, j] - 0.5)
    _fake_tune_output(tmp_path / "train", 12, rng, gain_of=product)
    _fake_tune_output(tmp_path / "test", 8, rng, gain_of=product)
    gains = {}
    for name, extra in (("pairs", ["--interact", "hull,min_dist,elevation"]), ("plain", [])):
        out = tmp_path / f"{name}.json"
        proc = run_module("nbv.learn", "--train", str(tmp_path / "train"), "--test", str(tmp_path / "test"),
                          "--transform", "standardise", "--folds", "3", *extra, "--out", str(out))
        assert proc.returncode == 0, proc.stderr
        scorer = load_scorer(out)
        gains[name] = scorer.info["test"]["picks"]["learned"]["gain"]
    assert scorer.design == Design("standardise")
    pairs = load_scorer(tmp_path / "pairs.json")
    assert pairs.design.columns[int(np.argmax(np.abs(pairs.weights)))] == "hull*min_dist"
    assert gains["pairs"] > gains["plain"] + 0.002
    proc = run_module("nbv.learn", "--train", str(tmp_path / "train"), "--interact", "hull,bogus", "--out",
                      str(tmp_path / "x.json"))
    assert proc.returncode == 2 and "bogus" in proc.stderr and "Traceback" not in proc.stderr


def test_learn_targets_psnr_gains_of_2d_decisions(tmp_path):
    """IoU gains follow min_dist, PSNR gains elevation: --target picks which one the scorer learns,
    both weighs the two; the PSNR table is reported, and it survives --export."""
    i, j = FEATURES.index("min_dist"), FEATURES.index("elevation")
    rng = np.random.default_rng(7)

    def psnr_of(x):
        return 2.0 * x[:, j]
    _fake_tune_output(tmp_path / "train", 10, rng, psnr_of=psnr_of)
    _fake_tune_output(tmp_path / "test", 6, rng, psnr_of=psnr_of)
    scorers = {}
    for target in ("iou", "psnr", "both"):
        out = tmp_path / f"{target}.json"
        proc = run_module("nbv.learn", "--train", str(tmp_path / "train"), "--test", str(tmp_path / "test"),
                          "--target", target, "--out", str(out))
        assert proc.returncode == 0, proc.stderr
        assert "PSNR gain (dB) of the pick" in proc.stdout
        scorers[target] = load_scorer(out)
    w = {t: np.abs(s.weights) for t, s in scorers.items()}
    assert np.argmax(w["iou"]) == i and np.argmax(w["psnr"]) == j
    assert min(w["both"][i], w["both"][j]) > 0.5 * max(w["both"][i], w["both"][j]) > 0
    assert np.delete(w["both"], [i, j]).max() < 0.5 * min(w["both"][i], w["both"][j])
    test = {t: s.info["test"] for t, s in scorers.items()}
    assert test["psnr"]["psnr"]["picks"]["learned"]["gain"] > test["iou"]["psnr"]["picks"]["learned"]["gain"] + 0.3
    assert test["iou"]["picks"]["learned"]["gain"] > test["psnr"]["picks"]["learned"]["gain"] + 0.01
    assert scorers["both"].info["target"] == "both" and "target" not in scorers["iou"].info
    npz = tmp_path / "train.npz"
    assert run_module("nbv.learn", "--train", str(tmp_path / "train"), "--export", str(npz)).returncode == 0
    proc = run_module("nbv.learn", "--train", str(npz), "--test", str(tmp_path / "test"), "--target", "both",
                      "--out", str(tmp_path / "again.json"))
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_array_equal(load_scorer(tmp_path / "again.json").weights, scorers["both"].weights)

    _fake_tune_output(tmp_path / "3d", 6, rng)                        # no PSNR gains: a one-line error, no file
    proc = run_module("nbv.learn", "--train", str(tmp_path / "3d"), "--target", "psnr", "--out", str(tmp_path / "x.json"))
    assert proc.returncode == 2 and "no PSNR gains" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.json").exists()


def test_learn_target_weights_iou_against_psnr(tmp_path):
    """both:W counts the standardised IoU gain W times: both:1 is both exactly, a larger W moves
    the scorer's weight from the PSNR feature (elevation) to the IoU one (min_dist); a bad spec is a
    one-line error."""
    from nbv.learn import parse_target, target_of
    rng = np.random.default_rng(11)
    data = {"gains": rng.normal(size=(4, 20)), "psnr_gains": rng.normal(size=(4, 20))}
    np.testing.assert_array_equal(target_of(data, "both:1"), target_of(data, "both"))
    z = [standardise(g[:, None])[:, 0] for g in (data["gains"][0], data["psnr_gains"][0])]
    np.testing.assert_allclose(target_of(data, "both:3")[0], 3 * z[0] + z[1])
    assert parse_target("both:2.5") == ("both", 2.5) and parse_target("psnr") == ("psnr", 1.0)
    i, j = FEATURES.index("min_dist"), FEATURES.index("elevation")
    _fake_tune_output(tmp_path / "train", 10, rng, psnr_of=lambda x: 2.0 * x[:, j])
    share = {}
    for target in ("both", "both:4"):
        out = tmp_path / f"{target.replace(':', '-')}.json"
        proc = run_module("nbv.learn", "--train", str(tmp_path / "train"), "--target", target, "--out", str(out))
        assert proc.returncode == 0, proc.stderr
        scorer = load_scorer(out)
        assert scorer.info["target"] == target
        share[target] = abs(scorer.weights[i]) / (abs(scorer.weights[i]) + abs(scorer.weights[j]))
    assert share["both:4"] > share["both"] + 0.1
    for bad in ("both:0", "iou:2", "both:x", "area"):
        proc = run_module("nbv.learn", "--train", str(tmp_path / "train"), "--target", bad, "--out", str(tmp_path / "x.json"))
        assert proc.returncode == 2 and "--target" in proc.stderr and "Traceback" not in proc.stderr, bad
    assert not (tmp_path / "x.json").exists()


def test_learn_export_refits_the_same_scorer_from_the_file(tmp_path):
    rng = np.random.default_rng(2)
    _fake_tune_output(tmp_path / "a", 6, rng)
    _fake_tune_output(tmp_path / "b", 5, rng)
    npz = tmp_path / "decisions" / "a.npz"
    proc = run_module("nbv.learn", "--train", str(tmp_path / "a"), "--export", str(npz))
    assert proc.returncode == 0, proc.stderr
    assert "12 decisions of 6 objects" in proc.stdout and not list(npz.parent.glob("*.tmp*"))
    from_folders, from_file = tmp_path / "s1.json", tmp_path / "s2.json"
    for train, out in ((tmp_path / "a", from_folders), (npz, from_file)):
        proc = run_module("nbv.learn", "--train", f"{train},{tmp_path / 'b'}", "--test", str(npz), "--out", str(out))
        assert proc.returncode == 0, proc.stderr
    a, b = load_scorer(from_folders), load_scorer(from_file)
    np.testing.assert_array_equal(a.weights, b.weights)              # float64 kept: the same fit, bit for bit
    assert a.info["test"]["picks"] == b.info["test"]["picks"]
    proc = run_module("nbv.learn", "--evaluate", str(from_file), "--test", str(npz))   # an existing scorer, no fit
    assert proc.returncode == 0, proc.stderr
    learned_row = next(line for line in proc.stdout.splitlines() if line.split()[:1] == ["learned"])
    assert float(learned_row.split()[1]) == pytest.approx(b.info["test"]["picks"]["learned"]["gain"], abs=1e-4)

    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    proc = run_module("nbv.learn", "--train", str(bad), "--out", str(tmp_path / "s3.json"))
    assert proc.returncode == 2 and "bad.npz: not a decisions file" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "s3.json").exists()
    proc = run_module("nbv.learn", "--train", str(tmp_path / "a"), "--export", str(tmp_path / "x.json"))
    assert proc.returncode == 2 and "--export" in proc.stderr and not (tmp_path / "x.json").exists()


def test_tune_features_learn_and_run_with_the_scorer(small_dataset, tiny_checkpoint, tmp_path):
    from conftest import RUN, read_csv
    common = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all", "--objects", "2",
              "--budget", "3", "--iou-points", "1000", "--grid", "16", "--search",
              "lambda_s=4;lambda_u=1;lambda_t=8;lambda_d=0.5;lam=0"]
    # a real command line; the next run replays it in-process
    r = run_module("nbv.tune", *common, "--out", str(tmp_path / "plain"), fresh=True)
    assert r.returncode == 0, r.stderr[-3000:]
    r = run_module("nbv.tune", *common, "--features", "--gains-from", str(tmp_path / "plain"), "--out", str(tmp_path / "t"))
    assert r.returncode == 0, r.stderr[-3000:]
    for episode in (tmp_path / "t" / "episodes").glob("*.json"):
        saved = json.loads(episode.read_text())
        assert saved["feature_names"] == list(FEATURES)
        for d in saved["decisions"]:
            x = np.array(d["features"])
            # a 3D model imagines no views: those two are NaN, every other feature is finite
            imagined = np.isin(FEATURES, IMAGINED)
            assert x.shape == (20, len(FEATURES)) and np.isfinite(x[:, ~imagined]).all() and np.isnan(x[:, imagined]).all()
            # the feature u_tuned is the grid's (tuned-3d) uncertainty of the same candidates
            assert np.allclose(x[:, FEATURES.index("u_tuned")], d["uncertainty"][0], rtol=1e-6)
    scorer = tmp_path / "scorer.json"
    r = run_module("nbv.learn", "--train", str(tmp_path / "t"), "--folds", "2", "--out", str(scorer), fresh=True)
    assert r.returncode == 0, r.stderr[-3000:]
    run = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--policies", "candidate",
           "--threads", "1", "--objects", "1", "--inits", "1"]
    r = run_module("nbv.run", *run, "--scorer", str(scorer), "--out", str(tmp_path / "run"))
    assert r.returncode == 0, r.stderr[-3000:]
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["scorer"] == load_scorer(scorer).digest()
    for row in read_csv(tmp_path / "run" / "episodes.csv"):
        if row["step"] != "1":
            scores = json.loads(row["candidate_uncertainty"])
            assert len(scores) == 20 and float(row["uncertainty"]) == pytest.approx(max(scores), abs=1e-5)
    r = run_module("nbv.run", *run, "--out", str(tmp_path / "run"))                   # same folder, no scorer
    assert r.returncode != 0 and "scorer" in r.stderr and "Traceback" not in r.stderr


def test_learn_reads_decisions_that_hold_only_the_base_features(tmp_path):
    """Files and folders of the 15 features of before: they load (the new columns missing), the
    default fit uses what they recorded, and naming a missing feature is a one-line error."""
    rng = np.random.default_rng(6)
    _fake_tune_output(tmp_path / "new", 6, rng)
    for f in (tmp_path / "new" / "episodes").glob("*.json"):    # rewrite as an earlier version recorded it
        saved = json.loads(f.read_text())
        saved["feature_names"] = list(BASE_FEATURES)
        for d in saved["decisions"]:
            d["features"] = [row[:len(BASE_FEATURES)] for row in d["features"]]
        f.write_text(json.dumps(saved))
    npz = tmp_path / "old.npz"
    assert run_module("nbv.learn", "--train", str(tmp_path / "new"), "--export", str(npz)).returncode == 0
    assert list(np.load(npz)["feature_names"]) == list(BASE_FEATURES)
    out = tmp_path / "s.json"
    proc = run_module("nbv.learn", "--train", str(npz), "--test", str(tmp_path / "new"), "--folds", "3", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    scorer = load_scorer(out)
    assert scorer.info["features_used"] == list(BASE_FEATURES)
    assert not scorer.weights[len(BASE_FEATURES):len(FEATURES)].any()
    proc = run_module("nbv.learn", "--train", str(npz), "--features", "u_tuned,outline", "--out", str(tmp_path / "x.json"))
    assert proc.returncode == 2 and "lack features outline" in proc.stderr and not (tmp_path / "x.json").exists()
    full = LearnedScorer(FEATURES, np.ones(len(FEATURES)), {})
    (tmp_path / "full.json").write_text(json.dumps(full.to_json()))
    proc = run_module("nbv.learn", "--evaluate", str(tmp_path / "full.json"), "--test", str(npz))
    assert proc.returncode == 2 and "lack features u_q90" in proc.stderr and "Traceback" not in proc.stderr


def test_bench_features_runs_and_checks_the_features_both_ways(small_dataset, tiny_checkpoint):
    r = run_module("benchmarks.features", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint),
                   "--split", "all", "--episodes", "1", "--budget", "3", "--grid", "16", fresh=True)
    assert r.returncode == 0, r.stderr[-3000:]
    mean = [line for line in r.stdout.splitlines() if line.startswith("mean")]
    assert len(mean) == 1 and mean[0].endswith("x") and "peak memory" in r.stdout
