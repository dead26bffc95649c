"""Session 27, as run: one deep-set layer of the cpu profile (B=1, K views, 8192 points, width 128) three
ways - the shipped matmul with the weight's transposed view, F.linear, and a contiguous transposed copy
of the weight - interleaved, 40 repetitions each, median milliseconds; the outputs are checked equal.
Run from the repo root: python docs/results/timing-s27/deepset_layouts.py"""
import statistics
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[3]))
import model.network as N  # noqa: E402

torch.set_num_threads(2)
torch.manual_seed(0)
layer = N.DeepSetLayer(128)
w_t = layer.fc_self.weight.t().contiguous()


def shipped(h):
    return N.DeepSetLayer.forward(layer, h)


def linear(h):
    per_point = F.linear(h.amax(dim=1, keepdim=True), layer.fc_pool.weight, layer.fc_self.bias)
    return F.linear(h, layer.fc_self.weight).add_(per_point).relu_()


def contiguous(h):
    per_point = F.linear(h.amax(dim=1, keepdim=True), layer.fc_pool.weight, layer.fc_self.bias)
    return torch.matmul(h, w_t).add_(per_point).relu_()


WAYS = {"shipped": shipped, "F.linear": linear, "contiguous W^T": contiguous}
print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; median ms of one deep-set layer")
print(f"{'K':>2s} " + " ".join(f"{n:>15s}" for n in WAYS) + "   max |diff|")
with torch.no_grad():
    for K in (1, 3, 5):
        h = torch.randn(1, K, 8192, 128).relu()
        ref = shipped(h)
        diff = max(float((f(h) - ref).abs().max()) for f in WAYS.values())
        times = {n: [] for n in WAYS}
        for _ in range(40):
            for n, f in WAYS.items():
                t = time.perf_counter()
                f(h)
                times[n].append(time.perf_counter() - t)
        print(f"{K:2d} " + " ".join(f"{1e3 * statistics.median(v):15.2f}" for v in times.values()) + f"   {diff:.1e}")
