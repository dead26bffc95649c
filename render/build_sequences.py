"""Generate CO3D-like recorded sequences with Mitsuba: ``python -m render.build_sequences --out DIR``.

CO3D cannot be downloaded here, so this renders what a CO3D video of a CAD part would be: a
hand-held camera on a ring around the top of the object (:mod:`render.camera_path`), about 100
frames, written in CO3D v2's layout (``CATEGORY/frame_annotations.jgz``,
``CATEGORY/sequence_annotations.jgz``, ``CATEGORY/SEQUENCE/images/*.jpg`` and ``masks/*.png``, the
cameras in PyTorch3D's NDC convention), and a ``transforms.json`` per sequence beside; ``--format
colmap`` or ``blender`` writes the same sequences as COLMAP models or Blender / NeRF-synthetic folders
instead (``render.colmap_format``, ``render.blender_format``), to try those readers. The category
is the part's family. Each sequence lives in a world frame of its own (a random rotation, scale and
shift of the part's), so a reader has to find the object from the cameras and masks, as with real
recordings; ``ground_truth.json`` records that frame and ``mesh.ply`` the part, for tests only.

Frames are rendered square with the project's 60 degree field of view and then cropped to a
landscape image, so the principal point is off centre. ``--mask-noise S`` makes the masks imperfect
(the boundary moved by smooth noise of about S pixels, a soft edge), the paper's stated weakness.
Sequences are written atomically; a re-run resumes.
"""
from __future__ import annotations

import argparse
import os
import shutil
import time
from pathlib import Path

import numpy as np
from PIL import Image
from scipy import ndimage
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from common.cli import claim_output_folder, command, fail, positive_int
from common.faults import fault_point
from common.files import read_json, writing
from common.hashing import stable_seed
from common.io import write_json_atomic, write_text_atomic
from render import blender_format, camera, colmap_format
from render.camera_path import RingPathConfig, ring_path
from render.capture import CaptureConfig, Capturer, linear_to_srgb8
from render.co3d_format import viewpoint_from_opengl, write_jgz
from render.dataset import procedural_spec, source_mesh
from render.meshes import MeshRejected
from render.shapes import FAMILY_SETS, families_arg

FORMAT = "co3d-like sequences v1"
LAYOUTS = ("co3d", "colmap", "blender")
CROP_HEIGHT = 0.85         # the landscape frame keeps this share of the rendered square's rows
JPEG_QUALITY = 95


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m render.build_sequences", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="dataset root (created; re-runs resume)")
    p.add_argument("--sequences", type=positive_int, default=12, help="number of sequences (one part each)")
    p.add_argument("--frames", type=positive_int, default=100, help="frames per sequence")
    p.add_argument("--resolution", type=positive_int, default=160, help="side of the rendered square, pixels")
    p.add_argument("--spp", type=positive_int, default=16)
    p.add_argument("--mask-noise", type=float, default=0.0, metavar="PIXELS",
                   help="move the masks' boundary by smooth noise of about this many pixels (0: exact masks)")
    p.add_argument("--seed", type=int, default=0, help="seed of the parts and the camera paths")
    p.add_argument("--families", type=families_arg, default="classic",
                   help="part families: 'classic', 'all' or a comma-separated list (the category of a sequence)")
    p.add_argument("--format", choices=LAYOUTS, default="co3d",
                   help="the layout written: co3d (CO3D v2 annotations, and a transforms.json per sequence), colmap "
                        "(images/, masks/ and a text model in sparse/0) or blender (transforms_train/val/test.json, "
                        "RGBA PNGs whose alpha is the mask)")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if not 16 <= args.resolution <= 2048:
        p.error(f"--resolution {args.resolution}: expected 16..2048")
    if args.frames < 11:
        p.error(f"--frames {args.frames}: expected at least 11 (10 are held out as test views)")
    if args.mask_noise < 0:
        p.error(f"--mask-noise {args.mask_noise}: expected 0 or more pixels")
    return args


def build_config(args) -> dict:
    families = args.families if isinstance(args.families, str) else list(args.families)
    return {"format": FORMAT, "frames": args.frames, "resolution": args.resolution, "spp": args.spp,
            "mask_noise": args.mask_noise, "seed": args.seed, "families": families, "holdout_families": [],
            "crop_height": CROP_HEIGHT, "integrator": "direct", **({"layout": args.format} if args.format != "co3d" else {})}


def world_frame(seed: int) -> np.ndarray:
    """(4, 4) the similarity (rotation, scale 0.5-3, shift) from the part's frame to a sequence's world."""
    rng = np.random.default_rng(seed)
    m = np.eye(4)
    m[:3, :3] = rng.uniform(0.5, 3.0) * Rotation.random(random_state=rng).as_matrix()
    m[:3, 3] = rng.normal(scale=2.0, size=3)
    return m


