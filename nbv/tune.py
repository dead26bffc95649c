"""Grid search of the uncertainty hyper-parameters on the validation split: ``python -m nbv.tune``.

The paper grid-searches its exponents on validation. Running full episodes for every setting is
too expensive here, so the search scores one-step decisions, which is exact for what a setting
changes: at every decision of random-policy trajectories (the same for every setting), the 20
admissible candidates are drawn, each candidate's true IoU gain is measured once (a Mitsuba capture
and the exact IoU), and each setting's view uncertainties are computed from the same cached
occupancy samples along the candidates' rays. A setting's score is the mean IoU gain of the
candidate it would pick; the random pick (mean gain) and the oracle pick (max gain) bound it.

``--search`` replaces grid values (a grid whose best lies on its edge can be widened);
``--gains-from`` reuses an earlier search's measured IoU gains, so a new grid costs only its
uncertainties (the replayed trajectories are checked against the earlier search).

``--ensemble`` adds checkpoints that acquire the same views: at every decision the epistemic
scores of the ensemble (--checkpoint and these; nbv.scoring.uncertainty.EPISTEMIC_VARIANTS, e.g. the
members' disagreement along the rays) are recorded beside the grid's and scored the same way, on
the same gains (those of --checkpoint's reconstruction).

``--ablations PRESET`` scores the paper's ablations of that preset (nbv.scoring.uncertainty.ABLATIONS:
no silhouette term, no depth term, the standard transmittance, no rate-of-change correction) and
the full preset on the same decisions.

``--true-error`` records every candidate's true view error (nbv.scoring.view_error: the prediction's
silhouette and depth against Mitsuba's exact ones on the same rays; uses GT) and scores picking
the largest one: how much any uncertainty that predicted the view error perfectly would gain. With
a 2D checkpoint it records each candidate's colour error too (``colour_error``, nbv.scoring.view_error: the
rendered colours' mean squared error against the candidate's capture, at --psnr-views x
--psnr-pixels random pixels of that view): the per-view error behind PSNR.

``--baselines`` records every candidate's classical view scores (occupancy entropy along the
rays and the occlusion-aware visible entropy, nbv.scoring.uncertainty.baseline_view_scores) and scores
picking the largest of each, as for the ablations.

``--features`` records every candidate's view features (nbv.scoring.scorer.FEATURES, from the same
cached occupancy and the acquired masks): the training and test data of ``python -m nbv.learn``.

With a 2D checkpoint every candidate's PSNR gain is measured too (``psnr_gains``, dB: nbv.run's PSNR,
over the same ``--psnr-views`` dataset views x ``--psnr-pixels`` pixels, after acquiring the
candidate minus before), so a scorer can be fitted to PSNR as well as IoU (nbv.learn --target).

A held-out estimate (``--folds``: the best setting of the other object folds picks each fold's
views) says how much of the best setting's gain is selection luck on these objects.

``--ray ADDRESS`` searches an episode per task on a Ray cluster (common.cluster): an episode's
decisions follow one trajectory, so the episode, not the decision, is the unit a worker replays
and the search resumes by.

A saved episode of OUT searched with other records or another grid (but the same trajectory: budget,
seed, base) is replayed like one of ``--gains-from``: its gains are reused and only what it lacks is
computed.

Writes OUT/tune.json (every setting's score, the bounds, the best, the named presets' scores, the
held-out estimate), OUT/preset.json (usable as
``nbv.run --preset OUT/preset.json``) and OUT/episodes/ (per-episode state: the search resumes).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, fields, replace
from functools import partial
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from common.cli import add_cluster_job_args, claim_output_folder, command, fail, positive_int, shipped_path
from common.cluster import ClusterError, connect, ray_map
from common.faults import fault_point
from common.files import read_json
from common.formats import FileFormat
from common.hashing import stable_seed
from common.io import write_json_atomic
from model.checkpoint import CheckpointError, load_model
from model.cli import open_checkpoint_and_split
from nbv.episodes.acquisition import acquire, capture_at, first_position
from nbv.episodes.decisions import evaluate_candidate
from nbv.episodes.episode import Episode, default_threads, measured_after_each, policy_rng, set_threads
from nbv.episodes.run_config import add_psnr_args
from nbv.fields.builtin import CachedField, EnsembleField, ModelField
from nbv.policies.builtin import admissible_positions
from nbv.scoring.grid_search import (
    REPLAY_RTOL,
    TUNE_EPISODE,
    ReplayError,
    error_chain,
    grid_index,
    grid_uncertainties,
    held_out,
    named_presets,
    parse_search,
    per_selection,
    psnr_bounds,
    replay_difference,
    score,
    settings,
    variant_table,
)
from nbv.scoring.scorer import FEATURES, candidate_features
from nbv.scoring.uncertainty import (
    BASELINE_SCORES,
    EPISTEMIC_VARIANTS,
    PRESETS,
    UncertaintyConfig,
    ablations,
    baseline_view_scores,
    epistemic_view_scores,
    load_preset,
    resolve_preset,
    view_samples,
)
from nbv.scoring.view_error import colour_error
from render.dataset import SPLITS, object_dir


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m nbv.tune", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=shipped_path("checkpoints/cpu3d.pt"))
    p.add_argument("--split", default="val", choices=(*SPLITS, "all"))
    p.add_argument("--objects", type=positive_int, default=5)
    p.add_argument("--inits", type=positive_int, default=1)
    p.add_argument("--budget", type=positive_int, default=4, help="decisions per trajectory = budget - 1")
    p.add_argument("--grid", type=positive_int, default=32, help="fast-path grid resolution")
    p.add_argument("--iou-points", type=positive_int, default=20000)
    p.add_argument("--base", default=None, help="preset the grid modifies (default paper-3d / paper-2d)")
    p.add_argument("--out", type=Path, default=Path("results/tune"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--search", default=None, metavar="SPEC",
                   help='grid values replacing the default ones, e.g. "lambda_s=4,8,16;lambda_u=0.5,1"')
    p.add_argument("--gains-from", type=Path, default=None, metavar="DIR",
                   help="an earlier search's folder (same data, checkpoint, budget, seed): reuse its measured "
                        "IoU gains, compute only the uncertainties of this grid (episodes it lacks are measured)")
    p.add_argument("--ensemble", default=None, metavar="CKPT[,CKPT...]",
                   help="more checkpoints: with --checkpoint, an ensemble whose epistemic scores are recorded and "
                        "scored beside the grid's (the gains stay --checkpoint's)")
    p.add_argument("--ablations", default=None, metavar="PRESET",
                   help="score the paper's ablations of this preset (a name or a preset .json) beside the grid")
    p.add_argument("--true-error", action="store_true",
                   help="record each candidate's true view error (uses GT) and score picking the largest")
    p.add_argument("--features", action="store_true",
                   help="record each candidate's view features (nbv.scoring.scorer.FEATURES): training data of "
                        "python -m nbv.learn")
    p.add_argument("--baselines", action="store_true",
                   help="record each candidate's classical view scores (nbv.scoring.uncertainty.BASELINE_SCORES: occupancy "
                        "entropy along the rays, occlusion-aware visible entropy) and score them like the ablations")
    p.add_argument("--folds", type=positive_int, default=5,
                   help="object folds for the held-out estimate of the tuned gain (1: none)")
    add_psnr_args(p)
    add_cluster_job_args(p, "episodes (one per task)", "--data, --checkpoint and --ensemble",
                         "time the first episode still to search, then print the episodes left and the hours they "
                         "will take here and per worker")
    return p.parse_args(argv)


def candidate_samples(field_, positions, cfg, per_member: bool = False) -> tuple[list[torch.Tensor], torch.Tensor]:
    """Occupancy along every candidate's rays, (M, S) each, and the sample distances t (S,).
    ``per_member``: every member's of an EnsembleField, (E, M, S) each."""
    with torch.no_grad():
        views = [view_samples(field_, pos, cfg, occupancy=field_.member_occupancy if per_member else None)
                 for pos in positions]
    return [v.occupancy for v in views], views[-1].t


