"""Checkpoints: weights + full model config + format version; load on CPU with weights_only=True."""
from __future__ import annotations

import os
from pathlib import Path

import torch

from common.faults import fault_point
from common.files import writing
from model.config import config_to_dict, model_config_from_dict
from model.network import OccupancyNetwork

FORMAT_VERSION = 2   # 2: GroupNorm encoder, pooled image, view-frame encoding


class CheckpointError(ValueError):
    """A checkpoint that cannot be used; ``str()`` is one line naming the file."""


def save_checkpoint(path: Path, model: OccupancyNetwork, **extra) -> None:
    """Atomic save (temporary file + rename) of weights, config and anything in ``extra``."""
    state = {"format_version": FORMAT_VERSION, "model_config": config_to_dict(model.cfg),
             "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()}, **extra}
    tmp = Path(str(path) + ".tmp")   # (one writer per folder: common.lock)
    try:
        with writing(path):
            try:
                torch.save(state, tmp)
            except RuntimeError as exc:   # (torch's C++ writer reports a full disk so)
                raise OSError(str(exc).splitlines()[0]) from None
            fault_point("write")
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_checkpoint(path: Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(exc).__name__})") from None
    if not isinstance(state, dict) or "format_version" not in state:
        raise CheckpointError(f"{path}: not a checkpoint of this project (no format_version)")
    if state["format_version"] != FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format {state['format_version']}, this version reads {FORMAT_VERSION}")
    return state


def load_model(path: Path) -> tuple[OccupancyNetwork, dict]:
    """(model in eval mode on CPU, the checkpoint dict)."""
    state = read_checkpoint(path)
    try:
        model = OccupancyNetwork(model_config_from_dict(state["model_config"]))
        model.load_state_dict(state["state_dict"])
    except (KeyError, ValueError, RuntimeError, TypeError) as exc:
        raise CheckpointError(f"{path}: weights do not match the model config ({str(exc).splitlines()[0][:100]})") from None
    return model.eval(), state
