"""One next-best-view episode: the ground truth and captures of an object, the seeds, acquisition,
the oracle's screen, and :func:`run_episode`, which drives a policy from the shared first view to
the budget and returns the episode's rows.

Seeds are hashes of their parts (:func:`common.hashing.stable_seed`): the first view of (object,
init) is shared by every policy; each policy's draws are its own; a capture is seeded by
(object, init, pose), so the same pose gives the same image whichever policy chose it.
"""
from __future__ import annotations

import ctypes
import json
import multiprocessing as mp
import signal
from functools import partial
from pathlib import Path

import numpy as np
import torch

from common.cluster import connect, ray_map
from common.faults import fault_point
from common.files import FileError
from common.hashing import stable_seed
from common.io import append_rows
from model.checkpoint import load_model
from model.device import resolve_device
from model.inference import iou, render_pixels
from model.render2d import psnr
from nbv.episodes.acquisition import FramePool, SphereAcquisition, UserAcquisition, acquire, held_out_frames
from nbv.episodes.run_config import RunConfig
from nbv.fields.builtin import CachedField, ModelField
from nbv.fields.user import make_field
from nbv.policies.builtin import (
    SPHERE,
    OracleHooks,
    Policy,
    PolicySettings,
    ViewOffer,
    builtin_policy,
    decide,
    seed_name,
)
from nbv.policies.user import as_policy
from nbv.scoring.uncertainty import UncertaintyConfig
from render import camera
from render.backend import mitsuba
from render.capture import Capturer, linear_to_srgb8
from render.dataset import capture_config_of, load_views, object_dir
from render.occupancy import points_inside, uniform_points
from render.sequences import find_sequences, load_sequence

CAPTURES_KEPT = 24  # one decision's candidates and the view chosen


class Episode:
    """Ground truth and capture of one object, shared by all its episodes."""

    def __init__(self, obj_dir: Path, iou_points: int, psnr_views: int = 0, psnr_pixels: int = 200):
        self.object_id = obj_dir.name
        cfg = capture_config_of(obj_dir.parent.parent)
        self.capturer = Capturer(str(obj_dir / "mesh.ply"), cfg)
        self.points = torch.as_tensor(uniform_points(self.object_id, iou_points), dtype=torch.float32)
        self.labels = points_inside(self.capturer.scene, self.points.numpy().astype(np.float64))
        # (init, field snapshot, IoU, PSNR) after the first view of the init run last: shared by its policies
        self.first_state: tuple | None = None
        self._captures: dict[tuple, tuple] = {}  # (seed, x, y, z) -> capture, oldest first
        self.psnr_targets = []
        if psnr_views:  # 2D models: seeded dataset views (exact Mitsuba captures) and pixels
            views = load_views(obj_dir)
            rng = np.random.default_rng(stable_seed(self.object_id, "nbv-psnr"))
            R = views["rgb"].shape[1]
            for t in rng.permutation(len(views["c2w"]))[:psnr_views]:
                pix = rng.integers(0, R * R, size=psnr_pixels)
                self.psnr_targets.append((views["c2w"][t], pix, views["rgb"][t].reshape(-1, 3)[pix] / 255.0))

    def capture(self, position: np.ndarray, seed: int, spp: int = 0):
        """(rgb uint8, mask bool, c2w) of a Mitsuba capture at ``position`` (shared: not to be modified),
        with ``spp`` samples per pixel (0: the dataset's). The last few are kept: the oracle's
        finalists and its choice are captured once, not again."""
        key = (seed, spp, *np.asarray(position, np.float64).tolist())
        if key not in self._captures:
            c2w = camera.look_at(torch.as_tensor(position, dtype=torch.float64)).numpy()
            rgb = linear_to_srgb8(self.capturer.rgb(c2w, seed, spp or None))
            mask = self.capturer.geometry(c2w[None])["mask"][0]
            self._captures[key] = (rgb, mask, c2w.astype(np.float32))
            while len(self._captures) > CAPTURES_KEPT:
                self._captures.pop(next(iter(self._captures)))
        return self._captures[key]

    def psnr(self, field_, reuse: bool = True) -> float | str:
        """PSNR of the 2D model conditioned on the field's views over the target pixels ("" for 3D;
        :func:`targets_psnr`)."""
        return targets_psnr(self.psnr_targets, field_, reuse)

    def oracle_score(self, field_, n_points: int) -> float:
        """What the oracle maximises: the true IoU on the first ``n_points`` points."""
        return self.iou(field_, n_points)

    def iou(self, field_, n: int | None = None, grid_field=None, margin: float = 0.5) -> float:
        """IoU of ``field_`` > 0.5 on the first ``n`` points; with ``grid_field`` (a CachedField
        wrapping ``field_``) and ``margin`` < 0.5 only points near the surface go to the network."""
        pts = self.points[:n] if n else self.points
        if grid_field is not None and margin < 0.5:
            pred = grid_field.occupied(pts, margin, key=f"iou-{len(pts)}")[0].numpy()
        else:
            with torch.no_grad():
                pred = field_.occupancy_fixed(f"iou-{len(pts)}", pts).numpy() > 0.5
        return iou(pred, self.labels[: len(pts)])


