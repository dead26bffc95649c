"""What the learned scorer's features cost per decision: ``python -m benchmarks.features
[--data DIR] [--checkpoint CKPT] [--split S] [--episodes E] [--budget B]``.

Replays the start of E episodes (test objects, dataset views added one at a time, as benchmarks.decision)
and times, per decision (20 candidates, 32x32 rays, 128 samples, the fast grid), the candidate
features of ``nbv.scoring.scorer.FEATURES`` without the costly ones (what a scorer that weights none of
them computes), with the traced visibility features, and (a model with a colour head) with the
imagined-view features instead; checks that the other features are the same every way.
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
from nbv.policies.builtin import admissible_positions
from nbv.scoring.imagined import supports_imagined
from nbv.scoring.scorer import FEATURES, IMAGINED, VISIBILITY_FEATURES, candidate_features
from nbv.scoring.uncertainty import PRESETS
from render.dataset import load_views, object_dir


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.features", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=shipped_path("checkpoints/cpu3d.pt"))
    p.add_argument("--split", default="test", help="the objects to replay: train, val, test or all")
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--budget", type=int, default=5, help="decisions per episode = budget - 1 (K = 1..budget-1)")
    p.add_argument("--grid", type=int, default=32, help="the decision grid (nbv.run's default)")
    args = p.parse_args(argv)


    model, ids = model_and_objects(args.checkpoint, args.data, args.split)
    cfg = PRESETS["tuned-3d"]
    traced = [FEATURES.index(n) for n in VISIBILITY_FEATURES]
    imagined = [FEATURES.index(n) for n in IMAGINED]
    rest = [i for i in range(len(FEATURES)) if i not in traced + imagined]
    rows = []
    for e in range(args.episodes):
        oid = ids[e % len(ids)]
        views = load_views(object_dir(args.data, oid))
        field_ = CachedField(ModelField(model), args.grid)
        can_imagine = supports_imagined(field_)
        for k in range(1, args.budget):
            field_.add_view(views["rgb"][k - 1], views["mask"][k - 1], views["c2w"][k - 1])
            acquired = views["c2w"][:k, :3, 3].astype(np.float64)
            cands = admissible_positions(np.random.default_rng(stable_seed("bench-features", e, k)), acquired, 20)
            field_.grid()                                   # built once per decision either way: not timed
            times, out = [], []
            for visibility, imagine in ((False, False), (True, False), (False, True)):
                if imagine and not can_imagine:
                    times.append(float("nan"))
                    continue
                t0 = time.perf_counter()
                out.append(candidate_features(field_, cands, acquired, cfg, visibility=visibility, imagined=imagine))
                times.append(time.perf_counter() - t0)
            if any(not np.array_equal(x[:, rest], out[0][:, rest]) for x in out) or not np.isfinite(out[1][:, traced]).all() \
                    or (can_imagine and not np.isfinite(out[2][:, imagined]).all()):
                raise SystemExit("benchmarks.features: the features differ with and without the costly ones")
            rows.append((oid, k, *times))
            print(f"{oid} K={k}: without {times[0]:.2f} s, with visibility {times[1]:.2f} s, with imagined {times[2]:.2f} s",
                  flush=True)
    print(f"\nfeatures of one decision: 20 candidates x {cfg.resolution}x{cfg.resolution} rays x {cfg.samples} samples, "
          f"grid {args.grid}^3, torch threads {torch.get_num_threads()}")
    print(f"{'object':<12}{'K':>3}{'without s':>11}{'+visibility s':>15}{'ratio':>8}{'+imagined s':>13}{'ratio':>8}")

    def line(name, k, a, b, c):
        return f"{name:<12}{k:>3}{a:>11.2f}{b:>15.2f}{b / a:>7.1f}x{c:>13.2f}{c / a:>7.1f}x"
    for row in rows:
        print(line(*row))
    print(line("mean", "", *(np.mean([r[j] for r in rows]) for j in (2, 3, 4))))
    print(f"peak memory (max RSS): {peak_memory_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
