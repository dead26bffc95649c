"""PNG and EXR reading/writing in the layouts the dataset uses (EXR through OpenEXR, float32)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenEXR
from PIL import Image


def write_png(path: Path, image: np.ndarray) -> None:
    """uint8 (H, W) or (H, W, 3) image."""
    Image.fromarray(image).save(path, optimize=False)


def read_png(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path))


def write_exr(path: Path, image: np.ndarray, name: str) -> None:
    """float32 (H, W) as channel ``name`` or (H, W, 3) as ``name`` R/G/B, ZIP compressed."""
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {name: np.ascontiguousarray(image, dtype=np.float32)}) as f:
        f.write(str(path))


def read_exr(path: Path) -> dict[str, np.ndarray]:
    """All channels of an EXR file (grouped RGB channels come back as (H, W, 3))."""
    with OpenEXR.File(str(path)) as f:
        return {k: np.array(v.pixels) for k, v in f.channels().items()}
