"""Exploration: does a candidate's alignment with the coordinate axes (max |component| of its unit
direction; CAD parts are modelled axis-aligned) rank the candidates of nbv.tune decisions?

    python scripts/explore_axis_alignment.py TUNE_DIR [TUNE_DIR ...]

Prints per folder the mean Spearman of the alignment with the IoU gains (and PSNR gains where
recorded), and the mean gain of its pick beside random's.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval.decisions import spearman  # noqa: E402
from render.cli import fail  # noqa: E402


def main(argv=None) -> int:
    folders = [Path(a) for a in (sys.argv[1:] if argv is None else argv)]
    if not folders:
        fail("name one or more nbv.tune output folders")
    for folder in folders:
        decisions = [d for f in sorted((folder / "episodes").glob("*.json")) for d in json.loads(f.read_text())["decisions"]]
        if not decisions:
            fail(f"{folder}: no episodes/*.json (an nbv.tune output)")
        parts = []
        for key, fmt in (("gains", "+.4f"), ("psnr_gains", "+.3f")):
            if any(key not in d for d in decisions):
                continue
            rho, pick, rand = [], [], []
            for d in decisions:
                c = np.asarray(d["candidates"])
                a = np.abs(c / np.linalg.norm(c, axis=1, keepdims=True)).max(1)
                g = np.asarray(d[key])
                rho.append(spearman(a, g))
                pick.append(g[a.argmax()])
                rand.append(g.mean())
            parts.append(f"{'IoU' if key == 'gains' else 'PSNR'}: Spearman {np.nanmean(rho):+.3f}, "
                         f"pick {format(np.mean(pick), fmt)}, random {format(np.mean(rand), fmt)}")
        print(f"{folder} ({len(decisions)} decisions): " + "; ".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main())
