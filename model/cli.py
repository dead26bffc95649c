"""Opening a checkpoint and a dataset split for the evaluation CLIs, with one-line errors."""
from __future__ import annotations

from pathlib import Path

from render.cli import fail


def open_checkpoint_and_split(checkpoint: Path, data: Path, split: str, limit: int | None):
    """(model, checkpoint dict, object ids of the split (first ``limit``), dataset manifest)."""
    from model.checkpoint import CheckpointError, load_model
    from render.dataset import object_ids, read_manifest
    try:
        model, state = load_model(checkpoint)
        ids = object_ids(data, split)[:limit]
        manifest = read_manifest(data)
    except (CheckpointError, FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    return model, state, ids, manifest
