"""Next-best-view benchmark: ``python -m nbv.run --data DIR --checkpoint CKPT --out RESULTS``.

For every object of the split and every initialisation, each policy starts from the same random
first view and acquires views up to the budget; every acquisition is a new Mitsuba capture at the
chosen pose (RGB + exact mask), the reconstruction is updated and its IoU measured (uniform points
seeded per object, labels from the exact inside test of the GT mesh). Finished episodes are
appended to episodes.csv atomically, so a re-run after a kill skips them. ``--policies`` also takes
policies of one's own, ``[NAME=]FILE.py:FUNCTION`` (nbv.user_policy); ``--field`` replaces the network
by the visual hull or a reconstruction of one's own (nbv.user_field).
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from common.cli import (
    check_writable_dir,
    fail,
    margin_arg,
    positive_int,
    shard_arg,
    shipped_path,
)
from common.io import append_rows, write_rows_atomic
from model.device import device_arg
from nbv.policies import CANDIDATES, POLICIES

FIELDS = ["object", "init", "policy", "step", "iou", "seconds", "x", "y", "z", "uncertainty",
          "candidate_uncertainty", "psnr"]   # psnr: 2D models only (empty for 3D)
CAPTURES_KEPT = 24  # one decision's candidates and the view chosen
MAX_BUDGET = 40  # the candidate pool (20 of 1000 draws, spaced) stays meaningful well below this


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m nbv.run", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=shipped_path("checkpoints/cpu3d.pt"))
    p.add_argument("--split", default="test", choices=("train", "val", "test", "all"))
    p.add_argument("--policies", default="candidate,gradient,random,even,odd,oracle",
                   help=f"comma-separated: {', '.join(POLICIES)}, or a policy of your own as [NAME=]FILE.py:FUNCTION "
                        "or [NAME=]MODULE:FUNCTION (nbv.user_policy; examples/policies.py)")
    p.add_argument("--inits", type=positive_int, default=10)
    p.add_argument("--budget", type=positive_int, default=5)
    p.add_argument("--out", type=Path, default=Path("results/nbv"))
    p.add_argument("--objects", type=positive_int)
    p.add_argument("--workers", type=positive_int, default=1,
                   help="worker processes sharing the cores; identical episodes for any W at equal --threads")
    p.add_argument("--threads", type=positive_int,
                   help="torch and Dr.Jit threads per process (default: torch's thread count / workers); runs with equal "
                        "threads per process give identical episodes for any --workers")
    p.add_argument("--device", type=device_arg, default="cpu",
                   help="where the network runs: cpu (the default: the numbers of docs/results.md), cuda or cuda:N "
                        "(float rounding differs there, so a run resumes only on the kind it started on); the "
                        "uncertainty renderer, captures and IoUs stay on the CPU")
    p.add_argument("--shard", type=shard_arg, default=(0, 1))
    p.add_argument("--preset", default=None, help="uncertainty preset (default: paper-3d, or paper-2d for a 2D checkpoint)")
    p.add_argument("--field", default="model",
                   help="the reconstruction the policies drive: model (the default: --checkpoint's network), visual-hull "
                        "(space carving of the exact masks, no checkpoint) or one of your own, FILE.py:FACTORY or "
                        "MODULE:FACTORY returning an nbv.fields.Field (nbv.user_field; examples/fields.py)")
    p.add_argument("--scorer", type=Path, default=None,
                   help="a learned view scorer (python -m nbv.learn): the candidate policies rank views by it "
                        "instead of the preset's uncertainty")
    p.add_argument("--grid", type=positive_int, default=32, help="fast-path grid resolution")
    p.add_argument("--band-grid", type=positive_int, default=None,
                   help="resolution of the grid that bands the IoU points and the oracle's screen (default: --grid's, "
                        "the decision grid); 16 takes 7%% off the default benchmark and moves IoUs by up to 4e-3 "
                        "(python -m benchmarks.iou --grid N measures it)")
    p.add_argument("--direct", action="store_true", help="query the network at every ray sample (slow path)")
    p.add_argument("--iou-points", type=positive_int, default=100000)
    p.add_argument("--iou-margin", type=margin_arg, default=0.3,
                   help="the band grid (--band-grid) labels IoU points whose grid cell is on one side of 0.5 by more than this; "
                        "the network the rest (0.5: the network at every point; python -m nbv.bench_iou measures the difference)")
    p.add_argument("--oracle-points", type=positive_int, default=20000, help="IoU points the oracle scores its finalists on")
    p.add_argument("--oracle-screen", type=margin_arg, default=0.3,
                   help="the oracle screens every candidate on the band of its points that the band grid cannot "
                        "decide by this margin and scores only the best --oracle-finalists on all its points "
                        "(0.5: every candidate on all points; python -m nbv.bench_oracle measures the difference)")
    p.add_argument("--oracle-finalists", type=positive_int, default=2)
    p.add_argument("--gradient-steps", type=positive_int, default=5)
    add_psnr_args(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--move-other-run", action="store_true",
                   help="when --out holds a run with other settings, rename it to OUT.old (never deleted) and start afresh")
    args = p.parse_args(argv)
    from nbv.user_policy import UserPolicyError, is_user_spec, parse_user_policy
    args.policy_list, args.user_policies = [], {}
    for spec in (s.strip() for s in args.policies.split(",")):
        if spec and not is_user_spec(spec):
            args.policy_list.append(spec)
        elif spec:
            try:
                user = parse_user_policy(spec, POLICIES)
            except UserPolicyError as exc:
                p.error(f"--policies: {exc}")
            args.user_policies[user.name] = user
            args.policy_list.append(user.name)
    unknown = [s for s in args.policy_list if s not in POLICIES and s not in args.user_policies]
    if unknown or not args.policy_list:
        p.error(f"--policies: unknown {', '.join(unknown) or '(empty)'}; choose from {', '.join(POLICIES)} "
                f"or give one of your own as [NAME=]FILE.py:FUNCTION")
    if len(set(args.policy_list)) != len(args.policy_list):
        p.error(f"--policies: {', '.join(sorted({n for n in args.policy_list if args.policy_list.count(n) > 1}))} given twice")
    if args.budget > MAX_BUDGET:
        p.error(f"--budget {args.budget}: at most {MAX_BUDGET} (20 candidates spaced apart among 1000 draws)")
    from nbv.user_field import FieldError, parse_field
    try:
        args.field_spec = parse_field(args.field)
    except FieldError as exc:
        p.error(str(exc))
    if args.field_spec is not None and args.direct and "gradient" in args.policy_list:
        p.error(f"--direct: the gradient policy needs the occupancy's gradient, which --field {args.field} need not have; "
                "drop --direct (the fast-path grid interpolates it differentiably)")
    return args


def add_psnr_args(p: argparse.ArgumentParser) -> None:
    """The PSNR targets of 2D models (Episode): nbv.run's metric, and nbv.tune's PSNR gains."""
    p.add_argument("--psnr-views", type=positive_int, default=5, help="2D models: dataset views rendered for PSNR")
    p.add_argument("--psnr-pixels", type=positive_int, default=200, help="2D models: random pixels per PSNR view")


class Episode:
    """Ground truth and capture of one object, shared by all its episodes."""

    def __init__(self, obj_dir: Path, iou_points: int, psnr_views: int = 0, psnr_pixels: int = 200):
        from render.capture import Capturer
        from render.dataset import capture_config_of
        from render.occupancy import points_inside, uniform_points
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
            from common.hashing import stable_seed
            from render.dataset import load_views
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
            from render import camera
            from render.capture import linear_to_srgb8
            c2w = camera.look_at(torch.as_tensor(position, dtype=torch.float64)).numpy()
            rgb = linear_to_srgb8(self.capturer.rgb(c2w, seed, spp or None))
            mask = self.capturer.geometry(c2w[None])["mask"][0]
            self._captures[key] = (rgb, mask, c2w.astype(np.float32))
            while len(self._captures) > CAPTURES_KEPT:
                self._captures.pop(next(iter(self._captures)))
        return self._captures[key]

    def psnr(self, field_, reuse: bool = True) -> float | str:
        """PSNR of the 2D model conditioned on the field's views over the target pixels ("" for 3D).
        A ModelField keeps the per-view features of the targets' samples across acquisitions
        (``reuse``; False: every view's features recomputed, the direct way: same numbers, tested)."""
        if not self.psnr_targets:
            return ""
        from model.render2d import psnr
        if reuse and hasattr(field_, "render_pixels_fixed"):
            pred = [field_.render_pixels_fixed(f"psnr-{i}", t, pix) for i, (t, pix, _) in enumerate(self.psnr_targets)]
        else:
            from model.inference import render_pixels
            rgb = np.stack([v["rgb"] for v in field_.views])
            c2w = np.stack([v["c2w"] for v in field_.views])
            pred = [render_pixels(field_.model, rgb, c2w, t, pix) for t, pix, _ in self.psnr_targets]
        return round(psnr(np.concatenate(pred), np.concatenate([g for _, _, g in self.psnr_targets])), 4)

    def iou(self, field_, n: int | None = None, grid_field=None, margin: float = 0.5) -> float:
        """IoU of ``field_`` > 0.5 on the first ``n`` points; with ``grid_field`` (a CachedField
        wrapping ``field_``) and ``margin`` < 0.5 only points near the surface go to the network."""
        from model.inference import iou
        pts = self.points[:n] if n else self.points
        if grid_field is not None and margin < 0.5:
            pred = grid_field.occupied(pts, margin, key=f"iou-{len(pts)}")[0].numpy()
        else:
            with torch.no_grad():
                pred = field_.occupancy_fixed(f"iou-{len(pts)}", pts).numpy() > 0.5
        return iou(pred, self.labels[: len(pts)])


def policy_rng(object_id: str, init: int, policy: str, seed: int) -> np.random.Generator:
    """The random stream of one episode's policy (distinct for every object, init and policy)."""
    from common.hashing import stable_seed
    return np.random.default_rng(stable_seed(object_id, init, policy, "policy", seed))


def first_position(object_id: str, init: int, seed: int) -> np.ndarray:
    """(3,) the random first view of (object, init), shared by every policy."""
    from common.hashing import stable_seed
    from render.camera import sphere_positions
    return sphere_positions(1, stable_seed(object_id, init, "first-view", seed))[0]


def capture_at(ep: "Episode", init: int, position, spp: int = 0):
    """The Mitsuba capture of ``position`` in an episode of ``init`` (seeded by object, init and pose;
    ``spp`` samples per pixel, 0: the dataset's)."""
    from common.hashing import stable_seed
    return ep.capture(position, stable_seed(ep.object_id, init, "capture", *np.round(position, 6)), spp)


def capture_all(ep: "Episode", init: int, positions, spp: int = 0) -> None:
    """Render (and keep) the captures of ``positions`` in a row: the oracle's prefetch."""
    for pos in positions:
        capture_at(ep, init, pos, spp)


def acquire(ep: "Episode", field_, init: int, position, spp: int = 0) -> None:
    """Capture the view at ``position`` into the field (``spp`` samples per pixel, 0: the dataset's)."""
    field_.add_view(*capture_at(ep, init, position, spp))


def measured_after_each(ep: "Episode", field_, init: int, positions, measure) -> list:
    """``measure()`` after acquiring each position in turn on the current reconstruction (each
    acquisition is undone before the next)."""
    out = []
    for pos in positions:
        acquire(ep, field_, init, pos)
        out.append(measure())
        field_.pop_view()
    return out


def iou_after_each(ep: "Episode", field_, base_field, init: int, positions, n_points: int) -> list[float]:
    """True IoU after acquiring each position in turn: the oracle's score and the IoU gain of candidates."""
    return measured_after_each(ep, field_, init, positions, lambda: ep.iou(base_field, n_points))


def oracle_band_screen(ep: "Episode", grid_field, base_field, init: int, n_points: int, margin: float,
                       spp: int = 0):
    """The oracle's screen for one decision: ``screen(position) -> IoU`` on the oracle's first
    ``n_points`` points, with the network asked only in the band that the current views' band grid
    (of ``grid_field``, a CachedField: its decision grid unless ``--band-grid``) cannot decide by
    ``margin`` (the points one more view is most likely to change) and the grid's sure labels elsewhere, given a capture of the position
    with ``spp`` samples per pixel (0: the dataset's). The band is found at the first call, inside
    the decision."""
    from model.inference import iou
    pts, labels = ep.points[:n_points], ep.labels[:n_points]
    band = []

    def screen(pos):
        if not band:
            band.extend(grid_field.band(pts, margin))
        sure_in, ask = band
        acquire(ep, grid_field, init, pos, spp)
        pred = sure_in.clone()
        if len(ask):
            pred[ask] = base_field.occupancy_fixed(f"oracle-band-{len(pts)}-{margin}", pts, ask) > 0.5
        grid_field.pop_view()
        return iou(pred.numpy(), labels)
    return screen


def run_episode(ep: Episode, init: int, policy: str, base_field, decision_field, cfg, args) -> list[dict]:
    from nbv.fields import CachedField
    from nbv.policies import decide
    rng = policy_rng(ep.object_id, init, policy, args.seed)
    first = first_position(ep.object_id, init, args.seed)
    decision_field.reset()  # (the base field too, when it is wrapped)
    acquired, rows = [], []

    def acquire_here(pos):
        acquire(ep, decision_field, init, pos)
        acquired.append(np.asarray(pos, dtype=np.float64))

    def oracle_score(pos):
        return iou_after_each(ep, decision_field, base_field, init, [pos], args.oracle_points)[0]

    grid_field = decision_field if isinstance(decision_field, CachedField) else None

    def measured_iou():  # the grid it builds is the one the next decision uses
        return ep.iou(base_field, grid_field=grid_field, margin=args.iou_margin)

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
    rows.append(_row(ep, init, policy, 1, iou1, 0.0, first, float("nan"), [], psnr1))
    for step in range(2, args.budget + 1):
        prebuilt = grid_field.fresh_grids() if grid_field is not None else {}  # built for the IoU just measured
        reads = dict(grid_field.reads) if grid_field is not None else {}
        screen = None
        if policy == "oracle" and grid_field is not None and oracle_screening(args)["oracle_finalists"]:
            screen = oracle_band_screen(ep, grid_field, base_field, init, args.oracle_points, args.oracle_screen)
        d = decide(policy, decision_field, np.array(acquired), rng, cfg.for_selection(step - 1),
                   score_fn=oracle_score, gradient_steps=args.gradient_steps, screen_fn=screen,
                   finalists=args.oracle_finalists, prefetch=lambda cands: capture_all(ep, init, cands),
                   scorer=getattr(args, "view_scorer", None), user=getattr(args, "user_policies", {}).get(policy))
        seconds = d.seconds + sum(s for n, s in prebuilt.items() if grid_field.reads[n] > reads[n])
        # (a grid built before the decision and read by it: its cost is the decision's)
        if step == 2 and grid_field is not None and set(grid_field.fresh_grids()) - set(prebuilt):
            ep.first_state = (init, decision_field.snapshot(), iou1, psnr1)  # share the grid it built too
        acquire_here(d.position)
        rows.append(_row(ep, init, policy, step, measured_iou(), seconds, d.position, d.uncertainty,
                         d.candidate_uncertainty.tolist(), ep.psnr(base_field)))
    return rows


class EpisodeRunner:
    """Runs (object, init, policy) episodes, keeping the last object's Episode (GT, capturer)."""

    def __init__(self, args, cfg, two_d: bool, model):
        from nbv.fields import CachedField, ModelField
        from nbv.user_field import make_field
        self.args, self.cfg, self.two_d = args, cfg, two_d
        spec = getattr(args, "field_spec", None)
        self.base = ModelField(model) if spec is None else make_field(spec)
        self.decision_field = self.base if args.direct else CachedField(self.base, args.grid, band_resolution=args.band_grid)
        self.current: Episode | None = None

    def __call__(self, task: tuple[str, int, str]) -> list[dict]:
        oid, init, policy = task
        a = self.args
        if self.current is None or self.current.object_id != oid:
            self.current = Episode(a.data / "objects" / oid, a.iou_points, a.psnr_views if self.two_d else 0,
                                   a.psnr_pixels)
        return run_episode(self.current, init, policy, self.base, self.decision_field, self.cfg, a)


_WORKER: EpisodeRunner | None = None


def set_threads(n: int) -> None:
    """Threads of this process for torch and Dr.Jit. (Gradient-policy iterates amplify float
    rounding, which depends on the thread count; other policies do not notice.)"""
    torch.set_num_threads(n)
    from render.backend import mitsuba
    mitsuba()
    import drjit as dr
    dr.set_thread_count(n)


def _init_worker(args, cfg, two_d: bool, threads: int) -> None:
    """Pool initialiser: die with the parent, share the cores, load the model once."""
    global _WORKER
    try:  # Linux: a SIGKILLed parent takes its workers with it (PR_SET_PDEATHSIG)
        import ctypes
        import signal
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)
    except OSError:
        pass
    set_threads(threads)
    model = None
    if getattr(args, "field_spec", None) is None:
        from model.checkpoint import load_model
        from model.device import resolve_device
        model = load_model(args.checkpoint)[0].to(resolve_device(args.device))
    _WORKER = EpisodeRunner(args, cfg, two_d, model)