TRUE_ERRORS = ("view_error", "silhouette_error", "depth_error", "view_error_surface", "silhouette_error_surface",
               "depth_error_surface")
"""nbv.episodes.decisions' true view errors of a candidate: of the volume-rendered prediction and of its
thresholded surface (what IoU sees); the depth errors are NaN where no ray hits in both."""


def candidate_true_error(ep, field_, position, cfg) -> dict[str, float]:
    """The :data:`TRUE_ERRORS` of the view at ``position`` (3,) for the field's current views."""
    scalars, _ = evaluate_candidate(ep, field_, position, cfg, cfg.resolution)
    return {k: scalars[k] for k in TRUE_ERRORS}


def candidate_colour_error(ep, field_, init: int, position, pixels: int) -> float:
    """nbv.scoring.view_error.colour_error of the view at ``position`` (3,) against its capture, at ``pixels``
    random pixels (seeded by object, init and pose), for a 2D model's ``field_`` (a ModelField)."""
    rgb, _, c2w = capture_at(ep, init, position)
    rng = np.random.default_rng(stable_seed(ep.object_id, init, "colour-error", *np.round(position, 6)))
    return colour_error(field_, c2w, rgb, rng.integers(0, rgb.shape[0] * rgb.shape[1], size=pixels))


def gains_after_each(ep, field_, init: int, positions, measures) -> list[list[float]]:
    """Per measure (callables of the current reconstruction, e.g. IoU and PSNR), its value after
    acquiring each position in turn (undone before the next) minus its value now: (M, P)."""
    before = [m() for m in measures]
    after = measured_after_each(ep, field_, init, positions, lambda: [m() for m in measures])
    return [[a[i] - b for a in after] for i, b in enumerate(before)]


