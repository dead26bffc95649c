"""How much of a candidate view's predicted surface one acquired camera sees, against the angle
between them (nbv.scorer.visibility_features): a check that the visibility test behaves like
that of an opaque object (all at 0 degrees, falling smoothly, none opposite) for a model's field.

    python scripts/visibility_profile.py [--data data/abc-probe] [--checkpoint checkpoints/cpu2d.pt] [--objects 3]

The acquired camera is at (0, -0.8, 0) and the candidate turned by each angle about z; prints per
object and angle the share of the candidate's surface rays that the acquired camera sees.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from nbv.fields import CachedField, ModelField  # noqa: E402
from nbv.run import Episode, acquire  # noqa: E402
from nbv.scorer import FEATURES, view_features  # noqa: E402
from nbv.uncertainty import rays_from_position, sample_points  # noqa: E402
from render.camera import RADIUS  # noqa: E402
from render.cli import fail  # noqa: E402

ANGLES = (0, 10, 30, 60, 90, 180)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc-probe"))
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/cpu2d.pt"))
    p.add_argument("--objects", type=int, default=3)
    args = p.parse_args(argv)
    from model.checkpoint import CheckpointError, load_model
    objects = sorted((args.data / "objects").glob("*")) if (args.data / "objects").is_dir() else []
    if not objects:
        fail(f"--data {args.data}: no objects/ folder with objects (python -m render.build_abc --out {args.data})")
    try:
        model, _ = load_model(args.checkpoint)
    except CheckpointError as exc:
        fail(str(exc))
    acquired = np.array([0.0, -RADIUS, 0.0])
    shares = []
    print(f"{'object':>12}" + "".join(f"{a:>7}°" for a in ANGLES))
    for obj in objects[:args.objects]:
        ep = Episode(obj, 1000)
        field_ = CachedField(ModelField(model), 64)
        acquire(ep, field_, 0, acquired)
        row = []
        for angle in ANGLES:
            th = np.radians(angle)
            pos = RADIUS * np.array([np.sin(th), -np.cos(th), 0.0])
            o, d = rays_from_position(torch.as_tensor(pos), 32)
            pts, t = sample_points(o, d, 128)
            with torch.no_grad():
                f = dict(zip(FEATURES, view_features(pts, field_.occupancy(pts).double(), t, pos, acquired[None],
                                                     field_.views, field_.occupancy)))
            surface = f["unseen"] + f["seen_once"]
            row.append(f["seen_once"] / surface if surface else float("nan"))
        shares.append(row)
        print(f"{obj.name:>12}" + "".join(f"{v:8.3f}" for v in row))
    print(f"{'mean':>12}" + "".join(f"{v:8.3f}" for v in np.nanmean(shares, 0)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
