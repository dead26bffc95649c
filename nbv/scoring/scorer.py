"""A learned view scorer (beyond the paper): the candidates of a decision ranked by a linear model
of view features, fitted to measured IoU gains (``python -m nbv.learn``).

The paper ranks views by one hand-designed uncertainty. The features here are that uncertainty
(two presets) and its terms, visual-hull terms from the acquired exact masks, and the geometry of
the candidate against the acquired views; all come from what a decision has anyway (the cached
occupancy along the candidate's rays, the acquired views). Features are standardised within each
decision (over its candidates: z-scores of the values or of their ranks, :class:`Design`), so the
model ranks candidates; it never sees a gain's scale. Products of chosen feature pairs let the
linear model weigh one feature by another (e.g. the hull share by the distance to the acquired views).
"""
from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from common.formats import FileFormat, FormatError
from common.grid import grid_points
from common.protocol import CUBE_HALF, RADIUS
from nbv.scoring.imagined import IMAGINED_FEATURES, ImaginedViews, supports_imagined
from nbv.scoring.uncertainty import (
    PRESETS,
    inside_cube,
    ray_uncertainty,
    silhouette_uncertainty,
    view_samples,
    view_uncertainty,
)
from render.camera import project_points
from render.visual_hull import visual_hull
from render.volume import transmittance

SHIPPED_SCORERS = {"3d": "checkpoints/view-scorer.json", "2d": "checkpoints/view-scorer-2d.json"}
"""The shipped view scorer of each supervision: candidate+scorer's when --scorer is not given."""

BASE_FEATURES = ("u_tuned", "u_paper", "u_sil", "u_depth", "silhouette", "boundary", "surface", "haze", "hull",
                 "hull_excess", "hull_gap", "min_dist", "mean_dist", "min_antipode_dist", "elevation")
"""The geometric features every decision file holds (files written before the others hold only these)."""
RAY_GRID_FEATURES = ("u_q90", "hull_depth", "outline", "depth_edges")
"""From the view's own ray grid: the uncertainty's tail, the hull's depth, the outline, the depth edges."""
VISIBILITY_FEATURES = ("unseen", "seen_once", "photo_spread")
"""The features of :func:`visibility_features` (traced to the acquired cameras: the costly ones)."""
IMAGINED = IMAGINED_FEATURES
"""The features of :mod:`nbv.scoring.imagined` (a render and a grid band per candidate)."""
SHAPE_FEATURES = ("pred_occluded", "pred_var_along")
"""From the predicted part's shape: its occluded material and its spread along the view."""

FEATURES = (*BASE_FEATURES, *RAY_GRID_FEATURES, *VISIBILITY_FEATURES, *IMAGINED, *SHAPE_FEATURES)
"""Per candidate view (means over its rays unless said): ``u_tuned``, ``u_paper``: the view
uncertainty of presets tuned-3d and paper-3d; ``u_sil``: silhouette uncertainty (lambda_s = 2);
``u_depth``: tuned-3d's depth uncertainty; ``silhouette``: s = 1 - T; ``boundary``: share of rays
with 0.1 < s < 0.9; ``surface``: share of rays some sample of which has o > 0.5; ``haze``: share
with s > 0.5 but no such sample; ``hull``: share of rays through the visual hull of the acquired
masks; ``hull_excess``: share through the hull that miss the predicted surface (what the view could
carve or find); ``hull_gap``: mean over rays hitting both of (first surface sample - first hull
sample) / cube side (hidden concavity in front of the surface); ``min_dist``, ``mean_dist``,
``min_antipode_dist``: camera distance to the nearest acquired view, to all of them on average,
to the nearest antipode of one, / radius; ``elevation``: |z| / radius.
``u_q90``: the 90th percentile over rays of tuned-3d's per-ray uncertainty (a view with a few very
uncertain rays); ``hull_depth``: mean length of the rays inside the visual hull / cube side (how
much of the hull the view looks through, not only how many rays); on the view's R x R ray grid,
over the pairs of neighbouring rays (rows and columns): ``outline``: share of pairs of which
exactly one ray hits the predicted surface (the predicted silhouette's perimeter: a complex
outline), ``depth_edges``: share of pairs both hitting whose first surface depths differ by more
than a tenth of the cube side (occlusion edges: the view looks past an edge into depth). From
what the acquired views see of the candidate's predicted surface (the last sample before a ray's
rendered opacity exceeds 0.5, seen by an acquired camera when it projects into its
image and the segment to it keeps a transmittance above half the candidate ray's there:
:func:`visibility_features`), as shares of all the view's rays:
``unseen``: rays whose surface no acquired view sees (coverage); ``seen_once``: seen by exactly one
(no second view to pin its depth: what the 2D model lacks); ``photo_spread``: the acquired images'
colours at the projections of a surface point seen by two or more, their std over those views
(mean over channels, in [0, 1]; 0 for the other rays): photo-inconsistency, where the predicted
surface or its appearance is wrong (specular highlights, a misplaced depth). For a model with a
colour head (NaN otherwise), what the candidate's view as the model itself imagines it would change
in the predicted occupancy if it were acquired (:mod:`nbv.scoring.imagined`):
``imagined_change`` (the mean |change| over the decision grid) and ``imagined_flips`` (the share of
grid points that cross 0.5). ``pred_occluded``, the share of the predicted
material along the view's rays that lies behind predicted material, sum of o (1 - T) over sum of o
with T the transmittance before the sample (:func:`occluded_share`; low for a view along the
part's thin directions, which sees most of its material at the front).
``pred_var_along``, the predicted part's spread along the viewing direction, d^T C d / tr(C) for the
unit direction d from the origin to the camera and C the second moments of the decision grid's
occupancy about its centroid (:func:`occupancy_moments`, :func:`spread_along`; small: a view along
the part's thinnest direction, where plates, flanges and gears have their holes and profiles).
NaN where the field has no grid to take it from."""



