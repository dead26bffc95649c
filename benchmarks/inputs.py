"""What every ``nbv`` benchmark opens first: the checkpoint and the objects of a split, with
one-line errors (a missing or unreadable checkpoint, a folder without a dataset or without the split)."""
from __future__ import annotations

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