def _run_in_worker(task):
    return _WORKER(task)


def _row(ep, init, policy, step, iou, seconds, pos, u, cand_u, psnr) -> dict:
    return {"object": ep.object_id, "init": init, "policy": policy, "step": step, "iou": round(iou, 6),
            "seconds": round(seconds, 4), "x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2]),
            "uncertainty": u, "candidate_uncertainty": json.dumps([round(float(v), 6) for v in cand_u]), "psnr": psnr}


def read_episodes(path: Path, budget: int) -> list[dict]:
    """Rows of complete episodes only (a torn last write is dropped); the file is rewritten clean."""
    if not path.is_file():
        return []
    text = path.read_text()
    header = text.split("\n", 1)[0].strip()
    if header != ",".join(FIELDS):
        raise ValueError(f"{path}: written by another version of nbv.run (columns differ); use a new --out folder")
    torn = not text.endswith("\n")  # a write cut short: its last line is incomplete
    if torn:
        text = text[: text.rfind("\n") + 1]
    rows = [r for r in csv.DictReader(io.StringIO(text, newline="")) if r.get("psnr") is not None and r["step"]]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["object"], r["init"], r["policy"]), []).append(r)
    complete = [r for g in groups.values() if sorted(int(x["step"]) for x in g) == list(range(1, budget + 1)) for r in g]
    if torn or len(complete) != len(rows):
        write_rows_atomic(path, complete, FIELDS)
    return complete


