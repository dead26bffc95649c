"""Where a 2D checkpoint's PSNR error lies: its squared error on whole target images, split by the
exact mask into background, object interior and the silhouette's edge band.

    python scripts/psnr_error_split.py --data data/abc --checkpoint checkpoints/cpu2d.pt --split test --objects 6

For each object, K = --inputs input views (eval.recon's seeded order) and --targets target views
that are never inputs (eval.recon's PSNR targets), rendered in full at --samples samples per ray.
Regions: edge = pixels within --band pixels of the mask's boundary (either side); background and
interior = the rest outside / inside the mask. Prints each region's share of the pixels and of the
squared error, and the PSNR the images would have if only that region were wrong (the rest exact);
also the PSNR of painting each target's object pixels its mean colour (a shading-free reference).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from render.cli import positive_int  # noqa: E402


def region_masks(mask: np.ndarray, band: int) -> dict[str, np.ndarray]:
    """(R, R) bool mask -> {background, interior, edge} (R, R) bool, a partition of the image."""
    from scipy.ndimage import binary_dilation, binary_erosion
    edge = binary_dilation(mask, iterations=band) & ~binary_erosion(mask, iterations=band)
    return {"background": ~mask & ~edge, "interior": mask & ~edge, "edge": edge}


def psnr_of_mse(mse: float) -> float:
    return float(-10 * np.log10(mse)) if mse > 0 else float("inf")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=Path("checkpoints/cpu2d.pt"))
    p.add_argument("--split", default="test", choices=("train", "val", "test", "all"))
    p.add_argument("--objects", type=positive_int, default=6)
    p.add_argument("--inputs", type=positive_int, default=5, help="input views K")
    p.add_argument("--targets", type=positive_int, default=3, help="target views per object")
    p.add_argument("--samples", type=positive_int, default=128, help="samples per ray (eval.recon's default)")
    p.add_argument("--band", type=positive_int, default=2, help="edge band half-width in pixels")
    args = p.parse_args(argv)
    import torch

    from eval.recon import psnr_targets, view_order
    from model.cli import open_checkpoint_and_split
    from model.inference import render_pixels
    from render.dataset import load_views
    from render.cli import fail
    torch.set_num_threads(2)
    model, _, ids, _ = open_checkpoint_and_split(args.checkpoint, args.data, args.split, args.objects)
    if not model.cfg.colour_head:
        fail(f"--checkpoint {args.checkpoint}: a 3D checkpoint (no colour head)")
    pixels, errors, flat = {}, {}, []
    for oid in ids:
        views = load_views(args.data / "objects" / oid)
        order = view_order(oid, len(views["c2w"]))
        R = views["rgb"].shape[1]
        inputs = order[:args.inputs]
        for t, _ in psnr_targets(oid, order, args.inputs, args.targets, 1, R):
            pred = render_pixels(model, views["rgb"][inputs], views["c2w"][inputs], views["c2w"][t], None,
                                 args.samples).reshape(R, R, 3)
            gt = views["rgb"][t] / 255.0
            se = ((pred - gt) ** 2).mean(-1)                                   # (R, R)
            mask = views["mask"][t]
            for name, sel in region_masks(mask, args.band).items():
                pixels[name] = pixels.get(name, 0) + int(sel.sum())
                errors[name] = errors.get(name, 0.0) + float(se[sel].sum())
            flat_se = ((gt[mask] - gt[mask].mean(0)) ** 2).mean(-1).sum() if mask.any() else 0.0
            flat.append(float(flat_se))
    n, total = sum(pixels.values()), sum(errors.values())
    print(f"{args.checkpoint} on {len(ids)} {args.split} objects x {args.targets} targets, K = {args.inputs}, "
          f"{args.samples} samples: PSNR {psnr_of_mse(total / n):.2f} dB")
    print(f"{'region':>12}{'pixels':>9}{'error':>9}{'PSNR if only it were wrong':>28}")
    for name in pixels:
        print(f"{name:>12}{pixels[name] / n:>9.1%}{errors[name] / total:>9.1%}{psnr_of_mse(errors[name] / n):>25.2f} dB")
    print(f"object pixels painted their mean colour (rest exact): {psnr_of_mse(sum(flat) / n):.2f} dB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
