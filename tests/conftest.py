"""Shared fixtures: a small dataset built once per test session with the real CLI."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import render.cli  # noqa: F401  (its import keeps freed memory for reuse, as in every tool: keep_freed_memory)

ROOT = Path(__file__).resolve().parents[1]
SMALL_BUILD = ["--objects", "3", "--views", "6", "--resolution", "64", "--spp", "4"]


def run_module(module: str, *args: str, timeout: float = 600, **kw) -> subprocess.CompletedProcess:
    """Run ``python -m module args`` from the repository root; returns the completed process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout, **kw)


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "abc"
    proc = run_module("render.build_abc", "--out", str(out), *SMALL_BUILD)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory) -> Path:
    """An untrained tiny 3D model at 64 px (the pipeline's plumbing, not its quality)."""
    import torch
    from dataclasses import replace

    from model.checkpoint import save_checkpoint
    from model.config import PROFILES
    from model.network import OccupancyNetwork
    torch.manual_seed(0)
    model = OccupancyNetwork(replace(PROFILES["tiny"][0], resolution=64))
    path = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    save_checkpoint(path, model, supervision="3d", step=0)
    return path
