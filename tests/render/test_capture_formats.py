"""Captures in the formats people have: the same generated sequence written as CO3D (with its
transforms.json), as a COLMAP model and as a Blender / NeRF-synthetic folder reads back as the same
normalised sequence and gives the same episodes; bad files are one line naming them."""
import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import run_module
from PIL import Image

from common.files import FileError
from render import camera
from render.colmap_format import ColmapImage, pinhole_intrinsics, quaternion_from_rotation, read_model, write_model
from render.sequences import find_sequences, load_sequence, raw_frames

LAYOUTS = ("co3d", "colmap", "blender")
BUILD = ("--sequences", "1", "--frames", "22", "--resolution", "40", "--spp", "2", "--no-progress")


@pytest.fixture(scope="module")
def layouts(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("layouts")
    out = {}
    for layout in LAYOUTS:
        out[layout] = root / layout
        proc = run_module("render.build_sequences", "--out", str(out[layout]), "--format", layout, *BUILD)
        assert proc.returncode == 0, proc.stderr
    return out


def _copy(src: Path, tmp_path: Path) -> Path:
    shutil.copytree(src, tmp_path / "copy")
    return tmp_path / "copy"


def test_opencv_pose_round_trip():
    """OpenCV world-to-camera <-> OpenGL camera-to-world: a world point in front of the OpenGL camera
    (negative z) is in front of the OpenCV one (positive z), at the same depth and pixel."""
    c2w = camera.look_at(camera.project_to_sphere(camera.torch.tensor([0.3, -0.5, 0.4], dtype=camera.torch.float64))).numpy()
    rot, t = camera.opencv_from_opengl(c2w)
    np.testing.assert_allclose(camera.opengl_from_opencv(rot, t), c2w, atol=1e-15)
    p = np.array([0.05, -0.1, 0.02])
    p_cv = rot @ p + t
    p_gl = np.linalg.inv(c2w) @ np.append(p, 1)
    np.testing.assert_allclose(p_cv, [p_gl[0], -p_gl[1], -p_gl[2]], atol=1e-15)
    assert p_cv[2] > 0
    q = quaternion_from_rotation(rot)
    assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-15


def test_every_layout_is_found_and_reads_as_the_same_sequence(layouts):
    """Poses to 1e-9 and masks equal. The images too for COLMAP; the Blender PNGs hold the same
    pixels, padded to the rendered square, and the resampling's ties at .5 may round one level
    differently there."""
    refs = {layout: find_sequences(root) for layout, root in layouts.items()}
    assert [r[0].format for r in refs.values()] == ["co3d", "colmap", "blender"]
    reference = load_sequence(find_sequences(layouts["co3d"], "transforms")[0])
    ref_frames = raw_frames(find_sequences(layouts["co3d"], "transforms")[0])
    for layout, (ref,) in refs.items():
        seq = load_sequence(ref)
        frames = raw_frames(ref)
        np.testing.assert_allclose(np.stack([f.c2w for f in frames]), np.stack([f.c2w for f in ref_frames]), atol=1e-9)
        np.testing.assert_allclose(seq.c2w, reference.c2w, atol=1e-9)
        assert seq.scale == pytest.approx(reference.scale, rel=1e-9)
        np.testing.assert_array_equal(seq.mask, reference.mask)
        diff = np.abs(seq.rgb.astype(int) - reference.rgb)
        assert diff.max() == 0 if layout in ("co3d", "colmap") else diff.max() <= 1 and (diff > 0).mean() < 1e-3
    blender = raw_frames(refs["blender"][0])
    assert [f.origin for f in blender].count("transforms_test.json") == 2 and blender[0].mask is None


def _episodes(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(f)]


def test_the_same_episodes_in_every_layout(layouts, tmp_path):
    rows = {}
    for layout, root in layouts.items():
        out = tmp_path / layout
        proc = run_module("nbv.run", "--sequences", str(root), "--split", "all", "--checkpoint",
                          "checkpoints/cpu2d-sequences.pt", "--out", str(out), "--inits", "1", "--budget", "2",
                          "--policies", "fvs,candidate", "--psnr-pixels", "50")
        assert proc.returncode == 0, proc.stderr[-2000:]
        rows[layout] = _episodes(out / "episodes.csv")
    assert rows["colmap"] == rows["co3d"] and len(rows["co3d"]) == 4
    # Blender: the same views chosen, the PSNR within 0.01 dB (the one-level rounding ties above)
    for a, b in zip(rows["blender"], rows["co3d"], strict=True):
        assert {k: v for k, v in a.items() if k != "psnr"} == {k: v for k, v in b.items() if k != "psnr"}
        assert abs(float(a["psnr"]) - float(b["psnr"])) < 0.01


def test_colmap_binary_models_read_like_text(layouts, tmp_path):
    import pycolmap
    model = next(layouts["colmap"].glob("*/*/sparse/0"))
    binary = tmp_path / "bin"
    binary.mkdir()
    pycolmap.Reconstruction(str(model)).write_binary(str(binary))
    a, b = read_model(model), read_model(binary)
    assert [im.name for im in a] == [im.name for im in b]
    np.testing.assert_allclose(np.stack([im.c2w for im in a]), np.stack([im.c2w for im in b]), atol=1e-12)


def test_colmap_camera_models():
    k = pinhole_intrinsics("SIMPLE_RADIAL", [50.0, 20.0, 15.0, 0.0], 40, 30, "cam")
    assert k == {"fl_x": 50.0, "fl_y": 50.0, "cx": 20.0, "cy": 15.0, "w": 40, "h": 30}
    with pytest.raises(FileError, match="cam: camera model OPENCV has distortion"):
        pinhole_intrinsics("OPENCV", [50, 50, 20, 15, 0.1, 0, 0, 0], 40, 30, "cam")
    with pytest.raises(FileError, match="cam: camera model FISHEYE cannot be used"):
        pinhole_intrinsics("FISHEYE", [50, 20, 15, 0.1], 40, 30, "cam")


def test_bad_colmap_captures_are_one_line(layouts, tmp_path):
    root = _copy(layouts["colmap"], tmp_path)
    folder = next(root.glob("*/*/sparse/0")).parent.parent
    images = sorted((folder / "images").iterdir())
    images[3].unlink()
    with pytest.raises(FileError, match=f"{images[3].name}: listed in .*images.txt but missing"):
        load_sequence(find_sequences(root)[0])
    shutil.copy(images[4], images[3])
    mask = folder / "masks" / images[5].with_suffix(".png").name
    Image.fromarray(np.zeros((7, 9), np.uint8)).save(mask)
    with pytest.raises(FileError, match=f"{mask.name}: mask is 9x7 pixels"):
        load_sequence(find_sequences(root)[0])
    mask.unlink()
    with pytest.raises(FileError, match=f"{images[5].name}: no mask"):
        load_sequence(find_sequences(root)[0])
    im = ColmapImage("a.jpg", np.eye(4), {"fl_x": 1.0, "fl_y": 1.0, "cx": 1.0, "cy": 1.0, "w": 2, "h": 2})
    write_model(tmp_path / "model", [im])
    text = (tmp_path / "model" / "cameras.txt").read_text().replace("PINHOLE", "OPENCV_FISHEYE")
    (tmp_path / "model" / "cameras.txt").write_text(text)
    with pytest.raises(FileError):
        read_model(tmp_path / "model")


def test_bad_blender_captures_are_one_line(layouts, tmp_path):
    root = _copy(layouts["blender"], tmp_path)
    folder = next(root.glob("*/*/transforms_train.json")).parent
    first = json.loads((folder / "transforms_train.json").read_text())["frames"][0]["file_path"]
    image = folder / f"{first}.png"
    rgba = np.asarray(Image.open(image)).copy()
    rgba[..., 3] = 0
    Image.fromarray(rgba).save(image)
    with pytest.raises(FileError, match=f"{image.name}: empty alpha channel"):
        load_sequence(find_sequences(root)[0])
    Image.fromarray(rgba[..., :3]).save(image)
    with pytest.raises(FileError, match=f"{image.name}: no mask"):
        load_sequence(find_sequences(root)[0])
    (folder / "transforms_val.json").write_text("{ not json")
    with pytest.raises(FileError, match="transforms_val.json: not valid JSON"):
        load_sequence(find_sequences(root)[0])


def test_a_forced_format_that_is_not_there_is_one_line(layouts):
    with pytest.raises(FileError, match="no sequences of colmap format"):
        find_sequences(layouts["blender"], "colmap")
    proc = run_module("nbv.run", "--sequences", str(layouts["blender"]), "--sequence-format", "colmap",
                      "--checkpoint", "checkpoints/cpu2d-sequences.pt", "--out", "/tmp/never-written")
    assert proc.returncode != 0 and "no sequences of colmap format" in proc.stderr.strip().splitlines()[-1]
    assert not Path("/tmp/never-written").exists()
