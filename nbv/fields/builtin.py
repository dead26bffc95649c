"""The field interface between next-best-view and reconstructions.

A field answers "occupancy probability at these points, given the views acquired so far". The
learned model, the visual hull, an oracle built from the GT grid and analytic test fields all
implement it, so the same uncertainty renderer and policies work with any of them.
"""
from __future__ import annotations

import time

import numpy as np
import torch
import torch.nn.functional as F

from common.grid import grid_points
from common.protocol import CUBE_HALF
from model.device import module_device
from model.inference import POINT_CHUNK
from render.camera import camera_rays
from render.visual_hull import visual_hull
from render.volume import composite, sample_points


class Field:
    """Base class. Subclasses implement :meth:`predict`; views arrive through :meth:`add_view`."""

    def __init__(self):
        self.views: list[dict] = []

    def reset(self) -> None:
        self.views = []

    def add_view(self, rgb: np.ndarray, mask: np.ndarray, c2w: np.ndarray) -> None:
        """rgb (R, R, 3) uint8, mask (R, R) bool, c2w (4, 4) OpenGL camera-to-world."""
        self.views.append({"rgb": rgb, "mask": mask, "c2w": np.asarray(c2w, np.float32)})

    def pop_view(self) -> None:
        """Forget the most recent view (the oracle tries candidates on the current reconstruction)."""
        self.views.pop()

    def snapshot(self):
        """The state after the views so far, for :meth:`restore` (episodes of every policy start
        from the same first view: its work is done once). Later calls do not change it."""
        return list(self.views)

    def restore(self, snap) -> None:
        """Back to the state of :meth:`snapshot` (which stays valid for further restores)."""
        self.views = list(snap)

    def occupancy(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) points -> (...) probabilities in [0, 1]; 0 outside the cube (protocol)."""
        flat = points.reshape(-1, 3)
        return _zero_outside_cube(flat, self.predict(flat)).to(points.dtype).reshape(points.shape[:-1])

    def occupancy_fixed(self, key: str, points: torch.Tensor, index: torch.Tensor | None = None) -> torch.Tensor:
        """:meth:`occupancy` of a point set that recurs while views arrive (the fast-path grid, the IoU
        points), named by ``key``; with ``index`` (M,) only ``points.reshape(-1, 3)[index]`` are
        asked and (M,) comes back. Fields that can reuse per-view work across calls override this;
        the answer is the same as :meth:`occupancy` (tested)."""
        if index is None:
            return self.occupancy(points)
        return self.occupancy(points.reshape(-1, 3)[index])

    def predict(self, points: torch.Tensor) -> torch.Tensor:
        """The extension point: (N, 3) float32 points in the cube -> (N,) occupancy probabilities, from
        the views in ``self.views``. (A subclass written against the older name ``_occupancy`` still
        works: that method is called.)"""
        if type(self)._occupancy is not Field._occupancy:
            return self._occupancy(points)
        raise NotImplementedError(f"{type(self).__name__} answers no occupancy: implement predict(points)")

    def _occupancy(self, points: torch.Tensor) -> torch.Tensor:
        """The older name of :meth:`predict`, kept so that fields written against it keep working."""
        raise NotImplementedError


def _zero_outside_cube(flat: torch.Tensor, occ: torch.Tensor) -> torch.Tensor:
    """(N,) occupancy of (N, 3) points, set to 0 outside the cube (protocol)."""
    return torch.where((flat.abs() <= CUBE_HALF).all(-1), occ, torch.zeros_like(occ))


def sample_grid(volume: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Trilinear lookup of an (n, n, n) grid indexed [ix, iy, iz] over the cube at (N, 3) points:
    (N,); of a (C, n, n, n) grid of C channels: (N, C). Beyond the cube it fades to 0 within one cell
    (zero padding); :meth:`Field.occupancy` sets it to 0 there."""
    channels = volume.dim() == 4
    vol = (volume if channels else volume[None]).permute(0, 3, 2, 1)[None]   # (1, C, D=z, H=y, W=x)
    g = (points / CUBE_HALF)[None, None, None]                      # align_corners=True: grid ends at +-0.4
    out = F.grid_sample(vol, g.to(vol.dtype), mode="bilinear", align_corners=True, padding_mode="zeros")[0, :, 0, 0]
    return out.t() if channels else out[0]


