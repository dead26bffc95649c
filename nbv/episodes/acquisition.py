"""How an episode acquires views: one interface, three kinds.

An acquisition is what nbv.policies.builtin.ViewOffer says a policy may pick from (``offer``, ``dense``,
``camera``, ``on_demand``), plus ``first()``, the position of the episode's first view, shared by
every policy of an (object, init), and ``capture(position) -> (rgb, mask, c2w)``: rgb (R, R, 3)
uint8, mask (R, R) bool, c2w (4, 4) float32 OpenGL camera-to-world in the project's convention.

* :class:`SphereAcquisition`: a Mitsuba capture anywhere on the camera sphere (the ABC settings),
  seeded by (object, init, pose) so the same pose gives the same image whichever policy chose it;
* :class:`FramePool`: the frames of a recorded sequence (the CO3D protocol): 10 evenly spaced
  frames are held out as test views, the others are the pool, minus those already acquired;
* :class:`UserAcquisition`: ``nbv.run --acquire FILE.py:FACTORY``, one's own capture (a robot arm,
  a turntable): see that class.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.hashing import stable_seed
from common.plugin import PluginError, load_function, split_target
from nbv.policies.builtin import ViewOffer, admissible
from render.camera import sphere_positions

TEST_FRAMES = 10   # held out per sequence as the PSNR targets (the paper's CO3D protocol)


def first_position(object_id: str, init: int, seed: int) -> np.ndarray:
    """(3,) the random first view of (object, init) on the sphere, shared by every policy."""
    return sphere_positions(1, stable_seed(object_id, init, "first-view", seed))[0]


def capture_at(ep, init: int, position, spp: int = 0):
    """The Mitsuba capture of ``position`` in an episode of ``init`` (``ep``: an nbv.episodes.episode.Episode;
    seeded by object, init and pose; ``spp`` samples per pixel, 0: the dataset's)."""
    return ep.capture(position, stable_seed(ep.object_id, init, "capture", *np.round(position, 6)), spp)


def capture_all(ep, init: int, positions, spp: int = 0) -> None:
    """Render (and keep) the captures of ``positions`` in a row: the oracle's prefetch."""
    for pos in positions:
        capture_at(ep, init, pos, spp)


def acquire(ep, field_, init: int, position, spp: int = 0) -> None:
    """Capture the view at ``position`` into the field (``spp`` samples per pixel, 0: the dataset's)."""
    field_.add_view(*capture_at(ep, init, position, spp))


class SphereAcquisition(ViewOffer):
    """Mitsuba captures of an nbv.episodes.episode.Episode's object anywhere on the camera sphere."""

    def __init__(self, ep, init: int, seed: int):
        self.ep, self.init, self.seed = ep, init, seed

    def first(self) -> np.ndarray:
        return first_position(self.ep.object_id, self.init, self.seed)

    def capture(self, position, spp: int = 0):
        return capture_at(self.ep, self.init, position, spp)

    def prefetch(self, positions) -> None:
        capture_all(self.ep, self.init, positions)

    def snap(self, position: np.ndarray) -> np.ndarray:
        """The view acquired for a policy's ``position``: the position itself."""
        return position


def held_out_frames(n: int, test: int = TEST_FRAMES) -> np.ndarray:
    """(test,) indices of ``test`` evenly spaced frames of ``n`` (first and last included)."""
    if n <= test:
        raise ValueError(f"a sequence of {n} frames: more than {test} are needed ({test} are held out as test views)")
    return np.unique(np.round(np.linspace(0, n - 1, test)).astype(int))


class FramePool(ViewOffer):
    """The frames of a recorded, normalised sequence as the views on offer.

    ``rgb`` (N, R, R, 3) uint8, ``mask`` (N, R, R) bool, ``c2w`` (N, 4, 4): the frames in order (as
    render.sequences.Sequence has them); a frame is named by its camera centre. The pool policies:
    ``offer`` draws candidates uniformly from the admissible frames left (the sphere's distance bound
    to the acquired cameras), ``dense`` is every frame left, so ``even`` takes the frame farthest from the
    acquired views and ``odd`` the second of two such picks; ``random`` a uniform frame left."""

    on_demand = False

    def __init__(self, key: str, rgb: np.ndarray, mask: np.ndarray, c2w: np.ndarray, init: int = 0, seed: int = 0):
        self.key, self.rgb, self.mask = key, rgb, mask
        self.c2w = np.asarray(c2w, dtype=np.float32)
        self.positions = self.c2w[:, :3, 3].astype(np.float64)
        self.test = held_out_frames(len(c2w))
        self.pool = np.setdiff1d(np.arange(len(c2w)), self.test)
        self.init, self.seed = init, seed

    def index(self, position) -> int:
        """The frame whose camera centre is ``position``; ValueError for a position of no frame."""
        d = np.linalg.norm(self.positions - np.asarray(position, dtype=np.float64), axis=1)
        i = int(np.argmin(d))
        if d[i] > 1e-6:
            raise ValueError(f"{self.key}: no frame at camera position {np.round(position, 4).tolist()}")
        return i

    def left(self, acquired: np.ndarray) -> np.ndarray:
        """Indices of the pool's frames not acquired, in frame order."""
        taken = {self.index(p) for p in acquired}
        return np.array([i for i in self.pool if i not in taken], dtype=int)

    def first(self) -> np.ndarray:
        rng = np.random.default_rng(stable_seed(self.key, self.init, "first-view", self.seed))
        return self.positions[self.pool[int(rng.integers(len(self.pool)))]]

    def offer(self, rng: np.random.Generator, acquired: np.ndarray, n: int) -> np.ndarray:
        """(n, 3) frames drawn uniformly from those left that are admissible as on the sphere: at squared
        distance > MIN_SQ_DIST (in the normalised frame) from every acquired camera, the bound lowered
        until n frames pass (nbv.policies.builtin.admissible)."""
        left = self.left(acquired)
        left = left[admissible(self.positions[left], acquired, n)]
        return self.positions[np.sort(rng.choice(left, size=min(n, len(left)), replace=False))]

    def dense(self, rng: np.random.Generator, acquired: np.ndarray) -> np.ndarray:
        return self.positions[self.left(acquired)]

    def camera(self, position) -> np.ndarray:
        return self.c2w[self.index(position)]

    def capture(self, position, spp: int = 0):
        i = self.index(position)
        return self.rgb[i], self.mask[i], self.c2w[i]

    def prefetch(self, positions) -> None:
        """(Nothing to render: the frames are recorded.)"""

    def snap(self, position: np.ndarray) -> np.ndarray:
        """The frame left whose camera direction is nearest ``position``'s (a policy of one's own may
        answer any position; a pool can only give a frame it has)."""
        p = np.asarray(position, dtype=np.float64)
        cand = self.positions[self.pool]
        cos = cand @ p / (np.linalg.norm(cand, axis=1) * max(np.linalg.norm(p), 1e-12))
        return cand[int(np.argmax(cos))]


class AcquisitionError(PluginError):
    """An acquisition of one's own that cannot be used or failed; one line naming it."""


@dataclass(frozen=True)
class AcquisitionSpec:
    """``--acquire TARGET:FACTORY``: TARGET a .py file (absolute) or a module."""
    target: str
    factory: str
    sha256: str

    @property
    def spec(self) -> str:
        return f"{self.target}:{self.factory}"

    def record(self) -> dict:
        return {"spec": self.spec, "sha256": self.sha256}


def parse_acquisition(spec: str) -> AcquisitionSpec:
    """``TARGET:FACTORY`` -> an AcquisitionSpec whose factory loads; AcquisitionError otherwise."""
    try:
        target, factory = split_target(f"--acquire {spec!r}", spec)
        _, sha = load_function(target, factory, f"--acquire {spec!r}")
    except PluginError as exc:
        raise AcquisitionError(str(exc)) from None
    return AcquisitionSpec(target, factory, sha)


class UserAcquisition(ViewOffer):
    """One's own capture: ``FACTORY(object_id, object_dir, init, seed)`` is called once per episode
    and returns an object with

    * ``capture(position)`` -> (rgb, mask, c2w) or a dict with those keys (and an optional ``depth``):
      rgb (R, R, 3) uint8, mask (R, R) bool, c2w (4, 4) OpenGL camera-to-world, the project's
      intrinsics (60 degree field of view);

    and optionally ``offer(rng, acquired, n)``, ``dense(rng, acquired)``, ``first()``,
    ``camera(position)`` and ``on_demand`` (without them: the camera sphere's). The episode's
    measurements stay the dataset's ground truth of the object. Anything the code raises or answers
    wrongly is one AcquisitionError line naming it."""

    def __init__(self, spec: AcquisitionSpec, object_id: str, object_dir, init: int, seed: int):
        self.spec, self.label = spec, f"--acquire {spec.spec}"
        fn, _ = load_function(spec.target, spec.factory, self.label)
        self.impl = self._call(fn, object_id, object_dir, init, seed)
        if not callable(getattr(self.impl, "capture", None)):
            raise AcquisitionError(f"{self.label}: its factory's answer has no capture(position) method")
        self.on_demand = bool(getattr(self.impl, "on_demand", True))
        self.fallback_first = first_position(object_id, init, seed)

    def _call(self, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:   # the user's code: one line naming it, not a traceback of the run
            raise AcquisitionError(f"{self.label}: {getattr(fn, '__name__', 'it')} failed: {type(exc).__name__}: {exc}") from None

    def _optional(self, name: str, default, *args):
        fn = getattr(self.impl, name, None)
        return default(*args) if fn is None else self._call(fn, *args)

    def first(self) -> np.ndarray:
        return np.asarray(self._optional("first", lambda: self.fallback_first), dtype=np.float64)

    def offer(self, rng, acquired, n):
        return np.asarray(self._optional("offer", super().offer, rng, acquired, n), dtype=np.float64).reshape(-1, 3)

    def dense(self, rng, acquired):
        return np.asarray(self._optional("dense", super().dense, rng, acquired), dtype=np.float64).reshape(-1, 3)

    def camera(self, position):
        return self._optional("camera", super().camera, position)

    def capture(self, position, spp: int = 0):
        out = self._call(self.impl.capture, np.asarray(position, dtype=np.float64).copy())
        try:
            rgb, mask, c2w = (out["rgb"], out["mask"], out["c2w"]) if isinstance(out, dict) else out
            rgb, mask = np.asarray(rgb), np.asarray(mask).astype(bool)
            c2w = np.asarray(c2w, dtype=np.float32)
        except (KeyError, TypeError, ValueError) as exc:
            raise AcquisitionError(f"{self.label}: capture answered {type(out).__name__}, not (rgb, mask, c2w) "
                                   f"({type(exc).__name__}: {exc})") from None
        r = rgb.shape[0] if rgb.ndim == 3 else -1
        if rgb.shape != (r, r, 3) or rgb.dtype != np.uint8 or mask.shape != (r, r) or c2w.shape != (4, 4) \
                or not np.isfinite(c2w).all():
            raise AcquisitionError(f"{self.label}: capture answered rgb {rgb.shape} {rgb.dtype}, mask {mask.shape}, "
                                   f"c2w {c2w.shape}: expected (R, R, 3) uint8, (R, R) and a finite (4, 4)")
        return rgb, mask, c2w

    def prefetch(self, positions) -> None:
        """(One's own capture is asked for each view when it is acquired.)"""

    def snap(self, position: np.ndarray) -> np.ndarray:
        return position
