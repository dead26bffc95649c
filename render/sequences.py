"""Recorded, posed image sequences (CO3D v2, nerfstudio / instant-ngp ``transforms.json``, COLMAP
sparse models, Blender / NeRF-synthetic split files), read into the project's one camera convention
and normalised the way the paper prepares CO3D.

Reading gives :class:`RawFrame` records (a frame's files, its OpenGL camera-to-world in the
recording's world frame and its pixel intrinsics). :func:`load_sequence` then normalises a sequence:

1. each frame is resampled to the project's camera: a square of side ``2 f tan(FOV/2)`` pixels
   around the principal point, scaled to ``resolution`` (so the focal length becomes the one of the
   60 degree field of view and the principal point the centre); what lies outside the recorded
   image is background;
2. the mask removes the background: outside it the image is the project's white background;
3. the scene is centred and scaled from the cameras and masks: the point nearest every optical axis
   gives a first centre, a visual hull carved by the masks (tolerant of imperfect ones) gives the
   object's box, and the box is moved and scaled to fit the cube [-0.4, 0.4]^3, as a CAD part is.

Any bad or missing file comes out as one ``FileError`` line naming the frame's file.
"""
from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image

from common.files import FileError, read_json, reading
from common.hashing import sha256
from common.protocol import FOV_DEG
from render import blender_format, camera, colmap_format
from render.co3d_format import opengl_from_viewpoint, read_jgz
from render.dataset import split_of
from render.meshes import FIT_HALF
from render.visual_hull import hull_agreement

FORMATS = ("co3d", "transforms", "colmap", "blender")
MASK_FOLDER = "masks"     # COLMAP captures: masks/ beside images/ (nerfstudio's convention)
MASK_THRESHOLD = 0.5      # CO3D masks are P(foreground) * 255
HULL_AGREEMENT = 0.75     # a point is in the hull when this share of all views see it in their mask
BACKGROUND = 255          # the project's white background (Mitsuba's constant white environment)


@dataclass(frozen=True)
class RawFrame:
    """One recorded frame as the files describe it.

    c2w: (4, 4) float64 OpenGL camera-to-world in the recording's world frame; intrinsics: fl_x,
    fl_y, cx, cy (pixels, pixel centres at +0.5), w, h. ``mask`` None: the image's alpha channel is
    the mask. ``origin``: the file the frame was listed in, where a sequence pools several."""
    frame_number: int
    image: Path
    mask: Path | None
    c2w: np.ndarray
    intrinsics: dict
    origin: str = ""


@dataclass(frozen=True)
class SequenceRef:
    """Where a sequence is: its ``category`` and ``name``, the ``format`` and the file read."""
    category: str
    name: str
    format: str
    source: Path

    @property
    def key(self) -> str:
        return f"{self.category}/{self.name}"

    @property
    def split(self) -> str:
        """train / val / test, 80/10/10 by a hash of the sequence name (the paper's ratio)."""
        return split_of(self.name)


@dataclass
class Sequence:
    """A normalised sequence (every array in frame order).

    rgb: (N, R, R, 3) uint8, background white; mask: (N, R, R) bool; c2w: (N, 4, 4) float32 OpenGL
    camera-to-world in the normalised frame, ``x_normalised = scale * (x_world - centre)``; the
    cameras' intrinsics are the project's (``render.camera.intrinsics(R)``)."""
    ref: SequenceRef
    frame_numbers: np.ndarray
    rgb: np.ndarray
    mask: np.ndarray
    c2w: np.ndarray
    centre: np.ndarray
    scale: float


