"""Recorded sequences: CO3D's camera convention, the generator (render.build_sequences) and the
loader (render.sequences) on both formats, checked against Mitsuba ray casts of the part."""
import gzip
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import run_module

from common.files import FileError
from render import camera
from render.capture import CaptureConfig, Capturer
from render.co3d_format import INTRINSICS_FORMATS, opengl_from_viewpoint, read_jgz, viewpoint_from_opengl
from render.sequences import find_sequences, load_sequence, nearest_point_to_axes, raw_frames

FRAMES = 16


@pytest.fixture(scope="module")
def sequences(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("seq") / "co3d"
    proc = run_module("render.build_sequences", "--out", str(out), "--sequences", "2", "--frames", str(FRAMES),
                      "--resolution", "96", "--spp", "4", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    return out


def copy_of(sequences: Path, tmp_path: Path) -> Path:
    out = tmp_path / "copy"
    shutil.copytree(sequences, out)
    return out


@pytest.mark.parametrize("fmt", INTRINSICS_FORMATS)
def test_viewpoint_round_trip_and_pytorch3d_projection(fmt):
    """OpenGL -> CO3D viewpoint -> OpenGL is the identity, and PyTorch3D's own projection formula
    (X_cam = X R + T; ndc = f X/Z + p; +X left, +Y up) puts a point on the pixel the OpenGL camera does."""
    c2w = camera.look_at(torch.tensor([0.3, -0.5, 0.6], dtype=torch.float64)).numpy()
    size_hw, fl, c = (180, 240), (200.0, 210.0), (110.0, 95.0)
    vp = viewpoint_from_opengl(c2w, fl, c, size_hw, fmt)
    back, k = opengl_from_viewpoint(vp, size_hw)
    np.testing.assert_allclose(back, c2w, atol=1e-12)
    assert (k["fl_x"], k["fl_y"], k["cx"], k["cy"], k["w"], k["h"]) == pytest.approx((*fl, *c, 240, 180))
    x = np.array([0.05, 0.1, -0.02])
    x_cam = x @ np.asarray(vp["R"]) + np.asarray(vp["T"])
    ndc = np.asarray(vp["focal_length"]) * x_cam[:2] / x_cam[2] + np.asarray(vp["principal_point"])
    s = np.array([90.0, 90.0]) if fmt == "ndc_isotropic" else np.array([120.0, 90.0])
    u, v = np.array([120.0, 90.0]) - ndc * s
    p = np.linalg.inv(c2w) @ np.append(x, 1.0)
    assert (u, v) == pytest.approx((c[0] + fl[0] * p[0] / -p[2], c[1] - fl[1] * p[1] / -p[2]))


def test_generated_layout_is_co3d_v2(sequences):
    cats = sorted(p.name for p in sequences.iterdir() if (p / "frame_annotations.jgz").is_file())
    assert cats
    frames = [f for c in cats for f in read_jgz(sequences / c / "frame_annotations.jgz")]
    seqs = [s for c in cats for s in read_jgz(sequences / c / "sequence_annotations.jgz")]
    assert len(frames) == 2 * FRAMES and {s["sequence_name"] for s in seqs} == {"seq00000", "seq00001"}
    f = frames[0]
    assert set(f) >= {"sequence_name", "frame_number", "frame_timestamp", "image", "mask", "viewpoint"}
    assert f["viewpoint"]["intrinsics_format"] == "ndc_isotropic"
    h, w = f["image"]["size"]
    assert h < w                                         # landscape, so the square crop is exercised
    assert (sequences / f["image"]["path"]).is_file() and (sequences / f["mask"]["path"]).is_file()


def pixel_ray(frame, u: float, v: float) -> tuple[np.ndarray, np.ndarray]:
    """World origin and unit direction through continuous pixel (u, v) of a raw frame's camera."""
    k = frame.intrinsics
    d_cam = np.array([(u - k["cx"]) / k["fl_x"], -(v - k["cy"]) / k["fl_y"], -1.0])
    d = frame.c2w[:3, :3] @ d_cam
    return frame.c2w[:3, 3], d / np.linalg.norm(d)


@pytest.mark.parametrize("fmt", ["co3d", "transforms"])
def test_pixel_and_loader_ray_hit_the_same_surface_point(sequences, fmt):
    """The round trip: the ray the loader gives for a pixel of a written frame (from the recorded
    camera, converted from PyTorch3D's NDC), taken back to the part's frame (ground_truth.json),
    hits the part exactly where the generator's exact mask says its own ray did."""
    ref = find_sequences(sequences, fmt)[0]
    folder = ref.source.parent / ref.name if fmt == "co3d" else ref.source.parent
    gt = json.loads((folder / "ground_truth.json").read_text())
    part_from_world = np.linalg.inv(np.asarray(gt["world_from_part"]))
    cap = Capturer(str(folder / "mesh.ply"), CaptureConfig(resolution=8, spp=1))
    frames = raw_frames(ref)
    assert [f.frame_number for f in frames] == list(range(FRAMES))
    from PIL import Image
    for frame in frames[:: FRAMES // 4]:
        mask = np.asarray(Image.open(frame.mask)) > 127
        h, w = mask.shape
        rows, cols = np.mgrid[0:h:3, 0:w:3]
        o, d = zip(*(pixel_ray(frame, c + 0.5, r + 0.5) for r, c in zip(rows.ravel(), cols.ravel(), strict=True)), strict=True)
        o = (part_from_world[:3, :3] @ np.array(o).T).T + part_from_world[:3, 3]
        d = (part_from_world[:3, :3] @ np.array(d).T).T
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        hit = cap.cast(o, d, np.ones(len(o)), (len(o),))["mask"]
        assert (hit == mask[rows.ravel(), cols.ravel()]).mean() > 0.99


def test_loader_normalises_like_a_cad_part(sequences):
    """Both formats give the same normalised sequence; the object lands in the cube, and the
    normalised cameras see masks that a Mitsuba cast of the part (placed by the loader's
    normalisation) reproduces."""
    co3d, tf = load_sequence(find_sequences(sequences, "co3d")[0]), load_sequence(find_sequences(sequences, "transforms")[0])
    np.testing.assert_array_equal(co3d.rgb, tf.rgb)
    np.testing.assert_allclose(co3d.c2w, tf.c2w, atol=1e-5)
    assert co3d.rgb.shape == (FRAMES, 128, 128, 3) and co3d.mask.any(axis=(1, 2)).all()
    from scipy import ndimage
    near = np.stack([ndimage.binary_dilation(m, iterations=2) for m in co3d.mask])
    assert (co3d.rgb[~near] == 255).all()             # background removed: white (edges anti-aliased)
    folder = co3d.ref.source.parent / co3d.ref.name
    world_from_part = np.asarray(json.loads((folder / "ground_truth.json").read_text())["world_from_part"])
    s = np.cbrt(np.linalg.det(world_from_part[:3, :3]))
    part_origin = co3d.scale * (world_from_part[:3, 3] - co3d.centre)
    assert np.linalg.norm(part_origin) < 0.1                          # the part's centre near the origin
    assert 0.7 < co3d.scale * s < 1.3                                 # and its size near the cube's
    norm_from_part = np.eye(4)
    norm_from_part[:3, :3] = co3d.scale * world_from_part[:3, :3]
    norm_from_part[:3, 3] = part_origin
    part_from_norm = np.linalg.inv(norm_from_part)
    cap = Capturer(str(folder / "mesh.ply"), CaptureConfig(resolution=128, spp=1))
    for i in (0, FRAMES // 2):
        o, d, z = camera.camera_rays(torch.as_tensor(co3d.c2w[i], dtype=torch.float64), 128)
        o = o.numpy() @ part_from_norm[:3, :3].T + part_from_norm[:3, 3]
        d = d.numpy() @ part_from_norm[:3, :3].T
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        cast = cap.cast(o, d, z.numpy(), (128, 128))["mask"]
        assert (cast == co3d.mask[i]).mean() > 0.98


def test_nearest_point_to_axes():
    eyes = np.array([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 3.0], [-1.0, -1.0, 1.0]])
    target = np.array([0.1, -0.2, 0.3])
    c2w = camera.look_at(torch.as_tensor(eyes), torch.as_tensor(target).expand(4, 3)).numpy()
    np.testing.assert_allclose(nearest_point_to_axes(c2w), target, atol=1e-9)


def first_frame_record(root: Path) -> tuple[Path, list, dict]:
    ann = sorted(root.glob("*/frame_annotations.jgz"))[0]
    frames = read_jgz(ann)
    return ann, frames, frames[0]


def rewrite(ann: Path, frames: list) -> None:
    with gzip.open(ann, "wt") as f:
        json.dump(frames, f)


def test_missing_mask_names_the_frame(sequences, tmp_path):
    root = copy_of(sequences, tmp_path)
    _, _, f = first_frame_record(root)
    (root / f["mask"]["path"]).unlink()
    ref = find_sequences(root)[0]
    with pytest.raises(FileError, match=r"frame000001\.png: missing"):
        load_sequence(ref)


def test_frame_without_a_pose(sequences, tmp_path):
    root = copy_of(sequences, tmp_path)
    ann, frames, f = first_frame_record(root)
    f["viewpoint"] = None
    rewrite(ann, frames)
    with pytest.raises(FileError, match=r"frame 0 \(.*frame000001\.jpg\): no camera pose"):
        load_sequence(find_sequences(root)[0])


def test_transforms_frame_without_a_pose(sequences, tmp_path):
    root = copy_of(sequences, tmp_path)
    tf = sorted(root.glob("*/*/transforms.json"))[0]
    data = json.loads(tf.read_text())
    del data["frames"][3]["transform_matrix"]
    tf.write_text(json.dumps(data))
    with pytest.raises(FileError, match=r"frame 3 \(images/frame000004\.jpg\): no camera pose"):
        load_sequence(find_sequences(root, "transforms")[0])


@pytest.mark.parametrize("shape, needle", [((40, 40), "mask is 40x40 pixels"), (None, "empty mask")])
def test_non_square_or_empty_mask(sequences, tmp_path, shape, needle):
    """A mask that is not its image's size (a square one for a landscape frame), or that is empty."""
    from PIL import Image
    root = copy_of(sequences, tmp_path)
    _, _, f = first_frame_record(root)
    h, w = f["image"]["size"]
    Image.fromarray(np.zeros(shape or (h, w), np.uint8)).save(root / f["mask"]["path"])
    with pytest.raises(FileError, match=needle):
        load_sequence(find_sequences(root)[0])


def test_annotation_file_that_is_not_gzip_json(sequences, tmp_path):
    root = copy_of(sequences, tmp_path)
    ann, _, _ = first_frame_record(root)
    ann.write_text("[not gzip]")
    with pytest.raises(FileError, match=r"frame_annotations\.jgz: not a CO3D annotation file"):
        find_sequences(root)


def test_generator_resumes_and_refuses_other_settings(sequences, tmp_path):
    root = copy_of(sequences, tmp_path)
    before = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    proc = run_module("render.build_sequences", "--out", str(root), "--sequences", "2", "--frames", str(FRAMES),
                      "--resolution", "96", "--spp", "4", "--no-progress")
    assert proc.returncode == 0, proc.stderr
    assert {p: p.read_bytes() for p in root.rglob("*") if p.is_file() and p.name != ".lock"} == \
           {p: b for p, b in before.items() if p.name != ".lock"}
    proc = run_module("render.build_sequences", "--out", str(root), "--sequences", "2", "--frames", "20",
                      "--resolution", "96", "--spp", "4", "--no-progress")
    assert proc.returncode == 2 and "built with other settings (frames)" in proc.stderr
