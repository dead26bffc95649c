"""A capture of one's own for nbv.run (nbv.episodes.acquisition.UserAcquisition): a turntable.

    python -m nbv.run --acquire examples/acquisition.py:turntable --policies candidate,random,even \
        --objects 2 --inits 2 --out results/turntable

The object turns on a table in front of a fixed camera, which can be set to a few heights: the views
on offer are the camera positions of a ring at each height (``offer``), and a capture renders the
object from there. Here Mitsuba does the rendering (the dataset's mesh stands for the real object);
on a real rig, ``capture`` would turn the table, take the photograph and segment it. Each episode
calls the factory once; a policy's pick is captured when it is acquired. The gradient policy needs
poses on demand (``on_demand``), which a turntable does not give.
"""
import numpy as np
import torch

from render import camera
from render.capture import Capturer, linear_to_srgb8
from render.dataset import capture_config_of

HEIGHTS = (0.15, 0.45)      # camera heights (z) on the sphere of radius 0.8
STOPS = 36                  # table positions per turn (10 degrees apart)


class Turntable:
    on_demand = False

    def __init__(self, object_dir, init: int, seed: int):
        self.capturer = Capturer(str(object_dir / "mesh.ply"), capture_config_of(object_dir.parent.parent))
        self.init, self.seed = init, seed
        angles = np.arange(STOPS) * 2 * np.pi / STOPS
        ring = [np.stack([np.cos(angles) * np.sqrt(0.64 - h * h), np.sin(angles) * np.sqrt(0.64 - h * h),
                          np.full(STOPS, h)], -1) for h in HEIGHTS]
        self.positions = np.concatenate(ring)

    def first(self):
        """The episode's first view, shared by its policies: a table position of its own per init."""
        return self.positions[(7 * self.init) % len(self.positions)]

    def offer(self, rng, acquired, n):
        taken = [int(np.argmin(np.linalg.norm(self.positions - a, axis=1))) for a in acquired]
        left = np.setdiff1d(np.arange(len(self.positions)), taken)
        return self.positions[np.sort(rng.choice(left, size=min(n, len(left)), replace=False))]

    def dense(self, rng, acquired):
        return self.offer(rng, acquired, len(self.positions))

    def capture(self, position):
        c2w = camera.look_at(torch.as_tensor(position, dtype=torch.float64)).numpy()
        rgb = linear_to_srgb8(self.capturer.rgb(c2w, self.seed))
        mask = self.capturer.geometry(c2w[None])["mask"][0]
        return rgb, mask, c2w


def turntable(object_id, object_dir, init, seed):
    """The factory nbv.run calls once per episode: (object id, its dataset folder, init, run seed)."""
    return Turntable(object_dir, init, seed)
