"""The uncertainty terms against rays computed by hand, and the ablation switches."""
import math
from dataclasses import replace

import pytest
import torch

from nbv.scoring import uncertainty as U

OCC = torch.tensor([[0.1, 0.6, 0.9, 0.3]], dtype=torch.float64)
T = torch.tensor([0.1, 0.2, 0.3, 0.4], dtype=torch.float64)
CFG = U.PRESETS["paper-3d"]  # lambda_s=2, lambda_u=2, lambda_t=4, lambda_d=0.5, lambda=1

# by hand (see the derivation in the comments)
S = 1 - 0.9 * 0.4 * 0.1 * 0.7                                   # silhouette = 0.9748
U_SIL = 1 - (2 * (S - 0.5)) ** 2                                 # 0.098263
U_P = [1 - 0.8 ** 2, 1 - 0.2 ** 2, 1 - 0.8 ** 2, 1 - 0.4 ** 2]   # 0.36 0.96 0.36 0.84
T_U = [1.0, 1.0, 1 - 0.2 ** 4, (1 - 0.2 ** 4) * (1 - 0.8 ** 4)]  # only o > 0.5 attenuates
D = [1 - math.sqrt(0.5), 1 - math.sqrt(0.8), 1 - math.sqrt(0.3), 1 - math.sqrt(0.6)]  # |o_{k+1} - o_{k-1}|
U_DEPTH = sum(a * b * c for a, b, c in zip(T_U, D, U_P, strict=True))          # 0.480955


def close(a, b, tol=1e-5):
    return abs(float(a) - float(b)) < tol


def test_silhouette_terms():
    assert close(U.silhouette(OCC)[0], S)
    assert close(U.silhouette_uncertainty(U.silhouette(OCC), 2.0)[0], U_SIL)


def test_point_and_transmittance_terms():
    assert torch.allclose(U.point_uncertainty(OCC, 2.0)[0], torch.tensor(U_P, dtype=OCC.dtype), atol=1e-5)
    assert torch.allclose(U.uncertainty_transmittance(OCC, 4.0)[0], torch.tensor(T_U, dtype=OCC.dtype), atol=1e-5)
    assert torch.allclose(U.rate_of_change(OCC, 0.5)[0], torch.tensor(D, dtype=OCC.dtype), atol=1e-5)
    assert torch.allclose(U.transmittance(OCC)[0], torch.tensor([1, 0.9, 0.9 * 0.4, 0.9 * 0.4 * 0.1], dtype=OCC.dtype))


def test_depth_and_view_uncertainty():
    assert close(U.depth_uncertainty(OCC, T, CFG)[0], U_DEPTH)
    assert close(U.view_uncertainty(OCC, T, CFG), (U_SIL + 1) * U_DEPTH)
    two = torch.cat([OCC, torch.full_like(OCC, 0.0)])  # an empty ray: certain, no uncertainty
    assert close(U.ray_uncertainty(two, T, CFG)["u"][1], 0.0)
    assert close(U.view_uncertainty(two, T, CFG), (U_SIL + 1) * U_DEPTH / 2)


def test_ablations():
    no_sil = replace(CFG, use_silhouette=False)
    assert close(U.view_uncertainty(OCC, T, no_sil), 1.0 * U_DEPTH)
    assert close(U.view_uncertainty(OCC, T, replace(no_sil, lam=0.0)), U_DEPTH)   # lam = 0: u_depth, not 0
    no_depth = replace(CFG, use_depth=False)
    assert close(U.view_uncertainty(OCC, T, no_depth), U_SIL + 1)
    std_T = replace(CFG, uncertainty_transmittance=False)
    T_std = [1, 0.9, 0.36, 0.036]
    assert close(U.depth_uncertainty(OCC, T, std_T)[0], sum(a * b * c for a, b, c in zip(T_std, D, U_P, strict=True)))
    no_d = replace(CFG, rate_of_change=False)
    assert close(U.depth_uncertainty(OCC, T, no_d)[0], sum(a * c for a, c in zip(T_U, U_P, strict=True)))
    t2 = replace(CFG, depth_weight_t2=True)
    w = [(t / 0.4) ** 2 for t in (0.1, 0.2, 0.3, 0.4)]
    assert close(U.depth_uncertainty(OCC, T, t2)[0], sum(a * b * c * e for a, b, c, e in zip(T_U, D, U_P, w, strict=True)))