@dataclass(frozen=True)
class TuneConfig:
    """The settings every episode of a search runs with (nbv.tune's flags of them)."""
    data: Path
    checkpoint: Path
    grid: int = 32                       # the fast-path grid's resolution
    budget: int = 4
    seed: int = 0
    iou_points: int = 20000
    psnr_views: int = 5
    psnr_pixels: int = 200
    threads: int | None = None
    workers: int = 1
    ray: str | None = None
    true_error: bool = False             # the records each decision holds besides the gains (recorders_of)
    features: bool = False
    baselines: bool = False

    @classmethod
    def from_namespace(cls, ns: argparse.Namespace) -> TuneConfig:
        return cls(**{f.name: getattr(ns, f.name) for f in fields(cls)})


@dataclass
class Candidates:
    """One decision of a search's trajectory, as the recorders see it: the candidate positions
    (N, 3), the decision field's occupancy along each one's rays ((M, S) each, distances t (S,)),
    and what was acquired before it."""
    ep: Episode
    init: int
    step: int
    positions: np.ndarray
    occupancy: list[torch.Tensor]
    t: torch.Tensor
    acquired: np.ndarray
    decision_field: CachedField
    base_field: ModelField
    base_cfg: UncertaintyConfig


class AblationScores:
    """``ablation``: per ablation of a preset (--ablations), its view uncertainty of each candidate."""
    def __init__(self, preset: UncertaintyConfig):
        self.preset = preset

    def __call__(self, c: Candidates) -> dict:
        variants = ablations(self.preset.for_selection(c.step - 1))
        return {"ablation": dict(zip(variants, grid_uncertainties(c.occupancy, c.t, list(variants.values())),
                                     strict=False))}


class TrueErrors:
    """``true_error``: each kind of :data:`TRUE_ERRORS` of each candidate (--true-error; uses GT), and for
    a 2D model its ``colour_error`` at ``psnr_pixels`` per target view."""
    def __init__(self, psnr_pixels: int):
        self.psnr_pixels = psnr_pixels

    def __call__(self, c: Candidates) -> dict:
        errors = [candidate_true_error(c.ep, c.decision_field, p, c.base_cfg) for p in c.positions]
        out = {k: [e[k] for e in errors] for k in TRUE_ERRORS}
        if c.ep.psnr_targets:
            pixels = len(c.ep.psnr_targets) * self.psnr_pixels
            out["colour_error"] = [candidate_colour_error(c.ep, c.base_field, c.init, p, pixels) for p in c.positions]
        return {"true_error": out}


def view_features_of(c: Candidates) -> dict:
    """``features``: each candidate's nbv.scoring.scorer.FEATURES (--features)."""
    return {"features": candidate_features(c.decision_field, c.positions, c.acquired, c.base_cfg).tolist()}


def baseline_scores_of(c: Candidates) -> dict:
    """``baseline``: each candidate's nbv.scoring.uncertainty.BASELINE_SCORES (--baselines)."""
    scores = [baseline_view_scores(o) for o in c.occupancy]
    return {"baseline": {k: [s[k] for s in scores] for k in BASELINE_SCORES}}


class EpistemicScores:
    """``epistemic``: the ensemble's scores of each candidate per EPISTEMIC_VARIANTS (--ensemble). The
    ensemble follows the trajectory's views (:meth:`acquire`)."""
    def __init__(self, ensemble: EnsembleField):
        self.ensemble = ensemble

    def acquire(self, ep, init: int, position, first: bool = False) -> None:
        if first:
            self.ensemble.reset()
        acquire(ep, self.ensemble, init, position)

    def __call__(self, c: Candidates) -> dict:
        members = candidate_samples(self.ensemble, c.positions, c.base_cfg, True)[0]
        scores = [epistemic_view_scores(m, c.t, c.base_cfg) for m in members]
        return {"epistemic": {k: [s[k] for s in scores] for k in EPISTEMIC_VARIANTS}}