RESUME_KEYS = ("dataset_checksum", "checkpoint_sha256", "field", "device", "preset", "uncertainty", "scorer", "grid", "band_grid", "direct",
               "iou_points", "iou_margin", "oracle_points", "oracle_screen", "oracle_finalists", "seed", "gradient_steps", "psnr_views", "budget")
# settings that config.json files of older runs do not record (they ran the exact oracle and banded
# the IoU on the decision grid)
LEGACY_RUN = {"field": None, "device": "cpu", "band_grid": None, "oracle_points": 20000, "iou_margin": 0.5, "oracle_screen": 0.5, "oracle_finalists": None}


def oracle_screening(args) -> dict:
    """How the oracle screens, as recorded in config.json: one spelling for "no screening" (the exact
    oracle: margin 0.5, as many finalists as candidates, or the direct path, which has no grid)."""
    if args.oracle_screen < 0.5 and args.oracle_finalists < CANDIDATES and not args.direct:
        return {"oracle_screen": args.oracle_screen, "oracle_finalists": args.oracle_finalists}
    return {"oracle_screen": 0.5, "oracle_finalists": None}


def _check_same_run(path: Path, new: dict, move_aside: bool = False) -> None:
    """A folder is resumed only by the same run: settings that change results must match. With
    ``move_aside`` a folder of another run is renamed (OUT.old, OUT.old-2, ...) and OUT started afresh."""
    if not path.is_file():
        return
    try:
        old = json.loads(path.read_text())
    except json.JSONDecodeError:
        return  # never written whole; nothing to protect
    old = {**LEGACY_RUN, **old}
    new_json = json.loads(json.dumps(new, default=str))
    differ = [k for k in RESUME_KEYS if old.get(k) != new_json.get(k)]
    if differ and not move_aside:
        fail(f"{path.parent}: holds a run with different {', '.join(differ)}; use a new --out folder "
             f"(or --move-other-run)")
    if differ:
        out = path.parent
        aside, k = out.with_name(out.name + ".old"), 1
        while aside.exists():
            k += 1
            aside = out.with_name(f"{out.name}.old-{k}")
        out.rename(aside)
        out.mkdir()
        print(f"{out}: held a run with different {', '.join(differ)}; moved it to {aside}", file=sys.stderr)