def view_features(points: torch.Tensor, occ: torch.Tensor, t: torch.Tensor, position, acquired: np.ndarray,
                  views: list[dict], occupancy=None, imagined: dict | None = None,
                  moments: np.ndarray | None = None) -> np.ndarray:
    """The :data:`FEATURES` of one candidate view.

    Args:
        points: (M, S, 3) samples along the view's rays; occ: (M, S) occupancy there; t: (S,).
        position: (3,) the candidate camera; acquired: (K, 3) acquired cameras;
        views: the field's acquired views (``mask`` (R, R) bool, ``c2w`` (4, 4) and ``rgb`` (R, R, 3)
        uint8 each), for the hull and :func:`visibility_features`;
        occupancy: the field's (N, 3) -> (N,) occupancy, for the visibility features (NaN without it);
        imagined: the :data:`IMAGINED` features of the view (nbv.scoring.imagined; NaN without them);
        moments: (3, 3) :func:`occupancy_moments` of the field, for ``pred_var_along`` (NaN without them).
    Returns:
        (F,) float64.
    """
    occ = occ.to(torch.float64)
    tuned = ray_uncertainty(occ, t, PRESETS["tuned-3d"])
    s = tuned["silhouette"]
    above = occ > 0.5
    hit = above.any(-1)
    S = occ.shape[-1]
    if views:
        flat = points.reshape(-1, 3).detach().numpy().astype(np.float64)
        inside = visual_hull(np.stack([v["mask"] for v in views]), np.stack([v["c2w"] for v in views]), flat)
        in_hull = torch.as_tensor(inside.reshape(occ.shape) > 0) & inside_cube(points)
    else:
        in_hull = inside_cube(points)
    hull_hit = in_hull.any(-1)
    first_surface = torch.where(hit, above.to(torch.int8).argmax(-1), torch.full_like(hit, S, dtype=torch.long))
    first_hull = torch.where(hull_hit, in_hull.to(torch.int8).argmax(-1), torch.full_like(hit, S, dtype=torch.long))
    both = hit & hull_hit
    step = float(t[1] - t[0]) if len(t) > 1 else 0.0
    gap = ((first_surface - first_hull).clamp_min(0).to(torch.float64) * step / (2 * CUBE_HALF))[both]
    outline, depth_edges = grid_edges(hit, first_surface.to(torch.float64) * step / (2 * CUBE_HALF))
    p = np.asarray(position, np.float64)
    acquired = np.asarray(acquired, np.float64).reshape(-1, 3)
    d = np.linalg.norm(acquired - p, axis=-1) / RADIUS if len(acquired) else np.full(1, 2.0)
    da = np.linalg.norm(-acquired - p, axis=-1) / RADIUS if len(acquired) else np.full(1, 2.0)
    values = {
        "u_tuned": float(tuned["u"].mean()),
        "u_paper": float(view_uncertainty(occ, t, PRESETS["paper-3d"])),
        "u_sil": float(silhouette_uncertainty(s, 2.0).mean()),
        "u_depth": float(tuned["u_depth"].mean()),
        "silhouette": float(s.mean()),
        "boundary": float(((s > 0.1) & (s < 0.9)).double().mean()),
        "surface": float(hit.double().mean()),
        "haze": float(((s > 0.5) & ~hit).double().mean()),
        "hull": float(hull_hit.double().mean()),
        "hull_excess": float((hull_hit & ~hit).double().mean()),
        "hull_gap": float(gap.mean()) if len(gap) else 0.0,
        "min_dist": float(d.min()), "mean_dist": float(d.mean()), "min_antipode_dist": float(da.min()),
        "elevation": float(abs(p[2]) / RADIUS),
        "u_q90": float(torch.quantile(tuned["u"].to(torch.float64), 0.9)),
        "hull_depth": float(in_hull.sum(-1).to(torch.float64).mean() * step / (2 * CUBE_HALF)),
        "outline": outline, "depth_edges": depth_edges,
        **visibility_features(points, occ, step, views, occupancy),
        **(imagined if imagined is not None else dict.fromkeys(IMAGINED, float("nan"))),
        "pred_occluded": occluded_share(occ),
        "pred_var_along": float(spread_along(moments, p[None])[0]) if moments is not None else float("nan"),
    }
    return np.array([values[k] for k in FEATURES])