def recorders_of(cfg: TuneConfig, ablation_cfg: UncertaintyConfig | None, ensemble) -> list:
    """What each decision records besides the gains and the grid's uncertainties."""
    out = []
    if ablation_cfg is not None:
        out.append(AblationScores(ablation_cfg))
    if cfg.true_error:
        out.append(TrueErrors(cfg.psnr_pixels))
    if cfg.features:
        out.append(view_features_of)
    if cfg.baselines:
        out.append(baseline_scores_of)
    if ensemble is not None:
        out.append(EpistemicScores(ensemble))
    return out


def _reused_gains(known, i: int, step: int, cands, u, shared, ep, init: int, base_field, decision_field):
    """The IoU (and PSNR) gains of decision ``i`` of a replayed trajectory, from ``known``; ReplayError
    when the replay is not that decision (other candidates, or uncertainties off by more than
    REPLAY_RTOL). PSNR gains it lacks are measured."""
    saved = known[0][i]
    if saved["step"] != step or ("candidates" in saved and not np.allclose(saved["candidates"], cands)):
        raise ReplayError(f"{ep.object_id} init {init} step {step}: the saved decision is not this one's replay "
                          "(other candidates)")
    off = replay_difference([u[j] for j, _ in shared], [saved["uncertainty"][k] for _, k in shared])
    if off > REPLAY_RTOL:
        raise ReplayError(f"{ep.object_id} init {init} step {step}: the saved decision is not this one's replay "
                          f"(uncertainties differ by up to {off:.1e} relative, more than {REPLAY_RTOL:g})")
    gains, psnr_gains = saved["gains"], saved.get("psnr_gains")
    if ep.psnr_targets and psnr_gains is None:
        (psnr_gains,) = gains_after_each(ep, decision_field, init, cands, [lambda: ep.psnr(base_field)])
    return gains, psnr_gains


def tune_episode(ep, init: int, base_field, decision_field, base_cfg, grid: list[dict], cfg: TuneConfig,
                 recorders: list = (), known: tuple[list[dict], list[dict]] | None = None) -> list[dict]:
    """Decisions of one random trajectory: the candidates (20, 3), their IoU gains (20,) (for a 2D
    model also their ``psnr_gains`` (20,), dB), every setting's uncertainties (G, 20), and what each
    of ``recorders`` (:func:`recorders_of`: callables of :class:`Candidates` returning the keys they
    add) records. ``known``: (decisions, settings) of the same trajectory from an earlier search
    with another grid or other records; their measured gains are reused and the rest computed. The
    trajectory is replayed from the same seeds, and checked: the candidates (where saved) and the
    uncertainties of the settings both grids hold must be the earlier ones (ReplayError otherwise)."""
    cfgs = [replace(base_cfg, **g) for g in grid]
    followers = [r for r in recorders if hasattr(r, "acquire")]   # (an ensemble follows the views)
    rng = policy_rng(ep.object_id, init, "tune", cfg.seed)
    decision_field.reset()
    first = first_position(ep.object_id, init, cfg.seed)
    acquire(ep, decision_field, init, first)
    for r in followers:
        r.acquire(ep, init, first, first=True)
    acquired, out = [first], []
    shared = [(j, known[1].index(g)) for j, g in enumerate(grid) if g in known[1]] if known is not None else []
    for i, step in enumerate(range(2, cfg.budget + 1)):
        cands = admissible_positions(rng, np.array(acquired), 20)
        occ, t = candidate_samples(decision_field, cands, base_cfg)
        u = grid_uncertainties(occ, t, cfgs)
        if known is not None:
            gains, psnr_gains = _reused_gains(known, i, step, cands, u, shared, ep, init, base_field, decision_field)
        else:
            measures = [lambda: ep.iou(base_field, cfg.iou_points)] + ([lambda: ep.psnr(base_field)] if ep.psnr_targets else [])
            gains, *psnr = gains_after_each(ep, decision_field, init, cands, measures)
            psnr_gains = psnr[0] if psnr else None
        decision = {"object": ep.object_id, "init": init, "step": step, "candidates": np.asarray(cands).tolist(),
                    "gains": gains, "uncertainty": u}
        if psnr_gains is not None:
            decision["psnr_gains"] = psnr_gains
        here = Candidates(ep, init, step, cands, occ, t, np.array(acquired), decision_field, base_field, base_cfg)
        for record in recorders:
            decision.update(record(here))
        out.append(decision)
        pick = cands[int(rng.integers(len(cands)))]            # the trajectory goes on at random
        acquire(ep, decision_field, init, pick)
        for r in followers:
            r.acquire(ep, init, pick)
        acquired.append(pick)
        fault_point("work")
    return out