def noisy_mask(mask: np.ndarray, pixels: float, seed: int) -> np.ndarray:
    """(H, W) uint8 P(foreground) * 255: the exact ``mask`` (bool) with its boundary moved by smooth
    noise of about ``pixels`` pixels and a one-pixel soft edge; exact (0 / 255) for ``pixels`` 0."""
    if pixels <= 0:
        return mask.astype(np.uint8) * 255
    inside = ndimage.distance_transform_edt(mask) - ndimage.distance_transform_edt(~mask)
    noise = ndimage.gaussian_filter(np.random.default_rng(seed).normal(size=mask.shape), sigma=4.0)
    noise *= pixels / max(noise.std(), 1e-9)
    return np.round(255 / (1 + np.exp(-(inside + noise)))).astype(np.uint8)


def build_sequence(root: Path, name: str, seed: int, spec, cfg: dict) -> str:
    """Render and write one sequence into ``root/CATEGORY/name`` atomically (module doc); returns
    its category (the part's family). Raises MeshRejected for a part that cannot be used."""
    tmp = root / ".partial" / name
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "images").mkdir(parents=True)
    (tmp / "masks").mkdir()
    try:
        mesh, info, _ = source_mesh(spec)   # (procedural parts: solid as they are)
        category = info["family"]
        with writing(tmp / "mesh.ply"):
            mesh.export(tmp / "mesh.ply", encoding="binary")
        R = cfg["resolution"]
        cap = Capturer(str(tmp / "mesh.ply"), CaptureConfig(resolution=R, spp=cfg["spp"], integrator="direct"))
        c2w_part = ring_path(stable_seed(seed, "path"), RingPathConfig(frames=cfg["frames"]))
        world = world_frame(stable_seed(seed, "world"))
        c2w_world = world @ c2w_part
        c2w_world[:, :3, :3] /= np.cbrt(np.linalg.det(world[:3, :3]))     # camera axes stay unit length
        h = int(round(CROP_HEIGHT * R))
        top = int(np.random.default_rng(stable_seed(seed, "crop")).integers(0, R - h + 1))
        f = camera.focal_length(R)
        intr = {"fl_x": f, "fl_y": f, "cx": R / 2, "cy": R / 2 - top, "w": R, "h": h}
        masks = cap.geometry(c2w_part)["mask"]
        layout = cfg.get("layout", "co3d")
        frames, tf_frames, written = [], [], []
        for i, (c2w_p, c2w_w) in enumerate(zip(c2w_part, c2w_world, strict=True)):
            rgb = linear_to_srgb8(cap.rgb(c2w_p, stable_seed(seed, "rgb", i)))[top:top + h]
            mask = noisy_mask(masks[i][top:top + h], cfg["mask_noise"], stable_seed(seed, "mask", i))
            stem = f"frame{i + 1:06d}"
            with writing(tmp / f"images/{stem}.jpg"):
                Image.fromarray(rgb).save(tmp / f"images/{stem}.jpg", quality=JPEG_QUALITY)
            with writing(tmp / f"masks/{stem}.png"):
                Image.fromarray(mask).save(tmp / f"masks/{stem}.png")
            written.append((stem, c2w_w))
            rel = f"{category}/{name}"
            frames.append({"sequence_name": name, "frame_number": i, "frame_timestamp": i / 30.0,
                           "image": {"path": f"{rel}/images/{stem}.jpg", "size": [h, R]},
                           "depth": None,
                           "mask": {"path": f"{rel}/masks/{stem}.png", "mass": float(mask.sum() / 255.0)},
                           "viewpoint": viewpoint_from_opengl(c2w_w, (f, f), (intr["cx"], intr["cy"]), (h, R)),
                           "meta": {"frame_type": "generated", "frame_splits": []}})
            tf_frames.append({"file_path": f"images/{stem}.jpg", "mask_path": f"masks/{stem}.png",
                              "transform_matrix": c2w_w.tolist()})
            fault_point("work")
        del cap
        if layout == "co3d":
            write_json_atomic(tmp / "transforms.json", {"camera_model": "OPENCV", **intr, "k1": 0.0, "k2": 0.0,
                                                         "p1": 0.0, "p2": 0.0, "frames": tf_frames})
        else:
            write_layout(tmp, layout, written, intr, top)
        sequence = {"sequence_name": name, "category": category, "video": None, "point_cloud": None,
                    "viewpoint_quality_score": 1.0}
        write_json_atomic(tmp / "annotations.json", {"frames": frames, "sequence": sequence})
        write_json_atomic(tmp / "ground_truth.json", {
            "mesh": "mesh.ply", "world_from_part": world.tolist(), **info,
            "note": "x_world = world_from_part @ x_part; mesh.ply is in the part's frame"})
        final = root / category / name
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp, final)
        return category
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_layout(folder: Path, layout: str, written: list[tuple[str, np.ndarray]], intr: dict, top: int) -> None:
    """A sequence's frames (``images/STEM.jpg`` and ``masks/STEM.png`` in ``folder``, with their OpenGL
    camera-to-world) in the ``layout`` colmap (a text model in sparse/0 beside them) or blender (RGBA
    PNGs, the JPEG's pixels and the mask as alpha, padded back to the rendered square so that the
    principal point is the centre as ``camera_angle_x`` says; the JPEGs and masks are removed)."""
    if layout == "colmap":
        colmap_format.write_model(folder / "sparse" / "0", [colmap_format.ColmapImage(f"{stem}.jpg", c2w, intr)
                                                            for stem, c2w in written])
        return
    side, frames = intr["w"], []
    for stem, c2w in written:
        with Image.open(folder / f"images/{stem}.jpg") as im:
            rgb = np.asarray(im.convert("RGB"))
        with Image.open(folder / f"masks/{stem}.png") as im:
            alpha = np.asarray(im.convert("L"))
        full_rgb, full_alpha = np.full((side, side, 3), 255, np.uint8), np.zeros((side, side), np.uint8)
        full_rgb[top:top + rgb.shape[0]], full_alpha[top:top + rgb.shape[0]] = rgb, alpha
        frames.append((stem, full_rgb, full_alpha, c2w))
        (folder / f"images/{stem}.jpg").unlink()
    shutil.rmtree(folder / "masks")
    tenth = len(frames) // 10
    blender_format.write_frames(folder, frames, 2 * float(np.arctan(side / (2 * intr["fl_x"]))), splits=(tenth, tenth))