def visibility_features(points: torch.Tensor, occ: torch.Tensor, step: float, views: list[dict],
                        occupancy) -> dict[str, float]:
    """``unseen``, ``seen_once`` and ``photo_spread`` of :data:`FEATURES` (shares of the M rays).

    A ray's surface point is its last sample before the rendered opacity 1 - T first exceeds 0.5
    (alpha = o, as the renderer: for the 3D model's near-binary occupancy that is the sample in
    front of the first o > 0.5; for a 2D model's soft occupancy, the median depth). An acquired
    camera sees it when it projects into that camera's image and the transmittance of the segment
    towards the camera (samples ``step`` apart, the first one step off the point) is above half the
    transmittance T_c the candidate's own ray has there (T_c >= 0.5; about 1 for a sharp surface):
    the camera sees it at least half as clearly as the candidate would. A fixed threshold instead
    flips at random in a 2D model's haze (T_c is about 0.6 there: a camera 10 degrees away missed a
    fifth of the points its neighbour sees).

    Args:
        points: (M, S, 3) samples along the candidate's rays, ``step`` apart; occ: (M, S) there;
        views: the acquired views (``c2w`` (4, 4), ``mask`` (R, R), ``rgb`` (R, R, 3) uint8 when
        photo_spread is wanted: NaN without it); occupancy: (N, 3) -> (N,), or None (all NaN).
    """
    if occupancy is None:
        return dict.fromkeys(VISIBILITY_FEATURES, float("nan"))
    M = occ.shape[0]
    _, _, seen, pix = surface_visibility(points, occ, step, views, occupancy)
    H = seen.shape[1]
    has_rgb = all("rgb" in v for v in views)
    n = seen.sum(0)                                                           # (H,) views seeing each point
    spread = float("nan")
    if has_rgb:
        colours = torch.zeros(len(views), H, 3, dtype=torch.float64)
        for k, v in enumerate(views):
            colours[k] = torch.as_tensor(v["rgb"])[pix[k, :, 1], pix[k, :, 0]].to(torch.float64) / 255
        w = seen[..., None].to(torch.float64)
        mean = (w * colours).sum(0) / n.clamp_min(1)[:, None]
        std = ((w * (colours - mean) ** 2).sum(0) / n.clamp_min(1)[:, None]).sqrt().mean(-1)   # (H,)
        spread = float(std[n >= 2].sum() / M)
    return {"unseen": float((n == 0).sum() / M), "seen_once": float((n == 1).sum() / M), "photo_spread": spread}


