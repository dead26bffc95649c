"""Per policy: episodes of RUN_B whose poses differ from RUN_A's, and the largest |dIoU| in the rest.

    python docs/results/speed-s31/pose_changes.py RUN_A RUN_B
"""
import collections
import csv
import sys

import numpy as np


def rows(d):
    return {(r["object"], r["init"], r["policy"], int(r["step"])): r for r in csv.DictReader(open(f"{d}/episodes.csv"))}


a, b = rows(sys.argv[1]), rows(sys.argv[2])
moved = {}  # episode -> first step whose pose differs
for k in a:
    if np.abs(np.array([float(a[k][c]) - float(b[k][c]) for c in "xyz"])).max() > 1e-6:
        e = k[:3]
        moved[e] = min(moved.get(e, 99), k[3])
print(f"{'policy':10} {'episodes':>8} {'poses moved':>11} {'at steps':>12} {'mean |dIoU|':>12} {'max |dIoU| (same poses)':>24}")
for p in dict.fromkeys(k[2] for k in a):
    eps = {k[:3] for k in a if k[2] == p}
    mv = [e for e in eps if e in moved]
    d = [abs(float(a[k]["iou"]) - float(b[k]["iou"])) for k in a if k[2] == p and k[:3] not in moved]
    steps = dict(sorted(collections.Counter(moved[e] for e in mv).items()))
    print(f"{p:10} {len(eps):8d} {len(mv):11d} {str(steps or '-'):>12} {np.mean(d):12.2e} {max(d):24.2e}")
