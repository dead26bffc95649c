"""examples/policies.py against hand-computed rays and analytic visibility."""

import numpy as np
import torch
from conftest import load_examples

from nbv.scoring.uncertainty import rays_from_position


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
    def h(q):
        return -(q * np.log(q) + (1 - q) * np.log(1 - q))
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