def surface_visibility(points: torch.Tensor, occ: torch.Tensor, step: float, views: list[dict], occupancy):
    """Which acquired cameras see the candidate rays' surface points (the test of
    :func:`visibility_features`).

    Args: as :func:`visibility_features` (``occupancy`` not None).
    Returns:
        rays (H,) indices of the rays that have a surface point; p (H, 3) float64 those points;
        seen (K, H) bool per acquired view; pix (K, H, 2) long (column, row) pixel of each point in
        each view (clamped into the image; meaningful where seen).
    """
    T = transmittance(occ)
    opaque = 1 - T * (1 - occ) > 0.5                                         # (M, S): opacity after each sample
    hit = opaque.any(-1)
    front = (opaque.to(torch.int8).argmax(-1) - 1).clamp_min(0)[hit]
    rays = hit.nonzero()[:, 0]
    p = points[rays, front].to(torch.float64)                                # (H, 3)
    own = T[rays, front].to(torch.float64)                                   # (H,) T_c
    H = len(p)
    step = step if step > 0 else 2 * CUBE_HALF / 64
    # (Q,): the cube's diagonal
    s = step * torch.arange(1, int(np.ceil(2 * CUBE_HALF * 3 ** 0.5 / step)) + 1, dtype=torch.float64)
    seen = torch.zeros(len(views), H, dtype=torch.bool)
    pix = torch.zeros(len(views), H, 2, dtype=torch.long)
    for k, v in enumerate(views):
        c2w = torch.as_tensor(np.asarray(v["c2w"], np.float64))
        R = v["mask"].shape[0]
        uv, z = project_points(p, c2w, R)
        in_image = (z > 1e-6) & (uv >= 0).all(-1) & (uv < R).all(-1)
        to_camera = c2w[:3, 3] - p                                           # (H, 3)
        q = p[:, None] + s[:, None] * (to_camera / to_camera.norm(dim=-1, keepdim=True))[:, None]   # (H, Q, 3)
        o = occupancy(q.reshape(-1, 3)).reshape(H, -1).to(torch.float64)     # 0 outside the cube: past the camera too
        seen[k] = in_image & ((1 - o).prod(-1) > own / 2)
        pix[k] = uv.floor().long().clamp(0, R - 1)
    return rays, p, seen, pix


DEPTH_EDGE = 0.1
"""A depth edge: neighbouring first-surface depths more than this many cube sides apart."""


def occluded_share(occ: torch.Tensor) -> float:
    """sum over the view's samples of o * (1 - T) / sum of o: the share of the predicted material
    that lies behind predicted material. occ (M, S) along M rays, near to far; T the transmittance
    before each sample, prod over earlier samples of (1 - o). 0 for a view that sees nothing."""
    occ = occ.to(torch.float64)
    total = occ.sum()
    return float((occ * (1 - transmittance(occ))).sum() / total) if total > 0 else 0.0


def occupancy_moments(grid: np.ndarray) -> np.ndarray:
    """(3, 3) second moments about the centroid of an (n, n, n) grid over the cube ([ix, iy, iz] order,
    :func:`common.grid.grid_points`), each corner weighted by its value (a bool grid: the occupied
    ones); the identity for an empty grid (no direction preferred). In units of the cube's half side."""
    n = grid.shape[0]
    w = np.asarray(grid, np.float64).reshape(-1)
    if w.sum() <= 0:
        return np.eye(3)
    c = np.linspace(-1.0, 1.0, n)
    q = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    q = q - w @ q / w.sum()
    return (q * w[:, None]).T @ q / w.sum()


