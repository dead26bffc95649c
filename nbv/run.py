"""Next-best-view benchmark: ``python -m nbv.run --data DIR --checkpoint CKPT --out RESULTS``.

For every object of the split and every initialisation, each policy starts from the same random
first view and acquires views up to the budget; every acquisition is a new Mitsuba capture at the
chosen pose (RGB + exact mask), the reconstruction is updated and its IoU measured (uniform points
seeded per object, labels from the exact inside test of the GT mesh). Finished episodes are
appended to episodes.csv atomically, so a re-run after a kill skips them. ``--policies`` also takes
policies of one's own, ``[NAME=]FILE.py:FUNCTION`` (nbv.policies.user); ``--field`` replaces the network
by the visual hull or a reconstruction of one's own (nbv.fields.user); ``--acquire`` the Mitsuba
captures by a capture of one's own (nbv.episodes.acquisition.UserAcquisition).

``--sequences DIR`` runs the paper's CO3D protocol on recorded, posed sequences (CO3D v2 or
transforms.json; ``python -m render.build_sequences`` makes CO3D-like ones): the views are picked
from each sequence's frames (nbv.episodes.acquisition.FramePool), 10 evenly spaced frames are held out, and
the metric is the 2D model's PSNR on them after each view.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch
from tqdm import tqdm

from common.cli import (
    add_ray_arg,
    claim_output_folder,
    command,
    fail,
    margin_arg,
    positive_int,
    shard_arg,
    shipped_path,
)
from common.cluster import ClusterError, connect
from common.hashing import sha256
from common.io import write_text_atomic
from common.plugin import PluginError
from model.cli import open_checkpoint, open_checkpoint_and_split, open_sequences, open_split
from model.device import describe, device_arg, resolve_or_fail
from nbv.episodes.acquisition import AcquisitionError, UserAcquisition
from nbv.episodes.episode import EpisodeRunner, base_field_factory, default_threads, run_tasks, set_threads
from nbv.episodes.run_config import POOL_CANDIDATES, POOL_POLICIES, SCORED, RunConfig, RunConfigError, add_psnr_args
from nbv.fields.user import FieldError, make_field
from nbv.policies.builtin import CANDIDATES, GRADIENT_NEEDS_POSES, POLICIES
from nbv.results.figures import chosen_views_grid
from nbv.results.run_folder import read_episodes, repair_episodes
from nbv.results.summary import summarise_run
from nbv.results.view3d import episode_figure
from nbv.scoring.scorer import SHIPPED_SCORERS, ScorerError, load_scorer
from nbv.scoring.uncertainty import resolve_preset
from render.dataset import SPLITS, object_dir
from render.sequences import FORMATS as SEQUENCE_FORMATS

DEFAULT = RunConfig()
"""The flags' defaults are the RunConfig's."""
POOL_PRESET = "paper-co3d"
"""candidate's uncertainty on recorded frames: the paper's CO3D setting, silhouette only, lambda_s 0.5."""


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m nbv.run", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=DEFAULT.data, help="dataset folder (python -m render.build_abc)")
    p.add_argument("--checkpoint", type=Path, default=shipped_path(str(DEFAULT.checkpoint)),
                   help="the network's checkpoint (python -m model.train; shipped: checkpoints/cpu3d.pt, cpu2d.pt)")
    p.add_argument("--split", default=DEFAULT.split, choices=(*SPLITS, "all"), help="the objects to run on")
    p.add_argument("--sequences", type=Path, default=None,
                   help="recorded posed sequences instead of --data: a CO3D v2 root (or category) or transforms.json "
                        "folders (python -m render.build_sequences); the views are the frames, 10 held out for PSNR; "
                        "needs a 2D checkpoint")
    p.add_argument("--sequence-format", choices=("auto", *SEQUENCE_FORMATS), default="auto",
                   help="read --sequences as this layout (default auto: CO3D where there is any, else each capture "
                        "folder's transforms.json, COLMAP sparse model or Blender transforms_train.json)")
    p.add_argument("--carve", action="store_true",
                   help="set the network's occupancy to 0 outside the visual hull of the acquired views' exact masks "
                        "(a post-process of --field model, recorded in config.json; compare it with a run without)")
    p.add_argument("--policies", default=None,
                   help=f"comma-separated: {', '.join(POLICIES)}, or a policy of your own as [NAME=]FILE.py:FUNCTION "
                        "or [NAME=]MODULE:FUNCTION (nbv.policies.user; examples/policies.py); default "
                        f"{','.join(DEFAULT.policies)}, and {','.join(POOL_POLICIES)} on --sequences")
    p.add_argument("--candidates", type=positive_int, default=None,
                   help=f"candidates per decision of candidate, fvs and the oracle (default {CANDIDATES}, "
                        f"{POOL_CANDIDATES} on --sequences: the paper's)")
    p.add_argument("--acquire", default=None, metavar="FILE.py:FACTORY",
                   help="capture views with code of your own instead of Mitsuba (a robot arm, a turntable): "
                        "FACTORY(object_id, object_dir, init, seed) returns an object with capture(position) "
                        "(nbv.episodes.acquisition.UserAcquisition; examples/acquisition.py)")
    p.add_argument("--inits", type=positive_int, default=DEFAULT.inits, help="first views (initialisations) per object")
    p.add_argument("--budget", type=positive_int, default=DEFAULT.budget, help="views per episode, the first one included")
    p.add_argument("--out", type=Path, default=DEFAULT.out,
                   help="results folder: episodes.csv, config.json, summary.json, tables.txt, per_object.csv, plots")
    p.add_argument("--objects", type=positive_int, help="only the first N objects of the split")
    p.add_argument("--workers", type=positive_int, default=DEFAULT.workers,
                   help="worker processes sharing the cores; identical episodes for any W at equal --threads")
    add_ray_arg(p, "episodes", "--data and --checkpoint")
    p.add_argument("--threads", type=positive_int,
                   help="torch and Dr.Jit threads per process (default: torch's thread count / workers); runs with equal "
                        "threads per process give identical episodes for any --workers")
    p.add_argument("--device", type=device_arg, default=DEFAULT.device,
                   help="where the network runs: cpu (the default: the numbers of docs/results.md), cuda or cuda:N "
                        "(float rounding differs there, so a run resumes only on the kind it started on); the "
                        "uncertainty renderer, captures and IoUs stay on the CPU")
    p.add_argument("--shard", type=shard_arg, default=DEFAULT.shard, help="I/N: only objects with index %% N == I")
    p.add_argument("--preset", default=None, help="uncertainty preset (default: paper-3d, or paper-2d for a 2D checkpoint, "
                                                  "paper-co3d on --sequences)")
    p.add_argument("--field", default=DEFAULT.field,
                   help="the reconstruction the policies drive: model (the default: --checkpoint's network), visual-hull "
                        "(space carving of the exact masks, no checkpoint) or one of your own, FILE.py:FACTORY or "
                        "MODULE:FACTORY returning an nbv.fields.builtin.Field (nbv.fields.user; examples/fields.py)")
    p.add_argument("--scorer", type=Path, default=None,
                   help="a learned view scorer (python -m nbv.learn): candidate and candidate+scorer rank views by it "
                        "instead of the preset's uncertainty (default: candidate ranks by the uncertainty, candidate+scorer "
                        "by the shipped scorer of the checkpoint's supervision, checkpoints/view-scorer[-2d].json)")
    p.add_argument("--grid", type=positive_int, default=DEFAULT.grid, help="fast-path grid resolution")
    p.add_argument("--band-grid", type=positive_int, default=None,
                   help="resolution of the grid that bands the IoU points and the oracle's screen (default: --grid's, "
                        "the decision grid); 16 takes 7%% off the default benchmark and moves IoUs by up to 4e-3 "
                        "(python -m benchmarks.iou --grid N measures it)")
    p.add_argument("--direct", action="store_true", help="query the network at every ray sample (slow path)")
    p.add_argument("--iou-points", type=positive_int, default=DEFAULT.iou_points, help="uniform points of the IoU")
    p.add_argument("--iou-margin", type=margin_arg, default=DEFAULT.iou_margin,
                   help="the band grid (--band-grid) labels IoU points whose grid cell is on one side of 0.5 by more than this; "
                        "the network the rest (0.5: the network at every point; python -m benchmarks.iou measures "
                        "the difference)")
    p.add_argument("--oracle-points", type=positive_int, default=DEFAULT.oracle_points,
                   help="IoU points the oracle scores its finalists on")
    p.add_argument("--oracle-screen", type=margin_arg, default=DEFAULT.oracle_screen,
                   help="the oracle screens every candidate on the band of its points that the band grid cannot "
                        "decide by this margin and scores only the best --oracle-finalists on all its points "
                        "(0.5: every candidate on all points; python -m benchmarks.oracle measures the difference)")
    p.add_argument("--oracle-finalists", type=positive_int, default=DEFAULT.oracle_finalists,
                   help="candidates the oracle scores on all its points after the screen")
    p.add_argument("--gradient-steps", type=positive_int, default=DEFAULT.gradient_steps,
                   help="Adam steps of the gradient policy")
    add_psnr_args(p)
    p.add_argument("--seed", type=int, default=DEFAULT.seed, help="seed mixed into every first view, draw and capture")
    p.add_argument("--dry-run", action="store_true",
                   help="write nothing: time one episode of each policy on the first object still to run, then print the "
                        "episodes to run and the hours they will take here and per worker core")
    p.add_argument("--move-other-run", action="store_true",
                   help="when --out holds a run with other settings, rename it to OUT.old (never deleted) and start afresh")
    args = p.parse_args(argv)
    try:
        args.run = RunConfig.from_namespace(args)
    except RunConfigError as exc:
        p.error(str(exc))
    return args


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    view_scorer = None
    if args.scorer is not None:
        try:
            view_scorer = load_scorer(args.scorer)
        except ScorerError as exc:
            fail(f"--scorer {exc}")
    run = replace(args.run, view_scorer=view_scorer)
    run, model, state, ids, manifest = open_inputs(run)
    if run.acquire is not None:   # a factory that fails does so before anything is written
        try:
            views = UserAcquisition(run.acquire, ids[0], object_dir(run.data, ids[0]), 0, run.seed)
        except AcquisitionError as exc:
            fail(str(exc))
        if "gradient" in run.policies and not views.on_demand:
            fail(f"--policies gradient with --acquire {run.acquire.spec}: {GRADIENT_NEEDS_POSES} (its on_demand is False)")
    device = resolve_or_fail(run.device)
    if model is not None:
        model.to(device)
    two_d = state.get("supervision", "3d") == "2d"
    scorer_path = run.scorer or shipped_path(SHIPPED_SCORERS["2d" if two_d else "3d"])
    if SCORED in run.policies:
        try:
            run = replace(run, policy_scorer=view_scorer or load_scorer(scorer_path))
        except ScorerError as exc:
            fail(f"{SCORED}: {exc}")
    for scorer in (view_scorer, run.policy_scorer):
        if scorer is not None and scorer.uses_imagined:
            if model is None or not model.cfg.colour_head:
                fail(f"scorer {scorer_path}: it weights imagined views, which need a checkpoint with a colour head "
                     f"(2D); {run.checkpoint} has none")
            if run.direct:
                fail(f"scorer {scorer_path}: it weights imagined views, which need the fast-path grid (drop --direct)")
    try:
        preset, cfg = resolve_preset(run.preset or (POOL_PRESET if run.sequences is not None else None), state)
    except ValueError as exc:
        fail(str(exc))
    shard_i, shard_n = run.shard
    ids = [oid for k, oid in enumerate(ids) if k % shard_n == shard_i]
    if args.dry_run:   # before --out is created: a dry run writes nothing
        return dry_run(run, cfg, two_d, model, ids)
    if run.ray is not None:   # before --out is claimed: a cluster that is not there leaves nothing
        try:
            connect(run.ray, run.workers * (run.threads or default_threads(run.workers)))
        except ClusterError as exc:
            fail(str(exc))
    claim_output_folder(run.out, "--out")
    episodes_path = run.out / "episodes.csv"
    record = run.record(dataset_checksum=manifest["checksum"],
                        checkpoint_sha256=sha256(run.checkpoint) if model is not None else None,
                        device=device.type, device_name=describe(device), preset=preset,
                        uncertainty=dict(vars(cfg)), two_d=two_d)
    record = run.resume_record(record)
    try:
        done = {(r["object"], int(r["init"]), r["policy"]) for r in repair_episodes(episodes_path, run.budget)}
    except ValueError as exc:
        fail(str(exc))
    todo = [(oid, i, p) for oid in ids for i in range(run.inits) for p in run.policies if (oid, i, p) not in done]
    write_text_atomic(run.out / "config.json", json.dumps(record, indent=1, default=str))
    bar = tqdm(total=len(todo), desc="episodes", unit="ep", dynamic_ncols=True)
    start = time.time()
    threads = run.threads or default_threads(run.workers)
    try:
        run_tasks(todo, run, cfg, two_d, model, threads, episodes_path, bar)
    except (PluginError, ClusterError) as exc:   # code of one's own or the cluster failed: finished episodes stay
        bar.close()
        fail(str(exc))
    bar.close()
    summary = summarise_run(run.out, run.budget)
    if run.sequences is None:    # (the figures show the objects' meshes, which recorded sequences lack)
        fresh_field, meshes = base_field_factory(model, run.field_spec, run.carve), {}
        try:
            chosen_views_grid(run.out, run.data, fresh_field, mesh_resolution=run.grid, meshes=meshes)
            figure = episode_figure(run.out, run.data, fresh_field, mesh_resolution=run.grid, meshes=meshes)
        except PluginError as exc:
            fail(str(exc))
        write_text_atomic(run.out / "episode3d.json", figure.to_json())
    print(summary["tables"])
    print(f"{len(todo)} episodes in {time.time() - start:.0f} s ({len(done)} already done); results in {run.out}")
    return 0


def open_inputs(run: RunConfig) -> tuple[RunConfig, object, dict, list[str], dict]:
    """(the run with what its inputs fix, the network or None, its checkpoint state, the object ids,
    the dataset's manifest) of the run's inputs: recorded sequences and a 2D checkpoint, a dataset and
    the checkpoint, or a dataset and a field of one's own (no checkpoint opened). One-line exits for
    inputs that cannot be used, before anything is written."""
    if run.sequences is not None:
        model, state = open_checkpoint(run.checkpoint)
        if state.get("supervision", "3d") != "2d":
            fail(f"--sequences: the metric is PSNR, which needs a 2D checkpoint (colour head); {run.checkpoint} is 3D "
                 "(shipped: checkpoints/cpu2d-sequences.pt)")
        refs, checksum = open_sequences(run.sequences, run.split, run.objects, run.sequence_format)
        ids, manifest = [r.name for r in refs], {"checksum": checksum}
        run = replace(run, sequence_resolution=int(model.cfg.resolution))
    elif run.field_spec is None:
        model, state, ids, manifest = open_checkpoint_and_split(run.checkpoint, run.data, run.split, run.objects)
    else:   # a field that is not the network: no checkpoint is opened
        model, state, (ids, manifest) = None, {}, open_split(run.data, run.split, run.objects)
        try:
            make_field(run.field_spec)   # a factory that fails does so before anything is written
        except FieldError as exc:
            fail(str(exc))
        if run.device.startswith("cuda"):
            fail(f"--device {run.device}: only the model (--field model) runs on a GPU; --field {run.field} runs on the CPU")
    return run, model, state, ids, manifest


def dry_run(run: RunConfig, cfg, two_d: bool, model, ids: list[str]) -> int:
    """``--dry-run``: the episodes still to run (those in --out's episodes.csv are done), one of each policy
    timed on the first object, and the cost: hours on this machine with --workers, and per worker core."""
    done = {(r["object"], int(r["init"]), r["policy"]) for r in read_episodes(run.out / "episodes.csv", run.budget)}
    todo = [(oid, i, p) for oid in ids for i in range(run.inits) for p in run.policies if (oid, i, p) not in done]
    if not todo:
        print(f"{run.out}: nothing to run ({len(done)} episodes done)")
        return 0
    set_threads(run.threads or torch.get_num_threads())
    runner = EpisodeRunner(run, cfg, two_d, model)
    first = todo[0][0]
    runner((first, 0, run.policies[0]))   # (the object's ground truth and grids: loaded once, not timed)
    seconds = {}
    for policy in run.policies:
        start = time.perf_counter()
        runner((first, 0, policy))
        seconds[policy] = time.perf_counter() - start
    lines = [f"{'policy':<22}{'episodes':>9}{'s/episode':>11}{'core-hours':>12}"]
    for policy in run.policies:
        n = sum(p == policy for _, _, p in todo)
        lines.append(f"{policy:<22}{n:>9}{seconds[policy]:>11.1f}{n * seconds[policy] / 3600:>12.2f}")
    total = sum(seconds[p] for _, _, p in todo) / 3600
    lines.append(f"{'all':<22}{len(todo):>9}{'':>11}{total:>12.2f}")
    print("\n".join(lines))
    print(f"dry run: {len(todo)} episodes to run ({len(done)} done) of {len(ids)} objects; timed on {first} with "
          f"{run.threads or torch.get_num_threads()} thread(s): about {total:.2f} h with one worker, "
          f"{total / run.workers:.2f} h with --workers {run.workers}; nothing written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