class ModelField(Field):
    """The occupancy network; per-view encoder features are computed once when a view arrives.

    For recurring point sets (:meth:`occupancy_fixed`) the per-view decoder features (the network up
    to the deep-set layers, which is independent for each view) are also kept, for the points of
    the set asked so far (all of them, or a subset by index: the IoU points near the surface):
    acquiring a view then costs one view's features plus the cross-view layers, not K views' worth.

    The network runs on the model's device (``model.to("cuda")``: its image maps and kept features
    stay there); points come in and answers go out on the caller's device (the CPU in nbv), so on
    the CPU nothing is copied.
    """

    def __init__(self, model, chunk: int | None = None, carve: bool = False):
        """``carve``: the network's occupancy set to 0 outside the visual hull of the acquired views'
        exact masks (a post-process: ``nbv.run --carve``)."""
        super().__init__()
        self.model, self.chunk, self.carve = model.eval(), chunk or POINT_CHUNK, carve
        self.device = module_device(model)
        self._maps: list[list[torch.Tensor]] = []
        # key -> (points (N, 3), [(N, H) features per view], [(N,) bool: which rows are computed, per view])
        self._fixed: dict[str, tuple[torch.Tensor, list[torch.Tensor], list[torch.Tensor]]] = {}

    def reset(self) -> None:
        super().reset()
        self._maps = []
        self._fixed = {}

    def add_view(self, rgb, mask, c2w) -> None:
        super().add_view(rgb, mask, c2w)
        with torch.no_grad():
            self._maps.append(self.model.encode_views(torch.as_tensor(rgb, device=self.device)[None, None],
                                                      torch.as_tensor(np.asarray(mask) > 0.5)[None, None]))

    def pop_view(self) -> None:
        super().pop_view()
        self._maps.pop()
        for _, feats, have in self._fixed.values():
            del feats[len(self.views):], have[len(self.views):]

    def snapshot(self):
        # the feature blocks are filled in place later: copies, here and at every restore
        return (list(self.views), list(self._maps), _copy_fixed(self._fixed))

    def restore(self, snap) -> None:
        views, maps, fixed = snap
        self.views, self._maps, self._fixed = list(views), list(maps), _copy_fixed(fixed)

    def _cached_view_features(self, key: str, flat: torch.Tensor, idx: torch.Tensor) -> list[torch.Tensor]:
        """The per-view decoder features of the recurring point set ``key`` (flat (N, 3) float32),
        computed for the rows ``idx`` (M,) where not yet: [(N, H) per current view, on the model's
        device] (rows outside everything asked so far are undefined). No grad."""
        entry = self._fixed.get(key)
        if entry is None or entry[0].shape != flat.shape or not torch.equal(entry[0], flat):
            entry = self._fixed[key] = (flat.clone(), [], [])
        _, feats, have = entry
        for i in range(len(self.views)):
            if i == len(feats):  # filled lazily: only the points asked so far
                feats.append(torch.empty(len(flat), self.model.cfg.decoder.hidden, device=self.device))
                have.append(torch.zeros(len(flat), dtype=torch.bool))      # (bookkeeping, where flat is)
            missing = idx[~have[i][idx]]
            if len(missing):
                c2w = torch.as_tensor(self.views[i]["c2w"], device=self.device)[None, None]
                p = flat[missing].to(self.device)
                feats[i][missing.to(self.device)] = torch.cat([
                    self.model.view_features(self._maps[i], c2w, p[j:j + self.chunk][None])[0, 0]
                    for j in range(0, len(p), self.chunk)])
                have[i][missing] = True
        return feats

    def pooled_fixed(self, key: str, points: torch.Tensor, index: torch.Tensor | None = None,
                     occupancy: bool = False) -> torch.Tensor:
        """The pooled decoder features (N, hidden) of the recurring point set ``key`` ((..., 3);
        with ``index`` (M,) only those rows: (M, hidden)), from the kept per-view features; with
        ``occupancy`` instead the network's occupancy there ((N,) or (M,), before the protocol's 0
        outside the cube). No grad."""
        if not self.views:
            raise RuntimeError("ModelField: no view acquired yet")
        flat = points.reshape(-1, 3).float()
        idx = torch.arange(len(flat)) if index is None else index.reshape(-1).long()
        with torch.no_grad():
            feats = self._cached_view_features(key, flat, idx)
            out = []
            for j in range(0, len(idx), self.chunk):
                sel = slice(j, j + self.chunk) if index is None else idx[j:j + self.chunk].to(self.device)
                h = self.model.pool_views(torch.stack([f[sel] for f in feats])[None])[0]   # (n, H)
                out.append(torch.sigmoid(self.model.head(h)[:, 0]) if occupancy else h)
        return torch.cat(out).to(flat.device)

    def occupancy_fixed(self, key: str, points: torch.Tensor, index: torch.Tensor | None = None) -> torch.Tensor:
        if points.requires_grad:
            return Field.occupancy_fixed(self, key, points, index)
        flat = points.reshape(-1, 3).float()
        occ = self._carved(flat if index is None else flat[index.reshape(-1).long()],
                           self.pooled_fixed(key, flat, index, occupancy=True))
        if index is None:
            return _zero_outside_cube(flat, occ).to(points.dtype).reshape(points.shape[:-1])
        return _zero_outside_cube(flat[index.reshape(-1).long()], occ).to(points.dtype)

    def render_pixels_fixed(self, key: str, target_c2w: np.ndarray, pixels: np.ndarray, samples: int = 128) -> np.ndarray:
        """Colours (P, 3) in [0, 1] of a 2D model (colour head) at ``pixels`` (P,) (flat indices) of
        the target camera ``target_c2w`` (4, 4), conditioned on the views so far: what
        ``model.inference.render_pixels`` gives (tested), with the per-view decoder features of the
        rays' in-cube samples kept under ``key`` while views arrive (the samples do not depend on
        the views), so an acquisition costs one view's features plus the cross-view layers and heads."""
        if not self.views:
            raise RuntimeError("ModelField: no view acquired yet")
        R = self.views[0]["rgb"].shape[0]
        target = torch.as_tensor(target_c2w, dtype=torch.float32)
        o, d, _ = camera_rays(target, R)
        pix = torch.as_tensor(pixels)
        pts, _ = sample_points(o[pix][None], d[pix][None], samples)            # (1, P, S, 3)
        P, S = pts.shape[1:3]
        flat = pts.reshape(-1, 3)
        inside = (flat.abs() <= CUBE_HALF).all(-1)
        idx = torch.nonzero(inside)[:, 0]
        dirs = d[pix][:, None].expand(P, S, 3).reshape(-1, 3)
        occ, colour = torch.zeros(P * S), torch.zeros(P * S, 3)
        dev = self.device
        with torch.no_grad():
            feats = self._cached_view_features(key, flat, idx)
            for j in range(0, len(idx), self.chunk):
                sel = idx[j:j + self.chunk]
                h = self.model.pool_views(torch.stack([f[sel.to(dev)] for f in feats])[None])   # (1, n, H)
                logits, rgb = self.model.occupancy_and_colour_of_pooled(h, flat[sel][None].to(dev), dirs[sel][None].to(dev),
                                                                        target[None].to(dev))
                occ[sel], colour[sel] = torch.sigmoid(logits[0]).to(occ.device), rgb[0].to(occ.device)
            occ = self._carved(flat, occ)
            return composite(occ.reshape(1, P, S), colour.reshape(1, P, S, 3))["colour"][0].numpy()

    def predict(self, points: torch.Tensor) -> torch.Tensor:
        if not self.views:
            raise RuntimeError("ModelField: no view acquired yet")
        maps = [torch.cat([m[s] for m in self._maps], 0) for s in range(len(self._maps[0]))]
        c2w = torch.as_tensor(np.stack([v["c2w"] for v in self.views]), device=self.device)[None]
        on = points.float().to(self.device)  # the network runs in float32 (differentiable: the gradient policy)
        with torch.set_grad_enabled(points.requires_grad):
            out = [torch.sigmoid(self.model.occupancy_logits(maps, c2w, on[i:i + self.chunk][None]))[0]
                   for i in range(0, len(on), self.chunk)]
        return self._carved(points, torch.cat(out).to(points.device))

    def _carved(self, points: torch.Tensor, occ: torch.Tensor) -> torch.Tensor:
        """``occ`` (N,) at ``points`` (N, 3), times the visual hull of the views' masks when ``carve``."""
        if not self.carve:
            return occ
        masks = np.stack([v["mask"] for v in self.views])
        c2w = np.stack([v["c2w"] for v in self.views])
        hull = visual_hull(masks, c2w, points.detach().cpu().numpy())
        return occ * torch.as_tensor(hull, dtype=occ.dtype, device=occ.device)


