"""nbv.policies.builtin: admissible views, the candidate, gradient and oracle policies."""

import numpy as np
from conftest import CFG
from fakes import SoftBoxField

from nbv.policies.builtin import (
    GradientConfig,
    admissible_positions,
    builtin_policy,
    decide,
    gradient_policy,
)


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
    """With small steps each Adam step lowers the paper's objective (so the gradient's sign and the
    projection are right) and the view kept is more uncertain than the start; a policy that stepped
    uphill, or kept the start, fails it. (At the default rate of 0.5 the steps jump about the sphere.)"""
    import torch

    from nbv.policies.builtin import gradient_objective
    acquired = np.array([[0.0, 0.0, 0.8]])
    for seed in (3, 4, 5):
        d = gradient_policy(SoftBoxField(), acquired, np.random.default_rng(seed), CFG, GradientConfig(steps=3, lr=0.03))
        assert np.allclose(np.linalg.norm(d.candidates, axis=1), 0.8)
        losses = [float(gradient_objective(SoftBoxField(), torch.as_tensor(p), torch.as_tensor(acquired), CFG, 16)[0])
                  for p in d.candidates]
        assert all(b < a for a, b in zip(losses, losses[1:], strict=False)), losses
        assert d.uncertainty > d.candidate_uncertainty[0] + 0.005


def test_oracle_screening_scores_only_the_finalists_and_keeps_the_best_of_them():
    from nbv.policies.builtin import OracleConfig, OracleHooks, admissible_positions, oracle_policy
    def truth(pos):                                   # the "true IoU" of a view
        return float(pos[0] + 2 * pos[1])

    def noisy(pos):                                   # a screen that is wrong for some views
        return truth(pos) + (0.3 if pos[2] > 0.5 else 0.0)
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
