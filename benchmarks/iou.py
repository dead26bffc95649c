"""IoU benchmark of nbv.run: ``python -m benchmarks.iou --data DIR --checkpoint CKPT [--episodes E]``.

nbv.run measures the true IoU after every acquisition on 100k uniform points. Two ways, on the
same reconstructions (test objects, dataset views added one at a time, K = 1..budget):

* ``exact``: the network at every point (per-view features kept across acquisitions) — the
  protocol as written;
* ``banded``: a G^3 grid (``--grid``: nbv.run's band grid, by default its 32^3 decision grid)
  decides every point whose grid cell lies wholly on one side of 0.5 by more than the margin, the
  network the rest.

For each margin the table gives the share of points the network still answered, the points whose
label differs from exact (worst and total over all reconstructions), the largest |IoU difference|,
and the seconds of each way (banded with and without building the grid).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.inputs import model_and_objects
from common.cli import command, margin_list, peak_memory_mib, shipped_path
from model.inference import iou
from nbv.episodes.episode import Episode
from nbv.fields.builtin import CachedField, ModelField
from render.dataset import load_views, object_dir


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.iou", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=shipped_path("checkpoints/cpu3d.pt"))
    p.add_argument("--episodes", type=int, default=4, help="test objects, one episode each")
    p.add_argument("--budget", type=int, default=5)
    p.add_argument("--grid", type=int, default=32, help="the band grid (nbv.run's default: its 32^3 decision grid)")
    p.add_argument("--points", type=int, default=100000)
    p.add_argument("--margins", type=margin_list, default=[0.05, 0.1, 0.2, 0.3])
    args = p.parse_args(argv)


    margins = args.margins
    model, ids = model_and_objects(args.checkpoint, args.data)
    rows = []  # (object, K, exact s, grid s, exact IoU, [(asked, differing, IoU, s) per margin])
    for e in range(args.episodes):
        oid = ids[e % len(ids)]
        ep = Episode(object_dir(args.data, oid), args.points)
        views = load_views(object_dir(args.data, oid))
        base = ModelField(model)
        cached = CachedField(base, args.grid)
        for k in range(1, args.budget + 1):
            cached.add_view(views["rgb"][k - 1], views["mask"][k - 1], views["c2w"][k - 1])
            t0 = time.perf_counter()
            with torch.no_grad():
                exact = base.occupancy_fixed("iou", ep.points).numpy() > 0.5
            t_exact = time.perf_counter() - t0
            t0 = time.perf_counter()
            cached.grid()
            t_grid = time.perf_counter() - t0
            per_margin = []
            for m in margins:
                t0 = time.perf_counter()
                pred, asked = cached.occupied(ep.points, m)
                t = time.perf_counter() - t0
                pred = pred.numpy()
                per_margin.append((asked / len(pred), int((pred != exact).sum()), iou(pred, ep.labels), t))
            rows.append((oid, k, t_exact, t_grid, iou(exact, ep.labels), per_margin))
            print(f"{oid} K={k}: exact {t_exact:.2f} s, grid {t_grid:.2f} s, " + ", ".join(
                f"m={m}: asked {a:.1%} differ {d} ({t:.2f} s)" for m, (a, d, _, t) in zip(margins, per_margin, strict=False)),
                flush=True)
    n_rec = len(rows)
    t_exact = np.mean([r[2] for r in rows])
    t_grid = np.mean([r[3] for r in rows])
    print(f"\nIoU on {args.points} points: {n_rec} reconstructions ({args.episodes} test objects x K = 1..{args.budget}), "
          f"grid {args.grid}^3, torch threads {torch.get_num_threads()}; exact {t_exact:.2f} s per IoU")
    print(f"{'margin':>7}{'asked':>8}{'differ max':>11}{'differ all':>11}{'|dIoU| max':>11}{'banded s':>9}"
          f"{'+grid s':>9}{'vs exact':>9}{'+grid':>8}")
    for j, m in enumerate(margins):
        asked = np.mean([r[5][j][0] for r in rows])
        differ = [r[5][j][1] for r in rows]
        d_iou = max(abs(r[5][j][2] - r[4]) for r in rows)
        t = np.mean([r[5][j][3] for r in rows])
        print(f"{m:>7.2f}{asked:>8.1%}{max(differ):>11d}{sum(differ):>11d}{d_iou:>11.5f}{t:>9.2f}{t + t_grid:>9.2f}"
              f"{t_exact / t:>8.1f}x{t_exact / (t + t_grid):>7.1f}x")
    print(f"peak memory (max RSS): {peak_memory_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
