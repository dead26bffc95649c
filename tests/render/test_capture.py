"""Masks and depth against an independent ray cast (trimesh + embree) from transforms.json."""
import json

import numpy as np
import pytest
import trimesh

from render.imageio import read_exr, read_png


def rays_from_transforms(meta: dict, frame: dict):
    """Pixel-centre rays written independently of render.camera, from the stored intrinsics."""
    w, h = int(meta["w"]), int(meta["h"])
    j, i = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    d_cam = np.stack([(j - meta["cx"]) / meta["fl_x"], -(i - meta["cy"]) / meta["fl_y"], -np.ones_like(j)], -1)
    c2w = np.array(frame["transform_matrix"])
    d = d_cam.reshape(-1, 3) @ c2w[:3, :3].T
    return np.tile(c2w[:3, 3], (len(d), 1)), d / np.linalg.norm(d, axis=1, keepdims=True), c2w


@pytest.fixture(scope="module")
def objects(small_dataset):
    return sorted((small_dataset / "objects").iterdir())


def test_masks_and_depth_match_independent_ray_cast(objects):
    agree = total = 0
    rel_errors = []
    for obj in objects:
        mesh = trimesh.load(obj / "mesh.ply", force="mesh")
        meta = json.loads((obj / "transforms.json").read_text())
        for frame in meta["frames"]:
            o, d, c2w = rays_from_transforms(meta, frame)
            loc, ray_idx, _ = mesh.ray.intersects_location(o, d, multiple_hits=False)
            hit = np.zeros(len(o), bool)
            hit[ray_idx] = True
            mask = read_png(obj / frame["mask_path"]).reshape(-1) > 127
            agree += (hit == mask).sum()
            total += len(hit)
            zdepth = np.full(len(o), np.nan)
            zdepth[ray_idx] = (loc - c2w[:3, 3]) @ (-c2w[:3, 2])
            depth = read_exr(obj / frame["depth_file_path"])["Z"].reshape(-1)
            both = hit & mask
            rel_errors.append(np.abs(depth[both] - zdepth[both]) / zdepth[both])
            assert (depth[~mask] == 0).all()
    assert agree / total >= 0.999, f"mask agreement {agree / total:.5f}"
    rel = np.concatenate(rel_errors)
    assert np.median(rel) < 1e-5 and np.quantile(rel, 0.999) < 1e-4, (np.median(rel), rel.max())


def test_backprojected_depth_lies_on_surface(objects):
    obj = objects[0]
    mesh = trimesh.load(obj / "mesh.ply", force="mesh")
    meta = json.loads((obj / "transforms.json").read_text())
    frame = meta["frames"][0]
    o, d, c2w = rays_from_transforms(meta, frame)
    depth = read_exr(obj / frame["depth_file_path"])["Z"].reshape(-1)
    sel = depth > 0
    t = depth[sel] / (d[sel] @ (-c2w[:3, 2]))  # z-depth -> distance along the unit ray
    pts = o[sel] + t[:, None] * d[sel]
    _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
    assert sel.sum() > 100
    assert np.quantile(dist, 0.999) < 1e-4, dist.max()


def test_rgb_is_specular_object_on_white(objects):
    obj = objects[0]
    rgb = read_png(obj / "rgb/000.png")
    mask = read_png(obj / "mask/000.png") > 127
    assert rgb.shape == mask.shape + (3,)
    # background (away from the anti-aliased silhouette) is pure white
    from scipy import ndimage
    far = ~ndimage.binary_dilation(mask, iterations=2)
    assert (rgb[far] == 255).all()
    assert rgb[mask].mean() < 250  # the object is visibly shaded


def test_normals_are_unit_on_object(objects):
    n = read_exr(objects[0] / "normal/000.exr")["N"]
    mask = read_png(objects[0] / "mask/000.png") > 127
    assert np.allclose(np.linalg.norm(n[mask], axis=-1), 1, atol=1e-4)
    assert (n[~mask] == 0).all()


def test_direct_integrator_has_the_expectation_of_mitsuba_path(objects):
    """The one-kernel ``direct`` RGB integrator against Mitsuba's ``path`` (max depth 2) at 512 spp:
    the same image up to Monte Carlo noise, no bias in the image mean or per channel."""
    from dataclasses import replace

    import torch

    from render import camera
    from render.capture import CaptureConfig, Capturer
    c2w = camera.look_at(torch.tensor([0.45, -0.5, 0.4], dtype=torch.float64)).numpy()
    cfg = CaptureConfig(resolution=32, spp=512)
    images = {name: Capturer(str(objects[0] / "mesh.ply"), replace(cfg, integrator=name)).rgb(c2w, 3)
              for name in ("path", "direct")}
    diff = images["direct"] - images["path"]
    on_object = images["path"].mean(-1) < 0.99
    assert on_object.mean() > 0.1                              # the view sees the part
    assert np.abs(diff.reshape(-1, 3).mean(0)).max() < 3e-3, diff.reshape(-1, 3).mean(0)
    assert np.abs(diff[on_object]).mean() < 0.015, np.abs(diff[on_object]).mean()
    assert (images["direct"][~on_object] == images["path"][~on_object]).mean() > 0.9   # exact white background


@pytest.mark.parametrize("integrator", ["path", "direct"])
def test_rgb_with_fewer_samples_per_pixel_is_a_noisier_image_of_the_same_scene(objects, integrator):
    """Capturer.rgb(spp=s) (benchmarks.oracle's cheap screen captures): the config's spp by default, the
    same expectation with fewer samples (more noise, not another image), and spp < 1 refused."""
    import torch

    from render import camera
    from render.capture import CaptureConfig, Capturer
    c2w = camera.look_at(torch.tensor([0.45, -0.5, 0.4], dtype=torch.float64)).numpy()
    cap = Capturer(str(objects[0] / "mesh.ply"), CaptureConfig(resolution=32, spp=64, integrator=integrator))
    full, default, few = cap.rgb(c2w, 3), cap.rgb(c2w, 3, spp=None), cap.rgb(c2w, 3, spp=4)
    assert np.array_equal(full, default)
    on_object = full.mean(-1) < 0.99
    assert on_object.mean() > 0.1
    assert not np.array_equal(few[on_object], full[on_object])
    assert abs(few[on_object].mean() - full[on_object].mean()) < 0.01           # same expectation
    noise = [np.abs(cap.rgb(c2w, seed, spp=n) - cap.rgb(c2w, seed + 100, spp=n))[on_object].mean() for n, seed in ((4, 5), (64,
                                                                                                                            7))]
    assert noise[0] > 2 * noise[1], noise                                        # 16x the samples: about 4x less noise
    with pytest.raises(ValueError, match="spp 0"):
        cap.rgb(c2w, 3, spp=0)


def test_legacy_datasets_read_as_built_with_path(small_dataset):
    from render.dataset import capture_config_of, with_legacy_defaults
    old = {"capture": {"spp": 16}, "views": 25}
    assert with_legacy_defaults(old)["capture"] == {"spp": 16, "integrator": "path"}
    assert with_legacy_defaults(old)["views"] == 25
    assert capture_config_of(small_dataset).integrator == "path"     # built with the default
