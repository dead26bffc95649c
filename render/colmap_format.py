"""COLMAP sparse models (``sparse/0/cameras``, ``images``, ``points3D``; text or binary), read
through pycolmap and written as text.

A model gives, per registered image, its file name, its camera (a model and its parameters) and its
pose as OpenCV world-to-camera (``X_cam = R X_world + t``, R from the quaternion ``qw qx qy qz``).
The pose is converted to the project's OpenGL camera-to-world by ``render.camera.opengl_from_opencv``.
Pinhole models are used as they are. A radial model with all its distortion coefficients zero is a
pinhole one; with distortion it is refused in one line (undistort the images first: ``colmap
image_undistorter`` writes a PINHOLE model), since the project's resampling assumes a pinhole.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from common.files import FileError, writing
from render.camera import opencv_from_opengl, opengl_from_opencv

MODEL_FILES = ("cameras", "images", "points3D")
# camera model -> (index of fx, fy, cx, cy in its parameters (fy = fx where there is one focal length),
#                  indices of its distortion coefficients)
PINHOLE_PARAMS = {
    "SIMPLE_PINHOLE": ((0, 0, 1, 2), ()),
    "PINHOLE": ((0, 1, 2, 3), ()),
    "SIMPLE_RADIAL": ((0, 0, 1, 2), (3,)),
    "RADIAL": ((0, 0, 1, 2), (3, 4)),
    "OPENCV": ((0, 1, 2, 3), (4, 5, 6, 7)),
}


@dataclass(frozen=True)
class ColmapImage:
    """One registered image: ``name`` (relative to the images folder), OpenGL camera-to-world (4, 4)
    float64 and pixel intrinsics (fl_x, fl_y, cx, cy, w, h)."""
    name: str
    c2w: np.ndarray
    intrinsics: dict


def model_folder(folder: Path) -> Path | None:
    """The sparse model under a capture folder (``sparse/0``, or ``sparse`` itself), or None."""
    for cand in (folder / "sparse" / "0", folder / "sparse"):
        if any((cand / f"cameras{ext}").is_file() for ext in (".txt", ".bin")):
            return cand
    return None


def model_file(model: Path) -> Path:
    """The file of ``model`` that holds the poses (images.bin, else images.txt): what identifies it."""
    return model / "images.bin" if (model / "images.bin").is_file() else model / "images.txt"


def pinhole_intrinsics(model_name: str, params, width: int, height: int, where: str) -> dict:
    """Pixel intrinsics of a COLMAP camera; FileError naming ``where`` for a model the project cannot use."""
    if model_name not in PINHOLE_PARAMS:
        raise FileError(f"{where}: camera model {model_name} cannot be used (PINHOLE, SIMPLE_PINHOLE, or a radial "
                        "model without distortion; undistort the images first: colmap image_undistorter)")
    (fx, fy, cx, cy), distortion = PINHOLE_PARAMS[model_name]
    p = [float(v) for v in params]
    if any(p[i] != 0.0 for i in distortion):
        raise FileError(f"{where}: camera model {model_name} has distortion coefficients "
                        f"{[p[i] for i in distortion]}; undistort the images to a PINHOLE model first "
                        "(colmap image_undistorter)")
    return {"fl_x": p[fx], "fl_y": p[fy], "cx": p[cx], "cy": p[cy], "w": int(width), "h": int(height)}


def read_model(model: Path) -> list[ColmapImage]:
    """The registered images of a COLMAP model folder (text or binary), sorted by name; FileError (one
    line naming the folder) when pycolmap cannot read it."""
    import pycolmap  # (a large extension: loaded when a COLMAP model is read)
    try:
        rec = pycolmap.Reconstruction(str(model))
    except (ValueError, RuntimeError, OSError) as exc:
        raise FileError(f"{model}: not a COLMAP model ({str(exc).splitlines()[-1][:120]})") from None
    cams = {}
    for cid, cam in rec.cameras.items():
        cams[cid] = pinhole_intrinsics(cam.model.name, cam.params, cam.width, cam.height,
                                       f"{model}: camera {cid}")
    out = []
    for image in rec.images.values():
        pose = image.cam_from_world() if callable(image.cam_from_world) else image.cam_from_world
        c2w = opengl_from_opencv(pose.rotation.matrix(), np.asarray(pose.translation))
        out.append(ColmapImage(image.name, c2w, dict(cams[image.camera_id])))
    if not out:
        raise FileError(f"{model}: the COLMAP model has no registered images")
    return sorted(out, key=lambda im: im.name)


def quaternion_from_rotation(rot: np.ndarray) -> np.ndarray:
    """(4,) float64 unit quaternion (w, x, y, z), w >= 0, of a (3, 3) rotation (Shepperd's method)."""
    from scipy.spatial.transform import Rotation
    x, y, z, w = Rotation.from_matrix(rot).as_quat()
    q = np.array([w, x, y, z])
    return -q if q[0] < 0 else q


def write_model(model: Path, images: list[ColmapImage]) -> None:
    """A COLMAP text model of ``images`` (one PINHOLE camera per distinct intrinsics, no 3D points) in
    the folder ``model`` (created)."""
    model.mkdir(parents=True, exist_ok=True)
    cams: dict[tuple, int] = {}
    cam_lines, image_lines = [], []
    for i, im in enumerate(images, start=1):
        k = im.intrinsics
        key = (k["w"], k["h"], k["fl_x"], k["fl_y"], k["cx"], k["cy"])
        if key not in cams:
            cams[key] = len(cams) + 1
            cam_lines.append(f"{cams[key]} PINHOLE {k['w']} {k['h']} " + " ".join(f"{v:.17g}" for v in key[2:]))
        rot, t = opencv_from_opengl(im.c2w)
        q = quaternion_from_rotation(rot)
        image_lines += [f"{i} " + " ".join(f"{v:.17g}" for v in (*q, *t)) + f" {cams[key]} {im.name}", ""]
    texts = {"cameras": ["# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]", *cam_lines],
             "images": ["# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then its POINTS2D (none)", *image_lines],
             "points3D": ["# POINT3D_ID X Y Z R G B ERROR TRACK[] (none)"]}
    for name, lines in texts.items():
        path = model / f"{name}.txt"
        with writing(path):
            path.write_text("\n".join(lines) + "\n")
