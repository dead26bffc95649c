"""Next-best-view policies: candidate, gradient, random, even, odd, fvs and the oracle.

A policy picks among the views its acquisition offers (``views``, see :class:`ViewOffer`): on the
camera sphere (:data:`SPHERE`, the default) any position, drawn as below; on a recorded frame pool
(nbv.episodes.acquisition.FramePool) the frames not yet acquired. The gradient policy needs poses on demand
and is refused where the views are only picked.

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
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import numpy as np
import torch

from common.protocol import RADIUS
from nbv.fields.builtin import Field
from nbv.scoring.scorer import candidate_features
from nbv.scoring.uncertainty import (
    UncertaintyConfig,
    view_samples,
    view_uncertainty,
)
from render.camera import project_to_sphere, sphere_positions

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


class ViewOffer:
    """The views on offer to a policy; this one is the camera sphere, where any position can be
    captured (``on_demand``). ``offer`` draws ``n`` admissible candidates, ``dense`` the many positions
    ``even`` and ``odd`` search for the farthest one, ``camera`` the camera-to-world of a position
    (None: the look-at camera of the sphere). nbv.episodes.acquisition.FramePool offers recorded frames."""
    on_demand = True

    def offer(self, rng: np.random.Generator, acquired: np.ndarray, n: int) -> np.ndarray:
        """(n, 3) candidate positions (:func:`admissible_positions`)."""
        return admissible_positions(rng, acquired, n)

    def dense(self, rng: np.random.Generator, acquired: np.ndarray) -> np.ndarray:
        """(DRAWS, 3) random sphere positions."""
        return sphere_positions(DRAWS, int(rng.integers(2 ** 62)))

    def camera(self, position: np.ndarray) -> np.ndarray | None:
        return None


SPHERE = ViewOffer()
"""The camera sphere: what every policy picks from unless given other views."""

GRADIENT_NEEDS_POSES = ("the gradient policy moves the camera anywhere on the sphere; these views can only be picked "
                        "among those on offer (use candidate, fvs, random, even, odd or oracle)")
"""Why the gradient policy is refused where ``on_demand`` is False."""


Policy = Callable[[Field, np.ndarray, np.random.Generator, UncertaintyConfig], Decision]
"""Every policy, built in or one's own: ``policy(field, acquired (K, 3), rng, cfg) -> Decision``."""


@dataclass(frozen=True)
class CandidateConfig:
    """``candidate``: the best of ``candidates`` admissible random views by the uncertainty, or by
    ``scorer`` (an nbv.scoring.scorer.LearnedScorer) when one is given; ``avoid_antipodes``: the antipodes of
    the acquired views count as acquired."""
    candidates: int = CANDIDATES
    avoid_antipodes: bool = False
    scorer: Any = None


@dataclass(frozen=True)
class GradientConfig:
    """``gradient``: ``steps`` Adam steps of rate ``lr`` on the camera position, the uncertainty
    rendered with ``resolution``² rays."""
    steps: int = 5
    lr: float = 0.5
    resolution: int = 16


@dataclass(frozen=True)
class OracleConfig:
    """``oracle``: of ``candidates`` admissible random views, the one whose acquisition gives the
    highest true IoU; with a screen, only the screen's best ``finalists`` are scored exactly."""
    candidates: int = CANDIDATES
    finalists: int = 2


@dataclass(frozen=True)
class OracleHooks:
    """What an episode lends the oracle: ``score(position) -> true IoU`` after acquiring it,
    optionally a cheaper ``screen`` of the same, and ``prefetch(candidates)``, which renders their
    captures first."""
    score: Callable[[np.ndarray], float]
    screen: Callable[[np.ndarray], float] | None = None
    prefetch: Callable[[np.ndarray], None] | None = None