def write_category_annotations(root: Path, category: str) -> None:
    """``frame_annotations.jgz`` and ``sequence_annotations.jgz`` of ``category`` from its complete
    sequences' records (rewritten whole after each sequence)."""
    frames, sequences = [], []
    for rec in sorted((root / category).glob("*/annotations.json")):
        data = read_json(rec, "a sequence's annotations")
        frames += data["frames"]
        sequences.append(data["sequence"])
    write_jgz(root / category / "frame_annotations.jgz", frames)
    write_jgz(root / category / "sequence_annotations.jgz", sequences)


@command
def main(argv=None) -> None:
    args = parse_args(argv)
    cfg = build_config(args)
    claim_output_folder(args.out)
    config_path = args.out / "sequences.json"
    if config_path.exists():
        recorded = read_json(config_path, "the sequences' build record")
        if recorded.get("config") != cfg:
            diff = sorted(k for k in cfg if recorded.get("config", {}).get(k) != cfg[k])
            fail(f"--out {args.out}: built with other settings ({', '.join(diff)}); use another --out")
    families = FAMILY_SETS.get(cfg["families"], cfg["families"]) if isinstance(cfg["families"], str) else cfg["families"]
    plan = []
    for i in range(args.sequences):
        name = f"seq{i:05d}"
        spec = procedural_spec(f"part{i:05d}", {"seed": args.seed, "families": families, "holdout_families": []})
        plan.append((name, spec))
    done = {p.parent.name: p.parent.parent.name for p in args.out.glob("*/*/annotations.json")}
    rejected, t0 = [], time.perf_counter()
    bar = tqdm(plan, desc="sequences", unit="seq", disable=args.no_progress)
    for name, spec in bar:
        if name in done:
            continue
        try:
            category = build_sequence(args.out, name, stable_seed("sequence", args.seed, name), spec, cfg)
        except MeshRejected as exc:
            rejected.append(f"{name}: {exc}")
            continue
        done[name] = category
        if args.format == "co3d":
            write_category_annotations(args.out, category)
        write_json_atomic(config_path, {"format": FORMAT, "config": cfg,
                                        "sequences": {n: c for n, c in sorted(done.items())}})
        fault_point("item")
    bar.close()
    if rejected:
        write_text_atomic(args.out / "rejects.log", "\n".join(rejected) + "\n")
    shutil.rmtree(args.out / ".partial", ignore_errors=True)
    print(f"{len(done)} sequences of {args.frames} frames in {args.out} ({len(set(done.values()))} categories, "
          f"{len(rejected)} parts rejected; {time.perf_counter() - t0:.0f} s); read them with "
          f"render.sequences.find_sequences or python -m nbv.run --sequences {args.out}")


if __name__ == "__main__":
    main()