def print_variant_table(table: dict, steps: list[int]) -> None:
    """One row per variant of :func:`variant_table`: its gain, its gain per step, its Spearman per step."""
    gains, rhos = "".join(f"{'g@' + str(k):>9}" for k in steps), "".join(f"{'rho@' + str(k):>8}" for k in steps)
    print(f"{'variant':>26}{'gain':>9}{gains}{rhos}")
    for name, row in table.items():
        print(f"{name:>26}{row['gain']:>+9.4f}" + "".join(f"{r['gain']:>+9.4f}" for r in row["per_selection"])
              + "".join(f"{r['spearman']:>+8.3f}" for r in row["per_selection"]))


def open_ensemble(model, paths: list[str] | None, resolution: int):
    """The EnsembleField of ``model`` and the checkpoints at ``paths``, each member behind its own
    fast-path grid; None without ``paths``. Exits with a one-line error naming a checkpoint that
    does not load."""
    if paths is None:
        return None
    if not paths:
        fail("--ensemble: no checkpoint given")
    members = [model]
    for path in paths:
        try:
            members.append(load_model(Path(path))[0])
        except (CheckpointError, FileNotFoundError) as exc:
            fail(f"--ensemble: {exc}")
    return EnsembleField([CachedField(ModelField(m), resolution) for m in members])


@dataclass(frozen=True)
class TuneJob:
    """What every episode of a search needs besides the network: its settings, the base preset, the
    grid, the ablations' preset, the ensemble's checkpoints, 2D or not."""
    cfg: TuneConfig
    base_cfg: UncertaintyConfig
    grid: list[dict]
    ablation_cfg: UncertaintyConfig | None
    ensemble_names: list[str] | None
    two_d: bool

    @property
    def threads(self) -> int:
        return self.cfg.threads or default_threads(self.cfg.workers if self.cfg.ray else 1)


class TuneWorker:
    """``worker((object, init, known)) -> decisions`` (tune_episode), with the network, its fields, the
    ensemble and the recorders built once per process: this one's (``model``, ``ensemble`` given) or a
    Ray actor's."""

    def __init__(self, job: TuneJob, model=None, ensemble=None):
        set_threads(job.threads)
        if model is None:
            model = load_model(job.cfg.checkpoint)[0]
            ensemble = open_ensemble(model, job.ensemble_names, job.cfg.grid)
        self.job, self.base = job, ModelField(model)
        self.field = CachedField(self.base, job.cfg.grid)
        self.recorders = recorders_of(job.cfg, job.ablation_cfg, ensemble)

    def __call__(self, item) -> list[dict]:
        oid, init, known = item
        c = self.job.cfg
        ep = Episode(object_dir(c.data, oid), c.iou_points, c.psnr_views if self.job.two_d else 0, c.psnr_pixels)
        return tune_episode(ep, init, self.base, self.field, self.job.base_cfg, self.job.grid, c, self.recorders, known)


def dry_run(job: TuneJob, model, ensemble, todo: list[tuple], saved: int, workers: int, out: Path) -> int:
    """``--dry-run``: the episodes still to search, the first one timed; the hours here and per worker."""
    if not todo:
        print(f"{out}: nothing to search ({saved} episodes saved)")
        return 0
    start = time.perf_counter()
    decisions = len(TuneWorker(job, model, ensemble)(todo[0]))
    seconds = time.perf_counter() - start
    hours = seconds * len(todo) / 3600
    print(f"dry run: {len(todo)} episodes to search ({saved} saved), {decisions} decisions each; {todo[0][0]} init "
          f"{todo[0][1]} took {seconds:.1f} s with {job.threads} thread(s): about {hours:.2f} h in one process, "
          f"{hours / workers:.2f} h on {workers} Ray worker(s); nothing written")
    return 0


TUNE_RESULT = FileFormat("an nbv.tune result", 1, writer="nbv.tune")
"""OUT/tune.json: every setting's score, the bounds, the best and the named presets' scores."""