def admissible(points: np.ndarray, acquired: np.ndarray, n: int, min_sq_dist: float = MIN_SQ_DIST) -> np.ndarray:
    """(P,) bool: which of the (P, 3) ``points`` lie at squared distance > bound from every one of the
    (K, 3) ``acquired``; the bound starts at ``min_sq_dist`` and is lowered by 0.1 until at least
    min(n, P) points pass (so a crowded sphere or a small pool still offers n views)."""
    if not len(acquired):
        return np.ones(len(points), dtype=bool)
    d2 = ((points[:, None] - acquired[None]) ** 2).sum(-1).min(1)
    bound = min_sq_dist
    while (d2 > bound).sum() < min(n, len(points)):
        bound -= 0.1
    return d2 > bound


def admissible_positions(rng: np.random.Generator, acquired: np.ndarray, n: int,
                         min_sq_dist: float = MIN_SQ_DIST) -> np.ndarray:
    """(n, 3) random sphere positions at squared distance > bound from every acquired one (:func:`admissible`)."""
    pts = sphere_positions(DRAWS, int(rng.integers(2 ** 62)))
    return pts[admissible(pts, acquired, n, min_sq_dist)][:n]


def position_uncertainty(field_: Field, position: torch.Tensor, cfg: UncertaintyConfig,
                         resolution: int | None = None, c2w: np.ndarray | None = None) -> torch.Tensor:
    """Scalar view uncertainty of the camera at ``position`` (differentiable when the field is): the
    look-at camera there, or the camera ``c2w`` (4, 4) of a recorded frame."""
    v = view_samples(field_, position, cfg, resolution, c2w)
    return view_uncertainty(v.occupancy, v.t, cfg)


def with_antipodes(acquired: np.ndarray) -> np.ndarray:
    """(2M, 3): the acquired positions (M, 3) followed by their antipodes."""
    return np.vstack([acquired, -acquired]) if len(acquired) else acquired


def candidate_policy(field_, acquired, rng, cfg: UncertaintyConfig, config: CandidateConfig = CandidateConfig(),
                     views: ViewOffer = SPHERE) -> Decision:
    """The most uncertain of ``config.candidates`` admissible random views (antipodes of acquired
    views count as acquired with ``config.avoid_antipodes``). With ``config.scorer`` the views are
    ranked by its score instead (recorded in place of the uncertainty); the pool is the same."""
    scorer = config.scorer
    cands = views.offer(rng, with_antipodes(acquired) if config.avoid_antipodes else acquired, config.candidates)
    if scorer is not None:
        u = scorer.score(candidate_features(field_, cands, acquired, cfg, visibility=scorer.uses_visibility,
                                            imagined=scorer.uses_imagined))
        best = int(np.argmax(u))
        return Decision(cands[best], float(u[best]), cands, u)
    with torch.no_grad():
        u = np.array([float(position_uncertainty(field_, torch.as_tensor(c), cfg, c2w=views.camera(c))) for c in cands])
    best = int(np.argmax(u))
    return Decision(cands[best], float(u[best]), cands, u)


