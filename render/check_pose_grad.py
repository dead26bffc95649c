"""Print the camera-pose gradient check: ``python -m render.check_pose_grad --mesh MESH.ply``.

Mitsuba AD gradients of two losses on two renderings against central finite differences, at
three poses (the table behind the test in tests/render/test_pose_grad.py).
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from common.cli import command, fail
from render.meshes import MeshRejected, load_mesh
from render.pose_grad import PoseRenderer, finite_difference, mse_to, weighted_sum

POSES = ([0.5, 0.4, 0.45], [0.1, -0.7, 0.3], [-0.6, 0.3, -0.4])


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m render.check_pose_grad")
    p.add_argument("--mesh", required=True)
    p.add_argument("--scale", type=float, default=0.6, help="shrink so the object stays inside the view")
    p.add_argument("--resolution", type=int, default=48)
    args = p.parse_args(argv)

    if not Path(args.mesh).is_file():
        fail(f"--mesh {args.mesh}: file not found")
    try:
        mesh = load_mesh(Path(args.mesh))
    except MeshRejected as exc:
        fail(f"--mesh {exc}")
    mesh.apply_scale(args.scale)
    R = args.resolution
    with tempfile.TemporaryDirectory() as tmp:   # the scaled copy is removed afterwards
        ply = str(Path(tmp) / "scaled.ply")
        mesh.export(ply)
        print(f"{'mode':<11}{'pose':<22}{'loss':<6}{'|grad|':>9}{'rel. error':>12}")
        for mode in ("silhouette", "depth"):
            for pose in POSES:
                pos = np.array(pose) * 0.8 / np.linalg.norm(pose)
                r = PoseRenderer(ply, pos, resolution=R, mode=mode)
                target = r.render(pos + np.array([0.05, -0.03, 0.04]), spp=128)
                for name, loss in (("mse", mse_to(target)), ("ramp", weighted_sum(np.tile(np.linspace(-1, 1, R), (R, 1))))):
                    fd = finite_difference(r, loss, eps=0.01, spp=768)
                    _, g = r.loss_and_grad(loss, spp=512)
                    print(f"{mode:<11}{str(pose):<22}{name:<6}{np.linalg.norm(g):>9.4f}"
                          f"{np.linalg.norm(g - fd) / np.linalg.norm(fd):>12.3f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
