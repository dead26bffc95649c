"""Candidate-decision benchmark: ``python -m benchmarks.decision --data DIR --checkpoint CKPT [--episodes E]``.

Replays the start of E episodes (test objects, dataset views added one at a time) and times each
``candidate`` decision (20 candidates, 32x32 rays, 128 samples) three ways on the same decision:

* ``fast``: the field on a G^3 grid, updated incrementally (each view's decoder features at the
  grid points are kept, so a new view costs one view plus the cross-view layers) — what nbv.run uses;
* ``regrid``: the same grid recomputed from scratch for every decision (the cache's baseline);
* ``direct``: the network queried at every ray sample (candidates x rays x samples x K views).

Reports the speed-ups, how often fast and direct choose the same view, the direct-path uncertainty
of the fast pick relative to the direct pick (1 = as good), and peak memory.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.inputs import model_and_objects
from common.cli import command, peak_memory_mib, shipped_path
from common.hashing import stable_seed
from nbv.fields.builtin import CachedField, ModelField
from nbv.policies.builtin import candidate_policy
from nbv.scoring.uncertainty import PRESETS
from render.dataset import load_views, object_dir


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.decision")
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=shipped_path("checkpoints/cpu3d.pt"))
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--budget", type=int, default=4, help="decisions per episode = budget - 1 (K = 1..budget-1)")
    p.add_argument("--grid", type=int, default=32)
    p.add_argument("--skip-direct", action="store_true")
    args = p.parse_args(argv)


    model, ids = model_and_objects(args.checkpoint, args.data)
    cfg = PRESETS["paper-3d"]
    rows = []
    for e in range(args.episodes):
        oid = ids[e % len(ids)]
        views = load_views(object_dir(args.data, oid))
        base = ModelField(model)
        fast_field = CachedField(base, args.grid)
        for k in range(1, args.budget):
            fast_field.add_view(views["rgb"][k - 1], views["mask"][k - 1], views["c2w"][k - 1])
            acquired = views["c2w"][:k, :3, 3].astype(np.float64)
            seed = stable_seed("bench", e, k)

            def timed(field_, acquired=acquired, seed=seed):   # called right away, in this iteration
                t0 = time.perf_counter()
                d = candidate_policy(field_, acquired, np.random.default_rng(seed), cfg)
                return d, time.perf_counter() - t0

            fast, t_fast = timed(fast_field)
            regrid, t_regrid = timed(CachedField(base, args.grid, reuse_view_features=False))
            if not np.allclose(fast.candidate_uncertainty, regrid.candidate_uncertainty, rtol=1e-4, atol=1e-6):
                raise SystemExit("benchmarks.decision: the incremental grid disagrees with the recomputed one")
            same = quality = float("nan")
            t_direct = float("nan")
            if not args.skip_direct:
                with torch.no_grad():
                    direct, t_direct = timed(base)
                same = float(np.allclose(fast.position, direct.position))
                u = direct.candidate_uncertainty
                quality = float(u[int(np.argmax(fast.candidate_uncertainty))] / u.max())
            rows.append((oid, k, t_fast, t_regrid, t_direct, same, quality))
            print(f"{oid} K={k}: fast {t_fast:.2f} s, regrid {t_regrid:.2f} s, direct {t_direct:.2f} s, "
                  f"same view {same}, pick quality {quality:.3f}", flush=True)
    a = np.array([r[2:] for r in rows])
    print(f"\ncandidate decision: 20 candidates x {cfg.resolution}x{cfg.resolution} rays x {cfg.samples} samples, "
          f"grid {args.grid}^3, torch threads {torch.get_num_threads()}")
    print(f"{'object':<12}{'K':>3}{'fast s':>9}{'regrid s':>10}{'direct s':>10}{'vs regrid':>11}{'vs direct':>11}"
          f"{'same':>6}{'quality':>9}")
    for r in rows:
        print(f"{r[0]:<12}{r[1]:>3}{r[2]:>9.2f}{r[3]:>10.2f}{r[4]:>10.2f}{r[3] / r[2]:>10.1f}x{r[4] / r[2]:>10.1f}x"
              f"{'-' if r[5] != r[5] else int(r[5]):>6}{r[6]:>9.3f}")
    m = np.nanmean(a, 0) if np.isfinite(a[:, 2]).any() else np.r_[a[:, :2].mean(0), np.nan, np.nan, np.nan]
    print(f"{'mean':<12}{'':>3}{m[0]:>9.2f}{m[1]:>10.2f}{m[2]:>10.2f}{m[1] / m[0]:>10.1f}x{m[2] / m[0]:>10.1f}x"
          f"{m[3]:>6.0%}{m[4]:>9.3f}")
    print(f"peak memory (max RSS): {peak_memory_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