def targets_psnr(targets: list[tuple], field_, reuse: bool = True) -> float | str:
    """PSNR of the 2D model conditioned on the field's views over ``targets`` [(c2w (4, 4), pixel
    indices (P,), true colours (P, 3) in [0, 1])] ("" without targets). A ModelField keeps the
    per-view features of the targets' samples across acquisitions (``reuse``; False: every view's
    features recomputed, the direct way: same numbers, tested)."""
    if not targets:
        return ""
    if reuse and hasattr(field_, "render_pixels_fixed"):
        pred = [field_.render_pixels_fixed(f"psnr-{i}", t, pix) for i, (t, pix, _) in enumerate(targets)]
    else:
        rgb = np.stack([v["rgb"] for v in field_.views])
        c2w = np.stack([v["c2w"] for v in field_.views])
        masks = np.stack([v["mask"] for v in field_.views])
        pred = [render_pixels(field_.model, rgb, c2w, t, pix, masks=masks) for t, pix, _ in targets]
    return round(psnr(np.concatenate(pred), np.concatenate([g for _, _, g in targets])), 4)


class PoolEpisode:
    """A recorded sequence (render.sequences.Sequence) as an episode's object: its frames are the
    acquisition (nbv.episodes.acquisition.FramePool, one per init) and its 10 held-out frames the PSNR
    targets (``psnr_pixels`` seeded pixels of each). There is no volumetric ground truth: the IoU is
    not measured, and the oracle maximises the PSNR."""

    def __init__(self, sequence, psnr_pixels: int = 200):
        self.sequence = sequence
        self.object_id = sequence.ref.name
        self.first_state: tuple | None = None
        rng = np.random.default_rng(stable_seed(self.object_id, "nbv-psnr"))
        R = sequence.rgb.shape[1]
        self.psnr_targets = []
        for t in held_out_frames(len(sequence.c2w)):
            pix = rng.integers(0, R * R, size=psnr_pixels)
            self.psnr_targets.append((sequence.c2w[t], pix, sequence.rgb[t].reshape(-1, 3)[pix] / 255.0))

    def pool(self, init: int, seed: int) -> FramePool:
        s = self.sequence
        return FramePool(self.object_id, s.rgb, s.mask, s.c2w, init, seed)

    def psnr(self, field_, reuse: bool = True) -> float | str:
        return targets_psnr(self.psnr_targets, field_, reuse)

    def iou(self, field_, n=None, grid_field=None, margin: float = 0.5) -> str:
        return ""

    def oracle_score(self, field_, n_points: int) -> float:
        """What the oracle maximises on a pool: the PSNR on the held-out frames."""
        return self.psnr(field_)


def policy_rng(object_id: str, init: int, policy: str, seed: int) -> np.random.Generator:
    """The random stream of one episode's policy (distinct for every object, init and policy)."""
    return np.random.default_rng(stable_seed(object_id, init, policy, "policy", seed))


def measured_after_each(ep: Episode, field_, init: int, positions, measure) -> list:
    """``measure()`` after acquiring each position in turn on the current reconstruction (each
    acquisition is undone before the next)."""
    out = []
    for pos in positions:
        acquire(ep, field_, init, pos)
        out.append(measure())
        field_.pop_view()
    return out