def _policies_so_far(path: Path, policies: list[str]) -> list[str]:
    """The folder's policies after this run: those of earlier runs into it, then the new ones."""
    try:
        old = json.loads(path.read_text()).get("policies", []) if path.is_file() else []
    except json.JSONDecodeError:
        old = []
    return list(dict.fromkeys([*old, *policies]))


def base_field_factory(model, spec):
    """A function making fresh base fields: the model's, or those of a --field (nbv.user_field.FieldSpec)."""
    from nbv.fields import ModelField
    from nbv.user_field import make_field
    return (lambda: ModelField(model)) if spec is None else (lambda: make_field(spec))


def run_tasks(todo: list[tuple], args, cfg, two_d: bool, model, threads: int, episodes_path: Path, bar) -> None:
    """Every (object, init, policy) episode of ``todo``, each appended to episodes.csv as it finishes."""
    if args.workers == 1:
        set_threads(threads)
        runner = EpisodeRunner(args, cfg, two_d, model)
        for task in todo:
            append_rows(episodes_path, runner(task), FIELDS)
            bar.update(1)
    elif todo:
        import multiprocessing as mp
        with mp.get_context("spawn").Pool(args.workers, _init_worker, (args, cfg, two_d, threads)) as pool:
            # tasks stay in object order, so a worker mostly keeps its Episode between tasks
            for rows in pool.imap_unordered(_run_in_worker, todo):
                append_rows(episodes_path, rows, FIELDS)     # one writer: the parent
                bar.update(1)


