"""What the benchmarks open first: the checkpoint and the objects of a split, with one-line errors (a
missing or unreadable checkpoint, a folder without a dataset or without the split), or a generated
recorded sequence."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from common.cli import fail
from model.checkpoint import load_model
from render.dataset import object_ids


def model_and_objects(checkpoint: Path, data: Path, split: str = "test"):
    """(model, sorted object ids of ``split`` in the dataset ``data``); exits with ``error: ...``
    naming the file or folder when either cannot be opened."""
    try:
        model, _ = load_model(checkpoint)
        ids = object_ids(data, split)
    except (FileNotFoundError, ValueError) as exc:           # a CheckpointError is a ValueError
        fail(str(exc))
    return model, ids


def generate_sequence(root: Path, frames: int, layout: str = "co3d") -> None:
    """One generated recorded sequence of ``frames`` frames in ``layout`` under ``root``, built by the
    command that builds them (``python -m render.build_sequences``, run as a user would)."""
    command = [sys.executable, "-m", "render.build_sequences", "--out", str(root), "--sequences", "1",
               "--frames", str(frames), "--format", layout, "--no-progress"]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        fail(f"{root}: could not generate a sequence ({(done.stderr.strip().splitlines() or ['?'])[-1]})")
