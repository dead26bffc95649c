"""Model benchmark: ``python -m benchmarks.training [--profiles cpu,paper]``.

For each profile, on random inputs of the dataset's size: training throughput (point-view pairs
per second, forward + backward + Adam step, K = 3) and occupancy queries per second for K = 5
(forward only, per-view features cached as in next-best-view), with peak memory; with
``--two-d``, also the 2D-supervision training throughput (rendered rays per second, K = 3, the
profile's rays and samples per object); with ``--iou-chunks``, the next-best-view IoU evaluation
(100k points, views arriving one at a time, per-view decoder features kept) for several
point-chunk sizes, each against the first (the old default), with the largest output difference.
``--device`` runs the training and query rows on a GPU (``model.device``; the IoU rows stay on the
CPU, where nbv runs); peak memory is then the GPU's.
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace
from functools import partial

import numpy as np
import torch

from common.cli import command, fail, peak_memory_mib, positive_int_list
from model.config import PROFILES, TRAIN_2D
from model.device import describe, device_arg, resolve_or_fail, synchronize
from model.losses import RenderModule, occupancy_loss, rendering_loss
from model.network import OccupancyNetwork
from nbv.fields.builtin import ModelField
from render import camera


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.training")
    p.add_argument("--profiles", default="cpu,paper")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--two-d", action="store_true", help="also measure 2D training (rays/s)")
    p.add_argument("--iou-chunks", type=positive_int_list, default=[],
                   help="e.g. 65536,8192: time nbv's IoU evaluation per chunk size")
    p.add_argument("--iou-points", type=int, default=100000)
    p.add_argument("--device", type=device_arg, default="cpu", help="cpu (default), auto, cuda or cuda:N")
    args = p.parse_args(argv)
    device = resolve_or_fail(args.device)
    rows, rays = [], []
    names = [n.strip() for n in args.profiles.split(",") if n.strip()]
    unknown = [n for n in names if n not in PROFILES]
    if unknown or not names:
        fail(f"--profiles: unknown {', '.join(unknown) or '(empty)'}; choose from {', '.join(PROFILES)}")
    for name in names:
        mcfg, tcfg = PROFILES[name]
        model = OccupancyNetwork(mcfg).to(device)
        opt = torch.optim.Adam(model.parameters(), lr=1e-4)
        B, K, N, R = tcfg.batch_objects, 3, tcfg.points_per_object, mcfg.resolution
        images = torch.randint(0, 256, (B, K, R, R, 3), dtype=torch.uint8).to(device)
        c2w = camera.look_at(torch.tensor(camera.sphere_positions(B * K, 0), dtype=torch.float32)).reshape(B, K, 4, 4).to(device)
        pts = ((torch.rand(B, N, 3) - 0.5) * 0.8).to(device)
        labels = (torch.rand(B, N) > 0.8).float().to(device)
        seconds = step_seconds(partial(occupancy_step, model, images, c2w, pts, labels), opt, args.repeats, device)
        train_pv = B * K * N / seconds
        model.eval()
        q = (torch.rand(1, 50000, 3) * 0.8 - 0.4).to(device)
        cams = camera.look_at(torch.tensor(camera.sphere_positions(5, 1), dtype=torch.float32))[None].to(device)
        with torch.no_grad():
            maps = model.encode_views(torch.randint(0, 256, (1, 5, R, R, 3), dtype=torch.uint8).to(device))
            model.occupancy_logits(maps, cams, q[:, :1000])
            synchronize(device)
            t0 = time.perf_counter()
            model.occupancy_logits(maps, cams, q)
            synchronize(device)
            qps = q.shape[1] / (time.perf_counter() - t0)
        params = sum(p.numel() for p in model.parameters())
        peak = torch.cuda.max_memory_allocated(device) / 2 ** 20 if device.type == "cuda" else peak_memory_mib()
        rows.append((name, params, train_pv, qps, peak))
        if args.two_d:
            rays.append((name, *_rays_per_second(name, args.repeats, device)))
    print(f"\ntorch {torch.__version__}, {describe(device)}, {torch.get_num_threads()} CPU threads")
    print(f"{'profile':<8}{'params':>11}{'train point-views/s':>21}{'queries/s (K=5)':>17}{'peak MiB':>10}")
    for r in rows:
        print(f"{r[0]:<8}{r[1]:>11,}{r[2]:>21,.0f}{r[3]:>17,.0f}{r[4]:>10.0f}")
    if args.iou_chunks:
        _print_iou_chunks(args.iou_chunks, args.iou_points)
    if rays:
        print(f"\n2D supervision: {'profile':<8}{'rays/step':>10}{'samples':>9}{'train rays/s':>14}")
        for name, per_step, samples, rps in rays:
            print(f"                {name:<8}{per_step:>10}{samples:>9}{rps:>14,.0f}")
    return 0


def _print_iou_chunks(chunks: list[int], n_points: int, views: int = 5) -> None:
    """Seconds of ModelField.occupancy_fixed on n_points after each of 1..views arriving views
    (cpu profile, random weights and images), per chunk size; ratio against the first chunk."""
    torch.manual_seed(0)
    mcfg, _ = PROFILES["cpu"]
    model = OccupancyNetwork(mcfg).eval()
    R = mcfg.resolution
    images = torch.randint(0, 256, (views, R, R, 3), dtype=torch.uint8).numpy()
    masks = np.ones((views, R, R), dtype=bool)          # (the fields take each view's mask with it)
    c2w = camera.look_at(torch.tensor(camera.sphere_positions(views, 1), dtype=torch.float32)).numpy()
    points = torch.rand(n_points, 3) * 0.8 - 0.4
    results = {}
    for chunk in chunks:
        field, seconds = ModelField(model, chunk=chunk), []
        for k in range(views):
            field.add_view(images[k], masks[k], c2w[k])
            t0 = time.perf_counter()
            out = field.occupancy_fixed("iou", points)
            seconds.append(time.perf_counter() - t0)
        results[chunk] = (seconds, out)
    base_s, base_out = results[chunks[0]]
    print(f"\nIoU evaluation, {n_points:,} points, cpu profile (seconds after each arriving view)")
    views_header = "".join(f"{'K=' + str(k + 1):>8}" for k in range(views))
    print(f"{'chunk':>7}{views_header}{'total':>8}{'speed-up':>10}{'max |diff|':>12}")
    for chunk, (sec, out) in results.items():
        print(f"{chunk:>7}" + "".join(f"{t:>8.2f}" for t in sec) + f"{sum(sec):>8.2f}{sum(base_s) / sum(sec):>9.2f}x"
              f"{(out - base_out).abs().max().item():>12.1e}")


def occupancy_step(model, images, c2w, pts, labels):
    """The 3D training loss of one batch (what a training step differentiates)."""
    return occupancy_loss(model.occupancy_logits(model.encode_views(images), c2w, pts), labels, 1.0, 0.1)


def step_seconds(loss_fn, opt, repeats: int, device) -> float:
    """Mean seconds of ``repeats`` training steps (``loss_fn()``, backward, ``opt.step()``) after one
    untimed warm-up step, the device synchronised around each."""
    times = []
    for r in range(repeats + 1):
        synchronize(device)
        t0 = time.perf_counter()
        loss = loss_fn()
        opt.zero_grad()
        loss.backward()
        opt.step()
        synchronize(device)
        if r:
            times.append(time.perf_counter() - t0)
    return sum(times) / len(times)


def _rays_per_second(name: str, repeats: int, device) -> tuple[int, int, float]:
    """(rays per step, samples per ray, rays/s) of 2D training steps on random inputs (K = 3) on ``device``."""

    mcfg, tcfg = PROFILES[name]
    mcfg, tcfg = replace(mcfg, colour_head=True), replace(tcfg, **TRAIN_2D[name])
    net = OccupancyNetwork(mcfg).to(device)
    module = RenderModule(net, tcfg.ray_samples)
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    B, K, M, R = tcfg.batch_objects, 3, tcfg.rays_per_object, mcfg.resolution
    images = torch.randint(0, 256, (B, K, R, R, 3), dtype=torch.uint8).to(device)
    c2w = camera.look_at(torch.tensor(camera.sphere_positions(B * K, 0), dtype=torch.float32)).reshape(B, K, 4, 4).to(device)
    target = camera.look_at(torch.tensor(camera.sphere_positions(B, 2), dtype=torch.float32))
    o, d, _ = camera.camera_rays(target[0], R)
    o, d, target = o.to(device), d.to(device), target.to(device)
    batch = {"colour": torch.rand(B, M, 3, device=device), "mask": torch.zeros(B, M, device=device)}
    def loss():
        colour, sil = module(images, c2w, o[None, :M].expand(B, M, 3), d[None, :M].expand(B, M, 3), target)
        return rendering_loss(colour, sil, batch, 0.0)
    return B * M, tcfg.ray_samples, B * M / step_seconds(loss, opt, repeats, device)


if __name__ == "__main__":
    raise SystemExit(main())