def find_sequences(root: Path, fmt: str = "auto") -> list[SequenceRef]:
    """The sequences under ``root``, sorted by (category, name): CO3D category folders (``root`` a
    CO3D dataset root or one category), or capture folders (``root`` itself, or up to two levels below)
    holding a ``transforms.json``, a COLMAP model (``sparse/0`` or ``sparse``) or Blender split files
    (``transforms_train.json`` ...). ``fmt``: one of FORMATS, or "auto": CO3D where there is any, else
    each capture folder in the first of transforms.json, COLMAP and Blender that it holds."""
    root = Path(root)
    if fmt not in (*FORMATS, "auto"):
        raise ValueError(f"format {fmt!r}: expected auto, {', '.join(FORMATS)}")
    if not root.is_dir():
        raise FileError(f"{root}: no such folder of sequences")
    refs = []
    if fmt in ("co3d", "auto"):
        for ann in sorted([root / "frame_annotations.jgz", *root.glob("*/frame_annotations.jgz")]):
            if ann.is_file():
                refs += [SequenceRef(ann.parent.name, n, "co3d", ann) for n in sorted(frames_by_sequence(ann))]
    if fmt != "co3d" and not refs:
        for folder in [root, *sorted(p for p in root.glob("*") if p.is_dir()),
                       *sorted(p for p in root.glob("*/*") if p.is_dir())]:
            found = _capture_in(folder, fmt)
            if found:
                kind, source = found
                refs.append(SequenceRef(folder.parent.name if folder != root else "", folder.name, kind, source))
    if not refs:
        wanted = "any" if fmt == "auto" else fmt
        raise FileError(f"{root}: no sequences of {wanted} format (no frame_annotations.jgz of CO3D, transforms.json, "
                        "COLMAP sparse model or Blender transforms_train.json)")
    return sorted(refs, key=lambda r: (r.category, r.name))


def _capture_in(folder: Path, fmt: str) -> tuple[str, Path] | None:
    """(format, the file that identifies the capture) of the capture ``folder`` holds, or None."""
    if fmt in ("transforms", "auto") and (folder / "transforms.json").is_file():
        return "transforms", folder / "transforms.json"
    if fmt in ("colmap", "auto"):
        model = colmap_format.model_folder(folder)
        if model is not None:
            return "colmap", colmap_format.model_file(model)
    if fmt in ("blender", "auto") and blender_format.is_blender_folder(folder):
        return "blender", next(folder / n for n in blender_format.SPLIT_FILES if (folder / n).is_file())
    return None


