"""View uncertainty rendered through a predicted occupancy field (paper section 3.2).

One function per term, each a pure function over tensors. Shapes: M rays, S samples per ray.
Every term can be switched off or replaced through :class:`UncertaintyConfig` for the ablations.
"""
from __future__ import annotations

import json
import numbers
from dataclasses import dataclass, fields, replace
from pathlib import Path

import torch

from common.protocol import CUBE_HALF
from render import camera
from render.volume import sample_points, transmittance  # noqa: F401  (part of this module's API)

_EPS = 1e-12  # |x|^p is evaluated as max(|x|, eps)^p: finite gradients at x = 0 when p < 1


@dataclass(frozen=True)
class UncertaintyConfig:
    lambda_s: float = 2.0          # silhouette exponent
    lambda_u: float = 2.0          # point-uncertainty exponent
    lambda_t: float = 4.0          # uncertainty-transmittance exponent
    lambda_d: float | tuple = 0.5  # rate-of-change exponent (a tuple: one value per selection)
    lam: float = 1.0               # lambda: keeps depth uncertainty where silhouette uncertainty is 0
    distance_weight: float = 0.05  # gradient policy: weight of the distance to the acquired views (the paper's lambda_D)
    sphere_weight: float = 4.0     # gradient policy: weight of the penalty off the sphere (the paper's lambda_S)
    use_silhouette: bool = True
    use_depth: bool = True
    uncertainty_transmittance: bool = True   # False: the standard transmittance T
    rate_of_change: bool = True
    depth_weight_t2: bool = False  # the authors' code also weights by t^2 / t_max^2
    samples: int = 128
    resolution: int = 32           # rays per side for the candidate policy (16 for the gradient one)

    def for_selection(self, selection: int) -> UncertaintyConfig:
        """Resolve a per-selection lambda_d (selection = 1 for the first chosen view; past the
        tuple's end its last value). Raises ValueError for a selection below 1."""
        if isinstance(selection, bool) or not isinstance(selection, numbers.Integral) or selection < 1:
            raise ValueError(f"for_selection({selection!r}): selections count from 1 (the first chosen view)")
        if isinstance(self.lambda_d, (tuple, list)):
            values = tuple(self.lambda_d)
            return replace(self, lambda_d=float(values[min(selection, len(values)) - 1]))
        return self


PRESETS: dict[str, UncertaintyConfig] = {
    "paper-3d": UncertaintyConfig(),
    "code-3d": UncertaintyConfig(lambda_u=6.0, distance_weight=0.01, depth_weight_t2=True),
    "paper-2d": UncertaintyConfig(lambda_s=0.5, lambda_u=4.0, lambda_d=(10.0, 2.0, 0.5, 0.2), lam=0.0),
    # the authors' configs/ABC_2D_NBV.yml: pow_uncert 1, sil_pow 0.5, dir_dir [10, 2, .5, .2], dist_reg 0.01
    "code-2d": UncertaintyConfig(lambda_s=0.5, lambda_u=1.0, lambda_d=(10.0, 2.0, 0.5, 0.2), distance_weight=0.01, lam=0.0,
                                 depth_weight_t2=True),
    # the best of python -m nbv.tune's grid on validation objects, confirmed for several CPU checkpoints
    # on 60 fresh parts (first of 384, and of 120 on a widened grid); on the test split it beats random at
    # steps 3-5 where paper-3d does not (docs/results.md)
    "tuned-3d": UncertaintyConfig(lambda_s=4.0, lambda_u=1.0, lambda_t=8.0, lambda_d=0.5, lam=0.0),
    # the paper's CO3D setting: "only the silhouette uncertainty with lambda_s = 0.5"
    "paper-co3d": UncertaintyConfig(lambda_s=0.5, lambda_u=4.0, lambda_d=(10.0, 2.0, 0.5, 0.2), lam=0.0,
                                    use_depth=False),
}


ABLATIONS: dict[str, dict] = {
    "full": {}, "no-silhouette": {"use_silhouette": False}, "no-depth": {"use_depth": False},
    "standard-T": {"uncertainty_transmittance": False}, "no-rate-of-change": {"rate_of_change": False}}
"""The paper's ablations of its view uncertainty (appendix, "Next Best View Ablations"): each term off in turn."""


def ablations(cfg: UncertaintyConfig) -> dict[str, UncertaintyConfig]:
    """``cfg`` and each of its :data:`ABLATIONS`."""
    return {name: replace(cfg, **change) for name, change in ABLATIONS.items()}


def _pow(x: torch.Tensor, p: float) -> torch.Tensor:
    return x.abs().clamp_min(_EPS) ** p