def _user_policies_so_far(path: Path, policies: list) -> dict:
    """config.json's record of the policies of one's own (nbv.user_policy.record) after this run: those of
    earlier runs into the folder, then the new ones; exits if one of ``policies`` ran there with other code."""
    from nbv.user_policy import UserPolicyError, check_same_code, record
    try:
        old = json.loads(path.read_text()).get("user_policies") or {} if path.is_file() else {}
    except json.JSONDecodeError:
        old = {}
    try:
        check_same_code(old, policies, path.parent)
    except UserPolicyError as exc:
        fail(str(exc))
    return {**old, **record(policies)}


def main(argv=None) -> int:
    args = parse_args(argv)
    args.view_scorer = None
    if args.scorer is not None:
        from nbv.scorer import ScorerError, load_scorer
        try:
            args.view_scorer = load_scorer(args.scorer)
        except ScorerError as exc:
            fail(f"--scorer {exc}")
    from common.hashing import sha256
    from model.cli import open_checkpoint_and_split, open_split
    from nbv.uncertainty import resolve_preset
    if args.field_spec is None:
        model, state, ids, manifest = open_checkpoint_and_split(args.checkpoint, args.data, args.split, args.objects)
    else:   # a field that is not the network: no checkpoint is opened
        model, state, (ids, manifest) = None, {}, open_split(args.data, args.split, args.objects)
        from nbv.user_field import FieldError, make_field
        try:
            make_field(args.field_spec)   # a factory that fails does so before anything is written
        except FieldError as exc:
            fail(str(exc))
        if args.device.startswith("cuda"):
            fail(f"--device {args.device}: only the model (--field model) runs on a GPU; --field {args.field} runs on the CPU")
    from model.device import describe, resolve_or_fail
    device = resolve_or_fail(args.device)
    if model is not None:
        model.to(device)
    two_d = state.get("supervision", "3d") == "2d"
    if args.view_scorer is not None and args.view_scorer.uses_imagined:
        if model is None or not model.cfg.colour_head:
            fail(f"--scorer {args.scorer}: it weights imagined views, which need a checkpoint with a colour head "
                 f"(2D); {args.checkpoint} has none")
        if args.direct:
            fail(f"--scorer {args.scorer}: it weights imagined views, which need the fast-path grid (drop --direct)")
    try:
        preset, cfg = resolve_preset(args.preset, state)
    except ValueError as exc:
        fail(str(exc))
    check_writable_dir(args.out, "--out")
    shard_i, shard_n = args.shard
    ids = [oid for k, oid in enumerate(ids) if k % shard_n == shard_i]
    episodes_path = args.out / "episodes.csv"
    run_config = {
        "data": str(args.data), "dataset_checksum": manifest["checksum"], "checkpoint": str(args.checkpoint) if model is not None else None,
        "checkpoint_sha256": sha256(args.checkpoint) if model is not None else None, "device": device.type, "device_name": describe(device),
        "split": args.split, "policies": args.policy_list, "inits": args.inits,
        "budget": args.budget, "preset": preset, "uncertainty": {k: v for k, v in vars(cfg).items()},
        "scorer": None if args.view_scorer is None else args.view_scorer.digest(),
        "scorer_file": None if args.scorer is None else str(args.scorer),
        "grid": args.grid, "band_grid": None if args.direct or args.band_grid in (None, args.grid) else args.band_grid,
        "direct": args.direct, "iou_points": args.iou_points, "iou_margin": args.iou_margin, "oracle_points": args.oracle_points,
        **oracle_screening(args), "seed": args.seed, "supervision": "2d" if two_d else "3d",
        "gradient_steps": args.gradient_steps, "psnr_views": args.psnr_views if two_d else 0}
    if args.field_spec is not None:   # (runs of the model record no "field": their configs stay as they were)
        run_config["field"] = args.field_spec.record()
    _check_same_run(args.out / "config.json", run_config, args.move_other_run)
    run_config["policies"] = _policies_so_far(args.out / "config.json", args.policy_list)
    user_policies = _user_policies_so_far(args.out / "config.json", list(args.user_policies.values()))
    if user_policies:
        run_config["user_policies"] = user_policies
    try:
        done = {(r["object"], int(r["init"]), r["policy"]) for r in read_episodes(episodes_path, args.budget)}
    except ValueError as exc:
        fail(str(exc))
    todo = [(oid, i, p) for oid in ids for i in range(args.inits) for p in args.policy_list if (oid, i, p) not in done]
    (args.out / "config.json").write_text(json.dumps(run_config, indent=1, default=str))
    from tqdm import tqdm
    bar = tqdm(total=len(todo), desc="episodes", unit="ep", dynamic_ncols=True)
    start = time.time()
    threads = args.threads or max(1, torch.get_num_threads() // args.workers)  # honours OMP_NUM_THREADS
    from nbv.plugin import PluginError
    try:
        run_tasks(todo, args, cfg, two_d, model, threads, episodes_path, bar)
    except PluginError as exc:   # a policy or field of one's own failed: the finished episodes stay
        bar.close()
        fail(str(exc))
    bar.close()
    from nbv.report import chosen_views_grid, summarise_run
    summary = summarise_run(args.out, args.budget)
    try:
        chosen_views_grid(args.out, args.data, base_field_factory(model, args.field_spec), mesh_resolution=args.grid)
    except PluginError as exc:
        fail(str(exc))
    print(summary["tables"])
    print(f"{len(todo)} episodes in {time.time() - start:.0f} s ({len(done)} already done); results in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
