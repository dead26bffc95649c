"""docs/usage.md, generated from the command lines' own argparse definitions.

    python scripts/usage.py > docs/usage.md        # rewrite it
    python scripts/usage.py --check docs/usage.md  # exit 1 when it is not current (a test runs this)

Each command's section is its module docstring and a table of its flags (default and help as
argparse holds them), so the reference cannot drift from the code.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import sys
from pathlib import Path

from common.cli import command

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

GROUPS = {
    "Ground truth": ["render.build_abc", "render.build_sequences", "render.verify", "render.check_pose_grad"],
    "Reconstruction": ["model.train", "model.recipe", "eval.recon", "eval.ablation"],
    "Next best view": ["nbv.run", "nbv.merge", "nbv.report", "nbv.view", "nbv.export", "nbv.compare", "nbv.leaderboard",
                       "nbv.tune", "nbv.learn"],
    "Analysis and report": ["eval.analyse", "eval.scores", "eval.report", "eval.view_angles"],
    "Benchmarks": ["benchmarks.ground_truth", "benchmarks.training", "benchmarks.decision", "benchmarks.iou",
                   "benchmarks.oracle", "benchmarks.psnr", "benchmarks.pool", "benchmarks.features", "benchmarks.tune",
                   "benchmarks.cluster", "benchmarks.solids", "benchmarks.formats", "benchmarks.report"],
}

HEADER = """# Command reference

