"""Opening a checkpoint and a dataset split for the evaluation CLIs, with one-line errors."""
from __future__ import annotations

from pathlib import Path

from common.cli import fail
from model.checkpoint import CheckpointError, load_model
from render.dataset import object_ids, read_manifest


def open_checkpoint_and_split(checkpoint: Path, data: Path, split: str, limit: int | None):
    """(model, checkpoint dict, object ids of the split (first ``limit``), dataset manifest)."""
    try:
        model, state = load_model(checkpoint)
    except (CheckpointError, FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    return (model, state, *open_split(data, split, limit))


def open_split(data: Path, split: str, limit: int | None):
    """(object ids of the split (first ``limit``), dataset manifest), one-line errors."""
    try:
        return object_ids(data, split)[:limit], read_manifest(data)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