def sequences_of_split(root: Path, split: str, limit: int | None = None, fmt: str = "auto") -> list[SequenceRef]:
    """The sequences of ``split`` (train / val / test, or "all") under ``root`` read as ``fmt``
    (:func:`find_sequences`), the first ``limit``; FileError when there are none or two share a name
    (a name is the sequence's id in results)."""
    refs = find_sequences(root, fmt)
    names = [r.name for r in refs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise FileError(f"{root}: sequence names must be unique; {', '.join(twice[:3])} appear twice")
    refs = [r for r in refs if split == "all" or r.split == split][:limit]
    if not refs:
        raise FileError(f"{root}: no sequence in the {split} split")
    return refs


def sequences_checksum(refs: list[SequenceRef]) -> str:
    """One digest of the annotation files the sequences come from (cameras, frame lists, file paths)."""
    h = hashlib.sha256()
    for source in sorted({r.source for r in refs}):
        h.update(str(source.name).encode())
        h.update(sha256(source).encode())
    for r in refs:
        h.update(r.key.encode())
    return h.hexdigest()


def frames_by_sequence(annotations: Path) -> dict[str, list[dict]]:
    """{sequence name: its frame records} of a CO3D ``frame_annotations.jgz``, parsed once per version
    of the file (a category's file holds every frame of every sequence, and each sequence is read
    from it)."""
    stat = Path(annotations).stat()
    return _frames_by_sequence(str(annotations), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=4)
def _frames_by_sequence(path: str, mtime_ns: int, size: int) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for f in read_jgz(Path(path)):
        if f.get("sequence_name") is not None:
            out.setdefault(f["sequence_name"], []).append(f)
    return out


def raw_frames(ref: SequenceRef) -> list[RawFrame]:
    """The frames of a sequence in frame order, as its files give them."""
    readers = {"co3d": _co3d_frames, "transforms": _transforms_frames, "colmap": _colmap_frames,
               "blender": _blender_frames}
    return readers[ref.format](ref)


def _colmap_frames(ref: SequenceRef) -> list[RawFrame]:
    """A COLMAP model's registered images in name order; images under ``images/`` of the capture folder
    and masks under ``masks/`` (the image's name, its stem with .png, or its name with .png added)."""
    model = ref.source.parent
    folder = model.parent.parent if model.name != "sparse" else model.parent
    out = []
    for i, im in enumerate(colmap_format.read_model(model)):
        image = folder / "images" / im.name
        if not image.is_file():
            raise FileError(f"{image}: listed in {ref.source} but missing")
        out.append(RawFrame(i, image, _colmap_mask(folder, im.name), im.c2w, im.intrinsics))
    return out


def _colmap_mask(folder: Path, name: str) -> Path:
    """The mask of image ``name``: masks/NAME, masks/STEM.png or masks/NAME.png, the first that exists."""
    stem = Path(name).with_suffix(".png")
    cands = [folder / MASK_FOLDER / name, folder / MASK_FOLDER / stem, folder / MASK_FOLDER / f"{name}.png"]
    for cand in cands:
        if cand.is_file():
            return cand
    raise FileError(f"{folder / 'images' / name}: no mask ({', '.join(str(c.relative_to(folder)) for c in cands)})")


def _blender_frames(ref: SequenceRef) -> list[RawFrame]:
    """The three split files' frames pooled in file order; intrinsics from ``camera_angle_x`` and the
    image's size, masks from the alpha channel unless a frame names one."""
    out = []
    for i, f in enumerate(blender_format.read_frames(ref.source.parent)):
        where = f"{ref.source.parent / f.split_file}: frame {i} ({f.image.name})"
        out.append(RawFrame(i, f.image, f.mask, f.c2w,
                            _transforms_intrinsics({"camera_angle_x": f.camera_angle_x}, where, f.image), f.split_file))
    return out


def _co3d_frames(ref: SequenceRef) -> list[RawFrame]:
    dataset_root = ref.source.parent.parent      # CO3D paths are relative to the dataset root
    out = []
    for f in frames_by_sequence(ref.source).get(ref.name, []):
        n = f.get("frame_number")
        where = f"{ref.source}: {ref.key} frame {n}"
        image, mask, viewpoint = f.get("image") or {}, f.get("mask") or {}, f.get("viewpoint")
        if "path" not in image or "size" not in image:
            raise FileError(f"{where}: no image path and size")
        if "path" not in mask:
            raise FileError(f"{where} ({image['path']}): no mask")
        if not viewpoint:
            raise FileError(f"{where} ({image['path']}): no camera pose (viewpoint)")
        try:
            c2w, k = opengl_from_viewpoint(viewpoint, tuple(image["size"]))
        except ValueError as exc:
            raise FileError(f"{where} ({image['path']}): {exc}") from None
        out.append(RawFrame(int(n), dataset_root / image["path"], dataset_root / mask["path"], c2w, k))
    return sorted(out, key=lambda r: r.frame_number)


def _transforms_frames(ref: SequenceRef) -> list[RawFrame]:
    """nerfstudio / instant-ngp: intrinsics at the top level or per frame (``camera_angle_x`` for a
    centred principal point), OpenGL ``transform_matrix``, ``file_path`` and ``mask_path`` relative
    to the file's folder."""
    data = read_json(ref.source, "a transforms.json")
    folder = ref.source.parent
    frames = data.get("frames") if isinstance(data, dict) else None
    if not isinstance(frames, list) or not frames:
        raise FileError(f"{ref.source}: no frames")
    out = []
    for i, f in enumerate(frames):
        where = f"{ref.source}: frame {i} ({f.get('file_path', 'no file_path')})"
        if "file_path" not in f:
            raise FileError(f"{where}: no file_path")
        if "transform_matrix" not in f:
            raise FileError(f"{where}: no camera pose (transform_matrix)")
        c2w = np.asarray(f["transform_matrix"], dtype=np.float64)
        if c2w.shape != (4, 4) or not np.isfinite(c2w).all():
            raise FileError(f"{where}: transform_matrix is not a finite 4x4 matrix")
        image = folder / f["file_path"]
        mask = folder / f["mask_path"] if "mask_path" in f else None     # (None: the image's alpha)
        out.append(RawFrame(i, image, mask, c2w, _transforms_intrinsics({**data, **f}, where, image)))
    return out


def _transforms_intrinsics(d: dict, where: str, image: Path) -> dict:
    try:
        if "w" in d and "h" in d:
            w, h = int(d["w"]), int(d["h"])
        else:
            with reading(image, "an image"), Image.open(image) as im:
                w, h = im.size
        if "fl_x" in d:
            fx = float(d["fl_x"])
        else:
            fx = 0.5 * w / math.tan(0.5 * float(d["camera_angle_x"]))
        fy = float(d.get("fl_y", fx))
        return {"fl_x": fx, "fl_y": fy, "cx": float(d.get("cx", w / 2)), "cy": float(d.get("cy", h / 2)), "w": w, "h": h}
    except (KeyError, TypeError, ValueError) as exc:
        raise FileError(f"{where}: no intrinsics (fl_x or camera_angle_x; {type(exc).__name__}: {exc})") from None


def read_frame(frame: RawFrame) -> tuple[np.ndarray, np.ndarray]:
    """(rgb (H, W, 3) uint8, mask (H, W) bool) of a frame's files; FileError naming a missing,
    unreadable, mis-sized or empty one. A frame without a mask file takes its image's alpha channel."""
    with reading(frame.image, "an image"), Image.open(frame.image) as im:
        rgb = np.asarray(im.convert("RGB"))
        alpha = (np.asarray(im.convert("RGBA").getchannel("A"), dtype=np.float32) / 255.0
                 if frame.mask is None and _has_alpha(im) else None)
    if frame.mask is None:
        if alpha is None:
            raise FileError(f"{frame.image}: no mask (no mask_path, and the image has no alpha channel)")
        if not (alpha > MASK_THRESHOLD).any():
            raise FileError(f"{frame.image}: empty alpha channel (no foreground pixel to use as the mask)")
        return rgb, alpha > MASK_THRESHOLD
    with reading(frame.mask, "a mask image"), Image.open(frame.mask) as im:
        prob = np.asarray(im.convert("L"), dtype=np.float32) / 255.0
    if prob.shape != rgb.shape[:2]:
        raise FileError(f"{frame.mask}: mask is {prob.shape[1]}x{prob.shape[0]} pixels, its image "
                        f"{rgb.shape[1]}x{rgb.shape[0]}")
    mask = prob > MASK_THRESHOLD
    if not mask.any():
        raise FileError(f"{frame.mask}: empty mask (no foreground pixel)")
    return rgb, mask


def _has_alpha(im: Image.Image) -> bool:
    return im.mode in ("RGBA", "LA", "PA") or (im.mode == "P" and "transparency" in im.info)


def to_project_camera(rgb: np.ndarray, mask: np.ndarray, k: dict, resolution: int, supersample: int = 2
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Resample a frame to the project's camera (module doc, step 1), the background made white.

    Args:
        rgb: (H, W, 3) uint8; mask: (H, W) bool; k: pixel intrinsics.
    Returns:
        rgb (R, R, 3) uint8 and mask (R, R) bool, R = ``resolution``; each output pixel is the mean
        of ``supersample``² bilinear samples.
    """
    n = resolution * supersample
    d = camera.pixel_directions_camera(n, FOV_DEG, torch.float64)     # (n, n, 3), z = -1
    u = k["cx"] + k["fl_x"] * d[..., 0]
    v = k["cy"] - k["fl_y"] * d[..., 1]
    grid = torch.stack([2 * u / k["w"] - 1, 2 * v / k["h"] - 1], -1)[None].float()
    m = torch.as_tensor(mask, dtype=torch.float32)[None]
    src = torch.cat([torch.from_numpy(np.array(rgb)).permute(2, 0, 1).float() / 255.0 * m, m])[None]   # premultiplied
    out = F.avg_pool2d(F.grid_sample(src, grid, mode="bilinear", padding_mode="zeros", align_corners=False),
                       supersample)[0]
    alpha = out[3]
    img = out[:3] + BACKGROUND / 255.0 * (1 - alpha)       # over the white background
    keep = alpha > MASK_THRESHOLD
    return (img.permute(1, 2, 0).clamp(0, 1).numpy() * 255).round().astype(np.uint8), keep.numpy()


def nearest_point_to_axes(c2w: np.ndarray) -> np.ndarray:
    """(3,) the point with the least summed squared distance to the cameras' optical axes (N, 4, 4)."""
    o, d = c2w[:, :3, 3], -c2w[:, :3, 2]
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    proj = np.eye(3)[None] - d[:, :, None] * d[:, None, :]           # (N, 3, 3) off-axis projectors
    return np.linalg.solve(proj.sum(0), (proj @ o[:, :, None]).sum(0)[:, 0])


def place_object(masks: np.ndarray, c2w: np.ndarray, cells: int = 40) -> tuple[np.ndarray, float]:
    """(centre (3,), scale) with ``scale * (x - centre)`` fitting the masks' visual hull into the cube
    (module doc, step 3). masks: (N, R, R) bool of the project's camera; c2w: (N, 4, 4) world.
    ValueError when the masks carve away everything (poses and masks disagree)."""
    centre = nearest_point_to_axes(c2w)
    half = 0.6 * float(np.median(np.linalg.norm(c2w[:, :3, 3] - centre, axis=1)))   # the 60° cone's reach
    lo, hi = centre - half, centre + half
    for _ in range(2):        # a coarse box, then the hull again within it
        axes = [np.linspace(lo[i], hi[i], cells) for i in range(3)]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
        inside = pts[hull_agreement(masks, c2w, pts) >= HULL_AGREEMENT]
        if not len(inside):
            raise ValueError("the masks carve away every point: masks and camera poses disagree")
        cell = (hi - lo) / (cells - 1)
        lo, hi = inside.min(0) - cell, inside.max(0) + cell
    return (lo + hi) / 2, float(2 * FIT_HALF / (hi - lo).max())


def load_sequence(ref: SequenceRef, resolution: int = 128) -> Sequence:
    """The normalised sequence ``ref`` (module doc) at ``resolution`` pixels square."""
    frames = raw_frames(ref)
    if not frames:
        raise FileError(f"{ref.source}: sequence {ref.key} has no frames")
    rgbs, masks = [], []
    for f in frames:
        rgb, mask = to_project_camera(*read_frame(f), f.intrinsics, resolution)
        if not mask.any():
            raise FileError(f"{f.mask or f.image}: the mask's object lies outside the camera's 60 degree view")
        rgbs.append(rgb)
        masks.append(mask)
    c2w = np.stack([f.c2w for f in frames])
    masks = np.stack(masks)
    try:
        centre, scale = place_object(masks, c2w)
    except ValueError as exc:
        raise FileError(f"{ref.source}: sequence {ref.key}: {exc}") from None
    norm = c2w.copy()
    norm[:, :3, 3] = scale * (c2w[:, :3, 3] - centre)
    return Sequence(ref, np.array([f.frame_number for f in frames]), np.stack(rgbs), masks,
                    norm.astype(np.float32), centre, scale)