def iou_after_each(ep: Episode, field_, base_field, init: int, positions, n_points: int) -> list[float]:
    """True IoU after acquiring each position in turn: the oracle's score and the IoU gain of candidates."""
    return measured_after_each(ep, field_, init, positions, lambda: ep.iou(base_field, n_points))


def oracle_band_screen(ep: Episode, grid_field, base_field, init: int, n_points: int, margin: float,
                       spp: int = 0, views=None):
    """The oracle's screen for one decision: ``screen(position) -> IoU`` on the oracle's first
    ``n_points`` points, with the network asked only in the band that the current views' band grid
    (of ``grid_field``, a CachedField: its decision grid unless ``--band-grid``) cannot decide by
    ``margin`` (the points one more view is most likely to change) and the grid's sure labels
    elsewhere, given a capture of the position
    with ``spp`` samples per pixel (0: the dataset's). The band is found at the first call, inside
    the decision. ``views``: the acquisition (default: the object's Mitsuba sphere)."""
    views = SphereAcquisition(ep, init, 0) if views is None else views
    pts, labels = ep.points[:n_points], ep.labels[:n_points]
    band = []

    def screen(pos):
        if not band:
            band.extend(grid_field.band(pts, margin))
        sure_in, ask = band
        grid_field.add_view(*views.capture(pos, spp))
        pred = sure_in.clone()
        if len(ask):
            pred[ask] = base_field.occupancy_fixed(f"oracle-band-{len(pts)}-{margin}", pts, ask) > 0.5
        grid_field.pop_view()
        return iou(pred.numpy(), labels)
    return screen


def make_policy(name: str, settings: PolicySettings, hooks: OracleHooks | None = None, user=None,
                views: ViewOffer = SPHERE) -> Policy:
    """The policy ``name`` of a run picking among ``views``: a built-in one (nbv.policies.builtin.BUILTIN)
    or, with ``user`` (an nbv.policies.user.UserPolicy), a policy of one's own; both have the one
    signature of Policy."""
    return as_policy(user) if user is not None else builtin_policy(name, settings, hooks, views)


def run_episode(ep: Episode, init: int, policy: str, base_field, decision_field, cfg: UncertaintyConfig,
                run: RunConfig, views=None) -> list[dict]:
    """The rows (steps 1..budget) of ``policy`` from the first view of (object, init) to the budget:
    each step a decision on ``decision_field`` (the base field, or its fast-path grid), a capture
    of the chosen view through ``views`` (an nbv.episodes.acquisition acquisition; default: Mitsuba on the
    object's camera sphere), and the IoU (and PSNR for a 2D model) of ``base_field`` after it."""
    views = SphereAcquisition(ep, init, run.seed) if views is None else views
    rng = policy_rng(ep.object_id, init, seed_name(policy), run.seed)
    first = views.first()
    settings = run.policy_settings()
    user = run.user_policies.get(policy)
    decision_field.reset()  # (the base field too, when it is wrapped)
    acquired, rows = [], []

    def acquire_here(pos):
        decision_field.add_view(*views.capture(pos))
        acquired.append(np.asarray(pos, dtype=np.float64))

    def oracle_score(pos):
        decision_field.add_view(*views.capture(pos))
        score = ep.oracle_score(base_field, run.oracle_points)
        decision_field.pop_view()
        return score

    grid_field = decision_field if isinstance(decision_field, CachedField) else None

    def measured_iou():  # the grid it builds is the one the next decision uses
        return ep.iou(base_field, grid_field=grid_field, margin=run.iou_margin)

    if ep.first_state is not None and ep.first_state[0] == init:
        # every policy of (object, init) starts from the same capture: its features, grids and IoU
        # are computed once (the same numbers as computing them again)
        decision_field.restore(ep.first_state[1])
        acquired.append(np.asarray(first, dtype=np.float64))
    else:
        acquire_here(first)
        iou1, psnr1 = measured_iou(), ep.psnr(base_field)
        ep.first_state = (init, decision_field.snapshot(), iou1, psnr1)
    iou1, psnr1 = ep.first_state[2:]
    rows.append(_row(ep, init, policy, 1, iou1, 0.0, first, float("nan"), [], psnr1, np.zeros((0, 3))))
    for step in range(2, run.budget + 1):
        prebuilt = grid_field.fresh_grids() if grid_field is not None else {}  # built for the IoU just measured
        reads = dict(grid_field.reads) if grid_field is not None else {}
        hooks = None
        if policy == "oracle":
            screen = None
            if grid_field is not None and run.oracle_screening()["oracle_finalists"] and isinstance(ep, Episode):
                screen = oracle_band_screen(ep, grid_field, base_field, init, run.oracle_points, run.oracle_screen,
                                            views=views)
            hooks = OracleHooks(oracle_score, screen, views.prefetch)
        d = decide(make_policy(policy, settings, hooks, user, views), decision_field, np.array(acquired), rng,
                   cfg.for_selection(step - 1))
        if user is not None:
            d.position = views.snap(d.position)     # a pool gives the frame nearest a free answer
        seconds = d.seconds + sum(s for n, s in prebuilt.items() if grid_field.reads[n] > reads[n])
        # (a grid built before the decision and read by it: its cost is the decision's)
        if step == 2 and grid_field is not None and set(grid_field.fresh_grids()) - set(prebuilt):
            ep.first_state = (init, decision_field.snapshot(), iou1, psnr1)  # share the grid it built too
        acquire_here(d.position)
        rows.append(_row(ep, init, policy, step, measured_iou(), seconds, d.position, d.uncertainty,
                         d.candidate_uncertainty.tolist(), ep.psnr(base_field), d.candidates))
        fault_point("work")
    return rows


