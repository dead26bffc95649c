"""Train a shipped checkpoint again from scratch: ``python -m model.recipe cpu3d``.

Each shipped network (``checkpoints/cpu3d.pt``, ``cpu2d.pt``, ``cpu2d-sequences.pt``) was trained in
stages, each starting from the best checkpoint of the one before, some on more data than the last.
A recipe lists those stages with their recorded ``model.train`` arguments and runs them in order,
each in its own folder ``OUT/<stage>``, building each dataset before the first stage that needs it
(``render.build_abc`` / ``render.build_sequences``, which skip what is complete). Stopping it
anywhere loses at most one validation interval: run the same command again and it resumes the
stage it was in (``model.train --resume``, also after a stage's time limit) and skips the stages
that ended (their ``train.json`` says how).

It ends with ``OUT/<recipe>.pt`` (the last stage's best checkpoint, chosen on validation only) and
``OUT/<recipe>.json``: every stage's command, best validation score, wall minutes and datasets
next to those recorded for the shipped checkpoint. The result is the same schedule on the same
data, not the same bits: renders differ bit-wise between CPUs (the dataset checksums say whether
they did here) and float sums with the thread count. ``--dry-run`` prints the plan and the expected
hours; ``--list`` every recipe.
"""
from __future__ import annotations

import argparse
import csv
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from string import Formatter

from common.cli import claim_output_folder, command, fail, positive_int, shipped_path
from common.files import read_json, reading
from common.io import write_bytes_atomic, write_json_atomic
from model.records import read_train_record


@dataclass(frozen=True)
class Dataset:
    """A dataset a recipe trains on: where it goes under ``--data-root`` and the command that builds it."""
    folder: str
    build: tuple[str, ...]   # module and arguments, without --out
    minutes: float           # wall minutes to build it on the 2-core EPYC (estimated where the comment says)


@dataclass(frozen=True)
class Stage:
    """One ``model.train`` run; ``{name}`` in ``train`` is the folder of the recipe's dataset ``name``."""
    name: str
    train: tuple[str, ...]   # model.train arguments, without --out, --init, --resume, --threads
    minutes: float           # wall minutes: of this recipe's run of it where one was measured, else of the recorded run
    threads: int             # the torch threads of that run
    recorded_best: float     # its best validation score (mean IoU, or PSNR for 2D)
    recorded_step: int       # the step of that score


@dataclass(frozen=True)
class Recipe:
    name: str
    checkpoint: str          # the shipped checkpoint it trains again
    datasets: dict[str, Dataset]
    stages: tuple[Stage, ...]
    starts_from: str | None = None   # a recipe whose result is the first stage's --init
    # model.train flags added to every stage: the recipe trains a candidate successor of ``checkpoint`` on
    # its schedule and data (its stages' recorded scores are then those of ``checkpoint``, for comparison)
    levers: tuple[str, ...] = ()

    def train_args(self, stage: Stage, data_root: Path) -> list[str]:
        """The stage's recorded ``model.train`` arguments with its datasets' folders under ``data_root``
        (and the recipe's levers)."""
        folders = {key: str(data_root / d.folder) for key, d in self.datasets.items()}
        return [arg.format(**folders) for arg in stage.train] + list(self.levers)

    def datasets_of(self, stage: Stage) -> list[str]:
        """The keys of the datasets the stage trains on (its ``{name}`` fields)."""
        return [field for arg in stage.train for _, field, _, _ in Formatter().parse(arg) if field]


ABC = Dataset("abc", ("render.build_abc",), 6.7)
# 800 parts of generator seed 3, none in abc; minutes estimated from 1.9 s a part
ABC_EXTRA = Dataset("abc-extra", ("render.build_abc", "--objects", "800", "--seed", "3", "--workers", "2"), 25)
# 2000 parts of generator seed 4, none in abc or abc-extra; minutes estimated from 1.9 s a part
ABC_EXTRA2 = Dataset("abc-extra2", ("render.build_abc", "--objects", "2000", "--seed", "4", "--workers", "2"), 63)
# 240 CO3D-like sequences of all 24 families, 1 px of mask-boundary noise
SEQUENCES = Dataset("sequences", ("render.build_sequences", "--sequences", "240", "--frames", "100",
                                  "--families", "all", "--mask-noise", "1.0"), 25)

_3D = ("--supervision", "3d", "--profile", "cpu", "--data", "{abc}")
_2D = ("--supervision", "2d", "--profile", "cpu", "--data", "{abc}")
_EVERY_500 = ("--val-every", "500", "--patience", "12")

