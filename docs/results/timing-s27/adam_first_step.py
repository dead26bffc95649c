"""Session 27, as run: the gradient policy's first Adam step (lr 0.5) moves every coordinate of the camera
position by lr * sign(gradient), whatever the gradient's size, so a component near 0 whose sign a float
rounding flips sends the search elsewhere. Runs nbv.policies.gradient_policy itself (one step) on the
first decision of the first test object's first 3 inits, with an Adam that records the gradient and the
step it takes. Run from the repo root: python docs/results/timing-s27/adam_first_step.py"""
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
from model.cli import open_checkpoint_and_split  # noqa: E402
from nbv import run as R  # noqa: E402
from nbv.fields import CachedField, ModelField  # noqa: E402
from nbv.policies import gradient_policy  # noqa: E402
from nbv.uncertainty import resolve_preset  # noqa: E402


class RecordingAdam(torch.optim.Adam):
    """torch's Adam, keeping (gradient, step) of its single parameter at every step."""
    steps: list = []

    def step(self, closure=None):
        (p,) = self.param_groups[0]["params"]
        before, grad = p.detach().clone(), p.grad.detach().clone()
        out = super().step(closure)
        RecordingAdam.steps.append((grad, p.detach() - before))
        return out


torch.optim.Adam = RecordingAdam                 # what gradient_policy constructs
args = R.parse_args(["--preset", "tuned-3d"])
model, state, ids, manifest = open_checkpoint_and_split(args.checkpoint, args.data, "test", 2)
R.set_threads(2)
_, cfg = resolve_preset("tuned-3d", state)
field_ = CachedField(ModelField(model), args.grid)
ep = R.Episode(args.data / "objects" / ids[0], 1000)
for init in range(3):
    field_.reset()
    first = R.first_position(ids[0], init, args.seed)
    R.acquire(ep, field_, init, first)
    RecordingAdam.steps.clear()
    gradient_policy(field_, first[None], R.policy_rng(ids[0], init, "gradient", args.seed), cfg.for_selection(1), steps=1)
    g, step = RecordingAdam.steps[0]
    print(f"init {init}: gradient {np.array2string(g.numpy(), precision=3)}  first step "
          f"{np.array2string(step.numpy(), precision=6)}")
