"""Frame-pool decision benchmark: ``python -m benchmarks.pool [--sequences DIR] [--checkpoint CKPT]``.

Times the decisions of the CO3D protocol on one recorded sequence of 100 frames (a CO3D-like one is
generated in a temporary folder unless ``--sequences`` names some): after K = 1..4 acquired frames,
each pool policy's decision on nbv.run's fast path (the field on a 32^3 grid, updated incrementally),
``candidate`` with the paper's CO3D setting (10 candidates, silhouette uncertainty) and, as the naive
way, ``candidate`` scoring every frame left (up to 90) instead of 10. ``candidate`` is timed as nbv.run
sees it (the grid updated for the frame just acquired) and again on the built grid, where the naive
way runs too. Prints seconds per decision and the ratio of the naive way to candidate; the target
is at most 1 s per candidate decision.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.inputs import generate_sequence
from common.cli import command, fail, peak_memory_mib, positive_int, shipped_path
from model.checkpoint import load_model
from nbv.episodes.acquisition import FramePool
from nbv.fields.builtin import CachedField, ModelField
from nbv.policies.builtin import CandidateConfig, builtin_policy, candidate_policy, decide
from nbv.scoring.uncertainty import PRESETS
from render.sequences import find_sequences, load_sequence

POLICIES = ("candidate", "fvs", "random", "even", "odd")


def first_sequence(root: Path | None, tmp: Path, frames: int = 100):
    """The first sequence of ``root``, or of a CO3D-like one of ``frames`` frames generated into ``tmp``."""
    if root is None:
        root = tmp / "sequences"
        generate_sequence(root, frames)
    found = find_sequences(root)
    if not found:
        fail(f"--sequences {root}: no recorded sequence there")
    return load_sequence(found[0])


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.pool")
    p.add_argument("--sequences", type=Path, help="recorded sequences (default: one generated, of --frames frames)")
    p.add_argument("--frames", type=positive_int, default=100, help="the generated sequence's frames (the protocol's 100)")
    p.add_argument("--checkpoint", type=Path, default=shipped_path("checkpoints/cpu2d.pt"))
    p.add_argument("--grid", type=int, default=32)
    args = p.parse_args(argv)
    try:
        model, _ = load_model(args.checkpoint)
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    with tempfile.TemporaryDirectory() as tmp:
        seq = first_sequence(args.sequences, Path(tmp), args.frames)
    try:
        pool = FramePool(seq.ref.name, seq.rgb, seq.mask, seq.c2w)
    except ValueError as exc:   # (too few frames to hold out the test views)
        fail(f"{seq.ref.source}: {exc}")
    if len(pool.pool) < 5:
        fail(f"{seq.ref.source}: {len(seq.c2w)} frames leave {len(pool.pool)} to pick from after the {len(pool.test)} "
             "held out; the benchmark picks 5")
    cfg = PRESETS["paper-co3d"]
    field_ = CachedField(ModelField(model), args.grid)
    rng = np.random.default_rng(0)
    acquired = [pool.first()]
    field_.add_view(*pool.capture(acquired[0]))
    warm, every = "candidate, grid built", "candidate, every frame"
    times = {p: [] for p in (*POLICIES, warm, every)}
    for _ in range(4):
        a = np.array(acquired)
        for name in POLICIES:   # candidate first: its time includes the grid update for the new view
            times[name].append(decide(builtin_policy(name, views=pool), field_, a, rng, cfg).seconds)
        times[warm].append(decide(builtin_policy("candidate", views=pool), field_, a, rng, cfg).seconds)
        t0 = time.perf_counter()
        candidate_policy(field_, a, rng, cfg, CandidateConfig(candidates=len(pool.left(a))), pool)
        times[every].append(time.perf_counter() - t0)
        d = decide(builtin_policy("candidate", views=pool), field_, a, rng, cfg)
        acquired.append(d.position)
        field_.add_view(*pool.capture(d.position))
    print(f"frame pool of {len(seq.c2w)} frames ({len(pool.pool)} offered, {len(pool.test)} held out), "
          f"{cfg.resolution}x{cfg.resolution} rays x {cfg.samples} samples, grid {args.grid}^3, "
          f"torch threads {torch.get_num_threads()}; K = 1..4 acquired")
    print(f"{'policy':<24}{'s/decision':>11}{'max s':>8}")
    for name, t in times.items():
        print(f"{name:<24}{np.mean(t):>11.3f}{np.max(t):>8.3f}")
    ratio = np.mean(times[every]) / np.mean(times[warm])
    verdict = "met" if np.max(times["candidate"]) <= 1.0 else "missed"
    print(f"candidate's 10 candidates vs every frame left, on the same grid: {ratio:.1f}x faster; a decision with its "
          f"grid update at most {np.max(times['candidate']):.2f} s, target <= 1 s: {verdict}")
    print(f"peak memory (max RSS): {peak_memory_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