def spread_along(moments: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """(N,) d^T C d / tr(C) for the unit directions d of cameras at ``positions`` (N, 3) and C =
    ``moments`` (3, 3): the share of the part's spread along each viewing direction, in [0, 1]."""
    d = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    return np.einsum("ni,ij,nj->n", d, moments, d) / np.trace(moments)


def field_moments(field_, resolution: int = 32) -> np.ndarray:
    """:func:`occupancy_moments` of a field: its decision grid when it keeps one (nbv.fields.builtin.CachedField),
    else its occupancy at a ``resolution``^3 grid of the cube."""
    with torch.no_grad():
        grid = field_.grid() if hasattr(field_, "grid") else \
            field_.occupancy(grid_points(resolution)).reshape(resolution, resolution, resolution)
    return occupancy_moments(grid.numpy())


def grid_edges(hit: torch.Tensor, depth: torch.Tensor) -> tuple[float, float]:
    """``outline`` and ``depth_edges`` of :data:`FEATURES` from a view's rays, row-major on an R x R
    grid: hit (R*R,) bool (the ray meets the predicted surface), depth (R*R,) its first surface
    depth / cube side. (0, 0) where the rays are not a square grid (a single ray, say)."""
    r = int(round(len(hit) ** 0.5))
    if r < 2 or r * r != len(hit):
        return 0.0, 0.0
    h, d = hit.reshape(r, r), depth.reshape(r, r)
    pairs = [(h[:, 1:], h[:, :-1], d[:, 1:], d[:, :-1]), (h[1:], h[:-1], d[1:], d[:-1])]
    n = sum(a.numel() for a, *_ in pairs)
    outline = sum(int((a ^ b).sum()) for a, b, _, _ in pairs) / n
    edges = sum(int((a & b & ((da - db).abs() > DEPTH_EDGE)).sum()) for a, b, da, db in pairs) / n
    return outline, edges


def standardise(x: np.ndarray) -> np.ndarray:
    """(N, F) -> (N, F): each column centred and scaled to unit std over the N rows (0 where constant)."""
    x = np.asarray(x, np.float64)
    sd = x.std(0)
    return np.where(sd > 1e-12, (x - x.mean(0)) / np.where(sd > 1e-12, sd, 1.0), 0.0)


def average_ranks(x: np.ndarray) -> np.ndarray:
    """(N, F) -> (N, F): each column's values replaced by their ranks over the N rows, 0 .. N - 1,
    ties sharing the mean of their ranks (a feature that is 0 for several candidates gives them all
    the same rank, whatever their order)."""
    x = np.asarray(x, np.float64)
    less = (x[None, :, :] < x[:, None, :]).sum(1)
    equal = (x[None, :, :] == x[:, None, :]).sum(1)
    return less + (equal - 1) / 2.0


TRANSFORMS = ("standardise", "rank")
"""How a decision's raw features become the scorer's columns: ``standardise``: z-scores over the
decision's candidates; ``rank``: z-scores of the candidates' ranks (robust to the heavy tails and
the many ties of the share features: one outlying candidate cannot dominate a column)."""


@dataclass(frozen=True)
class Design:
    """The scorer's columns of one decision: the :data:`FEATURES` under ``transform``, then the
    product of every pair of ``interacting`` features (each product standardised again)."""
    transform: str = "standardise"
    interacting: tuple[str, ...] = ()

    def __post_init__(self):
        if self.transform not in TRANSFORMS:
            raise ValueError(f"transform {self.transform!r}: choose from {', '.join(TRANSFORMS)}")
        unknown = [n for n in self.interacting if n not in FEATURES]
        if unknown or len(set(self.interacting)) != len(self.interacting):
            raise ValueError(f"interacting features {list(self.interacting)}: unknown or repeated {unknown}")

    @property
    def pairs(self) -> list[tuple[str, str]]:
        return list(itertools.combinations(self.interacting, 2))

    @property
    def columns(self) -> tuple[str, ...]:
        """FEATURES, then ``a*b`` per pair: the names of the weights."""
        return FEATURES + tuple(f"{a}*{b}" for a, b in self.pairs)

    def matrix(self, x: np.ndarray) -> np.ndarray:
        """(N, F) raw features of one decision's candidates -> (N, len(columns)), every column
        standardised over the N candidates."""
        z = standardise(average_ranks(x) if self.transform == "rank" else x)
        if not self.pairs:
            return z
        products = np.stack([z[:, FEATURES.index(a)] * z[:, FEATURES.index(b)] for a, b in self.pairs], 1)
        return np.concatenate([z, standardise(products)], 1)

    def to_json(self) -> dict:
        return {"transform": self.transform, "interacting": list(self.interacting)}


class ScorerError(ValueError):
    """A scorer file that cannot be used; the message names it."""


SCORER = FileFormat("a view scorer", 1, writer="nbv.learn")
"""A learned scorer's JSON: its features' weights, the design (default: standardised features, no
pairs; written only when it is another) and how it was fitted."""


@dataclass
class LearnedScorer:
    """A linear ranking of candidates: score = design.matrix(features) @ weights."""
    features: tuple[str, ...]
    weights: np.ndarray          # (len(design.columns),)
    info: dict                   # how it was fitted and what it measured
    design: Design = Design()

    def score(self, x: np.ndarray) -> np.ndarray:
        """(N, F) features of one decision's candidates -> (N,) scores (higher: acquire first).
        Features it does not use may be NaN (not computed); a NaN in one it uses is a ValueError."""
        used = [FEATURES.index(n) for n in self.used_features()]
        if np.isnan(x[:, used]).any():
            raise ValueError("LearnedScorer: a feature it uses is NaN (not computed?)")
        x = np.where(np.isnan(x), 0.0, x)            # unused columns: constant, so 0 after standardising
        return self.design.matrix(x) @ self.weights

    def used_features(self) -> list[str]:
        """The features with a weight, alone or in a pair, in :data:`FEATURES` order."""
        used = {n for column, w in zip(self.design.columns, self.weights, strict=False) if w != 0 for n in column.split("*")}
        return [n for n in FEATURES if n in used]

    @property
    def uses_visibility(self) -> bool:
        """Whether it needs the traced features of :func:`visibility_features`."""
        return any(n in VISIBILITY_FEATURES for n in self.used_features())

    @property
    def uses_imagined(self) -> bool:
        """Whether it needs the :data:`IMAGINED` features (a model with a colour head)."""
        return any(n in IMAGINED for n in self.used_features())

    def to_json(self) -> dict:
        n = len(self.features)
        out = {"kind": "nbv-linear-view-scorer", "features": list(self.features),
               "weights": [float(w) for w in self.weights[:n]]}
        if self.design != Design():
            out.update(self.design.to_json(), pair_weights=[float(w) for w in self.weights[n:]])
        return SCORER.stamp({**out, "info": self.info})

    def digest(self) -> str:
        """A short hash of the design and weights (what a run must match to resume); a scorer of
        the default design that uses none of the features after :data:`BASE_FEATURES` hashes as it did before they existed."""
        n = len(self.features)
        while n > len(BASE_FEATURES) and self.weights[n - 1] == 0:   # later features it does not use
            n -= 1
        used = np.concatenate([self.weights[:n], self.weights[len(self.features):]])   # then the pairs' weights
        body = {"features": list(self.features[:n]), "weights": [float(w) for w in used]}
        if self.design != Design():
            body["design"] = self.design.to_json()
        return hashlib.sha256(json.dumps(body).encode()).hexdigest()[:16]


def load_scorer(path: Path) -> LearnedScorer:
    """Raises ScorerError with a one-line reason naming the file."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ScorerError(f"{path}: scorer file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ScorerError(f"{path}: not a scorer file ({exc})") from None
    if not isinstance(data, dict) or data.get("kind") != "nbv-linear-view-scorer":
        raise ScorerError(f"{path}: not a scorer file (written by python -m nbv.learn)")
    try:
        data = SCORER.read(data, path)
    except FormatError as exc:
        raise ScorerError(str(exc)) from None
    names, weights = tuple(data.get("features", ())), data.get("weights", ())
    unknown = set(names) - set(FEATURES)
    if unknown or len(names) != len(weights) or not names:
        raise ScorerError(f"{path}: features {sorted(unknown) or names} do not match this version's {FEATURES}")
    try:
        design = Design(data.get("transform", "standardise"), tuple(data.get("interacting", ())))
    except (ValueError, TypeError) as exc:
        raise ScorerError(f"{path}: {exc}") from None
    pair_weights = data.get("pair_weights", [])
    if len(pair_weights) != len(design.pairs):
        raise ScorerError(f"{path}: {len(pair_weights)} pair weights for {len(design.pairs)} feature pairs")
    w = np.zeros(len(FEATURES))
    for n, v in zip(names, weights, strict=False):
        w[FEATURES.index(n)] = float(v)
    return LearnedScorer(FEATURES, np.concatenate([w, np.asarray(pair_weights, np.float64)]), data.get("info", {}), design)


def candidate_features(field_, positions: np.ndarray, acquired: np.ndarray, cfg, visibility: bool = True,
                       imagined: bool = True) -> np.ndarray:
    """(N, F) features of the candidate cameras ``positions`` (N, 3) for the field's current views,
    along the rays of ``cfg`` (resolution, samples). ``visibility=False``: the features of
    :func:`visibility_features` are NaN, not traced (for a scorer that does not use them);
    ``imagined=False`` likewise for :data:`IMAGINED` (NaN also where the field cannot imagine views:
    :func:`nbv.scoring.imagined.supports_imagined`)."""
    out = []
    moments = field_moments(field_)
    with torch.no_grad():
        imagine = ImaginedViews(field_) if imagined and supports_imagined(field_) else None
        for pos in positions:
            v = view_samples(field_, pos, cfg)
            out.append(view_features(v.points, v.occupancy, v.t, pos, acquired, field_.views,
                                     field_.occupancy if visibility else None,
                                     None if imagine is None else imagine.features(pos), moments))
    return np.array(out)
