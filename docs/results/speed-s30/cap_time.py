import time, numpy as np, torch
from pathlib import Path
from render.capture import Capturer
from render.dataset import capture_config_of
from render import camera
import drjit as dr
data = Path("data/abc"); obj = sorted((data/"objects").iterdir())[0]
cfg = capture_config_of(data); cap = Capturer(str(obj/"mesh.ply"), cfg)
print(cfg)
rng = np.random.default_rng(0)
pos = camera.sphere_positions(30, 3)
def c2w(p): return camera.look_at(torch.as_tensor(p, dtype=torch.float64)).numpy()
for i in range(3): cap.rgb(c2w(pos[i]), i)
t=time.perf_counter()
for i in range(20): cap.rgb(c2w(pos[i]), i)
t_rgb=(time.perf_counter()-t)/20
t=time.perf_counter()
for i in range(20): cap.geometry(c2w(pos[i])[None])
t_geo=(time.perf_counter()-t)/20
# tracing only: record without evaluating
mi = cap.mi
t=time.perf_counter()
for i in range(20):
    cap.params["sensor.to_world"] = mi.Transform4f(camera.opengl_to_mitsuba(c2w(pos[i])).tolist()); cap.params.update()
    img = mi.render(cap.scene, spp=cfg.spp, seed=i)
t_trace=(time.perf_counter()-t)/20
dr.eval(img)
print(f"rgb {t_rgb*1e3:.1f} ms  geometry {t_geo*1e3:.1f} ms  render() w/o readback {t_trace*1e3:.1f} ms")
dr.set_flag(dr.JitFlag.KernelHistory, True)
dr.kernel_history_clear() if hasattr(dr,'kernel_history_clear') else None
t=time.perf_counter()
for i in range(10): cap.rgb(c2w(pos[i]), i)
wall=(time.perf_counter()-t)/10
h = dr.kernel_history()
print("kernels", len(h)); 
import collections
tot = collections.Counter()
for k in h:
    for key in ('execution_time','codegen_time','backend_time'):
        if key in k: tot[key]+=k[key]
    tot['n']+=1
print({k: v/10 for k,v in tot.items()}, "wall ms", wall*1e3)
print(h[0].keys())
per = h[:111]
for k in sorted(per, key=lambda k: -k['execution_time'])[:8]: print(k['type'], k['size'], k.get('input_count'), k['execution_time'], k.get('codegen_time'))
print(collections.Counter(k['size'] for k in per).most_common(5))
