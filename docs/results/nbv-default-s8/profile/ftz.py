"""Session 8 profile, as run: grid + banded IoU for K = 1..5 with and without flush-to-zero (same answers?). Run from the repo root: python docs/results/nbv-default-s8/profile/ftz.py"""
import time, torch, sys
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
time.sleep(1)
def run():
    cf.reset(); tg=tb=0; out=[]
    for cap in caps:
        cf.add_view(*cap)
        t=time.perf_counter(); out.append(cf.grid().clone()); tg+=time.perf_counter()-t
        t=time.perf_counter(); out.append(ep.iou(base, grid_field=cf, margin=0.3)); tb+=time.perf_counter()-t
    return tg, tb, out
for ftz in (False, True, False, True):
    torch.set_flush_denormal(ftz)
    tg, tb, out = run()
    if not ftz: ref = out
    same = all((torch.equal(a,b) if isinstance(a, torch.Tensor) else a==b) for a,b in zip(ref,out))
    print(f'ftz={ftz} grid {tg:.3f} band {tb:.3f} same {same}')
