"""CO3D v2's annotation files and PyTorch3D's camera convention, converted to and from the project's.

The format (facebookresearch/co3d, ``co3d/dataset/data_types.py``): per category folder,
``frame_annotations.jgz`` and ``sequence_annotations.jgz`` are gzipped JSON lists of
``FrameAnnotation`` / ``SequenceAnnotation`` dicts. A frame names its image and mask (paths relative
to the dataset root), its size ``[H, W]`` and its ``viewpoint``:

* ``R`` (3x3), ``T`` (3) in PyTorch3D's right-multiply form: ``X_cam = X_world @ R + T``, the camera
  frame with +X left, +Y up, +Z forward (into the scene);
* ``focal_length`` and ``principal_point`` (2 each) in normalised device coordinates, +X left, +Y up:
  ``intrinsics_format`` "ndc_isotropic" (the shorter image side spans [-1, 1], one scale for both
  axes; CO3D v2) or "ndc_norm_image_bounds" (each side spans [-1, 1]; the format's default).

To pixels as PyTorch3D's implicitron reads CO3D: with ``half = (W/2, H/2)`` and ``s = min(half)``
(isotropic) or ``s = half`` (per axis), ``f_px = f_ndc * s`` and ``c_px = half - p_ndc * s``, in
continuous pixel coordinates whose pixel centres are at +0.5, the project's convention.

This module is the one place where PyTorch3D's convention is converted (``DESIGN``: one camera
convention); the round trip is tested against Mitsuba ray casts.
"""
from __future__ import annotations

import gzip
import json
from pathlib import Path

import numpy as np

from common.faults import fault_point
from common.files import FileError, reading, writing

# OpenGL camera frame (+x right, +y up, looking down -z) <-> PyTorch3D's (+X left, +Y up, +Z forward)
GL_TO_P3D = np.diag([-1.0, 1.0, -1.0])
INTRINSICS_FORMATS = ("ndc_isotropic", "ndc_norm_image_bounds")


def viewpoint_from_opengl(c2w: np.ndarray, fl: tuple[float, float], c: tuple[float, float],
                          size_hw: tuple[int, int], intrinsics_format: str = "ndc_isotropic") -> dict:
    """A CO3D ``viewpoint`` dict of an OpenGL camera-to-world (4, 4) and pixel intrinsics
    (``fl`` = (fl_x, fl_y), ``c`` = (cx, cy), image ``size_hw`` = (H, W))."""
    w2c = np.linalg.inv(np.asarray(c2w, dtype=np.float64))
    rot, t = GL_TO_P3D @ w2c[:3, :3], GL_TO_P3D @ w2c[:3, 3]     # X_p3d = rot @ X_world + t
    half, s = _ndc_scale(size_hw, intrinsics_format)
    return {"R": rot.T.tolist(), "T": t.tolist(),                  # row vectors: X_world @ rot.T + t
            "focal_length": [fl[0] / s[0], fl[1] / s[1]],
            "principal_point": [(half[0] - c[0]) / s[0], (half[1] - c[1]) / s[1]],
            "intrinsics_format": intrinsics_format}


def opengl_from_viewpoint(viewpoint: dict, size_hw: tuple[int, int]) -> tuple[np.ndarray, dict]:
    """(OpenGL camera-to-world (4, 4) float64, pixel intrinsics {fl_x, fl_y, cx, cy, w, h}) of a CO3D
    ``viewpoint`` dict and the image's ``size_hw``; ValueError for a malformed one."""
    try:
        rot = np.asarray(viewpoint["R"], dtype=np.float64).T
        t = np.asarray(viewpoint["T"], dtype=np.float64)
        f = np.asarray(viewpoint["focal_length"], dtype=np.float64).reshape(-1)
        p = np.asarray(viewpoint["principal_point"], dtype=np.float64).reshape(-1)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"viewpoint lacks R, T, focal_length or principal_point ({type(exc).__name__}: {exc})") from None
    if rot.shape != (3, 3) or t.shape != (3,) or p.shape != (2,) or f.shape not in ((1,), (2,)):
        raise ValueError("viewpoint R must be 3x3, T 3 values, focal_length 1-2 and principal_point 2")
    fmt = viewpoint.get("intrinsics_format", "ndc_norm_image_bounds")
    half, s = _ndc_scale(size_hw, fmt)
    f = np.broadcast_to(f, (2,))
    w2c = np.eye(4)
    w2c[:3, :3], w2c[:3, 3] = GL_TO_P3D @ rot, GL_TO_P3D @ t
    h, w = size_hw
    return np.linalg.inv(w2c), {"fl_x": float(f[0] * s[0]), "fl_y": float(f[1] * s[1]),
                                "cx": float(half[0] - p[0] * s[0]), "cy": float(half[1] - p[1] * s[1]),
                                "w": int(w), "h": int(h)}


def _ndc_scale(size_hw, intrinsics_format: str) -> tuple[np.ndarray, np.ndarray]:
    """(half image size (x, y), pixels per NDC unit (x, y)) of an image (H, W) in ``intrinsics_format``."""
    if intrinsics_format not in INTRINSICS_FORMATS:
        raise ValueError(f"intrinsics_format {intrinsics_format!r}: expected one of {', '.join(INTRINSICS_FORMATS)}")
    h, w = size_hw
    half = np.array([w / 2.0, h / 2.0])
    return half, (np.full(2, half.min()) if intrinsics_format == "ndc_isotropic" else half)


def write_jgz(path: Path, records: list[dict]) -> None:
    """A gzipped JSON list (CO3D's ``.jgz``), written whole or not at all (``NAME.tmp`` + rename); the
    same records give the same bytes (no time or name in the gzip header)."""
    tmp = path.with_name(path.name + ".tmp")
    data = json.dumps(records).encode("utf8")
    try:
        with writing(path):
            with open(tmp, "wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0) as f:
                f.write(data[: len(data) // 2])
                f.flush()
                fault_point("write")
                f.write(data[len(data) // 2:])
            tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def read_jgz(path: Path) -> list[dict]:
    """The records of a CO3D ``.jgz`` file; a FileError naming it when missing or not gzip JSON."""
    with reading(path, "a CO3D annotation file (gzip JSON)"):
        with gzip.open(path, "rt", encoding="utf8") as f:
            data = json.load(f)
    if not isinstance(data, list):
        raise FileError(f"{path}: not a CO3D annotation file (a JSON list), but a JSON {type(data).__name__}")
    return data