def _copy_fixed(fixed: dict) -> dict:
    """A copy of ModelField's per-view feature cache whose blocks can be filled independently."""
    return {k: (pts, [f.clone() for f in feats], [h.clone() for h in have]) for k, (pts, feats, have) in fixed.items()}


class VisualHullField(Field):
    """Visual hull of the exact masks acquired so far (1 inside every view that sees the point)."""

    def predict(self, points: torch.Tensor) -> torch.Tensor:
        masks = np.stack([v["mask"] for v in self.views])
        c2w = np.stack([v["c2w"] for v in self.views])
        return torch.as_tensor(visual_hull(masks, c2w, points.detach().numpy()))


class CachedField(Field):
    """Fast path: evaluate a field once per decision on a G^3 grid over the cube, then answer every
    ray sample by trilinear interpolation (differentiable with respect to the points).

    The predicted occupancy does not depend on the candidate view, so this replaces
    (candidates x rays x samples) network queries by G^3 of them.

    A second, coarser grid (``band_resolution``, default: the same grid) can band the point sets
    whose labels only need the side of 0.5 (:meth:`occupied`, :meth:`band`: the IoU points, the
    oracle's screen): it finds the points near the surface that go to the wrapped field, so
    measuring an IoU after a view that no decision reads does not build the finer decision grid.
    Both grids are built on first use after a view change.
    """

    def __init__(self, field: Field, resolution: int = 64, reuse_view_features: bool = True,
                 band_resolution: int | None = None):
        super().__init__()
        self.field, self.resolution = field, resolution
        self.band_resolution = band_resolution or resolution
        self.reuse_view_features = reuse_view_features  # False: the whole grid recomputed (benchmark baseline)
        self._changes = 0      # bumped by every add/pop/reset: a grid is stale when it was built at another value
        self._grids: dict[int, tuple[torch.Tensor, int, float]] = {}  # resolution -> (grid, built at, seconds)
        self.reads = dict.fromkeys({resolution, self.band_resolution}, 0)  # queries answered per grid (by policies)

    @property
    def views(self):
        return self.field.views

    @views.setter
    def views(self, value):  # Field.__init__ assigns; the wrapped field owns the views
        pass

    def reset(self) -> None:
        self.field.reset()
        self._changes += 1

    def add_view(self, rgb, mask, c2w) -> None:
        self.field.add_view(rgb, mask, c2w)
        self._changes += 1

    def pop_view(self) -> None:
        self.field.pop_view()
        self._changes += 1

    def snapshot(self):
        return self.field.snapshot(), self.fresh_grids(with_grid=True)

    def restore(self, snap) -> None:
        inner, grids = snap
        self.field.restore(inner)
        self._changes += 1
        for n, (grid, seconds) in grids.items():  # the grids of those views, and what they cost to build
            self._grids[n] = (grid, self._changes, seconds)

    def fresh_grids(self, with_grid: bool = False) -> dict:
        """The grids of the current views built already: resolution -> build seconds (``with_grid``:
        -> (grid, build seconds))."""
        return {n: ((g, s) if with_grid else s) for n, (g, at, s) in self._grids.items() if at == self._changes}

    def is_fresh(self, resolution: int | None = None) -> bool:
        """Whether the grid (the decision grid, or that of ``resolution``) of the current views is built already."""
        return (resolution or self.resolution) in self.fresh_grids()

    def grid(self, resolution: int | None = None) -> torch.Tensor:
        """(G, G, G) occupancy at :func:`grid_points` of the decision grid (or of ``resolution``)."""
        n = resolution or self.resolution
        if not self.is_fresh(n):
            t0 = time.perf_counter()
            pts = grid_points(n)
            with torch.no_grad():
                occ = self.field.occupancy_fixed(self.grid_key(n), pts) if self.reuse_view_features \
                    else self.field.occupancy(pts)
            self._grids[n] = (occ.reshape(n, n, n), self._changes, time.perf_counter() - t0)
        return self._grids[n][0]

    def grid_key(self, resolution: int | None = None) -> str:
        """The recurring point set (:meth:`Field.occupancy_fixed`) of a grid's corners: the decision
        grid's is "cached-grid" (its kept per-view features are shared by nbv.scoring.imagined)."""
        n = resolution or self.resolution
        return "cached-grid" if n == self.resolution else f"band-grid-{n}"

    def predict(self, points: torch.Tensor) -> torch.Tensor:
        self.reads[self.resolution] += 1
        return sample_grid(self.grid(), points)

    def _band(self, flat: torch.Tensor, margin: float) -> tuple[torch.Tensor, torch.Tensor]:
        """(N,) bools for (N, 3) points: sure inside by the band grid, and to be asked (the band)."""
        inside_cube = (flat.abs() <= CUBE_HALF).all(-1)
        n = self.band_resolution
        g = self.grid(n)[None, None]
        cell_hi = F.max_pool3d(g, 2, stride=1)[0, 0]          # (n-1)^3: max over each cell's 8 corners
        cell_lo = -F.max_pool3d(-g, 2, stride=1)[0, 0]
        ijk = ((flat / CUBE_HALF + 1) / 2 * (n - 1)).floor().long().clamp(0, n - 2)
        hi, lo = (c[ijk[:, 0], ijk[:, 1], ijk[:, 2]] for c in (cell_hi, cell_lo))
        sure_in = inside_cube & (lo > 0.5 + margin)
        ask = inside_cube & ~sure_in & ~(hi < 0.5 - margin)   # outside the cube: 0 by the protocol
        return sure_in, ask

    def band(self, points: torch.Tensor, margin: float) -> tuple[torch.Tensor, torch.Tensor]:
        """For a policy (counted in :attr:`reads` of the band grid): which (N, 3) points the band grid
        of the current views says are inside by more than ``margin`` (N,) bool, and the indices (M,)
        of those it cannot decide: the band around the surface where one more view can change the
        answer most."""
        self.reads[self.band_resolution] += 1
        sure_in, ask = self._band(points.reshape(-1, 3), margin)
        return sure_in, ask.nonzero()[:, 0]

    def occupied(self, points: torch.Tensor, margin: float, key: str | None = None) -> tuple[torch.Tensor, int]:
        """Whether the *wrapped* field's occupancy exceeds 0.5 at (N, 3) points, asking it only near
        the surface: a point is decided by the band grid when all 8 corners of its grid cell lie on
        the same side of 0.5 by more than ``margin``; every other point goes to the wrapped field.

        Returns ((N,) bool, how many points the wrapped field answered). ``margin >= 0.5`` asks it
        for every point (the exact answer); how often a smaller margin differs from it is measured
        by ``python -m benchmarks.iou``. With ``key`` the points are a recurring set (the IoU points)
        and the wrapped field may keep per-view work for the points it was asked (:meth:`occupancy_fixed`).
        """
        flat = points.reshape(-1, 3)
        sure_in, ask = self._band(flat, margin)
        out = sure_in.clone()
        if ask.any():
            with torch.no_grad():
                occ = self.field.occupancy(flat[ask]) if key is None else \
                    self.field.occupancy_fixed(key, flat, ask.nonzero()[:, 0])
                out[ask] = occ > 0.5
        return out.reshape(points.shape[:-1]), int(ask.sum())


