"""Opening a checkpoint and a dataset split for the evaluation CLIs, with one-line errors."""
from __future__ import annotations

from pathlib import Path

from common.cli import fail
from model.checkpoint import CheckpointError, load_model
from render.dataset import check_objects, object_ids, read_manifest
from render.sequences import sequences_checksum, sequences_of_split


def open_checkpoint(checkpoint: Path):
    """(model, checkpoint dict), one-line errors."""
    try:
        return load_model(checkpoint)
    except (CheckpointError, FileNotFoundError, ValueError) as exc:
        fail(str(exc))


def open_checkpoint_and_split(checkpoint: Path, data: Path, split: str, limit: int | None):
    """(model, checkpoint dict, object ids of the split (first ``limit``), dataset manifest)."""
    return (*open_checkpoint(checkpoint), *open_split(data, split, limit))


def open_sequences(root: Path, split: str, limit: int | None, fmt: str = "auto"):
    """(the recorded sequences of the split (first ``limit``) read as ``fmt``, their checksum), one-line errors."""
    try:
        refs = sequences_of_split(root, split, limit, fmt)
        return refs, sequences_checksum(refs)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))


def open_split(data: Path, split: str, limit: int | None):
    """(object ids of the split (first ``limit``), dataset manifest), one-line errors; each of those objects
    is checked against the manifest here, before anything uses it (render.dataset.check_objects)."""
    try:
        ids, manifest = object_ids(data, split)[:limit], read_manifest(data)
        check_objects(data, ids, manifest)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    return ids, manifest
