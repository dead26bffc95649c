"""Exploration: does clipping the network's occupancy by the visual hull of the same exact masks raise IoU?

    python scripts/explore_hull_clip.py [SPLIT]          # default: test; the shipped checkpoint, the default dataset

For every object of the split and K = 1..5 of eval.recon's seeded view order: the IoU (100k seeded points,
exact labels) of the network's occupancy > 0.5, of the same AND inside the visual hull of the K exact
masks, and of the hull alone, and the share of points the network fills outside the hull. Prints one line
per object (model-and-hull minus model, K = 1..5) and the means.
"""
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from eval.recon import view_order  # noqa: E402
from model.checkpoint import load_model  # noqa: E402
from model.inference import iou, predict_occupancy  # noqa: E402
from model.visual_hull import visual_hull  # noqa: E402
from render.capture import Capturer  # noqa: E402
from render.dataset import load_views, object_ids  # noqa: E402
from render.occupancy import points_inside, uniform_points  # noqa: E402


def main() -> int:
    torch.set_num_threads(2)
    data = ROOT / "data" / "abc"
    model, _ = load_model(ROOT / "checkpoints" / "cpu3d.pt")
    split = sys.argv[1] if len(sys.argv) > 1 else "test"
    res = {k: [] for k in range(1, 6)}
    for oid in object_ids(data, split):
        d = data / "objects" / oid
        views = load_views(d)
        pts = uniform_points(oid, 100000)
        labels = points_inside(Capturer(str(d / "mesh.ply")).scene, pts)
        order = view_order(oid, len(views["c2w"]))
        for k in range(1, 6):
            v = order[:k]
            m = predict_occupancy(model, views["rgb"][v], views["c2w"][v], pts) > 0.5
            h = visual_hull(views["mask"][v], views["c2w"][v], pts) > 0.5
            res[k].append((iou(m, labels), iou(m & h, labels), iou(h, labels), float((m & ~h).mean())))
        print(oid, [round(res[k][-1][1] - res[k][-1][0], 4) for k in range(1, 6)], flush=True)
    for k in range(1, 6):
        a = np.array(res[k])
        print(f"K={k}: model {a[:, 0].mean():.4f}  model&hull {a[:, 1].mean():.4f}  ({(a[:, 1] - a[:, 0]).mean():+.4f})  "
              f"hull {a[:, 2].mean():.4f}  model outside hull {a[:, 3].mean():.4%} of points")
    return 0


if __name__ == "__main__":
    sys.exit(main())
