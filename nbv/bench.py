"""Candidate-decision benchmark: ``python -m nbv.bench --data DIR --checkpoint CKPT [--decisions N]``.

Times one ``candidate`` decision (20 candidates, 32x32 rays, 128 samples) on the fast path (the
field evaluated once on a grid and interpolated) and on the direct path (the network queried at
every ray sample), on the same decisions in the same run, and reports how often both choose the
same view, plus peak memory.
"""
from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m nbv.bench")
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/cpu3d.pt"))
    p.add_argument("--decisions", type=int, default=6)
    p.add_argument("--grid", type=int, default=32)
    p.add_argument("--skip-direct", action="store_true")
    args = p.parse_args(argv)
    from model.checkpoint import load_model
    from nbv.fields import CachedField, ModelField
    from nbv.policies import admissible_positions, candidate_policy
    from nbv.uncertainty import PRESETS
    from render.camera import stable_seed
    from render.dataset import load_views, object_ids

    model, _ = load_model(args.checkpoint)
    cfg = PRESETS["paper-3d"]
    ids = object_ids(args.data, "test")
    rows = []
    for k in range(args.decisions):
        oid = ids[k % len(ids)]
        views = load_views(args.data / "objects" / oid)
        n_views = 1 + k % 3
        base = ModelField(model)
        for i in range(n_views):
            base.add_view(views["rgb"][i], views["mask"][i], views["c2w"][i])
        acquired = views["c2w"][:n_views, :3, 3].astype(np.float64)
        seed = stable_seed("bench", k)
        cached = CachedField(base, args.grid)
        t0 = time.perf_counter()
        fast = candidate_policy(cached, acquired, np.random.default_rng(seed), cfg)
        t_fast = time.perf_counter() - t0
        if args.skip_direct:
            rows.append((oid, n_views, t_fast, float("nan"), float("nan")))
            continue
        t0 = time.perf_counter()
        slow = candidate_policy(base, acquired, np.random.default_rng(seed), cfg)
        t_direct = time.perf_counter() - t0
        rows.append((oid, n_views, t_fast, t_direct, float(np.allclose(fast.position, slow.position))))
        print(f"decision {k}: fast {t_fast:.2f} s, direct {t_direct:.2f} s, same view {bool(rows[-1][4])}", flush=True)
    a = np.array([r[2:] for r in rows])
    print(f"\ncandidate decision: 20 candidates x {cfg.resolution}x{cfg.resolution} rays x {cfg.samples} samples, "
          f"fast path grid {args.grid}^3")
    print(f"{'object':<12}{'K':>3}{'fast s':>9}{'direct s':>10}{'speed-up':>10}{'same':>6}")
    for r in rows:
        print(f"{r[0]:<12}{r[1]:>3}{r[2]:>9.2f}{r[3]:>10.2f}{r[3] / r[2]:>9.1f}x{int(r[4]) if r[4] == r[4] else '-':>6}")
    print(f"{'mean':<12}{'':>3}{a[:, 0].mean():>9.2f}{np.nanmean(a[:, 1]):>10.2f}"
          f"{np.nanmean(a[:, 1]) / a[:, 0].mean():>9.1f}x{np.nanmean(a[:, 2]):>6.0%}")
    print(f"peak memory (max RSS): {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