Every command of the project, its flags and what it writes. Run them from the project's folder
(a default `--checkpoint` that is not found from the working directory is taken from the
project's folder). Generated from the argparse definitions by `python scripts/usage.py`; a test
checks that this file is current.

Every batch command resumes: run it again with the same flags and it skips finished work. Bad
input gets a one-line `error: ...` naming the file or flag, and exit status 2. What survives which
fault is at the end ([What survives what](#what-survives-what)).
"""

SURVIVAL_INTRO = """Each batch job against the faults a laptop or a cluster produces. "Resumes" means: the same
command run again finishes the folder, and its outputs are those of an uninterrupted run (rows and
files compared, clocks aside), with no temporary file, half-built object or lock left. ✓: injected
and checked by the fault suite, `tests/faults/` (in CI); the kills come from fault points in the
code (`common/faults.py`), so each lands where it says. Unmarked cells are the same mechanism,
not injected.
"""

SURVIVAL_OUTRO = """The lock is the kernel's (`fcntl.flock` on `FOLDER/.lock`), so it goes with its holder however the
holder dies; the file records the holder for the refusal's message and is removed on release. Under
`--workers` (and torchrun) only the driver (rank 0) writes the folder.
"""

SURVIVAL_JOBS = ("render.build_abc", "model.train", "nbv.run", "nbv.tune", "eval.analyse")

SURVIVAL = [   # (fault, what happens to each of SURVIVAL_JOBS); ✓: injected and checked by tests/faults/
    ('SIGKILL inside a work item',
     'resumes; the half-built object is built again ✓',
     '`--resume` goes on from `last.pt`: the same weights and curve ✓',
     'resumes; the half-run episode is run again ✓',
     'resumes ✓',
     'resumes ✓'),
    ('SIGKILL in the middle of a write',
     '`manifest.json` is the old one or none; resumes ✓',
     '`last.pt`, `best.pt` stay whole; stopped before the first checkpoint, `--resume` starts at step 0 ✓',
     '`config.json` is written whole or not at all; a torn `episodes.csv` append is dropped and run again ✓',
     'episode files are written whole',
     'episode files are written whole'),
    ('SIGKILL between work items',
     'resumes ✓',
     'resumes ✓',
     'resumes ✓',
     'resumes ✓',
     'resumes ✓'),
    ('disk full (ENOSPC)',
     'one line naming the file; the half-built object is removed; resumes ✓',
     'one line naming the checkpoint',
     'one line naming the file; resumes ✓',
     'one line naming the file',
     'one line naming the file'),
    ('a second process on the same folder',
     "refused in one line naming the holder's pid, host and command ✓; "
     "the shards of one dataset (`--shard I/N`) build side by side, each once ✓",
     'refused',
     'refused; the first finishes, nothing written twice ✓',
     'refused',
     'refused, also while `nbv.run` writes the run'),
    ('a lock left by a killed job',
     'taken over, with a note ✓',
     'taken over, with a note',
     'taken over, with a note',
     'taken over, with a note',
     'taken over, with a note'),
    ('a dataset file missing, truncated or changed',
     '`--repair` rebuilds just the damaged objects, byte for byte ✓; `render.verify` lists them ✓',
     'refused in one line naming the object, the file and `--repair` ✓',
     'refused so ✓',
     'refused so ✓',
     'refused so (`eval.recon` too ✓)'),
    ('a truncated or foreign input file (JSON, PNG, EXR, NPZ, mesh, checkpoint)',
     'a bad `--source` mesh is left out, its reason in `rejects.log` ✓',
     'one line naming the file ✓',
     'one line naming the file',
     'one line naming the file',
     'one line naming the file ✓'),
    ('the same folder resumed with other settings',
     'refused, the folder untouched ✓',
     '`--resume` on other objects refused, untouched ✓',
     'refused, untouched ✓ (or `--move-other-run`)',
     'episodes searched otherwise are searched again',
     "the run's own settings are used"),
]



def survival_section() -> str:
    """The "What survives what" section: SURVIVAL as a markdown table between its two paragraphs."""
    rows = ["| fault | " + " | ".join(f"`{job}`" for job in SURVIVAL_JOBS) + " |", "|---" * (1 + len(SURVIVAL_JOBS)) + "|"]
    rows += ["| " + " | ".join(row) + " |" for row in SURVIVAL]
    return f"## What survives what\n\n{SURVIVAL_INTRO}\n" + "\n".join(rows) + f"\n\n{SURVIVAL_OUTRO}"


class _Captured(Exception):
    def __init__(self, parser: argparse.ArgumentParser):
        self.parser = parser


def parser_of(module_name: str) -> argparse.ArgumentParser:
    """The ArgumentParser that ``module.main`` builds, caught as it starts parsing (nothing runs)."""
    module = importlib.import_module(module_name)
    original = argparse.ArgumentParser.parse_args, argparse.ArgumentParser.parse_known_args

    def capture(self, *args, **kwargs):
        raise _Captured(self)
    argparse.ArgumentParser.parse_args = argparse.ArgumentParser.parse_known_args = capture
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            module.main([])
    except _Captured as caught:
        return caught.parser
    finally:
        argparse.ArgumentParser.parse_args, argparse.ArgumentParser.parse_known_args = original
    raise RuntimeError(f"{module_name}.main parsed no arguments")


def cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def flags_table(parser: argparse.ArgumentParser) -> str:
    formatter = parser._get_formatter()
    rows = ["| flag | default | what it does |", "|---|---|---|"]
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = ", ".join(f"`{s}`" for s in action.option_strings) or f"`{action.dest.upper()}`"
        if action.option_strings and action.nargs != 0:
            name += f" {cell(action.metavar or action.dest.upper())}"
        if action.choices:
            name += f" ({', '.join(map(str, action.choices))})"
        hidden = action.default is None or action.default is False or action.default == argparse.SUPPRESS or action.nargs == 0
        default = "" if hidden else f"`{cell(action.default)}`"
        help_text = formatter._expand_help(action) if action.help else ""
        rows.append(f"| {name} | {default} | {cell(help_text)} |")
    return "\n".join(rows)


def section(module_name: str) -> str:
    module = importlib.import_module(module_name)
    parser = parser_of(module_name)
    doc = (module.__doc__ or "").strip().split("\n", 1)
    body = doc[1].strip() if len(doc) > 1 else ""
    return f"### `python -m {module_name}`\n\n{cell(doc[0])}\n\n{body}\n\n{flags_table(parser)}\n".replace("\n\n\n", "\n\n")


RAY_JOBS = [   # (command, a task, what a worker reads, what comes back)
    ("python -m render.build_abc --ray auto --workers 64 --out data/abc-paper --objects 5000", "an object",
     "the `--source` meshes by shared path (nothing for the built-in generator)",
     "the object's files, through Ray's object store; the driver writes them and the manifest"),
    ("python -m nbv.run --ray auto --workers 64 --threads 2", "an episode", "dataset and checkpoint by shared path",
     "the episode's rows"),
    ("python -m nbv.tune --ray auto --workers 64 --threads 2 ...", "an episode (its 4 decisions)",
     "dataset and checkpoint by shared path", "the episode's scores"),
    ("python -m eval.analyse RESULTS --ray auto --workers 64 --threads 2", "an episode replay",
     "dataset and checkpoint by shared path", "the replay's rows (calibration runs on the driver)"),
]

PAPER_SCALE = """## Running at paper scale

The paper's protocol is 500 test objects x 10 first views x 6 policies: 30,000 episodes. The
default benchmark here (20 x 10 x 6 = 1,200 episodes) took 74.6 min on 2 EPYC cores, 3.73 s per
episode with one worker of 2 threads (docs/results.md); at that rate:

| workers (2 cores each) | paper scale (30,000 episodes) |
|---|---|
| 1 | 31.1 h |
| 8 | 3.9 h |
| 64 | 29 min |

The estimate for a run of one's own, timed on this machine before anything is written:
`python -m nbv.run ... --dry-run` (also `render.build_abc --dry-run`, `model.train --dry-run`).

**On Ray** (`pip install -e .[ray]`): start the cluster (`ray start --head` on one node,
`ray start --address HEAD:6379` on the others), then on the head

    python -m nbv.run --ray auto --workers 64 --threads 2 --out results/paper

Each worker is an actor that loads the checkpoint once and runs one episode at a time; the driver
writes `episodes.csv` as episodes come back, so the folder is a local run's (same rows, resumable,
one writer). A lost worker is restarted and its episode run again. Every node reads `--data` and
`--checkpoint` from the same paths: put them on a shared file system. The other batch jobs take
the same flags:

{ray_jobs}

`--ray local` starts a one-machine cluster (workers × threads CPUs); `--dry-run` with `--ray`
prints the hours per worker without connecting. Results are the same rows as `--workers 1`
(tests/test_cluster.py compares them for every job on a local cluster), a driver killed and
started again resumes from what it wrote, and `python -m benchmarks.cluster` measures Ray's
overhead per episode against one process.

**With SLURM or any other launcher**: one shard per task, then merge.

    #SBATCH --array=0-63
    python -m nbv.run --shard $SLURM_ARRAY_TASK_ID/64 --out runs/shard-$SLURM_ARRAY_TASK_ID
    # when all are done:
    python -m nbv.merge runs/shard-* --out results/paper

The merged folder is the one an unsharded run writes; `merge.json` lists missing and duplicated
episodes, and a shard of another run is refused. `render.build_abc --shard I/N` builds a dataset
the same way, all shards into one folder.
"""


def usage() -> str:
    parts = [HEADER]
    for group, modules in GROUPS.items():
        parts.append(f"## {group}\n")
        parts.extend(section(m) for m in modules)
    ray_jobs = "\n".join(["| job | a task | what a worker reads | what comes back |", "|---|---|---|---|",
                          *(f"| `{c}` | {t} | {r} | {b} |" for c, t, r, b in RAY_JOBS)])
    parts.append(PAPER_SCALE.format(ray_jobs=ray_jobs))
    parts.append(survival_section())
    return "\n".join(parts)


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python scripts/usage.py", description=__doc__.splitlines()[0])
    p.add_argument("--check", type=Path, help="exit 1 unless this file is what would be generated")
    args = p.parse_args(argv)
    text = usage()
    if args.check is None:
        sys.stdout.write(text)
        return 0
    if args.check.read_text() != text:
        print(f"{args.check}: not current; run python scripts/usage.py > {args.check}", file=sys.stderr)
        return 1
    print(f"{args.check}: current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