class EpisodeRunner:
    """Runs (object, init, policy) episodes, keeping the last object's Episode (GT, capturer)."""

    def __init__(self, run: RunConfig, cfg: UncertaintyConfig, two_d: bool, model):
        self.run, self.cfg, self.two_d = run, cfg, two_d
        spec = run.field_spec
        self.base = ModelField(model, carve=run.carve) if spec is None else make_field(spec)
        self.decision_field = self.base if run.direct else CachedField(self.base, run.grid, band_resolution=run.band_grid)
        self.current: Episode | None = None
        self.sequences = ({r.name: r for r in find_sequences(run.sequences, run.sequence_format)}
                          if run.sequences is not None else {})

    def __call__(self, task: tuple[str, int, str]) -> list[dict]:
        oid, init, policy = task
        a = self.run
        if self.current is None or self.current.object_id != oid:
            if a.sequences is not None:
                ref = self.sequences[oid]
                try:
                    self.current = PoolEpisode(load_sequence(ref, a.sequence_resolution), a.psnr_pixels)
                except FileError:
                    raise
                except ValueError as exc:   # (a sequence too short to hold out its test frames)
                    raise FileError(f"{ref.source}: {exc}") from None
            else:
                self.current = Episode(object_dir(a.data, oid), a.iou_points, a.psnr_views if self.two_d else 0,
                                       a.psnr_pixels)
        ep = self.current
        if isinstance(ep, PoolEpisode):
            views = ep.pool(init, a.seed)
            if len(views.pool) < a.budget:   # (else a policy would find no frame left to pick)
                raise FileError(f"{self.sequences[oid].source}: {len(ep.sequence.c2w)} frames leave {len(views.pool)} "
                                f"to pick from after the {len(ep.psnr_targets)} held out; --budget {a.budget} needs "
                                f"{a.budget} (a longer sequence, or a smaller --budget)")
        elif a.acquire is not None:
            views = UserAcquisition(a.acquire, oid, object_dir(a.data, oid), init, a.seed)
        else:
            views = SphereAcquisition(ep, init, a.seed)
        return run_episode(ep, init, policy, self.base, self.decision_field, self.cfg, a, views)


_WORKER: EpisodeRunner | None = None


def default_threads(workers: int) -> int:
    """Threads per worker process when none are given: torch's thread count (which honours
    OMP_NUM_THREADS) shared among ``workers``."""
    return max(1, torch.get_num_threads() // workers)


def set_threads(n: int) -> None:
    """Threads of this process for torch and Dr.Jit. (Gradient-policy iterates amplify float
    rounding, which depends on the thread count; other policies do not notice.)"""
    torch.set_num_threads(n)
    mitsuba()
    import drjit as dr  # Dr.Jit is slow to import: loaded only when used
    dr.set_thread_count(n)


def make_runner(run: RunConfig, cfg: UncertaintyConfig, two_d: bool, threads: int) -> EpisodeRunner:
    """A worker's EpisodeRunner: its threads set, the model loaded once (spawned pool and Ray alike)."""
    set_threads(threads)
    model = None
    if run.field_spec is None:
        model = load_model(run.checkpoint)[0].to(resolve_device(run.device))
    return EpisodeRunner(run, cfg, two_d, model)


def _init_worker(run: RunConfig, cfg: UncertaintyConfig, two_d: bool, threads: int) -> None:
    """Pool initialiser: die with the parent, share the cores, load the model once."""
    global _WORKER
    try:  # Linux: a SIGKILLed parent takes its workers with it (PR_SET_PDEATHSIG)
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)
    except OSError:
        pass
    _WORKER = make_runner(run, cfg, two_d, threads)


