"""Ground-truth benchmark: ``python -m render.bench [--objects N] [--resolution R] [--spp S]``.

Prints a table: views/s for RGB + exact mask + depth (+ normals), seconds per object for the
128^3 occupancy by ray parity next to ``trimesh.Trimesh.contains`` on the same grid (ratio measured
in the same run, and the fraction of cells where they disagree), and peak memory.
"""
from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import torch


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m render.bench")
    p.add_argument("--objects", type=int, default=4)
    p.add_argument("--views", type=int, default=25)
    p.add_argument("--resolution", type=int, default=128)
    p.add_argument("--spp", type=int, default=16)
    args = p.parse_args(argv)
    from render import camera
    from render.capture import CaptureConfig, Capturer
    from render.meshes import normalise
    from render.occupancy import grid_coords, occupancy_grid
    from render.shapes import make_part

    cfg = CaptureConfig(resolution=args.resolution, spp=args.spp)
    c = grid_coords()
    grid = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.objects):
            mesh, family = make_part(camera.stable_seed("bench", k))
            mesh = normalise(mesh)
            ply = str(Path(tmp) / f"{k}.ply")
            mesh.export(ply)
            cap = Capturer(ply, cfg)
            c2ws = camera.look_at(torch.as_tensor(camera.sphere_positions(args.views, k))).numpy()
            cap.rgb(c2ws[0], 0)  # compile the kernels once
            cap.geometry(c2ws[:1])
            t0 = time.perf_counter()
            for i, c2w in enumerate(c2ws):
                cap.rgb(c2w, i)
            t_rgb = time.perf_counter() - t0
            t0 = time.perf_counter()
            cap.geometry(c2ws)
            t_geo = time.perf_counter() - t0
            t0 = time.perf_counter()
            occ = occupancy_grid(cap.scene)
            t_occ = time.perf_counter() - t0
            t0 = time.perf_counter()
            ref = mesh.contains(grid).reshape(occ.shape)
            t_contains = time.perf_counter() - t0
            rows.append((family, args.views / (t_rgb + t_geo), t_rgb / args.views * 1e3, t_geo / args.views * 1e3,
                         t_occ, t_contains, float((ref != occ).mean())))
    print(f"\nMitsuba {args.resolution}x{args.resolution}, {args.spp} spp, {args.views} views/object, "
          f"torch threads {torch.get_num_threads()}")
    print(f"{'object':<18}{'views/s':>9}{'rgb ms':>9}{'geo ms':>9}{'occ s':>8}{'contains s':>12}{'speed-up':>10}{'disagree':>10}")
    for r in rows:
        print(f"{r[0]:<18}{r[1]:>9.1f}{r[2]:>9.1f}{r[3]:>9.2f}{r[4]:>8.2f}{r[5]:>12.2f}{r[5] / r[4]:>9.1f}x{r[6]:>10.1e}")
    a = np.array([r[1:] for r in rows])
    print(f"{'mean':<18}{a[:, 0].mean():>9.1f}{a[:, 1].mean():>9.1f}{a[:, 2].mean():>9.2f}{a[:, 3].mean():>8.2f}"
          f"{a[:, 4].mean():>12.2f}{a[:, 4].mean() / a[:, 3].mean():>9.1f}x{a[:, 5].mean():>10.1e}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS): {peak:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
