"""The largest differences between two nbv.run summary.json files, key by key (session 31).

    python docs/results/speed-s31/summary_diff.py SUMMARY_A SUMMARY_B

Means, worst cases, stds and bootstrap bounds, for the oracle and for the other policies apart.
"""
import json
import sys

KEYS = ("iou_mean", "iou_worst", "iou_std", "diff_mean", "ci_low", "ci_high")


def leaves(x, y, path=()):
    if isinstance(x, dict):
        for k in x:
            if k in y and k != "tables":
                yield from leaves(x[k], y[k], path + (k,))
    elif isinstance(x, float) and isinstance(y, float) and path[-1] in KEYS:
        yield abs(x - y), "/".join(path)


a, b = (json.load(open(p)) for p in sys.argv[1:3])
diffs = sorted(leaves(a, b), reverse=True)
for name, keep in (("oracle", lambda p: "oracle" in p), ("other policies", lambda p: "oracle" not in p)):
    print(f"{name}: " + ", ".join(f"{p} {d:.2e}" for d, p in [x for x in diffs if keep(x[1])][:3]))
print("gap closed by candidate:", {k: f"{v:.1%}" for k, v in a.get("candidate_gap_closed", {}).items()},
      "->", {k: f"{v:.1%}" for k, v in b.get("candidate_gap_closed", {}).items()})
