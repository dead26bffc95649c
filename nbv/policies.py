"""Next-best-view policies: candidate, gradient, random, even, odd and the oracle.

Positions are camera positions on the sphere of radius 0.8 (look-at origin, z up). Distances
between views are Euclidean distances between camera positions; "admissible" means a squared
distance above ``min_sq_dist`` (0.7, i.e. about 63 degrees apart) to every acquired view, the bound
lowered by 0.1 while fewer than the needed number of the 1000 drawn points survive (as in the
authors' code).

``candidate_antipodal`` (not in the paper) treats the antipode -p of every acquired position p as
acquired too. Seen from -p an object's silhouette is the mirror image of its silhouette from p
(exactly so for an orthographic camera, nearly so for this one), so a view near an antipode adds
little silhouette information, yet it looks at the side the reconstruction knows least and so
tends to have the highest uncertainty (docs/results.md).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from common.protocol import RADIUS
from nbv.fields import Field
from nbv.uncertainty import (
    UncertaintyConfig,
    rays_from_position,
    sample_points,
    view_uncertainty,
)
from render.camera import project_to_sphere, sphere_positions

POLICIES = ("candidate", "candidate_antipodal", "gradient", "random", "even", "odd", "oracle")
DRAWS = 1000
CANDIDATES = 20  # the pool of a candidate or oracle decision
MIN_SQ_DIST = 0.7


@dataclass
class Decision:
    position: np.ndarray                 # (3,) chosen camera position
    uncertainty: float                   # view uncertainty of the chosen view (nan when not computed)
    candidates: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))   # (N, 3) considered
    candidate_uncertainty: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (N,)
    seconds: float = 0.0


def admissible_positions(rng: np.random.Generator, acquired: np.ndarray, n: int,
                         min_sq_dist: float = MIN_SQ_DIST) -> np.ndarray:
    """(n, 3) random sphere positions at squared distance > bound from every acquired one."""
    pts = sphere_positions(DRAWS, int(rng.integers(2 ** 62)))
    bound = min_sq_dist
    while True:
        if len(acquired):
            d2 = ((pts[:, None] - acquired[None]) ** 2).sum(-1).min(1)
            keep = pts[d2 > bound]
        else:
            keep = pts
        if len(keep) >= n:
            return keep[:n]
        bound -= 0.1


def position_uncertainty(field_: Field, position: torch.Tensor, cfg: UncertaintyConfig,
                         resolution: int | None = None) -> torch.Tensor:
    """Scalar view uncertainty of the camera at ``position`` (differentiable when the field is)."""
    o, d = rays_from_position(position, resolution or cfg.resolution)
    pts, t = sample_points(o, d, cfg.samples)
    occ = field_.occupancy(pts)
    return view_uncertainty(occ.to(t.dtype), t, cfg)


def with_antipodes(acquired: np.ndarray) -> np.ndarray:
    """(2M, 3): the acquired positions (M, 3) followed by their antipodes."""
    return np.vstack([acquired, -acquired]) if len(acquired) else acquired


def candidate_policy(field_, acquired, rng, cfg: UncertaintyConfig, n: int = CANDIDATES,
                     avoid_antipodes: bool = False, scorer=None) -> Decision:
    """The most uncertain of n admissible random views (antipodes of acquired views count as
    acquired with ``avoid_antipodes``). With ``scorer`` (an nbv.scorer.LearnedScorer) the views are
    ranked by its score instead (recorded in place of the uncertainty); the pool is the same."""
    cands = admissible_positions(rng, with_antipodes(acquired) if avoid_antipodes else acquired, n)
    if scorer is not None:
        from nbv.scorer import candidate_features
        u = scorer.score(candidate_features(field_, cands, acquired, cfg, visibility=scorer.uses_visibility,
                                            imagined=scorer.uses_imagined))
        best = int(np.argmax(u))
        return Decision(cands[best], float(u[best]), cands, u)
    with torch.no_grad():
        u = np.array([float(position_uncertainty(field_, torch.as_tensor(c), cfg)) for c in cands])
    best = int(np.argmax(u))
    return Decision(cands[best], float(u[best]), cands, u)


def gradient_policy(field_, acquired, rng, cfg: UncertaintyConfig, steps: int = 5, lr: float = 0.5,
                    resolution: int = 16) -> Decision:
    """m Adam steps on the position maximising u - lambda_D * min dist + lambda_S penalty; best seen kept."""
    start = admissible_positions(rng, acquired, 1)[0]
    x = torch.tensor(start, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([x], lr=lr)
    acq = torch.as_tensor(acquired, dtype=torch.float64)
    seen_pos, seen_u = [], []
    for step in range(steps + 1):
        u = position_uncertainty(field_, x, cfg, resolution)
        with torch.no_grad():  # score the projected position (the one that would be acquired)
            p = project_to_sphere(x.detach())
            seen_pos.append(p.numpy().copy())
            seen_u.append(float(u) if torch.allclose(p, x.detach()) else
                          float(position_uncertainty(field_, p, cfg, resolution)))
        if step == steps:
            break
        dist = (x[None] - acq).norm(dim=-1).min() if len(acquired) else torch.zeros((), dtype=x.dtype)
        loss = -u - cfg.lambda_D * dist + cfg.lambda_S * (x.norm() - RADIUS).abs()
        opt.zero_grad()
        loss.backward()
        opt.step()
        with torch.no_grad():
            x.copy_(project_to_sphere(x))
    best = int(np.argmax(seen_u))
    return Decision(seen_pos[best], seen_u[best], np.array(seen_pos), np.array(seen_u))


def random_policy(field_, acquired, rng, cfg=None) -> Decision:
    return Decision(admissible_positions(rng, acquired, 1)[0], float("nan"))


def _farthest(acquired: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    pts = sphere_positions(DRAWS, int(rng.integers(2 ** 62)))
    d = np.linalg.norm(pts[:, None] - acquired[None], axis=-1).min(1)
    return pts[int(np.argmax(d))]


def even_policy(field_, acquired, rng, cfg=None) -> Decision:
    """Maximise the minimum distance to the acquired views over 1000 random points."""
    return Decision(_farthest(acquired, rng), float("nan"))


def odd_policy(field_, acquired, rng, cfg=None) -> Decision:
    """Every second pick of the even policy: simulate one even pick, then take the next one."""
    skipped = _farthest(acquired, rng)
    return Decision(_farthest(np.vstack([acquired, skipped[None]]), rng), float("nan"))


def oracle_policy(field_, acquired, rng, cfg, score_fn, n: int = CANDIDATES, screen_fn=None,
                  finalists: int = 2, prefetch=None) -> Decision:
    """The candidate (same pool as ``candidate``) whose acquisition gives the highest true IoU.

    ``score_fn(position) -> IoU`` acquires the view on a copy of the reconstruction (uses GT).
    With ``screen_fn`` (a cheaper estimate of the same IoU) every candidate is
    screened and only the best ``finalists`` of the screen are scored: the exact oracle's choice
    unless its best candidate misses the cut (how often: ``python -m nbv.bench_oracle``). The
    candidates' scores are returned, NaN for those that did not reach the final. ``prefetch(cands)``
    renders every candidate's capture first: Mitsuba's worker threads keep spinning for a while
    after a render and slow the network evaluation that follows (measured by python -m benchmarks.oracle), so
    20 renders in a row then 20 evaluations beat 20 alternations.
    """
    cands = admissible_positions(rng, acquired, n)
    if prefetch is not None:
        prefetch(cands)
    if screen_fn is None or finalists >= n:
        scores = np.array([score_fn(c) for c in cands])
    else:
        screen = np.array([screen_fn(c) for c in cands])
        scores = np.full(n, np.nan)
        for k in np.argsort(-screen, kind="stable")[:finalists]:
            scores[k] = score_fn(cands[k])
    best = int(np.nanargmax(scores))
    return Decision(cands[best], float("nan"), cands, scores)


def decide(name: str, field_, acquired: np.ndarray, rng, cfg, score_fn=None, gradient_steps: int = 5,
           screen_fn=None, finalists: int = 2, prefetch=None, scorer=None, user=None) -> Decision:
    """One decision of policy ``name``; ``scorer``: a learned view scorer for the candidate policies;
    ``user``: an nbv.user_policy.UserPolicy, a policy of one's own, named ``name``."""
    t0 = time.perf_counter()
    if user is not None:
        from nbv.user_policy import user_decision
        d = user_decision(user, field_, acquired, rng, cfg)
    elif name == "candidate":
        d = candidate_policy(field_, acquired, rng, cfg, scorer=scorer)
    elif name == "candidate_antipodal":
        d = candidate_policy(field_, acquired, rng, cfg, avoid_antipodes=True, scorer=scorer)
    elif name == "gradient":
        d = gradient_policy(field_, acquired, rng, cfg, steps=gradient_steps)
    elif name == "random":
        d = random_policy(field_, acquired, rng)
    elif name == "even":
        d = even_policy(field_, acquired, rng)
    elif name == "odd":
        d = odd_policy(field_, acquired, rng)
    elif name == "oracle":
        d = oracle_policy(field_, acquired, rng, cfg, score_fn, screen_fn=screen_fn, finalists=finalists,
                          prefetch=prefetch)
    else:
        raise ValueError(f"unknown policy {name!r}; expected one of {', '.join(POLICIES)}")
    d.seconds = time.perf_counter() - t0
    return d
