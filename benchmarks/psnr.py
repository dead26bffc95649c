"""PSNR-gain benchmark of a 2D checkpoint: ``python -m benchmarks.psnr --data DIR --checkpoint CKPT [--episodes E]``.

nbv.tune measures, for a 2D checkpoint, the PSNR after acquiring each of a decision's 20
candidates (nbv.run's PSNR: 5 seeded dataset views x 200 pixels, 128 samples per ray), and
nbv.run the PSNR after every step. Two ways, on the same reconstructions (test objects; the first
``K`` dataset views acquired, then each candidate acquired and undone in turn):

* ``reuse``: the per-view decoder features of the target rays' in-cube samples are kept across
  acquisitions (``ModelField.render_pixels_fixed``): a candidate costs one view's features plus
  the cross-view layers and the heads — what nbv.run and nbv.tune use;
* ``direct``: every view's features recomputed for every candidate (``model.inference.render_pixels``).

The table gives, per K, the seconds per candidate each way, the speed-up and the largest
|PSNR difference| between the two (dB), then peak memory.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from benchmarks.inputs import model_and_objects
from common.cli import command, fail, peak_memory_mib, positive_int_list, shipped_path
from common.hashing import stable_seed
from nbv.episodes.episode import Episode
from nbv.episodes.run_config import add_psnr_args
from nbv.fields.builtin import ModelField
from render.camera import sphere_positions
from render.dataset import load_views, object_dir


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.psnr", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=shipped_path("checkpoints/cpu2d.pt"))
    p.add_argument("--episodes", type=int, default=2, help="test objects, one episode each")
    p.add_argument("--inputs", type=positive_int_list, default=[1, 2, 3],
                   help="K: acquired views before the candidates, comma-separated")
    p.add_argument("--candidates", type=int, default=4, help="candidates per reconstruction")
    add_psnr_args(p)
    args = p.parse_args(argv)


    model, ids = model_and_objects(args.checkpoint, args.data)
    if not model.cfg.colour_head:
        fail(f"--checkpoint {args.checkpoint}: a 3D checkpoint (no colour head): PSNR needs a 2D one")
    ks = args.inputs
    rows = []  # (K, reuse s per candidate, direct s per candidate, max |dPSNR|)
    for e in range(args.episodes):
        oid = ids[e % len(ids)]
        ep = Episode(object_dir(args.data, oid), 1000, args.psnr_views, args.psnr_pixels)
        views = load_views(object_dir(args.data, oid))
        rng = np.random.default_rng(stable_seed(oid, "bench-psnr"))
        for k in ks:
            field_ = ModelField(model)
            for j in range(k):
                field_.add_view(views["rgb"][j], views["mask"][j], views["c2w"][j])
            ep.psnr(field_)                      # the K views' features, as the decision before has them
            positions = sphere_positions(args.candidates, int(rng.integers(1 << 31)))
            captures = [ep.capture(pos, 0) for pos in positions]    # Mitsuba, outside the timings
            times, values = {}, {}
            for way, reuse in (("reuse", True), ("direct", False)):
                t0, got = time.perf_counter(), []
                for capture in captures:
                    field_.add_view(*capture)
                    got.append(ep.psnr(field_, reuse=reuse))
                    field_.pop_view()
                times[way], values[way] = (time.perf_counter() - t0) / len(captures), np.array(got)
            rows.append((k, times["reuse"], times["direct"], float(np.abs(values["reuse"] - values["direct"]).max())))
            print(f"{oid} K={k}: reuse {times['reuse']:.2f} s, direct {times['direct']:.2f} s per candidate, "
                  f"max |dPSNR| {rows[-1][3]:.1e} dB", flush=True)
    print(f"\nPSNR over {args.psnr_views} views x {args.psnr_pixels} pixels, 128 samples; {args.episodes} test objects x "
          f"{args.candidates} candidates per K; torch threads {torch.get_num_threads()}")
    print(f"{'K':>3}{'reuse s':>9}{'direct s':>10}{'speed-up':>10}{'|dPSNR| max':>13}")
    for k in ks:
        r = [x for x in rows if x[0] == k]
        t_r, t_d = np.mean([x[1] for x in r]), np.mean([x[2] for x in r])
        print(f"{k:>3}{t_r:>9.2f}{t_d:>10.2f}{t_d / t_r:>9.1f}x{max(x[3] for x in r):>13.1e}")
    print(f"peak memory {peak_memory_mib():.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