class EnsembleField(Field):
    """Several fields that acquire the same views (e.g. checkpoints, each behind its own
    :class:`CachedField`): :meth:`occupancy` is the members' mean, :meth:`member_occupancy` each
    member's answer, from which epistemic uncertainty (their disagreement) is rendered."""

    def __init__(self, members: list[Field]):
        if not members:
            raise ValueError("EnsembleField: no members")
        super().__init__()
        self.members = list(members)

    @property
    def views(self):
        return self.members[0].views

    @views.setter
    def views(self, value):  # Field.__init__ assigns; the members own the views
        pass

    def reset(self) -> None:
        for m in self.members:
            m.reset()

    def add_view(self, rgb, mask, c2w) -> None:
        for m in self.members:
            m.add_view(rgb, mask, c2w)

    def pop_view(self) -> None:
        for m in self.members:
            m.pop_view()

    def snapshot(self):
        return [m.snapshot() for m in self.members]

    def restore(self, snap) -> None:
        for m, s in zip(self.members, snap, strict=False):
            m.restore(s)

    def member_occupancy(self, points: torch.Tensor) -> torch.Tensor:
        """(..., 3) points -> (E, ...) every member's occupancy (0 outside the cube)."""
        return torch.stack([m.occupancy(points) for m in self.members])

    def predict(self, points: torch.Tensor) -> torch.Tensor:
        return self.member_occupancy(points).mean(0)
