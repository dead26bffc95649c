"""Exploration: does an imagined view rank a 3D model's candidates, as it does a 2D model's?

    python scripts/explore_imagined_3d.py [--data data/abc-probe] [--decisions results/tune-probe-s16-s21]
                                          [--checkpoint checkpoints/cpu3d.pt] [--episodes 10] [--skip 0]
                                          [--resolution 32] [--samples 64] [--out SIGNALS.npz]
                                          [--imagine warp|model]

The 3D model has no colour head, so it cannot render a candidate's image itself. Here the image is
warped from the acquired ones: each ray of the candidate (at --resolution, each pixel repeated to
the capture size) meets the predicted surface (the last sample before the rendered opacity passes
0.5, on the decision grid), and takes the colour of that point in the acquired view that sees it
(nbv.scorer.surface_visibility) from the direction closest to the candidate's; grey where no view
sees it, white where the ray misses. That image is added as if acquired and nbv.imagined.GridChange
measures the change of the predicted occupancy in the grid's uncertain band (``imagined_change``,
``imagined_flips``). Decisions are replayed from an nbv.tune --features search (candidates checked
against the saved ones). Prints each signal's pick beside random, the oracle, u_tuned and the
shipped 3D scorer (in sample: it was fitted on these searches). Nothing is written but --out.

``--imagine model`` (session 23): the candidate's image is the model's own render instead, through
a colour head trained on the frozen 3D checkpoint (``python -m model.train --supervision 2d
--colour-only --init checkpoints/cpu3d.pt``; its occupancy is the 3D checkpoint's bit for bit, so
the replayed decisions are the same), measured as the 2D scorer's imagined features are
(nbv.imagined.ImaginedViews, its defaults: 16 x 16, 64 samples; --resolution/--samples ignored).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from explore_hallucination import (SCORER_OF_THE_SAVED_DECISIONS, add_replay_args, load_replay,  # noqa: E402
                                   print_signal_table, replay_decisions, save_rows, saved_features)
from render.cli import fail  # noqa: E402

GREY = 0.5
"""The colour of a surface point no acquired view sees."""


@torch.no_grad()
def warped_image(field_, position: np.ndarray, resolution: int, samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rgb (R, R, 3) uint8, mask (R, R) bool, c2w (4, 4) float32) of the candidate at ``position``
    warped from the field's acquired views through its predicted surface."""
    from nbv.imagined import coarse_pixels, repeat_pixels
    from nbv.scorer import surface_visibility
    from render import camera
    from render.volume import sample_points
    size = field_.views[0]["rgb"].shape[0]
    c2w = camera.look_at(torch.as_tensor(position, dtype=torch.float64))
    o, d, _ = camera.camera_rays(c2w, size)
    pix, step = coarse_pixels(size, resolution)
    pts, t = sample_points(o[pix], d[pix], samples)                             # (r*r, S, 3)
    occ = field_.occupancy(pts).to(torch.float64)
    rays, p, seen, at = surface_visibility(pts, occ, float(t[1] - t[0]), field_.views, field_.occupancy)
    cams = torch.as_tensor(np.stack([v["c2w"][:3, 3] for v in field_.views]), dtype=torch.float64)   # (K, 3)
    to_cams = cams[:, None] - p[None]                                           # (K, H, 3)
    to_cand = torch.as_tensor(position, dtype=torch.float64) - p                # (H, 3)
    cos = (to_cams / to_cams.norm(dim=-1, keepdim=True) * (to_cand / to_cand.norm(dim=-1, keepdim=True))).sum(-1)
    best = torch.where(seen, cos, torch.full_like(cos, -2.0)).argmax(0)         # (H,) the closest view that sees it
    images = torch.as_tensor(np.stack([v["rgb"] for v in field_.views])).to(torch.float64) / 255   # (K, R, R, 3)
    idx = torch.arange(len(rays))
    colour = images[best, at[best, idx, 1], at[best, idx, 0]]                   # (H, 3)
    colour[~seen.any(0)] = GREY
    small = torch.ones(resolution * resolution, 3, dtype=torch.float64)
    small[rays] = colour
    hit = torch.zeros(resolution * resolution, dtype=torch.bool)
    hit[rays] = True
    big = repeat_pixels(small.reshape(resolution, resolution, 3), step)
    mask = repeat_pixels(hit.reshape(resolution, resolution), step)
    return (big * 255 + 0.5).astype(np.uint8), mask, c2w.numpy().astype(np.float32)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_replay_args(p, "data/abc-probe", "results/tune-probe-s16-s21", "checkpoints/cpu3d.pt")
    p.add_argument("--scorer", type=Path, default=SCORER_OF_THE_SAVED_DECISIONS)
    p.add_argument("--resolution", type=int, default=32)
    p.add_argument("--samples", type=int, default=64)
    p.add_argument("--imagine", choices=("warp", "model"), default="warp",
                   help="warp: the acquired images through the predicted surface; model: the checkpoint's own render "
                        "(a 3d+colour checkpoint)")
    args = p.parse_args(argv)
    from nbv.imagined import GridChange, ImaginedViews
    from nbv.scorer import FEATURES
    files, model, scorer = load_replay(args, args.scorer)
    if args.imagine == "model" and not model.cfg.colour_head:
        fail(f"--imagine model: {args.checkpoint} has no colour head (train one: python -m model.train --supervision 2d "
             f"--colour-only --init checkpoints/cpu3d.pt)")
    rows = []
    for _, d, field_, cands, *_ in replay_decisions(files, args.data, model, args.grid):
        if args.imagine == "model":
            imagined = ImaginedViews(field_)
            signals = [imagined.features(c) for c in cands]
        else:
            grid_change = GridChange(field_)
            signals = [grid_change.change(*warped_image(field_, c, args.resolution, args.samples)) for c in cands]
        x = saved_features(d)
        rows.append({"gains": np.array(d["gains"]), "psnr": np.full(len(cands), np.nan),
                     "imagined_change": np.array([s["imagined_change"] for s in signals]),
                     "imagined_flips": np.array([s["imagined_flips"] for s in signals]),
                     "u_tuned": x[:, FEATURES.index("u_tuned")], "scorer": scorer.score(x),
                     "step": d["step"], "object": d["object"]})
    print_signal_table(rows, ("u_tuned", "scorer", "imagined_change", "imagined_flips"))
    save_rows(rows, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
