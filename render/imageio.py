"""PNG and EXR reading/writing in the layouts the dataset uses (EXR through OpenEXR, float32)."""
from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

import numpy as np
import OpenEXR
from PIL import Image

from common.files import reading, writing


def write_png(path: Path, image: np.ndarray) -> None:
    """uint8 (H, W) or (H, W, 3) image."""
    with writing(path):
        Image.fromarray(image).save(path, optimize=False)


def read_png(path: Path) -> np.ndarray:
    """The pixels of a PNG file; a ``FileError`` naming it when it is missing, truncated or not a PNG."""
    with reading(path, "a PNG image"), Image.open(path) as image:
        return np.asarray(image)


def write_exr(path: Path, image: np.ndarray, name: str) -> None:
    """float32 (H, W) as channel ``name`` or (H, W, 3) as ``name`` R/G/B, ZIP compressed."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with writing(path), OpenEXR.File(header, {name: np.ascontiguousarray(image, dtype=np.float32)}) as f:
        f.write(str(path))


def read_exr(path: Path) -> dict[str, np.ndarray]:
    """All channels of an EXR file (grouped RGB channels come back as (H, W, 3)); a ``FileError`` naming
    it when it is missing, truncated or not an EXR."""
    with reading(path, "an EXR image"), _c_stderr_silenced(), OpenEXR.File(str(path)) as f:
        return {k: np.array(v.pixels) for k, v in f.channels().items()}


@contextlib.contextmanager
def _c_stderr_silenced():
    """Keep the OpenEXR C library's own messages about a bad file off stderr (the ``FileError`` that
    follows says it in one line): file descriptor 2 points at /dev/null meanwhile."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