def _run_in_worker(task):
    return _WORKER(task)


def _row(ep, init, policy, step, iou, seconds, pos, u, cand_u, psnr, candidates) -> dict:
    """One row of episodes.csv (``iou`` "" where it is not measured: a recorded sequence), with the
    positions of the decision's candidates (``candidates`` (N, 3), for candidates.csv)."""
    return {"object": ep.object_id, "init": init, "policy": policy, "step": step,
            "candidate_positions": json.dumps(np.round(np.asarray(candidates, dtype=np.float64), 6).tolist()),
            "iou": iou if iou == "" else round(iou, 6),
            "seconds": round(seconds, 4), "x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2]),
            "uncertainty": u, "candidate_uncertainty": json.dumps([round(float(v), 6) for v in cand_u]), "psnr": psnr}


def base_field_factory(model, spec, carve: bool = False):
    """A function making fresh base fields: the model's (``carve``: inside the masks' visual hull only),
    or those of a --field (nbv.fields.user.FieldSpec)."""
    return (lambda: ModelField(model, carve=carve)) if spec is None else (lambda: make_field(spec))


def record_episode(episodes_path: Path, rows: list[dict]) -> None:
    """Append an episode: the positions of its decisions' candidates to candidates.csv beside, then
    its rows to episodes.csv (so an episode that counts as done has its candidates recorded; a kill
    between the two runs the episode again and records its candidates twice, the same both times)."""
    append_rows(episodes_path.with_name(CANDIDATES_FILE), [{k: r[k] for k in CANDIDATE_FIELDS} for r in rows],
                CANDIDATE_FIELDS)
    append_rows(episodes_path, [{k: r[k] for k in FIELDS} for r in rows], FIELDS)


def run_tasks(todo: list[tuple], run: RunConfig, cfg: UncertaintyConfig, two_d: bool, model, threads: int,
              episodes_path: Path, bar) -> None:
    """Every (object, init, policy) episode of ``todo``, each appended to episodes.csv as it finishes:
    here, in ``run.workers`` spawned processes, or on ``run.ray``'s cluster (common.cluster)."""
    if run.ray is not None and todo:
        connect(run.ray, run.workers * threads)
        for _, rows in ray_map(partial(make_runner, run, cfg, two_d, threads), todo, run.workers, threads):
            record_episode(episodes_path, rows)     # one writer: the driver
            bar.update(1)
            fault_point("item")
    elif run.workers == 1:
        set_threads(threads)
        runner = EpisodeRunner(run, cfg, two_d, model)
        for task in todo:
            record_episode(episodes_path, runner(task))
            bar.update(1)
            fault_point("item")
    elif todo:
        with mp.get_context("spawn").Pool(run.workers, _init_worker, (run, cfg, two_d, threads)) as pool:
            # tasks stay in object order, so a worker mostly keeps its Episode between tasks
            for rows in pool.imap_unordered(_run_in_worker, todo):
                record_episode(episodes_path, rows)     # one writer: the parent
                bar.update(1)
                fault_point("item")


FIELDS = ["object", "init", "policy", "step", "iou", "seconds", "x", "y", "z", "uncertainty",
          "candidate_uncertainty", "psnr"]   # psnr: 2D models only (empty for 3D)

CANDIDATES_FILE = "candidates.csv"
CANDIDATE_FIELDS = ["object", "init", "policy", "step", "candidate_positions"]
"""candidates.csv: per decision the (N, 3) positions of the candidates whose scores episodes.csv's
``candidate_uncertainty`` holds (the gradient policy's: its iterates), in the same order."""


