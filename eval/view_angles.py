"""Where do the policies look, and what does it gain? ``python -m eval.view_angles RESULTS``.

Reads RESULTS/episodes.csv of an ``nbv.run`` and relates each chosen view to the views already
acquired: the angle to the nearest acquired view, the angle to the nearest antipode of an
acquired view (from where the silhouette is the mirror image of one already seen), and the IoU
gain of the step. Prints, per step and policy, the mean angles, the share of picks inside the
antipodes' caps (the squared-distance bound of the admissible set, 0.7, ~63 degrees) and the
mean gain inside and outside them; then, for one step, the mean gain per 20-degree band of the
angle to the nearest acquired view. Writes RESULTS/view_angles.csv and view_angles.png.
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from common.cli import command, fail
from common.plotting import save_figure
from common.protocol import RADIUS
from nbv.policies.builtin import MIN_SQ_DIST
from nbv.results.summary import policy_width

CAP_DEG = float(np.degrees(2 * np.arcsin(np.sqrt(MIN_SQ_DIST) / (2 * RADIUS))))  # chord -> angle
BANDS = np.arange(0, 181, 20)
FIELDS = ["step", "policy", "n", "angle_acquired", "angle_antipode", "in_antipode_cap",
          "gain", "gain_in_cap", "gain_outside_cap"]


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (degrees) between the directions a (..., 3) and b (..., 3)."""
    cos = (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def picks(path: Path) -> list[dict]:
    """One record per (object, init, policy, step >= 2): angles to acquired views and antipodes, gain."""
    episodes: dict[tuple, dict[int, dict]] = {}
    with path.open(newline="") as f:
        for r in csv.DictReader(f):
            episodes.setdefault((r["object"], r["init"], r["policy"]), {})[int(r["step"])] = r
    out = []
    for (obj, init, policy), steps in episodes.items():
        if sorted(steps) != list(range(1, len(steps) + 1)):
            continue  # an incomplete episode (torn write): nbv.run drops it too
        pos = np.array([[float(steps[s][k]) for k in "xyz"] for s in sorted(steps)])
        for s in range(2, len(steps) + 1):
            new, acquired = pos[s - 1], pos[: s - 1]
            out.append({"object": obj, "init": init, "policy": policy, "step": s,
                        "angle_acquired": float(angle_deg(new[None], acquired).min()),
                        "angle_antipode": float(angle_deg(new[None], -acquired).min()),
                        "gain": float(steps[s]["iou"]) - float(steps[s - 1]["iou"])})
    return out


def summarise(records: list[dict]) -> list[dict]:
    rows = []
    for s in sorted({r["step"] for r in records}):
        for p in sorted({r["policy"] for r in records if r["step"] == s}):
            rs = [r for r in records if r["step"] == s and r["policy"] == p]
            gain = np.array([r["gain"] for r in rs])
            cap = np.array([r["angle_antipode"] < CAP_DEG for r in rs])
            rows.append({"step": s, "policy": p, "n": len(rs),
                         "angle_acquired": float(np.mean([r["angle_acquired"] for r in rs])),
                         "angle_antipode": float(np.mean([r["angle_antipode"] for r in rs])),
                         "in_antipode_cap": float(cap.mean()),
                         "gain": float(gain.mean()),
                         "gain_in_cap": float(gain[cap].mean()) if cap.any() else float("nan"),
                         "gain_outside_cap": float(gain[~cap].mean()) if (~cap).any() else float("nan")})
    return rows


def band_table(records: list[dict], step: int) -> tuple[list[str], dict[str, list[tuple[int, float]]]]:
    """Per policy, (n, mean gain) in each 20-degree band of the angle to the nearest acquired view."""
    labels = [f"{lo}-{hi}" for lo, hi in zip(BANDS[:-1], BANDS[1:], strict=False)]
    table = {}
    for p in sorted({r["policy"] for r in records if r["step"] == step}):
        a = np.array([r["angle_acquired"] for r in records if r["step"] == step and r["policy"] == p])
        g = np.array([r["gain"] for r in records if r["step"] == step and r["policy"] == p])
        band = np.clip(np.digitize(a, BANDS) - 1, 0, len(labels) - 1)
        table[p] = [(int((band == b).sum()), float(g[band == b].mean()) if (band == b).any() else float("nan"))
                    for b in range(len(labels))]
    return labels, table


def plot(path: Path, labels: list[str], table: dict, step: int) -> None:
    import matplotlib  # matplotlib is slow to import: loaded only when used
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib is slow to import: loaded only when used
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.arange(len(labels))
    for p, cells in table.items():
        ax.plot(x, [g for _, g in cells], "o-", label=p)
    ax.set_xticks(x, labels)
    ax.set_xlabel("angle between the new view and the nearest acquired view (degrees)")
    ax.set_ylabel(f"mean IoU gain at step {step}")
    ax.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


@command
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.view_angles", description=__doc__.split("\n\n")[0])
    ap.add_argument("results", type=Path, help="an nbv.run output folder (holds episodes.csv)")
    ap.add_argument("--step", type=int, default=2, help="step of the per-band table and plot (default 2)")
    args = ap.parse_args(argv)
    path = args.results / "episodes.csv"
    if not path.is_file():
        fail(f"{path}: not found (expected the output folder of python -m nbv.run)")
    try:
        records = picks(path)
    except (KeyError, ValueError) as e:
        fail(f"{path}: not an nbv.run episodes file ({e})")
    if not any(r["step"] == args.step for r in records):
        fail(f"--step {args.step}: no complete episode of {path} reaches it")
    rows = summarise(records)
    w = policy_width(r["policy"] for r in rows)
    print(f"picks against acquired views (angles in degrees; cap = within {CAP_DEG:.0f} deg of an antipode)")
    print(f"{'step':>4} {'policy':<{w}}{'n':>5}{'to acq':>8}{'to anti':>8}{'in cap':>8}{'gain':>9}"
          f"{'in cap':>9}{'outside':>9}")
    for r in rows:
        print(f"{r['step']:>4} {r['policy']:<{w}}{r['n']:>5}{r['angle_acquired']:>8.1f}{r['angle_antipode']:>8.1f}"
              f"{r['in_antipode_cap']:>8.0%}{r['gain']:>+9.4f}{r['gain_in_cap']:>+9.4f}{r['gain_outside_cap']:>+9.4f}")
    labels, table = band_table(records, args.step)
    print(f"\nstep {args.step}: mean IoU gain (n) per band of the angle to the nearest acquired view")
    print(f"{'policy':<{w}}" + "".join(f"{lab:>15}" for lab in labels))
    for p, cells in table.items():
        print(f"{p:<{w}}" + "".join(f"{g:>+9.4f} ({n:>3})" if n else f"{'-':>15}" for n, g in cells))
    tmp = args.results / "view_angles.csv.tmp"
    with tmp.open("w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=FIELDS)
        wr.writeheader()
        wr.writerows(rows)
    tmp.replace(args.results / "view_angles.csv")
    plot(args.results / "view_angles.png", labels, table, args.step)
    print(f"\nwrote {args.results / 'view_angles.csv'} and view_angles.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
