"""Session 28: GFLOPS of a 2048^2 product and of the deep-set shape (40960 x 128 x 128) with N threads: python docs/results/tune-speed-s28/matmul_threads.py N"""
import time, torch, sys, resource
n=int(sys.argv[1]); torch.set_num_threads(n)
big = torch.randn(2048,2048); big@big
r0=resource.getrusage(resource.RUSAGE_SELF); t=time.perf_counter()
for _ in range(20): big@big
t=time.perf_counter()-t; r1=resource.getrusage(resource.RUSAGE_SELF)
print(f"{n} threads: {20*2*2048**3/t/1e9:.1f} GFLOPS, cpu/wall {(r1.ru_utime-r0.ru_utime)/t:.2f}")
a = torch.randn(5*8192,128); w = torch.randn(128,128)
t=time.perf_counter()
for _ in range(50): a@w
t=time.perf_counter()-t
print(f"   skinny: {50*2*5*8192*128*128/t/1e9:.1f} GFLOPS")
