"""Session 8 profile, as run: seconds per episode step (capture, encode, 32^3 grid, banded IoU), with and without a render just before. Run from the repo root: python docs/results/nbv-default-s8/profile/step.py"""
import time, sys, numpy as np, torch
sys.argv=['x']
from nbv import run as R
from nbv.fields import CachedField, ModelField
from model.checkpoint import load_model
from model.cli import open_checkpoint_and_split
from pathlib import Path
args = R.parse_args(['--preset','tuned-3d'])
model, state, ids, manifest = open_checkpoint_and_split(args.checkpoint, args.data, 'test', 2)
R.set_threads(2)
base = ModelField(model); cf = CachedField(base, 32)
ep = R.Episode(args.data/'objects'/ids[0], 100000)
from render.camera import sphere_positions
T = {k:0.0 for k in ['render','encode','grid','band']}
n=0
for init in range(3):
    cf.reset()
    for pos in sphere_positions(5, 1000+init):
        t=time.perf_counter(); cap = R.capture_at(ep, init, pos); T['render']+=time.perf_counter()-t
        t=time.perf_counter(); cf.add_view(*cap); T['encode']+=time.perf_counter()-t
        t=time.perf_counter(); cf.grid(); T['grid']+=time.perf_counter()-t
        t=time.perf_counter(); ep.iou(base, grid_field=cf, margin=0.3); T['band']+=time.perf_counter()-t
        n+=1
print({k: round(v/n,4) for k,v in T.items()}, 'per step', n)
# without the render right before (spin)
T = {k:0.0 for k in ['render','encode','grid','band']}
caps=[]
for init in range(3):
    caps.append([R.capture_at(ep, init+10, pos) for pos in sphere_positions(5, 2000+init)])
time.sleep(1)
for cl in caps:
    cf.reset()
    for cap in cl:
        t=time.perf_counter(); cf.add_view(*cap); T['encode']+=time.perf_counter()-t
        t=time.perf_counter(); cf.grid(); T['grid']+=time.perf_counter()-t
        t=time.perf_counter(); ep.iou(base, grid_field=cf, margin=0.3); T['band']+=time.perf_counter()-t
print('no-spin', {k: round(v/n,4) for k,v in T.items()})
