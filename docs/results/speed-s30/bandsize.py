import torch, numpy as np
from pathlib import Path
from model.checkpoint import load_model
from nbv.fields import ModelField, CachedField
from nbv.run import Episode, capture_at
from render.camera import sphere_positions
from render.dataset import object_ids
model, _ = load_model("checkpoints/cpu3d.pt")
data = Path("data/abc")
for oid in object_ids(data, "test")[:4]:
    ep = Episode(data/"objects"/oid, 100000)
    f = CachedField(ModelField(model), 32)
    out = []
    for k in range(4):
        f.add_view(*capture_at(ep, 0, sphere_positions(1, k + 11)[0]))
        sure, ask = f.band(ep.points[:20000], 0.3)
        _, ask_iou = f.band(ep.points, 0.3)
        out.append(f"K={k+1}: oracle band {len(ask)/20000:.0%}, IoU band {len(ask_iou)/100000:.0%}")
    print(oid, "; ".join(out))
