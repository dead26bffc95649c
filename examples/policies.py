"""Next-best-view policies of one's own, to run beside the built-in ones (nbv.policies.user):

    python -m nbv.run --policies candidate,random,examples/policies.py:max_entropy,examples/policies.py:opposite \
        --objects 2 --inits 2 --out results/my-policies

``visible_entropy`` is the classical volumetric information gain (occlusion-aware, as in octree-based NBV
planners): the entropy the view would see, each sample weighted by the chance that the ray reaches it.
``coverage_gain`` scores a view by the surface it would see that no acquired view sees (the criterion of
coverage-based planners such as SCONE and MACARONS, here read off the predicted occupancy).

Each is called once per decision as ``policy(field, acquired, rng, cfg)`` and answers a camera position
(or an nbv.policies.builtin.Decision): see nbv/policies/user.py for what the arguments hold.
"""
import numpy as np
import torch

from nbv.policies import CANDIDATES, Decision, admissible_positions
from nbv.scoring.scorer import surface_visibility
from nbv.scoring.uncertainty import rays_from_position, sample_points
from render.camera import FAR, NEAR


def opposite(field, acquired, rng, cfg):
    """Of the candidate policy's pool (20 admissible random views), the one looking from the side most
    opposite the acquired views' mean direction. Ignores the reconstruction."""
    cands = admissible_positions(rng, acquired, CANDIDATES)
    return cands[int(np.argmin(cands @ acquired.mean(0)))]


def max_entropy(field, acquired, rng, cfg, rays: int = 16, samples: int = 64):
    """Of the candidate policy's pool (20 admissible random views), the one whose rays cross the most
    undecided occupancy: the mean binary entropy of the predicted occupancy over a rays x rays image of
    ``samples`` points per ray. The paper's view uncertainty without its silhouette and depth terms."""
    return best_of_pool(field, acquired, rng, rays, samples, lambda p, points: float(binary_entropy(p).mean()))


def visible_entropy(field, acquired, rng, cfg, rays: int = 32, samples: int = 128):
    """Of the candidate policy's pool (20 admissible random views), the one with the largest expected
    information gain: per ray the sum over its samples of the binary entropy of the predicted occupancy,
    weighted by the transmittance prod(1 - p) of the samples before it (the chance the ray gets there),
    averaged over a rays x rays image; the rays and samples of the candidate policy."""
    def gain(p, points):
        reach = torch.cumprod(torch.cat([torch.ones_like(p[:, :1]), 1 - p[:, :-1]], 1), 1)
        return float((reach * binary_entropy(p)).sum(1).mean())
    return best_of_pool(field, acquired, rng, rays, samples, gain)


def coverage_gain(field, acquired, rng, cfg, rays: int = 32, samples: int = 128):
    """Of the candidate policy's pool (20 admissible random views), the one that would see the most surface no
    acquired view sees: the share of its rays x rays rays whose predicted surface point is hidden from every
    acquired camera (or outside its image). Surface and visibility as the view scorer's ``unseen`` feature
    (nbv.scoring.scorer.surface_visibility: the sample in front of where the ray's opacity passes 0.5, traced to each
    acquired camera through the predicted occupancy)."""
    step = (FAR - NEAR) / (samples - 1)

    def gain(p, points):
        _, _, seen, _ = surface_visibility(points, p, step, field.views, field.occupancy)
        return float((seen.sum(0) == 0).sum()) / p.shape[0]
    return best_of_pool(field, acquired, rng, rays, samples, gain)


def binary_entropy(p: torch.Tensor) -> torch.Tensor:
    return -(p * p.log() + (1 - p) * (1 - p).log())


def best_of_pool(field, acquired, rng, rays: int, samples: int, score):
    """The candidate policy's pool (20 admissible random views) scored by ``score(p, points)``, p (rays * rays,
    samples) the predicted occupancy along each candidate's rays (float64, kept off 0 and 1) at ``points``
    (rays * rays, samples, 3): the best, as a Decision with every candidate's score."""
    cands = admissible_positions(rng, acquired, CANDIDATES)
    scores = []
    with torch.no_grad():
        for c in cands:
            o, d = rays_from_position(torch.as_tensor(c), rays)
            points, _ = sample_points(o, d, samples)
            scores.append(score(field.occupancy(points).double().clamp(1e-6, 1 - 1e-6), points))
    best = int(np.argmax(scores))
    return Decision(cands[best], scores[best], cands, np.array(scores))
