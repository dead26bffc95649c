"""The rows of two nbv.run folders whose IoUs differ most, recomputed three ways (session 31).

    python docs/results/speed-s31/exact_check.py RUN_A RUN_B [--rows N]

Each of the N rows (non-oracle policies, the same poses in both runs) is rebuilt by acquiring the
row's recorded poses (nbv.run's captures, same seeds) and its IoU measured exactly (every point
through the network), banded on the 32^3 grid and banded on the 16^3 grid (margin 0.3).
"""
import argparse
import csv
from pathlib import Path

import numpy as np
import torch


def main():
    p = argparse.ArgumentParser()
    p.add_argument("run_a", type=Path)
    p.add_argument("run_b", type=Path)
    p.add_argument("--rows", type=int, default=8)
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/cpu3d.pt"))
    args = p.parse_args()
    from model.checkpoint import load_model
    from nbv.fields import CachedField, ModelField
    from nbv.run import Episode, acquire, set_threads
    set_threads(torch.get_num_threads())
    load = lambda d: {(r["object"], int(r["init"]), r["policy"], int(r["step"])): r
                      for r in csv.DictReader(open(d / "episodes.csv"))}
    a, b = load(args.run_a), load(args.run_b)
    keys = sorted((k for k in a if k[2] != "oracle"), key=lambda k: -abs(float(a[k]["iou"]) - float(b[k]["iou"])))
    model, _ = load_model(args.checkpoint)
    print(f"{'object':10} {'init':>4} {'policy':9} {'step':>4} {'A':>9} {'B':>9} {'exact':>9} {'32^3':>9} {'16^3':>9}")
    for k in keys[: args.rows]:
        oid, init, policy, step = k
        ep = Episode(args.data / "objects" / oid, 100000)
        base = ModelField(model)
        field32, field16 = CachedField(base, 32), CachedField(base, 32, band_resolution=16)
        for s in range(1, step + 1):
            r = a[(oid, init, policy, s)]
            acquire(ep, base, init, np.array([float(r[c]) for c in "xyz"]))
        exact = ep.iou(base, margin=0.5)
        i32 = ep.iou(base, grid_field=field32, margin=0.3)
        i16 = ep.iou(base, grid_field=field16, margin=0.3)
        print(f"{oid:10} {init:4d} {policy:9} {step:4d} {float(a[k]['iou']):9.6f} {float(b[k]['iou']):9.6f} "
              f"{exact:9.6f} {i32:9.6f} {i16:9.6f}", flush=True)


if __name__ == "__main__":
    main()
