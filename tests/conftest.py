"""Shared fixtures: a small dataset built once per test session with the real CLI."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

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