def rays_from_position(position: torch.Tensor, resolution: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Rays of the look-at camera at ``position`` (3,), differentiable with respect to it.

    Returns:
        origins (R*R, 3), unit directions (R*R, 3).
    """
    c2w = camera.look_at(position)
    o, d, _ = camera.camera_rays(c2w, resolution)
    return o, d


@dataclass
class ViewSamples:
    """A camera's rays, the samples along them and a field's occupancy there (M rays, S samples)."""
    origins: torch.Tensor      # (M, 3)
    directions: torch.Tensor   # (M, 3) unit
    z_per_t: torch.Tensor      # (M,) camera depth per unit of ray distance
    points: torch.Tensor       # (M, S, 3)
    t: torch.Tensor            # (S,) sample distances along every ray
    occupancy: torch.Tensor    # (M, S) in t's dtype (or (E, M, S): every member's of an ensemble)


def view_samples(field_, position, cfg: UncertaintyConfig, resolution: int | None = None, c2w=None,
                 occupancy=None) -> ViewSamples:
    """The field's occupancy along the rays of the look-at camera at ``position`` (3,), or of the
    camera ``c2w`` (4, 4) of a recorded frame: ``resolution``² rays (default ``cfg.resolution``) of
    ``cfg.samples`` samples. Differentiable in a tensor ``position`` when the field is.
    ``occupancy``: what answers the points instead of ``field_.occupancy`` (e.g. an ensemble's
    ``member_occupancy``). The one path from a camera to the occupancy its uncertainty is made of."""
    if c2w is None:
        position = position if torch.is_tensor(position) else torch.as_tensor(position, dtype=torch.float64)
        c2w = camera.look_at(position)
    else:
        c2w = torch.as_tensor(c2w, dtype=torch.float64)
    o, d, z_per_t = camera.camera_rays(c2w, resolution or cfg.resolution)
    pts, t = sample_points(o, d, cfg.samples)
    occ = (occupancy or field_.occupancy)(pts).to(t.dtype)
    return ViewSamples(o, d, z_per_t, pts, t, occ)


def inside_cube(points: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> (...) bool: samples outside the cube have occupancy 0 by protocol."""
    return (points.abs() <= CUBE_HALF).all(-1)


def occupancy_uncertainty(o: torch.Tensor, beta: float) -> torch.Tensor:
    """u(o) = 1 - (2|o - 0.5|)^beta (the calibration exponent beta)."""
    return 1 - _pow(2 * (o - 0.5), beta)


def silhouette(o: torch.Tensor) -> torch.Tensor:
    """s(r) = 1 - T(t_n): one minus the transmittance through the whole ray. (M, S) -> (M,)."""
    return 1 - torch.prod(1 - o, dim=-1)


def silhouette_uncertainty(s: torch.Tensor, lambda_s: float) -> torch.Tensor:
    """u_sil = 1 - (2|s - 0.5|)^lambda_s."""
    return occupancy_uncertainty(s, lambda_s)


def point_uncertainty(o: torch.Tensor, lambda_u: float) -> torch.Tensor:
    """u_p = 1 - (2|o - 0.5|)^lambda_u."""
    return occupancy_uncertainty(o, lambda_u)


def uncertainty_transmittance(o: torch.Tensor, lambda_t: float) -> torch.Tensor:
    """T_u,k = prod_{j<k} (1 - relu(2 o_j - 1)^lambda_t): accumulates only confident occupancy."""
    a = _pow(torch.relu(2 * o - 1), lambda_t)
    ones = torch.ones_like(o[..., :1])
    return torch.cumprod(torch.cat([ones, 1 - a[..., :-1]], -1), -1)


def rate_of_change(o: torch.Tensor, lambda_d: float) -> torch.Tensor:
    """d_k = 1 - |o_{k+1} - o_{k-1}|^lambda_d (ends padded by repetition). (M, S) -> (M, S)."""
    padded = torch.cat([o[..., :1], o, o[..., -1:]], -1)
    return 1 - _pow(padded[..., 2:] - padded[..., :-2], lambda_d)


def depth_transmittance(o: torch.Tensor, cfg: UncertaintyConfig) -> torch.Tensor:
    """The transmittance the depth term weights by: T_u, or the standard T when that is switched off. (M, S) -> (M, S)."""
    return uncertainty_transmittance(o, cfg.lambda_t) if cfg.uncertainty_transmittance else transmittance(o)


class TermCache:
    """The terms of one view's rays (one ``o`` (M, S) and ``t`` (S,)), each kept for the values of the
    exponents it depends on. Passed to :func:`ray_uncertainty` for many settings of the same view
    (``nbv.tune``'s grid of 384), every term is computed once per distinct exponent instead of once per
    setting; the numbers are those computed without it (the same operations in the same order, tested)."""

    def __init__(self):
        self._terms: dict[tuple, torch.Tensor] = {}

    def get(self, key: tuple, compute) -> torch.Tensor:
        """The term named ``key`` (its name and every setting it depends on), computed by ``compute()`` once."""
        if key not in self._terms:
            self._terms[key] = compute()
        return self._terms[key]


def depth_uncertainty(o: torch.Tensor, t: torch.Tensor, cfg: UncertaintyConfig,
                      cache: TermCache | None = None) -> torch.Tensor:
    """u_depth = sum_k T_u(t_k) d(t_k) u_p(t_k) (optionally * t^2 / t_max^2). (M, S) -> (M,).
    ``cache``: terms of the same o and t kept across settings (:class:`TermCache`)."""
    if isinstance(cfg.lambda_d, (tuple, list)):
        raise ValueError(f"lambda_d={tuple(cfg.lambda_d)} holds one value per selection: resolve it with "
                         "cfg.for_selection(selection) before rendering the uncertainty")
    c = cache or TermCache()
    T_key = ("T_u", cfg.lambda_t) if cfg.uncertainty_transmittance else ("T",)
    d_key = ("d", cfg.lambda_d) if cfg.rate_of_change else None

    def total():
        u = c.get(T_key, lambda: depth_transmittance(o, cfg)) * c.get(("u_p", cfg.lambda_u),
                                                                      lambda: point_uncertainty(o, cfg.lambda_u))
        if d_key:
            u = u * c.get(d_key, lambda: rate_of_change(o, float(cfg.lambda_d)))
        if cfg.depth_weight_t2:
            u = u * c.get(("t2",), lambda: (t / t[-1]) ** 2)
        return u.sum(-1)
    return c.get(("u_depth", T_key, cfg.lambda_u, d_key, cfg.depth_weight_t2), total)


def ray_uncertainty(o: torch.Tensor, t: torch.Tensor, cfg: UncertaintyConfig,
                    cache: TermCache | None = None) -> dict[str, torch.Tensor]:
    """Per-ray terms: ``silhouette`` (M,), ``u_sil`` (M,), ``u_depth`` (M,), ``u`` (M,) = (u_sil + lam) u_depth.

    Without the silhouette term ``u`` is u_depth alone (lam u_depth ranks views alike for lam > 0,
    and would be 0 everywhere for lam = 0); without the depth term it is u_sil + lam.
    ``cache``: terms of the same o and t kept across settings (:class:`TermCache`)."""
    c = cache or TermCache()
    s = c.get(("silhouette",), lambda: silhouette(o))
    u_sil = c.get(("u_sil", cfg.lambda_s), lambda: silhouette_uncertainty(s, cfg.lambda_s)) if cfg.use_silhouette \
        else torch.zeros_like(s)
    u_depth = depth_uncertainty(o, t, cfg, c) if cfg.use_depth else torch.ones_like(s)
    u = (u_sil + cfg.lam) * u_depth if cfg.use_silhouette else u_depth
    return {"silhouette": s, "u_sil": u_sil, "u_depth": u_depth, "u": u}


def view_uncertainty(o: torch.Tensor, t: torch.Tensor, cfg: UncertaintyConfig,
                     cache: TermCache | None = None) -> torch.Tensor:
    """u(v) = mean over rays of (u_sil + lambda) * u_depth. o: (M, S) occupancy along the view's rays.
    ``cache``: terms of the same o and t kept across settings (:class:`TermCache`)."""
    return ray_uncertainty(o, t, cfg, cache)["u"].mean()


EPISTEMIC_VARIANTS = ("mean", "variance", "std", "bald", "silhouette-variance", "variance-unweighted")
"""View scores of an ensemble (E members' occupancy along the same rays), beyond the paper, whose
uncertainty is that of one network's probabilities (aleatoric in form): ``mean``: the paper's view
uncertainty of the members' mean occupancy; ``variance`` / ``std`` / ``bald``: the members'
disagreement per sample (variance, standard deviation, mutual information H(mean) - mean H)
summed along the ray under the uncertainty transmittance of the mean occupancy (disagreement the
view would see); ``silhouette-variance``: the variance of the members' silhouettes;
``variance-unweighted``: the variance summed along the whole ray, seen or hidden."""


def _entropy(o: torch.Tensor) -> torch.Tensor:
    """Binary entropy in nats, 0 at o = 0 and o = 1."""
    o = o.clamp(0, 1)
    return -(torch.xlogy(o, o) + torch.xlogy(1 - o, 1 - o))


BASELINE_SCORES = ("entropy", "visible_entropy")
"""Classical view scores beside the paper's (:func:`baseline_view_scores`)."""


def baseline_view_scores(o: torch.Tensor) -> dict[str, float]:
    """The :data:`BASELINE_SCORES` of one view from the occupancy o (M, S) along its M rays:
    ``entropy``, the mean binary entropy of every sample (occupancy entropy along the rays, blind to
    occlusion: examples/policies.py:max_entropy's score), and ``visible_entropy``, per ray the sum of
    the samples' entropies each weighted by the transmittance prod(1 - o) of the samples before it
    (the occlusion-aware information gain of volumetric planners: examples/policies.py:visible_entropy),
    mean over the rays."""
    h = _entropy(o)
    reach = torch.cumprod(torch.cat([torch.ones_like(o[:, :1]), 1 - o[:, :-1].clamp(0, 1)], 1), 1)
    return {"entropy": float(h.mean()), "visible_entropy": float((reach * h).sum(-1).mean())}


def member_disagreement(members: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per-sample disagreement of E members. members (E, M, S) -> ``variance``, ``std``, ``bald`` (M, S)."""
    variance = members.var(0, unbiased=False)
    return {"variance": variance, "std": variance.sqrt(),
            "bald": (_entropy(members.mean(0)) - _entropy(members).mean(0)).clamp_min(0)}


def epistemic_view_scores(members: torch.Tensor, t: torch.Tensor, cfg: UncertaintyConfig) -> dict[str, float]:
    """Every :data:`EPISTEMIC_VARIANTS` score of one view. members (E, M, S): the members' occupancy
    along the view's M rays; t (S,) the sample distances; cfg: the paper's terms for ``mean`` and
    the transmittance exponent lambda_t."""
    mean = members.mean(0)
    T = depth_transmittance(mean, cfg)
    per_sample = member_disagreement(members)
    out = {"mean": float(view_uncertainty(mean, t, cfg))}
    out.update({k: float((T * per_sample[k]).sum(-1).mean()) for k in ("variance", "std", "bald")})
    out["silhouette-variance"] = float(silhouette(members).var(0, unbiased=False).mean())
    out["variance-unweighted"] = float(per_sample["variance"].sum(-1).mean())
    return out


RENAMED = {"lambda_D": "distance_weight", "lambda_S": "sphere_weight"}
"""The older names of UncertaintyConfig fields (they differed from lambda_d and lambda_s only by case)."""


def renamed_fields(values: dict) -> dict:
    """``values`` (UncertaintyConfig fields by name) with the older names of :data:`RENAMED` replaced."""
    return {RENAMED.get(k, k): v for k, v in values.items()}


def load_preset(name_or_path: str) -> UncertaintyConfig:
    """A named preset, or a JSON file written by ``python -m nbv.tune`` ({"base": preset, "values": {...}}),
    either followed by ``:ABLATION`` (one of :data:`ABLATIONS`, e.g. ``tuned-3d:no-depth``) for
    that ablation of it.

    Raises ValueError with a one-line reason.
    """
    head, _, ablation = name_or_path.rpartition(":")
    if head and ablation in ABLATIONS:
        return replace(load_preset(head), **ABLATIONS[ablation])
    if name_or_path in PRESETS:
        return PRESETS[name_or_path]
    path = Path(name_or_path)
    if not path.suffix == ".json":
        raise ValueError(f"--preset {name_or_path}: unknown; choose from {', '.join(PRESETS)} or a preset .json file, "
                         f"optionally followed by :{'|:'.join(ABLATIONS)}")
    try:
        data = json.loads(path.read_text())
        base = PRESETS[data.get("base", "paper-3d")]
        names = {f.name for f in fields(UncertaintyConfig)}
        values = renamed_fields(data["values"])
        bad = set(values) - names
        if bad:
            raise ValueError(f"unknown fields {sorted(bad)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
        return replace(base, **values)
    except FileNotFoundError:
        raise ValueError(f"{path}: preset file not found") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a preset file ({exc})") from None


def resolve_preset(requested: str | None, checkpoint_state: dict) -> tuple[str, UncertaintyConfig]:
    """(name, config): the requested preset, else paper-2d for a 2D checkpoint and paper-3d otherwise.
    Raises ValueError with a one-line reason."""
    name = requested or ("paper-2d" if checkpoint_state.get("supervision", "3d") == "2d" else "paper-3d")
    return name, load_preset(name)