def same_trajectory(episode: dict, search_id: dict) -> bool:
    """Whether a saved episode replays this search's trajectory (same budget, seed and base): its
    gains can be reused."""
    return all(episode.get(k) == search_id[k] for k in ("budget", "seed", "base"))


def known_decisions(episode: dict, search_id: dict) -> tuple[list[dict], list[dict]]:
    """(decisions, grid settings) of a saved episode for :func:`tune_episode`'s ``known``; PSNR gains
    measured on other targets are dropped (measured again)."""
    decisions = episode["decisions"]
    if episode.get("psnr_targets") != search_id["psnr_targets"]:
        decisions = [{k: v for k, v in d.items() if k != "psnr_gains"} for d in decisions]
    return decisions, settings(episode["grid"])


@dataclass
class Search:
    """A search opened from the flags: the network, the objects, the base preset and the grid, the
    ensemble and the ablations' preset, and ``search_id``: what a saved episode must have been
    searched with to be reused (the base's fields outside the grid change the uncertainties too)."""
    model: object
    ids: list[str]
    two_d: bool
    base_name: str
    base_cfg: UncertaintyConfig
    search: dict
    grid: list[dict]
    ensemble_names: list[str] | None
    ensemble: object
    ablation_cfg: UncertaintyConfig | None
    search_id: dict


def open_search(args) -> Search:
    """The search of the flags; one-line exits for what cannot be opened (before anything is written)."""
    model, state, ids, _ = open_checkpoint_and_split(args.checkpoint, args.data, args.split, args.objects)
    two_d = state.get("supervision", "3d") == "2d"   # a 3d+colour checkpoint is judged as 3D (IoU gains)
    try:
        base_name, base_cfg = resolve_preset(args.base, state)
    except ValueError as exc:
        fail(str(exc))
    base_cfg = replace(base_cfg, lambda_d=float(base_cfg.for_selection(1).lambda_d))  # searched as one value
    try:
        search = parse_search(args.search)
    except ValueError as exc:
        fail(str(exc))
    if args.gains_from is not None and not (args.gains_from / "episodes").is_dir():
        fail(f"--gains-from {args.gains_from}: no episodes/ folder (not an nbv.tune output)")
    grid = settings(search)
    ensemble_names = None if args.ensemble is None else [x.strip() for x in args.ensemble.split(",") if x.strip()]
    ensemble = open_ensemble(model, ensemble_names, args.grid)   # (a checkpoint that does not load fails here)
    ablation_cfg = None
    if args.ablations is not None:
        try:
            ablation_cfg = load_preset(args.ablations)
        except ValueError as exc:
            fail(f"--ablations: {exc}")
    # what a saved episode must have been searched with to be reused (the base's fields outside the
    # grid change the uncertainties too); search_id_saved: as an episode file holds it (lists)
    search_id = {"grid": search, "base": base_name, "budget": args.budget, "seed": args.seed,
                 "ensemble": ensemble_names, "ablations": args.ablations, "true_error": args.true_error,
                 "colour_error": args.true_error and two_d, "baselines": args.baselines,
                 "feature_names": list(FEATURES) if args.features else None,
                 "psnr_targets": [args.psnr_views, args.psnr_pixels] if two_d else None}
    return Search(model, ids, two_d, base_name, base_cfg, search, grid, ensemble_names, ensemble, ablation_cfg, search_id)


def plan_episodes(args, s: Search) -> tuple[list[tuple], dict, list[tuple], list[str]]:
    """(every (object, init), the saved episodes this search reuses as they are, the work items
    (object, init, known decisions or None), the episodes --gains-from lacks)."""
    search_id_saved = json.loads(json.dumps(s.search_id))   # as an episode file holds it (lists)
    pairs = [(o, i) for o in s.ids for i in range(args.inits)]
    saved_of, todo, not_there = {}, [], []
    for oid, init in pairs:
        path = args.out / "episodes" / f"{oid}-{init}.json"
        saved = TUNE_EPISODE.read(read_json(path, "a saved tune episode"), path) if path.is_file() else None
        if saved is not None and all(saved.get(k) == v for k, v in search_id_saved.items()):   # (defaults: upgraded)
            saved_of[oid, init] = saved
            continue
        known = None
        earlier_path = None if args.gains_from is None else args.gains_from / "episodes" / f"{oid}-{init}.json"
        if saved is not None and same_trajectory(saved, search_id_saved):   # other records or grid: replayed
            known = known_decisions(saved, search_id_saved)
        elif earlier_path is not None and not earlier_path.is_file():   # a larger set than the earlier search's: measured
            not_there.append(f"{oid}-{init}")
        elif earlier_path is not None:
            earlier = TUNE_EPISODE.read(read_json(earlier_path, "a saved tune episode"), earlier_path)
            if (earlier.get("budget"), earlier["seed"]) != (args.budget, args.seed):
                fail(f"--gains-from {args.gains_from}: {oid}-{init} was searched with another --budget or --seed")
            if earlier["base"] not in (None, s.base_name):      # format 1 says nothing: the replay check decides
                fail(f"--gains-from {args.gains_from}: {oid}-{init} was searched on base {earlier['base']}, "
                     f"this search's base is {s.base_name}")
            known = known_decisions(earlier, search_id_saved)
        todo.append((oid, init, known))
    return pairs, saved_of, todo, not_there