_CPU3D = Recipe("cpu3d", "checkpoints/cpu3d.pt", {"abc": ABC, "extra": ABC_EXTRA, "extra2": ABC_EXTRA2}, (
        # recorded as 4045 steps at a constant rate (stopped by a time limit) and a resumed run that
        # decayed it over steps 4045-6000: one run with the same schedule
        Stage("1-scratch", _3D + ("--steps", "6000", "--lr-decay", "4045:6000") + _EVERY_500, 58, 1, 0.5303, 6000),
        Stage("2-longer", _3D + ("--steps", "12000", "--lr-decay", "4000:12000") + _EVERY_500, 49, 2, 0.5739, 12000),
        Stage("3-lower-rate", _3D + ("--lr", "3e-4", "--steps", "10000", "--lr-decay", "2000:10000") + _EVERY_500,
              43, 2, 0.5818, 7000),
        Stage("4-extra800", _3D + ("--extra-data", "{extra}", "--lr", "5e-4", "--steps", "14000",
                                   "--lr-decay", "3000:14000") + _EVERY_500, 57, 2, 0.6262, 14000),
        Stage("5-extra2800", _3D + ("--extra-data", "{extra}", "--extra-data", "{extra2}", "--lr", "5e-4",
                                    "--steps", "10000", "--lr-decay", "2000:10000") + _EVERY_500, 46, 2, 0.6415, 9500),
))

RECIPES: dict[str, Recipe] = {r.name: r for r in (
    _CPU3D,
    # the generalisation levers (docs/results.md, "Generalisation levers") on cpu3d's schedule and data, so
    # that the comparison with the shipped checkpoint is one of design alone; each step costs about what
    # a step of cpu3d does (1,500 steps: 30 min at one thread for both, beside other work)
    Recipe("cpu3d-general", "checkpoints/cpu3d.pt", _CPU3D.datasets, _CPU3D.stages,
           levers=("--silhouette-input", "--view-space", "--random-rotation")),
    Recipe("cpu2d", "checkpoints/cpu2d.pt", {"abc": ABC, "extra": ABC_EXTRA}, (
        # recorded as a run stopped by its time limit at step 1120 (constant rate: the steps say it all)
        Stage("1-scratch", _2D + ("--steps", "1120", "--val-every", "250"), 23, 1, 19.868, 1120),
        Stage("2-decay", _2D + ("--steps", "2800", "--lr-decay", "1400:2800", "--val-every", "250"), 25, 2, 20.777, 2800),
        Stage("3-extra800", _2D + ("--extra-data", "{extra}", "--steps", "6000", "--lr-decay", "2000:6000") + _EVERY_500,
              47, 2, 21.218, 3500),
    )),
    Recipe("cpu2d-sequences", "checkpoints/cpu2d-sequences.pt", {"sequences": SEQUENCES}, (
        # recorded as a 3000-step run stopped by hand after its step-1500 validation: the same rate schedule
        Stage("1-sequences", ("--sequences", "{sequences}", "--supervision", "2d", "--profile", "cpu", "--lr", "2.5e-4",
                              "--steps", "1500", "--lr-decay", "500:3000", "--val-every", "250", "--patience", "8"),
              36, 1, 23.452, 750),
    ), starts_from="cpu2d"),
)}


def expected_minutes(recipe: Recipe, with_start: bool = True) -> float:
    """Expected wall minutes of the stages and dataset builds (and of the recipe it starts from)."""
    own = sum(d.minutes for d in recipe.datasets.values()) + sum(s.minutes for s in recipe.stages)
    return own + (expected_minutes(RECIPES[recipe.starts_from]) if with_start and recipe.starts_from else 0.0)


def _stop_kind(folder: Path) -> str | None:
    """How the run in ``folder`` stopped, as its train.json records (None: still going, or killed)."""
    stop = read_train_record(folder).get("stop")
    return stop["kind"] if stop else None


def stage_state(folder: Path) -> str:
    """'new' (nothing there), 'done' (train.json records a stop by max steps or early stopping) or
    'unfinished' (killed, or stopped by its time limit: ``--resume`` goes on)."""
    if not (folder / "train.json").is_file():
        return "new"
    return "done" if _stop_kind(folder) in ("max_steps", "early_stopping") else "unfinished"


def _run(args: list[str], what: str) -> None:
    """Run ``python -m ARGS``; a failure ends the recipe with one line (the command's own error is above it)."""
    print("$ python -m " + shlex.join(args), flush=True)
    code = subprocess.run([sys.executable, "-m", *args]).returncode
    if code != 0:
        fail(f"{what} failed (exit {code}); fix what it says and run the recipe again: it resumes")


