"""Ground-truth benchmark: ``python -m benchmarks.ground_truth [--objects N] [--resolution R] [--spp S]``.

Prints a table: views/s for RGB + exact mask + depth (+ normals) with each RGB integrator
(``direct``, and Mitsuba's ``path`` as the reference, same run, same views), seconds per object for
the 128^3 occupancy by ray parity next to ``trimesh.Trimesh.contains`` on the same grid (ratio
measured in the same run, and the fraction of cells where they disagree), and peak memory.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import torch

from common.cli import command, peak_memory_mib
from common.hashing import stable_seed
from render import camera
from render.capture import CaptureConfig, Capturer
from render.meshes import normalise
from render.occupancy import grid_coords, occupancy_grid
from render.shapes import make_part


def render_all(cap, c2ws) -> list:
    """RGB captures of every (4, 4) camera of ``c2ws`` with ``cap`` (a render.capture.Capturer)."""
    return [cap.rgb(c2w, i) for i, c2w in enumerate(c2ws)]


def median_seconds(fn, repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.ground_truth")
    p.add_argument("--objects", type=int, default=4)
    p.add_argument("--views", type=int, default=25)
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--repeats", type=int, default=3, help="each timing is the median of this many runs")
    args = p.parse_args(argv)

    cfg = CaptureConfig(resolution=args.resolution, spp=args.spp)
    integrators = ("direct", "path")
    c = grid_coords()
    grid = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.objects):
            mesh, family = make_part(stable_seed("bench", k))
            mesh = normalise(mesh)
            ply = str(Path(tmp) / f"{k}.ply")
            mesh.export(ply)
            c2ws = camera.look_at(torch.as_tensor(camera.sphere_positions(args.views, k))).numpy()
            t_rgb = {}
            for name in integrators:
                cap = Capturer(ply, replace(cfg, integrator=name))
                cap.rgb(c2ws[0], 0)  # compile the kernels once
                t_rgb[name] = median_seconds(partial(render_all, cap, c2ws), args.repeats) / args.views
            cap.geometry(c2ws[:1])
            t_geo = median_seconds(partial(cap.geometry, c2ws), args.repeats) / args.views
            t0 = time.perf_counter()
            occ = occupancy_grid(cap.scene)
            t_occ = time.perf_counter() - t0
            t0 = time.perf_counter()
            ref = mesh.contains(grid).reshape(occ.shape)
            t_contains = time.perf_counter() - t0
            rows.append((family, 1 / (t_rgb["direct"] + t_geo), 1 / (t_rgb["path"] + t_geo), t_rgb["direct"] * 1e3,
                         t_rgb["path"] * 1e3, t_geo * 1e3, t_occ, t_contains, float((ref != occ).mean())))
    print(f"\nMitsuba {args.resolution}x{args.resolution}, {args.spp} spp, {args.views} views/object, "
          f"torch threads {torch.get_num_threads()}, median of {args.repeats} runs; "
          f"views/s = RGB + exact mask + depth + normals")
    head = ("object", "views/s", "(path)", "direct ms", "path ms", "geo ms", "occ s", "contains s", "speed-up", "disagree")
    print(f"{head[0]:<18}{head[1]:>9}{head[2]:>8}{head[3]:>11}{head[4]:>9}{head[5]:>8}{head[6]:>7}{head[7]:>12}"
          f"{head[8]:>10}{head[9]:>10}")

    def line(name, r):
        print(f"{name:<18}{r[0]:>9.1f}{r[1]:>8.1f}{r[2]:>11.1f}{r[3]:>9.1f}{r[4]:>8.2f}{r[5]:>7.2f}{r[6]:>12.2f}"
              f"{r[6] / r[5]:>9.1f}x{r[7]:>10.1e}")

    for r in rows:
        line(r[0], r[1:])
    a = np.array([r[1:] for r in rows])
    mean = a.mean(0)
    mean[0] = 1 / (a[:, 2] + a[:, 4]).mean() * 1e3  # views/s of the mean time per view, not the mean rate
    mean[1] = 1 / (a[:, 3] + a[:, 4]).mean() * 1e3
    line("mean", mean)
    print(f"direct integrator vs Mitsuba path: {a[:, 3].mean() / a[:, 2].mean():.2f}x faster RGB")
    print(f"peak memory (max RSS): {peak_memory_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