def run_episodes(args, job: TuneJob, s: Search, todo: list[tuple], saved_of: dict) -> None:
    """Search the work items (here or on Ray), each episode written as it finishes."""
    if args.ray is not None:
        finished = ray_map(partial(TuneWorker, job), todo, args.workers, job.threads)
    else:
        worker = TuneWorker(job, s.model, s.ensemble)
        finished = ((item, worker(item)) for item in todo)
    try:
        for (oid, init, _), decisions_here in tqdm(finished, total=len(todo), desc="tune episodes", unit="ep"):
            saved_of[oid, init] = {**s.search_id, "decisions": decisions_here}
            write_json_atomic(args.out / "episodes" / f"{oid}-{init}.json", TUNE_EPISODE.stamp(saved_of[oid, init]))
            fault_point("item")
    except ReplayError as exc:
        fail(f"--gains-from {args.gains_from}: {exc}" if args.gains_from is not None else
             f"{args.out}: {exc}; searched with another checkpoint or data? Search into a new --out")
    except ClusterError as exc:
        fail(str(exc))


def tune_result(args, s: Search, decisions: list[dict], not_there: list[str]) -> tuple[dict, dict]:
    """(tune.json's record of the decisions, the grid settings of its error chain by name)."""
    grid, base_cfg, base_name, search, ids = s.grid, s.base_cfg, s.base_name, s.search, s.ids
    ensemble_names = s.ensemble_names
    sc = score(decisions, len(grid))
    order = np.argsort(sc["setting_gain"])[::-1]
    best = grid[int(order[0])]
    table = [{**grid[int(i)], "mean_gain": sc["setting_gain"][int(i)]} for i in order]
    base_index = grid_index(grid, base_cfg)
    result = {"base": base_name, "checkpoint": str(args.checkpoint), "split": args.split, "objects": len(ids),
              "inits": args.inits, "grid": search, "gains_from": None if args.gains_from is None else str(args.gains_from),
              "measured_not_in_gains_from": not_there,
              "decisions": sc["decisions"], "random_gain": sc["random_gain"],
              "oracle_gain": sc["oracle_gain"], "best": best, "best_gain": table[0]["mean_gain"],
              "base_gain": sc["setting_gain"][base_index] if base_index is not None else None,
              "named": {name: {"gain": g, "rank": 1 + int(sum(x > g for x in sc["setting_gain"]))}
                        for name, g in named_presets(grid, base_cfg, sc["setting_gain"]).items()},
              "held_out": held_out(decisions, len(grid), args.folds),
              "per_selection": per_selection(decisions, grid, int(order[0])), "table": table,
              "ensemble": ensemble_names, "epistemic": variant_table(decisions, "epistemic"),
              "ablations": args.ablations, "ablation": variant_table(decisions, "ablation"),
              "true_error": variant_table(decisions, "true_error"), "baseline": variant_table(decisions, "baseline"),
              "psnr": psnr_bounds(decisions)}
    chain_settings = {"best": int(order[0]), **{name: grid_index(grid, PRESETS[name]) for name in result["named"]}}
    result["error_chain"] = error_chain(decisions, grid, chain_settings)
    return result, chain_settings


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    s = open_search(args)
    if args.ray is not None and not args.dry_run:   # before --out is claimed: a cluster that is not there leaves nothing
        try:
            connect(args.ray, args.workers * (args.threads or default_threads(args.workers)))
        except ClusterError as exc:
            fail(str(exc))
    if not args.dry_run:   # (a dry run writes nothing)
        claim_output_folder(args.out, "--out")
        (args.out / "episodes").mkdir(parents=True, exist_ok=True)
    pairs, saved_of, todo, not_there = plan_episodes(args, s)
    job = TuneJob(TuneConfig.from_namespace(args), s.base_cfg, s.grid, s.ablation_cfg, s.ensemble_names, s.two_d)
    if args.dry_run:
        return dry_run(job, s.model, s.ensemble, todo, len(saved_of), args.workers, args.out)
    run_episodes(args, job, s, todo, saved_of)
    result, chain_settings = tune_result(args, s, [d for pair in pairs for d in saved_of[pair]["decisions"]], not_there)
    write_json_atomic(args.out / "tune.json", TUNE_RESULT.stamp(result))
    write_json_atomic(args.out / "preset.json", {"base": s.base_name, "values": result["best"]})
    print_result(args, s, result, chain_settings, not_there)
    return 0