def _plan(recipe: Recipe, out: Path, data_root: Path, threads: int | None, start: Path | None) -> list[str]:
    what = f"a candidate successor of {recipe.checkpoint}" if recipe.levers else f"trains again {recipe.checkpoint}"
    lines = [f"recipe {recipe.name} -> {out / (recipe.name + '.pt')} ({what}); "
             f"expected {expected_minutes(recipe, start is None) / 60:.1f} h on 2 cores"]
    if recipe.starts_from:
        lines.append(f"  starts from: {start}" if start else
                     f"  starts from recipe {recipe.starts_from}, trained in {out / recipe.starts_from}")
    for d in recipe.datasets.values():
        lines.append(f"  data {data_root / d.folder}: python -m {shlex.join(d.build)} --out {data_root / d.folder}"
                     f"  (~{d.minutes:g} min)")
    for s in recipe.stages:
        lines.append(f"  stage {s.name} [{stage_state(out / s.name)}]: python -m model.train "
                     f"{shlex.join(_stage_args(recipe, s, out, data_root, threads, start))}  (~{s.minutes:g} min)")
    return lines


def _stage_args(recipe: Recipe, stage: Stage, out: Path, data_root: Path, threads: int | None,
                start: Path | None, progress: bool = True) -> list[str]:
    """``model.train``'s arguments for ``stage``: recorded ones, then --out, --init (the stage before's
    best.pt, or what the recipe starts from), --threads."""
    args = recipe.train_args(stage, data_root)
    i = recipe.stages.index(stage)
    init = (out / recipe.stages[i - 1].name / "best.pt" if i else
            start if start else out / recipe.starts_from / f"{recipe.starts_from}.pt" if recipe.starts_from else None)
    args += ["--out", str(out / stage.name)]
    if init is not None:
        args += ["--init", str(init)]
    if threads:
        args += ["--threads", str(threads)]
    if not progress:
        args.append("--no-progress")
    return args


def _build(dataset: Dataset, data_root: Path, workers: int | None, built: set[str]) -> None:
    """Build ``dataset`` under ``data_root`` (its builder skips the complete objects), once per recipe run."""
    if dataset.folder in built:
        return
    build = list(dataset.build)
    if workers and "--workers" in build:
        build[build.index("--workers") + 1] = str(workers)
    _run([*build, "--out", str(data_root / dataset.folder)], f"building {data_root / dataset.folder}")
    built.add(dataset.folder)


def run_recipe(recipe: Recipe, out: Path, data_root: Path, threads: int | None = None, workers: int | None = None,
               start: Path | None = None, progress: bool = True, until: str | None = None) -> dict:
    """Build the data, run or resume every stage (up to and with ``until``), and once the last one has
    ended write OUT/<name>.pt and OUT/<name>.json; returns the record of the stages that ended."""
    if recipe.starts_from and start is None:
        run_recipe(RECIPES[recipe.starts_from], out / recipe.starts_from, data_root, threads, workers, None, progress)
    claim_output_folder(out)
    built: set[str] = set()
    minutes_file = out / "minutes.json"
    minutes = read_json(minutes_file) if minutes_file.is_file() else {}
    for stage in recipe.stages:
        folder = out / stage.name
        state = stage_state(folder)
        if state != "done":   # each dataset is built (or checked complete) before the first stage that needs it
            for key in recipe.datasets_of(stage):
                _build(recipe.datasets[key], data_root, workers, built)
        while state != "done":
            args = _stage_args(recipe, stage, out, data_root, threads, start, progress)
            t0 = time.time()
            _run(["model.train", *args] + (["--resume"] if state == "unfinished" else []), f"stage {stage.name}")
            minutes[stage.name] = minutes.get(stage.name, 0.0) + (time.time() - t0) / 60
            write_json_atomic(minutes_file, minutes)
            state = stage_state(folder)
            if state == "unfinished" and _stop_kind(folder) != "time_limit":   # (else it would loop for ever)
                fail(f"stage {stage.name}: model.train ended without recording its stop in {folder / 'train.json'}")
        if stage.name == until:
            break
    record = _record(recipe, out, minutes, start)
    if len(record["stages"]) < len(recipe.stages):
        print(table(record))
        print(f"stopped after stage {until} (--until); the same command without --until goes on from there")
        return record
    last = out / recipe.stages[-1].name / "best.pt"
    write_bytes_atomic(out / f"{recipe.name}.pt", last.read_bytes())
    write_json_atomic(out / f"{recipe.name}.json", record)
    print(table(record))
    return record


