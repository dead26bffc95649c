import sys, torch
from torch.profiler import profile, ProfilerActivity
from nbv import run
with profile(activities=[ProfilerActivity.CPU]) as prof:
    run.main(["--preset", "tuned-3d", "--objects", "1", "--inits", "2", "--out", sys.argv[1]])
print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))
