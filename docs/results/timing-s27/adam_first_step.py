"""Session 27, as run: the gradient policy's first Adam step (lr 0.5) moves every coordinate of the camera
position by lr * sign(gradient), whatever the gradient's size, so a component near 0 whose sign a float
rounding flips sends the search elsewhere. Prints, for the first decision of the first test object's
first 3 inits, the loss gradient and the first step. Run from the repo root:
python docs/results/timing-s27/adam_first_step.py"""
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
from model.cli import open_checkpoint_and_split  # noqa: E402
from nbv import run as R  # noqa: E402
from nbv.fields import CachedField, ModelField  # noqa: E402
from nbv.policies import admissible_positions, position_uncertainty  # noqa: E402
from nbv.uncertainty import PRESETS  # noqa: E402

args = R.parse_args(["--preset", "tuned-3d"])
model, state, ids, manifest = open_checkpoint_and_split(args.checkpoint, args.data, "test", 2)
R.set_threads(2)
cfg = PRESETS["tuned-3d"]
field_ = CachedField(ModelField(model), 32)
ep = R.Episode(args.data / "objects" / ids[0], 1000)
for init in range(3):
    field_.reset()
    first = R.first_position(ids[0], init, args.seed)
    R.acquire(ep, field_, init, first)
    rng = R.policy_rng(ids[0], init, "gradient", args.seed)
    x = torch.tensor(admissible_positions(rng, first[None], 1)[0], dtype=torch.float64, requires_grad=True)
    x0 = x.detach().clone()
    opt = torch.optim.Adam([x], lr=0.5)
    u = position_uncertainty(field_, x, cfg, 16)
    dist = (x[None] - torch.as_tensor(first[None])).norm(dim=-1).min()
    loss = -u - cfg.lambda_D * dist + cfg.lambda_S * (x.norm() - 0.8).abs()
    loss.backward()
    g = x.grad.clone()
    opt.step()
    print(f"init {init}: gradient {np.array2string(g.numpy(), precision=3)}  first step "
          f"{np.array2string((x.detach() - x0).numpy(), precision=6)}")
