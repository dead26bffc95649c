"""Exploration: which geometric property of the *true* view explains what a view adds to the IoU?

    python scripts/explore_true_view.py [--sets NAME=DATA,...] [--resolution 32] [--samples 64] [--out TABLE.json]

``scripts/explore_view_intrinsic.py`` found that a candidate's measured IoU gain is to a large part
a property of the object and the direction (another trajectory's gains predict it), not of the
views acquired so far. Here every committed decision is regenerated the same way (seeded streams,
checked against the saved position features) and each candidate's true view is described from
the ground-truth mesh alone, by ray casts (trimesh with Embree, independent of Mitsuba and of the
model), on the candidate's R x R rays (the pixel centres of the project's camera) and S samples
between near and far:

* ``true_area``: share of rays that hit the part; ``true_outline``: share of neighbouring ray
  pairs (rows and columns) of which exactly one hits (the silhouette's perimeter);
  ``true_depth_edges``: pairs both hitting whose first-hit depths differ by more than a tenth of
  the cube side; ``true_layers``: mean number of entries into the part per hitting ray;
  ``true_hidden``: share of the part's samples behind a ray's first exit (material a view cannot
  see);
* against the visual hull of the acquired views' exact masks (ray cast at the dataset's
  resolution): ``true_hull_excess``: share of rays through the hull that miss the part (the
  ground-truth counterpart of the scorer's ``hull_excess``); ``true_carve``: mean hull length of
  the rays that miss the part / cube side (what the view's silhouette carves from the hull);
  ``true_hull_empty``: mean length of truly empty hull along every ray / cube side.

Each is scored like a policy (mean within-decision Spearman with the measured gains, share of the
random-to-oracle gap closed by its largest value) beside the other-trajectory kernel prediction of
explore_view_intrinsic (``other init, every step, axis, 20 deg``) on the same decisions. Nothing
is fitted; nothing ships.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from explore_view_intrinsic import (BESIDE_WIDTH, KINDS, evaluate, kernel_predictions, print_rows,  # noqa: E402
                                    regenerate, zscores)
from model.visual_hull import visual_hull  # noqa: E402
from render.camera import CUBE_HALF, FAR, NEAR, camera_rays, look_at  # noqa: E402
from render.cli import fail  # noqa: E402

DEFAULT_SETS = {"docs/results/decisions-s17/tune-probe-s16.npz": "data/abc-probe",
                "docs/results/decisions-s17/tune-features-s16.npz": "data/abc-tune",
                "docs/results/decisions-s17/tune-fresh5-s17.npz": "data/abc-fresh5",
                "docs/results/decisions-s24/tune-fresh9-s24.npz": "data/abc-fresh9"}
DESCRIPTORS = ("true_area", "true_outline", "true_depth_edges", "true_layers", "true_hidden",
               "true_hull_excess", "true_carve", "true_hull_empty")
MASK_RESOLUTION = 128


def ray_hits(mesh: trimesh.Trimesh, origins: np.ndarray, dirs: np.ndarray) -> list[np.ndarray]:
    """Per ray (M,) the sorted distances of every crossing of the mesh's surface."""
    loc, ray, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=True)
    t = ((loc - origins[ray]) * dirs[ray]).sum(1)
    order = np.lexsort((t, ray))
    ray, t = ray[order], t[order]
    starts = np.searchsorted(ray, np.arange(len(origins)))
    ends = np.searchsorted(ray, np.arange(len(origins)), side="right")
    return [t[a:b] for a, b in zip(starts, ends)]


def true_mask(mesh: trimesh.Trimesh, position: np.ndarray, resolution: int) -> np.ndarray:
    """(R, R) bool: the camera at ``position``'s pixels whose centre ray hits the mesh."""
    o, d, _ = camera_rays(look_at(torch.as_tensor(position, dtype=torch.float64)), resolution)
    return mesh.ray.intersects_any(o.numpy(), d.numpy()).reshape(resolution, resolution)


