"""Eager vs torch.compile on ModelField's two workloads (view features of one view, pooling of K views)."""
import time, sys, torch
from model.checkpoint import load_model
torch.set_num_threads(2)
m = load_model("checkpoints/cpu3d.pt")[0]
m = m.eval()
R = m.cfg.resolution
torch.manual_seed(0)
img = torch.randint(0, 255, (1, 1, R, R, 3), dtype=torch.uint8)
from render import camera
c2w = camera.look_at(torch.tensor([1.5, 0.8, 0.6], dtype=torch.float64)).float()[None, None]
pts = torch.rand(1, 8192, 3) - 0.5
with torch.no_grad():
    maps = m.encode_views(img)
def vf(p): return m.view_features(maps, c2w, p)
def pool(f): return torch.sigmoid(m.head(m.pool_views(f)))
feats = torch.randn(1, 3, 8192, m.cfg.decoder.hidden)
def bench(fn, x, n=20):
    with torch.no_grad():
        for _ in range(3): fn(x)
        t = time.perf_counter()
        for _ in range(n): fn(x)
    return (time.perf_counter() - t) / n * 1000
print("eager  view_features 8192: %.1f ms, pool K=3: %.1f ms" % (bench(vf, pts), bench(pool, feats)))
mode = sys.argv[1] if len(sys.argv) > 1 else "default"
import torch._inductor.config as ic
if "freeze" in sys.argv: ic.freezing = True
cvf, cpool = torch.compile(vf, dynamic=False), torch.compile(pool, dynamic=False)
t = time.perf_counter()
with torch.no_grad(): cvf(pts); cpool(feats)
print("compile time %.1f s" % (time.perf_counter() - t))
with torch.no_grad():
    print("max diff vf %.2e pool %.2e" % ((cvf(pts) - vf(pts)).abs().max(), (cpool(feats) - pool(feats)).abs().max()))
print("compiled view_features 8192: %.1f ms, pool K=3: %.1f ms" % (bench(cvf, pts), bench(cpool, feats)))
