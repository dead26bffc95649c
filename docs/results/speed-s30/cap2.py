import time, numpy as np, torch
from dataclasses import replace
from pathlib import Path
from render.capture import Capturer
from render.dataset import capture_config_of
from render import camera
data = Path("data/abc"); obj = sorted((data/"objects").iterdir())[0]
cfg = capture_config_of(data)
pos = camera.sphere_positions(30, 3)
def c2w(p): return camera.look_at(torch.as_tensor(p, dtype=torch.float64)).numpy()
for integ in ("path", "direct"):
    for spp in (16, 4, 2):
        cap = Capturer(str(obj/"mesh.ply"), replace(cfg, integrator=integ, spp=spp))
        for i in range(3): cap.rgb(c2w(pos[i]), i)
        t=time.perf_counter()
        for i in range(20): cap.rgb(c2w(pos[i]), i)
        print(integ, spp, f"{(time.perf_counter()-t)/20*1e3:.1f} ms")
