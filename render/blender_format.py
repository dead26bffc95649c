"""Blender / NeRF-synthetic captures: ``transforms_train.json``, ``transforms_val.json`` and
``transforms_test.json`` in one folder (the layout of the NeRF paper's synthetic scenes).

Each file has ``camera_angle_x`` (the horizontal field of view, radians; the principal point is the
image centre and the pixels square) and ``frames`` with ``file_path`` (relative to the folder,
often without its extension: ``./train/r_0`` is ``train/r_0.png``) and ``transform_matrix`` (OpenGL
camera-to-world, the project's convention). The images are RGBA, and the alpha channel is the mask.
The three files' frames are pooled into one sequence, each recording which file it came from.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from common.files import FileError, read_json, writing

SPLIT_FILES = ("transforms_train.json", "transforms_val.json", "transforms_test.json")
IMAGE_SUFFIXES = (".png", ".PNG")


@dataclass(frozen=True)
class BlenderFrame:
    """One frame: its image (RGBA), its split file, OpenGL camera-to-world (4, 4) float64, and its
    ``camera_angle_x`` and optional ``mask_path`` (None: the alpha channel is the mask)."""
    image: Path
    split_file: str
    c2w: np.ndarray
    camera_angle_x: float
    mask: Path | None


def is_blender_folder(folder: Path) -> bool:
    return any((folder / name).is_file() for name in SPLIT_FILES)


def image_path(folder: Path, file_path: str) -> Path:
    """The image a ``file_path`` names: as written, or with ``.png`` added when it has no extension."""
    path = folder / file_path
    if path.suffix or path.is_file():
        return path
    for suffix in IMAGE_SUFFIXES:
        if path.with_suffix(suffix).is_file():
            return path.with_suffix(suffix)
    return path.with_suffix(".png")   # (missing: reading it names this file)


def read_frames(folder: Path) -> list[BlenderFrame]:
    """The frames of every split file in ``folder``, in file order (train, val, test) and frame order;
    FileError naming the file for one that is not JSON or lacks what a frame needs."""
    out = []
    for name in SPLIT_FILES:
        path = folder / name
        if not path.is_file():
            continue
        data = read_json(path, "a Blender transforms file (JSON)")
        if not isinstance(data, dict) or not isinstance(data.get("frames"), list):
            raise FileError(f"{path}: no frames")
        for i, f in enumerate(data["frames"]):
            where = f"{path}: frame {i} ({f.get('file_path', 'no file_path') if isinstance(f, dict) else f})"
            if not isinstance(f, dict) or "file_path" not in f or "transform_matrix" not in f:
                raise FileError(f"{where}: needs file_path and transform_matrix")
            c2w = np.asarray(f["transform_matrix"], dtype=np.float64)
            if c2w.shape != (4, 4) or not np.isfinite(c2w).all():
                raise FileError(f"{where}: transform_matrix is not a finite 4x4 matrix")
            angle = f.get("camera_angle_x", data.get("camera_angle_x"))
            if not isinstance(angle, (int, float)) or not 0 < angle < np.pi:
                raise FileError(f"{where}: no camera_angle_x in (0, pi)")
            mask = folder / f["mask_path"] if "mask_path" in f else None
            out.append(BlenderFrame(image_path(folder, f["file_path"]), name, c2w, float(angle), mask))
    if not out:
        raise FileError(f"{folder}: no frames in {', '.join(SPLIT_FILES)}")
    return out


def write_frames(folder: Path, frames: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], camera_angle_x: float,
                 splits: tuple[int, int] = (0, 0)) -> None:
    """A Blender layout in ``folder``: ``frames`` are (stem, rgb (S, S, 3) uint8, mask (S, S) uint8
    P(foreground) * 255 as the alpha, OpenGL c2w (4, 4)), written as ``images/<stem>.png`` RGBA with
    ``file_path`` without its extension; the last ``splits`` = (val, test) frames go to the val and
    test files, the rest to train."""
    (folder / "images").mkdir(parents=True, exist_ok=True)
    n_val, n_test = splits
    n_train = len(frames) - n_val - n_test
    groups = {SPLIT_FILES[0]: frames[:n_train], SPLIT_FILES[1]: frames[n_train:n_train + n_val],
              SPLIT_FILES[2]: frames[n_train + n_val:]}
    for name, group in groups.items():
        records = []
        for stem, rgb, alpha, c2w in group:
            path = folder / "images" / f"{stem}.png"
            with writing(path):
                Image.fromarray(np.dstack([rgb, alpha]).astype(np.uint8), "RGBA").save(path)
            records.append({"file_path": f"./images/{stem}", "transform_matrix": np.asarray(c2w, np.float64).tolist()})
        path = folder / name
        with writing(path):
            path.write_text(json.dumps({"camera_angle_x": camera_angle_x, "frames": records}, indent=1))
