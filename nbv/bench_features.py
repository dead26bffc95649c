"""What the learned scorer's features cost per decision: ``python -m nbv.bench_features
[--data DIR] [--checkpoint CKPT] [--split S] [--episodes E] [--budget B]``.

Replays the start of E episodes (test objects, dataset views added one at a time, as nbv.bench)
and times, per decision (20 candidates, 32x32 rays, 128 samples, the fast grid), the candidate
features of ``nbv.scorer.FEATURES`` without the traced visibility features (what a scorer that
does not weight them computes) and with them; checks that the other features are the same both ways.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from render.cli import fail, peak_memory_mib


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m nbv.bench_features", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/cpu3d.pt"))
    p.add_argument("--split", default="test", help="the objects to replay: train, val, test or all")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--budget", type=int, default=5, help="decisions per episode = budget - 1 (K = 1..budget-1)")
    p.add_argument("--grid", type=int, default=32, help="the decision grid (nbv.run's default)")
    args = p.parse_args(argv)
    import torch
    from model.checkpoint import load_model
    from nbv.fields import CachedField, ModelField
    from nbv.policies import admissible_positions
    from nbv.scorer import FEATURES, VISIBILITY_FEATURES, candidate_features
    from nbv.uncertainty import PRESETS
    from render.camera import stable_seed
    from render.dataset import load_views, object_ids

    try:
        model, _ = load_model(args.checkpoint)
        ids = object_ids(args.data, args.split)
    except (FileNotFoundError, ValueError) as exc:           # a CheckpointError is a ValueError
        fail(str(exc))
    cfg = PRESETS["tuned-3d"]
    traced = [FEATURES.index(n) for n in VISIBILITY_FEATURES]
    rest = [i for i in range(len(FEATURES)) if i not in traced]
    rows = []
    for e in range(args.episodes):
        oid = ids[e % len(ids)]
        views = load_views(args.data / "objects" / oid)
        field_ = CachedField(ModelField(model), args.grid)
        for k in range(1, args.budget):
            field_.add_view(views["rgb"][k - 1], views["mask"][k - 1], views["c2w"][k - 1])
            acquired = views["c2w"][:k, :3, 3].astype(np.float64)
            cands = admissible_positions(np.random.default_rng(stable_seed("bench-features", e, k)), acquired, 20)
            field_.grid()                                   # built once per decision either way: not timed
            t0 = time.perf_counter()
            plain = candidate_features(field_, cands, acquired, cfg, visibility=False)
            t1 = time.perf_counter()
            full = candidate_features(field_, cands, acquired, cfg)
            times = (t1 - t0, time.perf_counter() - t1)
            if not np.array_equal(full[:, rest], plain[:, rest]) or not np.isfinite(full).all():
                raise SystemExit("nbv.bench_features: the features differ with and without the traced ones")
            rows.append((oid, k, *times))
            print(f"{oid} K={k}: without {times[0]:.2f} s, with {times[1]:.2f} s", flush=True)
    print(f"\nfeatures of one decision: 20 candidates x {cfg.resolution}x{cfg.resolution} rays x {cfg.samples} samples, "
          f"grid {args.grid}^3, torch threads {torch.get_num_threads()}")
    print(f"{'object':<12}{'K':>3}{'without s':>11}{'with s':>9}{'ratio':>8}")
    for oid, k, a, b in rows:
        print(f"{oid:<12}{k:>3}{a:>11.2f}{b:>9.2f}{b / a:>7.1f}x")
    a, b = np.mean([r[2] for r in rows]), np.mean([r[3] for r in rows])
    print(f"{'mean':<12}{'':>3}{a:>11.2f}{b:>9.2f}{b / a:>7.1f}x")
    print(f"peak memory (max RSS): {peak_memory_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
