import time, torch, numpy as np, sys
from pathlib import Path
from model.checkpoint import load_model
from nbv.fields import ModelField, grid_points
from nbv.run import Episode, capture_at
from render.camera import sphere_positions
from render.dataset import object_ids
torch.set_num_threads(2)
model, _ = load_model("checkpoints/cpu3d.pt")
data = Path("/work/main/data/abc")
ep = Episode(data/"objects"/object_ids(data, "test")[0], 100000)
caps = [capture_at(ep, 0, sphere_positions(1, k)[0]) for k in range(6)]
f = ModelField(model)
gp = grid_points(32)
band = torch.as_tensor(np.random.default_rng(0).choice(100000, 25000, replace=False))
tg = tb = 0
for k in range(5):
    f.add_view(*caps[k])
    t = time.perf_counter(); a = f.occupancy_fixed("g", gp); tg += time.perf_counter() - t
    t = time.perf_counter(); b = f.occupancy_fixed("i", ep.points, band); tb += time.perf_counter() - t
# oracle-like: add a 6th, evaluate band, pop, 5 times
t = time.perf_counter()
for r in range(5):
    f.add_view(*caps[5]); c = f.occupancy_fixed("i", ep.points, band); f.pop_view()
to = time.perf_counter() - t
t = time.perf_counter()
for r in range(6): snap = f.snapshot()
ts = time.perf_counter() - t
print(f"{sys.argv[1]}: grid K=1..5 {tg:.2f} s, band 25k K=1..5 {tb:.2f} s, 5x (add 6th, band, pop) {to:.2f} s, 6 snapshots {ts:.2f} s, sums {a.sum():.4f} {b.sum():.4f} {c.sum():.4f}")