def print_result(args, s: Search, result: dict, chain_settings: dict, not_there: list[str]) -> None:
    """The search's summary on the terminal: the bounds, the best settings, the named presets, the
    held-out gain, the per-step table and the variants' tables."""
    base_name, search, ensemble_names, grid, table, sc = s.base_name, s.search, s.ensemble_names, s.grid, result["table"], result
    base_text = "not on this grid" if result["base_gain"] is None else format(result["base_gain"], "+.4f")
    if not_there:
        print(f"--gains-from {args.gains_from}: {len(not_there)} episodes not there, measured ({', '.join(not_there[:3])}"
              f"{', ...' if len(not_there) > 3 else ''})")
    print(f"{sc['decisions']} decisions; mean IoU gain of the pick: random {sc['random_gain']:+.4f}, "
          f"oracle {sc['oracle_gain']:+.4f}, {base_name} {base_text}")
    if result["psnr"] is not None:
        print(f"mean PSNR gain of the pick (dB): random {result['psnr']['random_gain']:+.3f}, "
              f"oracle by PSNR {result['psnr']['oracle_gain']:+.3f}, oracle by IoU {result['psnr']['iou_oracle_gain']:+.3f}")
    print("best settings:")
    for row in table[:5]:
        print("  " + ", ".join(f"{k}={row[k]}" for k in search) + f": {row['mean_gain']:+.4f}")
    for name, row in result["named"].items():
        print(f"preset {name}: {row['gain']:+.4f} (rank {row['rank']} of {len(grid)})")
    if result["held_out"] is not None:
        h = result["held_out"]
        print(f"held out ({h['folds']} object folds, each picked by the best setting of the others): "
              f"{h['held_out_gain']:+.4f} (in-sample best {result['best_gain']:+.4f}, random {h['random_gain']:+.4f})")
    print("per selection (gain = mean IoU gain of the pick; rho = Spearman of uncertainty and gain per decision, mean):")
    print(f"{'step':>5}{'n':>4}{'random':>9}{'best':>9}{'best@step':>11}{'oracle':>9}{'rho best':>10}{'max rho@step':>14}")
    for r in result["per_selection"]:
        print(f"{r['step']:>5}{r['decisions']:>4}{r['random_gain']:>+9.4f}{r['chosen_gain']:>+9.4f}{r['best_gain_here']:>+11.4f}"
              f"{r['oracle_gain']:>+9.4f}{r['chosen_spearman']:>+10.3f}{r['best_spearman_here']:>+14.3f}")
    steps = [r["step"] for r in result["per_selection"]]
    for key, title in (("epistemic", f"ensemble of {1 + len(ensemble_names or [])} checkpoints, epistemic scores"),
                       ("ablation", f"ablations of {args.ablations}"),
                       ("baseline", "classical view scores"),
                       ("true_error", "picking the largest true view error (uses GT)")):
        if result[key] is not None:
            print(f"{title} (gain of the pick, all steps and per step; rho per step):")
            print_variant_table(result[key], steps)
    if result["error_chain"] is not None:
        print("uncertainty -> true view error -> IoU gain (Spearman per decision, mean):")
        names = list(chain_settings)
        print(f"{'step':>5}" + "".join(f"{'u(' + n + ') vs err':>22}" for n in names) + f"{'err vs gain':>13}")
        for r in result["error_chain"]:
            print(f"{r['step']:>5}" + "".join(f"{r[n + '_vs_error']:>+22.3f}" for n in names) + f"{r['error_vs_gain']:>+13.3f}")
    print(f"preset: {args.out / 'preset.json'} (nbv.run --preset {args.out / 'preset.json'})")


if __name__ == "__main__":
    sys.exit(main())