def gradient_objective(field_: Field, x: torch.Tensor, acquired: torch.Tensor, cfg: UncertaintyConfig,
                       resolution: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The gradient policy's loss at the camera position ``x`` (3,) and the view uncertainty u there:
    loss = -u - distance_weight * (distance to the nearest of the (K, 3) ``acquired``)
    + sphere_weight * |‖x‖ - radius|
    (the paper's objective: uncertain, far from the acquired views, on the sphere)."""
    u = position_uncertainty(field_, x, cfg, resolution)
    dist = (x[None] - acquired).norm(dim=-1).min() if len(acquired) else torch.zeros((), dtype=x.dtype)
    return -u - cfg.distance_weight * dist + cfg.sphere_weight * (x.norm() - RADIUS).abs(), u


def gradient_policy(field_, acquired, rng, cfg: UncertaintyConfig, config: GradientConfig = GradientConfig(),
                    views: ViewOffer = SPHERE) -> Decision:
    """``config.steps`` Adam steps on the camera position minimising :func:`gradient_objective`, each
    iterate projected onto the sphere; the iterate of highest uncertainty is kept (all are recorded).
    ValueError where ``views`` cannot capture a pose on demand."""
    if not views.on_demand:
        raise ValueError(GRADIENT_NEEDS_POSES)
    start = views.offer(rng, acquired, 1)[0]
    x = torch.tensor(start, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([x], lr=config.lr)
    acq = torch.as_tensor(acquired, dtype=torch.float64)
    seen_pos, seen_u = [], []
    for step in range(config.steps + 1):
        if step < config.steps:
            loss, u = gradient_objective(field_, x, acq, cfg, config.resolution)
        else:   # the last iterate is only scored
            u = position_uncertainty(field_, x, cfg, config.resolution)
        with torch.no_grad():  # score the projected position (the one that would be acquired)
            p = project_to_sphere(x.detach())
            seen_pos.append(p.numpy().copy())
            seen_u.append(float(u) if torch.allclose(p, x.detach()) else
                          float(position_uncertainty(field_, p, cfg, config.resolution)))
        if step == config.steps:
            break
        opt.zero_grad()
        loss.backward()
        opt.step()
        with torch.no_grad():
            x.copy_(project_to_sphere(x))
    best = int(np.argmax(seen_u))
    return Decision(seen_pos[best], seen_u[best], np.array(seen_pos), np.array(seen_u))


def random_policy(field_, acquired, rng, cfg=None, views: ViewOffer = SPHERE) -> Decision:
    """A random admissible view (on a pool: a random frame not acquired yet)."""
    return Decision(views.offer(rng, acquired, 1)[0], float("nan"))


def _farthest(acquired: np.ndarray, rng: np.random.Generator, views: ViewOffer) -> np.ndarray:
    pts = views.dense(rng, acquired)
    d = np.linalg.norm(pts[:, None] - acquired[None], axis=-1).min(1)
    return pts[int(np.argmax(d))]


def even_policy(field_, acquired, rng, cfg=None, views: ViewOffer = SPHERE) -> Decision:
    """Maximise the minimum distance to the acquired views over 1000 random points (on a pool: over
    every frame not acquired yet)."""
    return Decision(_farthest(acquired, rng, views), float("nan"))


def odd_policy(field_, acquired, rng, cfg=None, views: ViewOffer = SPHERE) -> Decision:
    """Every second pick of the even policy: simulate one even pick, then take the next one."""
    skipped = _farthest(acquired, rng, views)
    return Decision(_farthest(np.vstack([acquired, skipped[None]]), rng, views), float("nan"))


def fvs_policy(field_, acquired, rng, cfg=None, config: CandidateConfig = CandidateConfig(),
               views: ViewOffer = SPHERE) -> Decision:
    """Farthest view sampling: of the ``config.candidates`` views candidate would score, the one
    farthest from every acquired view (the largest distance to its nearest acquired camera); the
    candidates' distances are recorded as their scores."""
    cands = views.offer(rng, acquired, config.candidates)
    dist = np.linalg.norm(cands[:, None] - acquired[None], axis=-1).min(1)
    best = int(np.argmax(dist))
    return Decision(cands[best], float(dist[best]), cands, dist)


def oracle_policy(field_, acquired, rng, cfg, hooks: OracleHooks, config: OracleConfig = OracleConfig(),
                  views: ViewOffer = SPHERE) -> Decision:
    """The candidate (same pool as ``candidate``) whose acquisition gives the highest true IoU.

    ``hooks.score(position) -> IoU`` acquires the view on a copy of the reconstruction (uses GT).
    With ``hooks.screen`` (a cheaper estimate of the same IoU) every candidate is
    screened and only the best ``config.finalists`` of the screen are scored: the exact oracle's choice
    unless its best candidate misses the cut (how often: ``python -m benchmarks.oracle``). The
    candidates' scores are returned, NaN for those that did not reach the final. ``hooks.prefetch(cands)``
    renders every candidate's capture first: Mitsuba's worker threads keep spinning for a while
    after a render and slow the network evaluation that follows (measured by python -m benchmarks.oracle), so
    20 renders in a row then 20 evaluations beat 20 alternations.
    """
    cands = views.offer(rng, acquired, config.candidates)
    n = len(cands)         # (a frame pool may have fewer left)
    if hooks.prefetch is not None:
        hooks.prefetch(cands)
    if hooks.screen is None or config.finalists >= n:
        scores = np.array([hooks.score(c) for c in cands])
    else:
        screen = np.array([hooks.screen(c) for c in cands])
        scores = np.full(n, np.nan)
        for k in np.argsort(-screen, kind="stable")[:config.finalists]:
            scores[k] = hooks.score(cands[k])
    best = int(np.nanargmax(scores))
    return Decision(cands[best], float("nan"), cands, scores)


@dataclass(frozen=True)
class PolicySettings:
    """The frozen configuration of every built-in policy of a run; ``scored`` is that of
    ``candidate+scorer`` (its ``scorer`` set: a LearnedScorer)."""
    candidate: CandidateConfig = CandidateConfig()
    scored: CandidateConfig = CandidateConfig()
    gradient: GradientConfig = GradientConfig()
    oracle: OracleConfig = OracleConfig()


def _scored(settings: PolicySettings, hooks: OracleHooks | None, views: ViewOffer) -> Policy:
    if settings.scored.scorer is None:
        raise ValueError("candidate+scorer needs a learned view scorer (PolicySettings.scored.scorer)")
    return partial(candidate_policy, config=settings.scored, views=views)


def _oracle(settings: PolicySettings, hooks: OracleHooks | None, views: ViewOffer) -> Policy:
    if hooks is None:
        raise ValueError("the oracle needs the episode's ground truth (OracleHooks)")
    return partial(oracle_policy, hooks=hooks, config=settings.oracle, views=views)


BUILTIN: dict[str, Callable[[PolicySettings, OracleHooks | None, ViewOffer], Policy]] = {
    "candidate": lambda s, h, v: partial(candidate_policy, config=s.candidate, views=v),
    "candidate+scorer": _scored,
    "candidate_antipodal": lambda s, h, v: partial(candidate_policy, config=replace(s.candidate, avoid_antipodes=True),
                                                   views=v),
    "gradient": lambda s, h, v: partial(gradient_policy, config=s.gradient, views=v),
    "random": lambda s, h, v: partial(random_policy, views=v),
    "even": lambda s, h, v: partial(even_policy, views=v),
    "odd": lambda s, h, v: partial(odd_policy, views=v),
    "fvs": lambda s, h, v: partial(fvs_policy, config=s.candidate, views=v),
    "oracle": _oracle,
}
"""The built-in policies by name: each entry makes the policy from the run's settings, the episode's
ground-truth hooks (the oracle's) and the views on offer. Policies of one's own: nbv.policies.user."""

POLICIES = tuple(BUILTIN)

SEEDED_AS = {"candidate+scorer": "candidate", "fvs": "candidate"}
"""Policies that draw the random stream of another: ``candidate+scorer`` and ``fvs`` rank the very
pool that ``candidate`` draws, so they pair with it episode by episode (:func:`seed_name`)."""


def seed_name(policy: str) -> str:
    """The name a policy's random stream is seeded by (its own, or the one in :data:`SEEDED_AS`)."""
    return SEEDED_AS.get(policy, policy)


def builtin_policy(name: str, settings: PolicySettings = PolicySettings(), hooks: OracleHooks | None = None,
                   views: ViewOffer = SPHERE) -> Policy:
    """The built-in policy ``name`` picking among ``views``; raises ValueError for an unknown name, or
    for the gradient policy where views cannot be captured on demand."""
    if name not in BUILTIN:
        raise ValueError(f"unknown policy {name!r}; expected one of {', '.join(POLICIES)}")
    if name == "gradient" and not views.on_demand:
        raise ValueError(GRADIENT_NEEDS_POSES)
    return BUILTIN[name](settings, hooks, views)


def decide(policy: Policy, field_, acquired: np.ndarray, rng, cfg: UncertaintyConfig) -> Decision:
    """One decision of ``policy``, timed (``Decision.seconds``)."""
    t0 = time.perf_counter()
    d = policy(field_, acquired, rng, cfg)
    d.seconds = time.perf_counter() - t0
    return d