def _record(recipe: Recipe, out: Path, minutes: dict, start: Path | None) -> dict:
    shipped = shipped_path(recipe.checkpoint).with_suffix(".json")
    shipped_info = read_json(shipped) if shipped.is_file() else {}
    stages = []
    for s in recipe.stages:
        if stage_state(out / s.name) != "done":
            break
        run = read_train_record(out / s.name)
        stages.append({"stage": s.name, "command": run["command"], "stop": run["stop"],
                       "best_step": _best_step(out / s.name), "minutes": round(minutes.get(s.name, 0.0), 1),
                       "threads": _threads(run["command"]),
                       "dataset_checksum": run["dataset_checksum"], "extra_data": run["extra_data"],
                       "recorded": {"best": s.recorded_best, "best_step": s.recorded_step},
                       "expected": {"minutes": s.minutes, "threads": s.threads}})
    final = stages[-1] if stages else {}
    return {"recipe": recipe.name, "checkpoint": str(out / f"{recipe.name}.pt"), "trains_again": recipe.checkpoint,
            "starts_from": str(start) if start else recipe.starts_from,
            "same_data_as_shipped": final.get("dataset_checksum") == shipped_info.get("dataset_checksum"),
            "shipped_dataset_checksum": shipped_info.get("dataset_checksum"), "stages": stages}


def _best_step(folder: Path) -> int | None:
    """The step of the best validation in the stage's curve.csv."""
    with reading(folder / "curve.csv"), (folder / "curve.csv").open() as f:
        rows = list(csv.DictReader(f))
    key = "val_psnr_mean" if rows and rows[0].get("val_psnr_mean") else "val_iou_mean"
    return int(max(rows, key=lambda r: float(r[key]))["step"]) if rows else None


def _threads(command_line: str) -> int | None:
    parts = command_line.split()
    return int(parts[parts.index("--threads") + 1]) if "--threads" in parts else None


def table(record: dict) -> str:
    """Each stage's best validation score (and its step) and minutes here, next to the score recorded for
    the shipped checkpoint and the minutes expected."""
    lines = [f"{'stage':<14} {'best':>8} {'step':>6} {'minutes':>8}   {'recorded':>8} {'step':>6} {'expected':>8}"]
    for s in record["stages"]:
        r, e = s["recorded"], s["expected"]
        lines.append(f"{s['stage']:<14} {s['stop']['best']:>8.4f} {s['best_step'] or 0:>6} {s['minutes']:>8.1f}   "
                     f"{r['best']:>8.4f} {r['best_step']:>6} {e['minutes']:>8.1f}")
    return "\n".join(lines)


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m model.recipe", description=__doc__.splitlines()[0])
    p.add_argument("recipe", nargs="?", choices=sorted(RECIPES),
                   help="the shipped checkpoint to train again (cpu3d-general: a candidate successor of cpu3d)")
    p.add_argument("--out", type=Path, help="the recipe's folder (default runs/recipe-NAME; re-runs resume)")
    p.add_argument("--data-root", type=Path, default=Path("data"),
                   help="where the datasets are built, or found when complete (default data)")
    p.add_argument("--threads", type=positive_int, help="torch CPU threads of each stage")
    p.add_argument("--workers", type=positive_int, help="processes of each dataset build (default as recorded)")
    p.add_argument("--from", dest="start", type=Path, metavar="CKPT",
                   help="for a recipe that starts from another's result: start from CKPT instead of training it "
                        "(e.g. cpu2d-sequences --from checkpoints/cpu2d.pt)")
    p.add_argument("--until", metavar="STAGE", help="stop after this stage (e.g. 1-scratch: a check of the first)")
    p.add_argument("--list", action="store_true", help="list the recipes and their expected hours")
    p.add_argument("--dry-run", action="store_true", help="print the datasets and stages with their commands; run nothing")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.list or args.recipe is None:
        for r in RECIPES.values():
            start = f", after recipe {r.starts_from}" if r.starts_from else ""
            start += f", {' '.join(r.levers)}" if r.levers else ""
            print(f"{r.name:<16} {r.checkpoint:<32} {len(r.stages)} stage{'s' * (len(r.stages) > 1)}{start}, "
                  f"about {expected_minutes(r) / 60:.1f} h on 2 cores")
        return 0
    recipe = RECIPES[args.recipe]
    out = args.out or Path("runs") / f"recipe-{recipe.name}"
    if args.start is not None:
        if not recipe.starts_from:
            fail(f"--from: recipe {recipe.name} starts from scratch")
        if not args.start.is_file():
            fail(f"--from {args.start}: no such checkpoint")
    names = [s.name for s in recipe.stages]
    if args.until is not None and args.until not in names:
        fail(f"--until {args.until}: recipe {recipe.name} has the stages {', '.join(names)}")
    if args.dry_run:
        print("\n".join(_plan(recipe, out, args.data_root, args.threads, args.start)))
        return 0
    run_recipe(recipe, out, args.data_root, args.threads, args.workers, args.start, not args.no_progress, args.until)
    return 0


if __name__ == "__main__":
    sys.exit(main())
