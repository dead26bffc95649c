"""Where the network runs: ``--device auto|cpu|cuda|cuda:N`` of the training and evaluation tools.

``auto`` (the default) takes the GPU when torch sees one (under ``torchrun`` each process its
``LOCAL_RANK``'s) and the CPU otherwise, so a CPU machine gives the numbers it always gave: on the
CPU nothing is copied and no operation changes. Checkpoints are always written with CPU tensors
(``model.checkpoint``) and read onto the CPU, so a checkpoint trained on a GPU opens anywhere.
"""
from __future__ import annotations

import argparse
import os
import re

import torch

from common.cli import fail

DEVICE_HELP = ("auto (a GPU when torch sees one, else the CPU), cpu, cuda or cuda:N; under torchrun each "
               "process takes the GPU of its LOCAL_RANK")


class DeviceError(ValueError):
    """A device that cannot be used; ``str()`` is one line naming the argument."""


def device_arg(text: str) -> str:
    """argparse type: one of auto, cpu, cuda, cuda:N (checked against the machine later)."""
    if text in ("auto", "cpu", "cuda") or re.fullmatch(r"cuda:\d+", text):
        return text
    raise argparse.ArgumentTypeError(f"unknown device {text!r} (auto, cpu, cuda or cuda:N)")


def resolve_device(name: str, local_rank: int | None = None) -> torch.device:
    """The torch device for ``--device name``; ``local_rank`` (default: the ``LOCAL_RANK`` that
    torchrun sets, else 0) picks the GPU for ``auto`` and ``cuda``. Raises :class:`DeviceError`."""
    if local_rank is None:
        local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if name == "cpu" or (name == "auto" and not torch.cuda.is_available()):
        return torch.device("cpu")
    if not torch.cuda.is_available():
        build = "built without CUDA" if torch.version.cuda is None else f"CUDA {torch.version.cuda}, no GPU visible"
        raise DeviceError(f"--device {name}: torch {torch.__version__} ({build}); use --device cpu or auto")
    index = int(name.split(":")[1]) if ":" in name else local_rank
    count = torch.cuda.device_count()
    if index >= count:
        raise DeviceError(f"--device {name}: GPU {index} asked for, {count} visible")
    return torch.device("cuda", index)


def resolve_or_fail(name: str) -> torch.device:
    """:func:`resolve_device` for a command line: a :class:`DeviceError` becomes its one-line error and exit code 2."""
    try:
        return resolve_device(name)
    except DeviceError as exc:
        fail(str(exc))


def describe(device: torch.device) -> str:
    """``cpu`` or e.g. ``cuda:0 (NVIDIA H100 80GB HBM3)``: what train.json and the benchmarks record."""
    if device.type != "cuda":
        return device.type
    return f"{device} ({torch.cuda.get_device_name(device)})"


def module_device(module: torch.nn.Module) -> torch.device:
    """The device of a module's parameters (the device its inputs must be on)."""
    return next(module.parameters()).device


def to_device(batch: dict, device: torch.device) -> dict:
    """A batch dict with every tensor on ``device`` (the same tensors when they are there already)."""
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


def synchronize(device: torch.device) -> None:
    """Wait for the device's queued work (a GPU's kernels run asynchronously): before reading a timer."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)
