"""Training data: objects of a dataset split held in memory, and batch sampling.

Query points are grid points of the GT occupancy grid (so labels are exact): a share drawn
uniformly over the grid and the rest from cells on the surface (a cell whose 6-neighbourhood
contains both labels), where the decision boundary is learnt.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage
from tqdm import tqdm

from render.camera import camera_rays
from render.dataset import load_object_occupancy, load_views, object_dir, object_ids, read_manifest
from render.occupancy import grid_coords
from render.sequences import load_sequence, sequences_of_split
from render.shapes import random_rotation


@dataclass
class ObjectData:
    object_id: str
    rgb: np.ndarray          # (V, R, R, 3) uint8
    mask: np.ndarray         # (V, R, R) bool
    c2w: np.ndarray          # (V, 4, 4) float32
    occupancy: np.ndarray | None    # (G, G, G) bool; None for a recorded sequence (2D supervision only)
    surface: np.ndarray | None      # (S,) flat indices of surface cells


def surface_cells(occ: np.ndarray) -> np.ndarray:
    """Flat indices of grid cells with a label change in their 6-neighbourhood."""
    boundary = ndimage.binary_dilation(occ) & ~ndimage.binary_erosion(occ)
    return np.flatnonzero(boundary)


def load_split(root: Path, split: str, limit: int | None = None, progress: bool = True) -> list[ObjectData]:
    """The objects of a split (the first ``limit``), each checked against the manifest before use."""
    ids = object_ids(root, split)[:limit]
    manifest = read_manifest(root)
    out = []
    for oid in tqdm(ids, desc=f"loading {split}", disable=not progress, leave=False):
        d = object_dir(root, oid, manifest)
        views = load_views(d)
        occ = load_object_occupancy(d)
        out.append(ObjectData(oid, views["rgb"], views["mask"], views["c2w"], occ, surface_cells(occ)))
    return out


def load_sequence_split(root: Path, split: str, limit: int | None = None, progress: bool = True) -> list[ObjectData]:
    """The recorded sequences of a split (the first ``limit``), normalised (render.sequences), each as an
    object whose views are its frames (no occupancy: 2D supervision)."""
    refs = sequences_of_split(root, split, limit)
    return [ObjectData(r.name, s.rgb, s.mask, s.c2w, None, None)
            for r in tqdm(refs, desc=f"loading {split}", disable=not progress, leave=False)
            for s in [load_sequence(r)]]


def grid_points(flat: np.ndarray, n: int) -> np.ndarray:
    """(M,) flat grid indices -> (M, 3) float32 coordinates."""
    c = grid_coords(n)
    ix, iy, iz = np.unravel_index(flat, (n, n, n))
    return np.stack([c[ix], c[iy], c[iz]], -1).astype(np.float32)


def rotate_cameras(rotation: np.ndarray, c2w: np.ndarray) -> np.ndarray:
    """(..., 4, 4) camera-to-world turned with the object by a (3, 3) rotation about the origin, float32."""
    turn = np.eye(4)
    turn[:3, :3] = rotation
    return (turn @ c2w).astype(np.float32)


def sample_batch(objects: list[ObjectData], rng: np.random.Generator, batch: int, points: int,
                 surface_fraction: float, views: int, rotate: bool = False) -> dict[str, torch.Tensor]:
    """A batch of ``batch`` objects, each with ``views`` random input views and ``points`` queries.

    ``rotate``: each object turned with its cameras by a random rotation (the query points turn with
    it; the images and labels are those of the unturned object, which is what the turned scene shows).

    Returns:
        images (B, K, R, R, 3) uint8, masks (B, K, R, R) bool, c2w (B, K, 4, 4), points (B, N, 3),
        labels (B, N) float.
    """
    idx = rng.choice(len(objects), size=batch, replace=len(objects) < batch)
    imgs, masks, cams, pts, labels = [], [], [], [], []
    for i in idx:
        o = objects[i]
        v = rng.choice(len(o.c2w), size=views, replace=False)
        n = o.occupancy.shape[0]
        n_surf = int(points * surface_fraction) if len(o.surface) else 0
        flat = np.concatenate([rng.integers(0, n ** 3, size=points - n_surf),
                               o.surface[rng.integers(0, len(o.surface), size=n_surf)] if n_surf else
                               np.zeros(0, dtype=np.int64)])
        imgs.append(o.rgb[v])
        masks.append(o.mask[v])
        cams.append(o.c2w[v])
        pts.append(grid_points(flat, n))
        labels.append(o.occupancy.reshape(-1)[flat])
        if rotate:
            turn = random_rotation(rng)
            cams[-1] = rotate_cameras(turn, cams[-1])
            pts[-1] = (pts[-1] @ turn.T).astype(np.float32)
    return {"images": torch.from_numpy(np.stack(imgs)), "masks": torch.from_numpy(np.stack(masks)),
            "c2w": torch.from_numpy(np.stack(cams)),
            "points": torch.from_numpy(np.stack(pts)), "labels": torch.from_numpy(np.stack(labels)).float()}


def sample_ray_batch(objects: list[ObjectData], rng: np.random.Generator, batch: int, rays: int,
                     views: int, rotate: bool = False) -> dict[str, torch.Tensor]:
    """2D supervision: ``views`` input views, one other target view and ``rays`` random target pixels.

    ``rotate``: as :func:`sample_batch` (all cameras, the target's and its rays included, turn together).

    Returns:
        images (B, K, R, R, 3) uint8, masks (B, K, R, R) bool of the inputs, c2w (B, K, 4, 4),
        target_c2w (B, 4, 4), origins and
        directions (B, M, 3) of the target pixels' centre rays, colour (B, M, 3) in [0, 1] and
        mask (B, M) float (the exact mask, for the optional mask term).
    """
    idx = rng.choice(len(objects), size=batch, replace=len(objects) < batch)
    imgs, in_masks, cams, tcams, origins, dirs, colours, masks = [], [], [], [], [], [], [], []
    for i in idx:
        o = objects[i]
        v = rng.choice(len(o.c2w), size=views + 1, replace=False)
        inputs, target = v[:views], v[views]
        R = o.rgb.shape[1]
        pix = rng.integers(0, R * R, size=rays)
        c2w = rotate_cameras(random_rotation(rng), o.c2w[v]) if rotate else o.c2w[v]
        ray_o, ray_d, _ = camera_rays(torch.from_numpy(c2w[views]), R)
        imgs.append(o.rgb[inputs])
        in_masks.append(o.mask[inputs])
        cams.append(c2w[:views])
        tcams.append(c2w[views])
        origins.append(ray_o[pix])
        dirs.append(ray_d[pix])
        colours.append(o.rgb[target].reshape(-1, 3)[pix].astype(np.float32) / 255)
        masks.append(o.mask[target].reshape(-1)[pix].astype(np.float32))
    return {"images": torch.from_numpy(np.stack(imgs)), "masks": torch.from_numpy(np.stack(in_masks)),
            "c2w": torch.from_numpy(np.stack(cams)),
            "target_c2w": torch.from_numpy(np.stack(tcams)), "origins": torch.stack(origins).float(),
            "directions": torch.stack(dirs).float(), "colour": torch.from_numpy(np.stack(colours)),
            "mask": torch.from_numpy(np.stack(masks))}
