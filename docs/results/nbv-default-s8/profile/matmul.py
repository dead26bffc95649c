"""Session 8 profile, as run: torch profiler of the 32^3 grid at K = 5, 128x128 matmul and elementwise timings, denormals in the features, pool_views with flush-to-zero. Run from the repo root: python docs/results/nbv-default-s8/profile/matmul.py"""
import time, torch
from nbv import run as R
from nbv.fields import CachedField, ModelField
from model.cli import open_checkpoint_and_split
args = R.parse_args(['--preset','tuned-3d'])
model, state, ids, manifest = open_checkpoint_and_split(args.checkpoint, args.data, 'test', 2)
R.set_threads(2)
base = ModelField(model); cf = CachedField(base, 32)
ep = R.Episode(args.data/'objects'/ids[0], 100000)
from render.camera import sphere_positions
caps = [R.capture_at(ep, 0, pos) for pos in sphere_positions(5, 1000)]
for cap in caps: cf.add_view(*cap); cf.grid()
time.sleep(1)
from torch.profiler import profile
cf._changes += 1
with profile() as p:
    cf.grid()
print(p.key_averages().table(sort_by='self_cpu_time_total', row_limit=12))
x = torch.randn(1,5,8192,128)
W = torch.randn(128,128)
def T(f, n=20):
    f(); t=time.perf_counter()
    for _ in range(n): f()
    return (time.perf_counter()-t)/n*1e3
print('mm 5x8192 ms', T(lambda: torch.matmul(x, W.t())))
print('add_ ms', T(lambda: x.add_(1.0)))
print('relu_ ms', T(lambda: x.relu_()))
print('amax ms', T(lambda: x.amax(1, keepdim=True)))
feats=[torch.randn(32768,128) for _ in range(5)]
print('stack ms', T(lambda: torch.stack([f[:8192] for f in feats])[None]))
ent = base._fixed['cached-grid']
xs = torch.stack([f[:8192] for f in ent[1]])[None]
print('denormal frac in feats', ((xs!=0)&(xs.abs()<1.18e-38)).float().mean().item())
print('real feats pool_views ms', T(lambda: model.pool_views(xs)))
xr = torch.randn_like(xs).relu()
print('random feats pool_views ms', T(lambda: model.pool_views(xr)))
for l in model.deepset:
    w = l.fc_self.weight
    print('denormal weights', ((w!=0)&(w.abs()<1.18e-38)).sum().item(), ((l.fc_pool.weight!=0)&(l.fc_pool.weight.abs()<1.18e-38)).sum().item())
torch.set_flush_denormal(True)
print('FTZ real feats pool_views ms', T(lambda: model.pool_views(xs)))
cf._changes += 1
t=time.perf_counter(); cf.grid(); print('FTZ grid s', time.perf_counter()-t)
