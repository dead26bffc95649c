import time, torch, torch.nn.functional as F
from model.checkpoint import load_model
torch.set_num_threads(2)
model, _ = load_model("checkpoints/cpu3d.pt")
from model.inference import POINT_CHUNK as C
N = 32768; H = 128
L1 = model.deepset[0]
def tm(f, r=7):
    f(); ts=[]
    for _ in range(r):
        t=time.perf_counter(); f(); ts.append(time.perf_counter()-t)
    return sorted(ts)[r//2]*1e3
with torch.no_grad():
  for K in (1, 2, 3, 4, 5):
    feats = [torch.randn(N, H).relu() for _ in range(K)]
    selfs = [torch.matmul(f, L1.fc_self.weight.t()) for f in feats]
    mx = torch.stack(feats).amax(0)
    def old():
        out=[]
        for j in range(0, N, C):
            sel = slice(j, j+C)
            h = model.pool_views(torch.stack([f[sel] for f in feats])[None])[0]
            out.append(torch.sigmoid(model.head(h)[:, 0]))
        return torch.cat(out)
    def new():
        out=[]
        for j in range(0, N, C):
            sel = slice(j, j+C)
            p = F.linear(mx[sel], L1.fc_pool.weight, L1.fc_self.bias)
            h1 = torch.empty(K, p.shape[0], H)
            for k in range(K): torch.add(selfs[k][sel], p, out=h1[k])
            h1.relu_()
            h = model.deepset[1:](h1[None]).amax(dim=1)[0]
            out.append(torch.sigmoid(model.head(h)[:, 0]))
        return torch.cat(out)
    a, b = old(), new()
    print(K, f"old {tm(old):.1f} ms new {tm(new):.1f} ms  equal {torch.equal(a,b)} maxdiff {(a-b).abs().max().item():.2e}")