def test_per_selection_lambda_d():
    cfg = U.PRESETS["paper-2d"]
    assert cfg.for_selection(1).lambda_d == 10.0 and cfg.for_selection(4).lambda_d == 0.2
    assert cfg.for_selection(9).lambda_d == 0.2
    assert U.PRESETS["paper-3d"].for_selection(1) is U.PRESETS["paper-3d"]     # a single value: as it is


@pytest.mark.parametrize("selection", [0, -1, 1.5, True])
def test_selections_count_from_one(selection):
    with pytest.raises(ValueError, match="selections count from 1"):
        U.PRESETS["paper-2d"].for_selection(selection)


def test_an_unresolved_per_selection_lambda_d_is_refused_by_name():
    o, t = torch.full((2, 4), 0.6, dtype=torch.float64), torch.linspace(0.1, 0.4, 4, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"for_selection\(selection\)"):
        U.view_uncertainty(o, t, U.PRESETS["paper-2d"])
    assert torch.isfinite(U.view_uncertainty(o, t, U.PRESETS["paper-2d"].for_selection(2)))


def test_code_presets_are_the_authors_released_configurations():
    """configs/ABC_3D_NBV.yml and ABC_2D_NBV.yml of the authors' code: dist_reg 0.01, norm_reg 4,
    pow_uncert 6 / 1, sil_pow 2 / 0.5, pow_acc 4, dir_dir 0.5 / [10, 2, .5, .2], uncert_lam 1 / 0."""
    c3, c2 = U.PRESETS["code-3d"], U.PRESETS["code-2d"]
    fields = ("distance_weight", "sphere_weight", "lambda_u", "lambda_s", "lambda_t", "lambda_d", "lam")
    assert tuple(getattr(c3, f) for f in fields) == (0.01, 4.0, 6.0, 2.0, 4.0, 0.5, 1.0)
    assert tuple(getattr(c2, f) for f in fields) == (0.01, 4.0, 1.0, 0.5, 4.0, (10.0, 2.0, 0.5, 0.2), 0.0)


def test_confident_rays_have_low_uncertainty():
    certain = torch.tensor([[0.0, 0.0, 1.0, 1.0]], dtype=torch.float64)
    unsure = torch.tensor([[0.5, 0.5, 0.5, 0.5]], dtype=torch.float64)
    assert U.view_uncertainty(certain, T, CFG) < 1e-3 < U.view_uncertainty(unsure, T, CFG)


def test_rays_are_finite_and_differentiable_at_poles():
    for pos in ([0.0, 0.0, 0.8], [0.3, -0.4, 0.5]):
        p = torch.tensor(pos, dtype=torch.float64, requires_grad=True)
        o, d = U.rays_from_position(p, 8)
        pts, t = U.sample_points(o, d, 16)
        assert pts.shape == (64, 16, 3) and torch.isfinite(pts).all()
        pts.sum().backward()
        assert torch.isfinite(p.grad).all()


def _h(p):  # binary entropy in nats, by hand
    return -(p * math.log(p) + (1 - p) * math.log(1 - p))


