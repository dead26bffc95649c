"""Shared fixtures: a small dataset built once per test run with the real CLI."""
from __future__ import annotations

import csv
import io
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

import common.cli  # noqa: F401  (its import keeps freed memory for reuse, as in every tool: keep_freed_memory)
from nbv.scoring.uncertainty import PRESETS

ROOT = Path(__file__).resolve().parents[1]
SMALL_BUILD = ["--objects", "3", "--views", "6", "--resolution", "64", "--spp", "4"]


# Tools whose ``main(argv)`` the tests call inside this process: a fresh interpreter would pay torch's
# import (and torch._dynamo's, which the first optimizer pulls in) again for every run, about 5 s each.
# Each still runs as a real command line: a bad option (tests/test_cli_runner.py) and one end-to-end
# run with ``fresh=True`` (nbv.run and model.train in their SIGKILL and torchrun tests).
IN_PROCESS = {"model.train", "nbv.run", "nbv.merge", "nbv.tune", "nbv.learn", "nbv.report", "nbv.view", "nbv.compare",
              "nbv.leaderboard",
              "benchmarks.features", "nbv.export", "eval.recon", "eval.analyse", "eval.report", "render.check_pose_grad"}


def run_module(module: str, *args: str, timeout: float = 600, fresh: bool = False,
               **kw) -> subprocess.CompletedProcess:
    """Run ``python -m module args`` from the repository root; returns the completed process.

    Modules in ``IN_PROCESS`` run as ``module.main(args)`` in this interpreter (unless ``fresh`` or other
    subprocess arguments are given), with what ``python -m`` would show: stdout and stderr captured, the
    exit code of ``SystemExit``, an uncaught exception printed as a traceback with code 1. The working
    directory, ``sys.argv`` and the thread counts of torch and Dr.Jit (``--threads`` sets them) are
    restored afterwards."""
    if fresh or kw or module not in IN_PROCESS:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=env, capture_output=True,
                              text=True, timeout=timeout, **kw)
    return run_in_process(module, [str(a) for a in args])


def run_in_process(module: str, args: list[str]) -> subprocess.CompletedProcess:
    """``module.main(args)`` as a command line run (see ``run_module``)."""
    import contextlib
    import importlib
    import io
    import traceback

    import torch
    out, err = io.StringIO(), io.StringIO()
    threads, argv = torch.get_num_threads(), sys.argv
    dr_threads = sys.modules["drjit"].thread_count() if "drjit" in sys.modules else os.cpu_count()   # (its default)
    sys.argv = [module, *args]
    try:
        with contextlib.chdir(ROOT), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = importlib.import_module(module).main(args)
            except SystemExit as exc:
                code = exc.code
            except Exception:  # as the interpreter would: the traceback on stderr, exit code 1
                traceback.print_exc()
                code = 1
            if code is not None and not isinstance(code, int):   # sys.exit("message")
                print(code, file=sys.stderr)
                code = 1
    finally:
        sys.argv = argv
        torch.set_num_threads(threads)
        if "drjit" in sys.modules:
            sys.modules["drjit"].set_thread_count(dr_threads)
    return subprocess.CompletedProcess([sys.executable, "-m", module, *args], code or 0, out.getvalue(), err.getvalue())


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "abc"
    proc = run_module("render.build_abc", "--out", str(out), *SMALL_BUILD)
    assert proc.returncode == 0, proc.stderr
    return out


def _untrained_tiny(path: Path, supervision: str) -> Path:
    """An untrained tiny-profile model at 64 px saved at ``path``: 3D, or 2D with a colour head."""
    from dataclasses import replace

    import torch

    from model.checkpoint import save_checkpoint
    from model.config import PROFILES
    from model.network import OccupancyNetwork
    torch.manual_seed(0)
    model = OccupancyNetwork(replace(PROFILES["tiny"][0], resolution=64, colour_head=supervision == "2d"))
    save_checkpoint(path, model, supervision=supervision, step=0)
    return path


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """An untrained tiny 3D model at 64 px (the pipeline's plumbing, not its quality)."""
    return _untrained_tiny(tmp_path_factory.mktemp("ckpt") / "tiny.pt", "3d")


@pytest.fixture(scope="session")
def tiny_2d_checkpoint(tmp_path_factory) -> Path:
    """An untrained tiny 2D model at 64 px (a colour head: PSNR of rendered colour; plumbing, not quality)."""
    return _untrained_tiny(tmp_path_factory.mktemp("ckpt2d") / "tiny2d.pt", "2d")


@pytest.fixture(scope="session")
def fault_build(tmp_path_factory) -> Path:
    """The fault suite's dataset built without interruption (tests/faults/harness.py: BUILD)."""
    from faults.harness import BUILD
    out = tmp_path_factory.mktemp("faults") / "built"
    r = run_module("render.build_abc", "--out", str(out), *map(str, BUILD))
    assert r.returncode == 0, r.stderr[-2000:]
    return out


@pytest.fixture(scope="session")
def fault_run(small_dataset, tiny_checkpoint, tmp_path_factory) -> Path:
    """The fault suite's nbv.run without interruption (tests/faults/harness.py: run_args)."""
    from faults.harness import run_args
    out = tmp_path_factory.mktemp("faults") / "ran"
    r = run_module("nbv.run", *map(str, run_args(small_dataset, tiny_checkpoint)), "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    return out


CFG = replace(PRESETS["paper-3d"], resolution=16, samples=64)
"""The paper's 3D uncertainty on a coarse ray grid: cheap enough for the policy tests."""


def load_examples(name: str):
    """examples/NAME.py as a module (the folder is not a package: nbv.run loads it by path, as here)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


RUN = ["--split", "all", "--objects", "2", "--inits", "2", "--budget", "3", "--iou-points", "4000",
       "--oracle-points", "1000", "--grid", "16"]
"""nbv.run flags of a short run on the small dataset."""


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# Columns computed in float32 from the network along rendered rays: torch's CPU kernels are not
# bit-reproducible across processes on this machine (measured: relative differences up to 1.4e-4,
# one pixel of a surface error, in 3 of 8 runs of this test), so these are compared to a relative 1e-3; every
# other column (seeded candidates, choice, IoUs) must match exactly.
FLOAT_NOISE_COLUMNS = {"uncertainty", "view_error", "silhouette_error", "depth_error", "view_error_surface",
                       "silhouette_error_surface", "depth_error_surface", "ause_uncertainty", "ause_random"}


def assert_same_decisions(a: str, b: str) -> None:
    """Two eval.analyse decisions.csv texts agree: exactly, but for FLOAT_NOISE_COLUMNS (relative 1e-3)."""
    ra, rb = list(csv.DictReader(io.StringIO(a))), list(csv.DictReader(io.StringIO(b)))
    assert len(ra) == len(rb) and ra[0].keys() == rb[0].keys()
    for x, y in zip(ra, rb, strict=True):
        for k in x:
            if k in FLOAT_NOISE_COLUMNS:
                assert float(x[k]) == pytest.approx(float(y[k]), rel=1e-3, abs=1e-9), (k, x[k], y[k])
            else:
                assert x[k] == y[k], (k, x[k], y[k])