def neighbour_pairs(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R, R) -> the two values of every pair of neighbouring cells (rows, then columns), flattened."""
    return (np.concatenate([a[:, :-1].ravel(), a[:-1, :].ravel()]),
            np.concatenate([a[:, 1:].ravel(), a[1:, :].ravel()]))


def describe(mesh: trimesh.Trimesh, position: np.ndarray, hull_views: tuple[np.ndarray, np.ndarray],
             resolution: int, samples: int) -> dict[str, float]:
    """The DESCRIPTORS of the true view at ``position``; hull_views = (masks (K, R', R'), c2w (K, 4, 4))."""
    o, d, _ = camera_rays(look_at(torch.as_tensor(position, dtype=torch.float64)), resolution)
    o, d = o.numpy(), d.numpy()
    hits = ray_hits(mesh, o, d)
    n_hits = np.array([len(h) for h in hits])
    hit = n_hits > 0
    first = np.array([h[0] if len(h) else np.nan for h in hits])
    t = np.linspace(NEAR, FAR, samples)
    step = t[1] - t[0]
    crossings = np.stack([np.searchsorted(h, t) for h in hits])           # (M, S) crossings before each sample
    inside = crossings % 2 == 1
    behind = crossings >= 2                                                # past the first exit
    pts = o[:, None] + t[None, :, None] * d[:, None]
    in_cube = (np.abs(pts) <= CUBE_HALF).all(-1)
    masks, c2w = hull_views
    hull = visual_hull(masks, c2w, pts.reshape(-1, 3)).reshape(inside.shape) > 0
    hull &= in_cube
    side = 2 * CUBE_HALF
    h2d, f2d = hit.reshape(resolution, resolution), first.reshape(resolution, resolution)
    a, b = neighbour_pairs(h2d)
    fa, fb = neighbour_pairs(f2d)
    both = a & b
    hull_rays = hull.any(1)
    return {
        "true_area": float(hit.mean()),
        "true_outline": float((a != b).mean()),
        "true_depth_edges": float((both & (np.abs(np.nan_to_num(fa - fb)) > 0.1 * side)).mean()),
        "true_layers": float((n_hits[hit] / 2).mean()) if hit.any() else 0.0,
        "true_hidden": float((inside & behind).sum() / max(inside.sum(), 1)),
        "true_hull_excess": float((hull_rays & ~hit).mean()),
        "true_carve": float((hull.sum(1) * step / side)[~hit].sum() / len(hit)),
        "true_hull_empty": float((hull & ~inside).sum(1).mean() * step / side),
    }


def parse_sets(text: str | None) -> dict[str, str]:
    if text is None:
        return dict(DEFAULT_SETS)
    out = {}
    for item in text.split(","):
        if "=" not in item:
            fail(f"--sets: {item!r} is not NPZ=DATA")
        k, v = item.split("=", 1)
        out[k] = v
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sets", default=None, help="NPZ=DATA,...: committed decisions and the dataset of their parts")
    p.add_argument("--resolution", type=int, default=32)
    p.add_argument("--samples", type=int, default=64)
    p.add_argument("--out", type=Path, default=None, help="write the descriptors (.npz) and the table (.json) here")
    args = p.parse_args(argv)
    sets = parse_sets(args.sets)
    for npz, data in sets.items():
        if not Path(npz).is_file():
            fail(f"{npz}: no such decisions file")
        if not (Path(data) / "objects").is_dir():
            fail(f"{data}: not a dataset (no objects/); build it with render.build_abc")
    parts, descriptors = [], []
    t0 = time.perf_counter()
    for npz, data in sets.items():
        part = regenerate(Path(npz))
        values = np.zeros(part["positions"].shape[:2] + (len(DESCRIPTORS),))
        meshes = {}
        for row in range(len(part["steps"])):
            oid = part["object_ids"][row]
            if oid not in meshes:
                path = Path(data) / "objects" / oid / "mesh.ply"
                if not path.is_file():
                    fail(f"{path}: missing (is {data} the dataset {npz} was searched on?)")
                meshes = {oid: trimesh.load(path, force="mesh")}
            mesh = meshes[oid]
            acquired = part["acquired"][row]
            hull_views = (np.stack([true_mask(mesh, a, MASK_RESOLUTION) for a in acquired]),
                          look_at(torch.as_tensor(acquired, dtype=torch.float64)).numpy())
            for j, c in enumerate(part["positions"][row]):
                v = describe(mesh, c, hull_views, args.resolution, args.samples)
                values[row, j] = [v[k] for k in DESCRIPTORS]
            if (row + 1) % 40 == 0:
                print(f"{npz}: {row + 1}/{len(part['steps'])} decisions, {time.perf_counter() - t0:.0f} s", flush=True)
        parts.append(part)
        descriptors.append(values)
    data = {k: np.concatenate([q[k] for q in parts]) for k in ("gains", "steps", "objects", "positions", "inits")}
    values = np.concatenate(descriptors)
    z = zscores(data["gains"])
    kernel, has_other = kernel_predictions(data, z, KINDS[1], BESIDE_WIDTH, True)
    rows = []
    for name, score in [(f"{KINDS[1]}, axis, {BESIDE_WIDTH} deg (measured gains)", kernel)] + \
            [(k, values[..., i]) for i, k in enumerate(DESCRIPTORS)]:
        for label, keep in (("all", np.ones(len(z), bool)), ("second init", has_other)):
            if name.startswith(KINDS[1]) and label == "all":
                continue
            rows.append({"predictor": f"{name} [{label}]", **evaluate(score, data["gains"], keep, data["objects"])})
        for step in sorted(set(data["steps"])):
            rows.append({"predictor": f"  step {step}",
                         **evaluate(score, data["gains"], has_other & (data["steps"] == step), data["objects"])})
    print(f"\n{len(z)} decisions of {len(set(data['objects']))} objects ({time.perf_counter() - t0:.0f} s); "
          "steps: decisions with a second init")
    print_rows(rows, 62)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.out.with_suffix(".tmp.npz"), descriptors=values, names=np.array(DESCRIPTORS),
                            gains=data["gains"], objects=data["objects"].astype(str), steps=data["steps"])
        Path(args.out.with_suffix(".tmp.npz")).replace(args.out.with_suffix(".npz"))
        args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