def test_epistemic_scores_of_two_members_by_hand():
    # two members agree on a confident first sample (0.9) and disagree behind it (0.2 vs 0.6)
    members = torch.tensor([[[0.9, 0.2]], [[0.9, 0.6]]], dtype=torch.float64)      # (E=2, M=1, S=2)
    t = torch.tensor([0.1, 0.2], dtype=torch.float64)
    cfg = replace(CFG, lambda_t=2.0)
    T_u = 1 - 0.8 ** 2                               # the mean 0.9 attenuates by relu(2 * 0.9 - 1)^2 = 0.64
    s_a, s_b = 1 - 0.1 * 0.8, 1 - 0.1 * 0.4          # silhouettes 0.92 and 0.96
    got = U.epistemic_view_scores(members, t, cfg)
    assert set(got) == set(U.EPISTEMIC_VARIANTS)
    assert close(got["variance"], T_u * 0.2 ** 2)                       # variance of (0.2, 0.6) = 0.04
    assert close(got["std"], T_u * 0.2)
    assert close(got["bald"], T_u * (_h(0.4) - (_h(0.2) + _h(0.6)) / 2))
    assert close(got["silhouette-variance"], ((s_b - s_a) / 2) ** 2)
    assert close(got["variance-unweighted"], 0.04)
    mean = torch.tensor([[0.9, 0.4]], dtype=torch.float64)
    assert close(got["mean"], U.view_uncertainty(mean, t, cfg))
    # identical members: no disagreement, and the mean is the single member's paper uncertainty
    same = U.epistemic_view_scores(members[:1].repeat(3, 1, 1), t, cfg)
    assert all(abs(same[k]) < 1e-12 for k in U.EPISTEMIC_VARIANTS if k != "mean"), same
    assert close(same["mean"], U.view_uncertainty(members[0], t, cfg))


def test_the_papers_ablations_switch_one_term_each():
    abl = U.ablations(U.PRESETS["tuned-3d"])
    assert list(abl) == ["full", "no-silhouette", "no-depth", "standard-T", "no-rate-of-change"]
    assert abl["full"] == U.PRESETS["tuned-3d"]
    switches = ("use_silhouette", "use_depth", "uncertainty_transmittance", "rate_of_change")
    for name, switch in zip(list(abl)[1:], switches, strict=True):
        assert [getattr(abl[name], k) for k in switches] == [k != switch for k in switches], name
        assert replace(abl[name], **{switch: True}) == abl["full"]
    assert U.load_preset("tuned-3d:no-depth") == abl["no-depth"]          # the same ablations by name, for nbv.run --preset
    assert U.load_preset("paper-3d:standard-T") == replace(U.PRESETS["paper-3d"], uncertainty_transmittance=False)
    with pytest.raises(ValueError, match="no-rate-of-change"):
        U.load_preset("tuned-3d:no-such-term")


def test_tools_keep_freed_memory_so_the_terms_stop_page_faulting():
    """Every tool imports common.cli, which keeps glibc's freed memory for reuse: the uncertainty
    terms then fault in (almost) no fresh memory per view; AVT_DEFAULT_MALLOC=1 leaves the defaults."""
    from benchmarks.tune import measure
    kept, defaults = measure("per-setting", False, 1, 100, 1), measure("per-setting", True, 1, 100, 1)
    assert kept["tuned"] is True and defaults["tuned"] is False
    assert kept["values"] == defaults["values"]                   # allocation never changes a number
    assert kept["faults"] < 100 * 25, kept                        # < 100 KiB of fresh pages per view (one view's terms: ~20 MiB)


def test_term_cache_gives_the_uncached_numbers_for_every_setting():
    """A grid search's shared terms (TermCache) against one uncached evaluation per setting: equal to
    the last bit, over exponents, lam and every switch of the ablations and the authors' t^2 weight."""
    from nbv.scoring.grid_search import GRID, grid_uncertainties, settings
    g = torch.Generator().manual_seed(3)
    occ = [torch.rand(64, 32, dtype=torch.float64, generator=g) ** 3 for _ in range(3)]
    t = torch.linspace(0.4, 1.2, 32, dtype=torch.float64)
    bases = [U.PRESETS["paper-3d"], U.PRESETS["code-3d"], *U.ablations(U.PRESETS["tuned-3d"]).values()]
    cfgs = [replace(b, **s) for b in bases for s in settings(GRID)[::7]]
    got = grid_uncertainties(occ, t, cfgs)
    want = [[float(U.view_uncertainty(o, t, c)) for o in occ] for c in cfgs]
    assert got == want
    cache = U.TermCache()
    for c in cfgs:                                                 # every term of ray_uncertainty, not only the mean
        cached, direct = U.ray_uncertainty(occ[0], t, c, cache), U.ray_uncertainty(occ[0], t, c)
        assert all(torch.equal(cached[k], direct[k]) for k in direct), c
    assert len({round(v, 12) for row in got for v in row}) > len(cfgs)   # the settings do give different numbers
