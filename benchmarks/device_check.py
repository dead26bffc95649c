"""The GPU check, prepared here, run on a machine with a GPU.

The tools' ``--device`` paths (``model.device``) are tested on PyTorch's meta device on the CPU
(``tests/model/test_device.py``); this script is the real check, on a GPU, in one short run:

1. parity: the shipped checkpoints on the CPU and on the GPU, same inputs: the 3D model's occupancy
   at the GT grid's points (largest |difference|, labels that flip, IoU both ways) and the 2D model's
   colours at target pixels (largest |difference|, PSNR both ways), K = 1..5 views;
   and nbv's field (``nbv.fields.builtin.ModelField``, what ``nbv.run --device`` uses) on both: its 32³ grid,
   kept-feature queries of a point subset and (2D) pixels, K = 1..3 dataset views (nbv.run itself
   needs Mitsuba for its captures, which the device machine lacks);
2. ``model.train --device DEV`` (3D and 2D, tiny profile, a few steps) through the real command line,
   its best.pt then opened on the CPU (a GPU-trained checkpoint must load anywhere);
3. ``torchrun --nproc_per_node 1 -m model.train --device DEV``: the launcher's LOCAL_RANK picks the
   GPU (one process forms no process group: DistributedDataParallel over nccl needs a machine of
   several GPUs, which the lent kinds are not);
4. ``benchmarks.training --device DEV --profiles cpu,paper --two-d``: training throughput per profile.

The device machine has PyTorch but not this project's renderer packages; training reads a dataset,
which imports OpenEXR, trimesh and manifold3d. So, here, first:

    python benchmarks/device_check.py prepare            # .device/: 6 objects of data/abc, 3 wheels

then, on the device machine (the ``run`` tool, ``carry: [".device"]``):

    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site \\
      .device/wheels/*.whl && PYTHONPATH=/tmp/site:. PYTHONUNBUFFERED=1 python3 benchmarks/device_check.py run --out $OUT

(timeout_s 600 leaves room: about 4 minutes on this CPU with ``--device cpu``.) What travels is the
working tree (about 20 MB tracked) plus ``.device`` (10 MB): under the tool's 64 MiB.

``run --device cpu`` runs the same steps on this machine (what the script itself was checked with).
Writes OUT/device_check.json and prints each step's result; a failed step is reported, and the rest
still run.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
import traceback
from pathlib import Path

import numpy as np
import torch

from common.cli import command
from model.checkpoint import load_model
from model.data import grid_points, load_split
from model.device import describe, resolve_device
from model.inference import iou, predict_occupancy, render_pixels
from model.render2d import psnr
from nbv.fields.builtin import CachedField, ModelField

ROOT = Path(__file__).resolve().parents[1]
PREPARED = ROOT / ".device"
WHEELS = ("OpenEXR==3.5.3", "trimesh==5.2.5", "manifold3d==4.0.0")   # the versions set up here
SPLITS = {"train": 2, "val": 2, "test": 2}


def prepare(source: Path, out: Path, python_version: str) -> None:
    """Copy a few objects of ``source`` (what training reads: images, masks, depth, cameras, occupancy)
    into ``out``/abc with a manifest of their own, and download the wheels the dataset reader imports."""
    manifest = json.loads((source / "manifest.json").read_text())
    chosen = {}
    for split, n in SPLITS.items():
        chosen.update(dict(sorted((k, v) for k, v in manifest["objects"].items() if v["split"] == split)[:n]))
    data = out / "abc"
    if data.exists():
        shutil.rmtree(data)
    for oid in chosen:
        src, dst = source / "objects" / oid, data / "objects" / oid
        for name in ("rgb", "mask", "depth"):
            shutil.copytree(src / name, dst / name)
        for name in ("transforms.json", "meta.json", "occupancy.npz", "mesh.ply"):
            shutil.copy(src / name, dst / name)
    counts = {"objects": len(chosen), "rejected": 0, **{s: n for s, n in SPLITS.items()}}
    (data / "manifest.json").write_text(json.dumps({**manifest, "objects": chosen, "counts": counts,
                                                    "checksum": f"device-check-subset-of-{manifest['checksum']}"}))
    wheels = out / "wheels"
    shutil.rmtree(wheels, ignore_errors=True)
    subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary=:all:",
                    "--python-version", python_version, "--implementation", "cp",
                    *[a for p in ("manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64",
                                  "manylinux2014_x86_64") for a in ("--platform", p)],
                    "-d", str(wheels), *WHEELS], check=True)
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file()) / 2 ** 20
    print(f"prepared {out}: {len(chosen)} objects, wheels {sorted(p.name for p in wheels.iterdir())}, {size:.1f} MiB")


def parity(device) -> dict:
    """The shipped checkpoints on the CPU and on ``device``: same views, points and pixels."""

    objects = load_split(PREPARED / "abc", "test", progress=False)
    out = {}
    for name in ("cpu3d", "cpu2d"):
        cpu_model, _ = load_model(ROOT / "checkpoints" / f"{name}.pt")
        dev_model, _ = load_model(ROOT / "checkpoints" / f"{name}.pt")
        dev_model.to(device)
        rows = []
        for o in objects:
            rng = np.random.default_rng(0)
            order = rng.permutation(len(o.c2w))
            flat = rng.integers(0, o.occupancy.size, 20000)
            pts = grid_points(flat, o.occupancy.shape[0])           # the GT grid's points: exact labels
            labels = o.occupancy.reshape(-1)[flat]
            pix = rng.integers(0, o.rgb.shape[1] ** 2, 200)
            for k in range(1, 6):
                v, t = order[:k], order[5]
                a = predict_occupancy(cpu_model, o.rgb[v], o.c2w[v], pts)
                b = predict_occupancy(dev_model, o.rgb[v], o.c2w[v], pts)
                row = {"object": o.object_id, "k": k, "occupancy_max_abs_diff": float(np.abs(a - b).max()),
                       "labels_flipped": int(((a > 0.5) != (b > 0.5)).sum()),
                       "iou_cpu": iou(a > 0.5, labels), "iou_device": iou(b > 0.5, labels)}
                if name == "cpu2d":
                    ca = render_pixels(cpu_model, o.rgb[v], o.c2w[v], o.c2w[t], pix, 128)
                    cb = render_pixels(dev_model, o.rgb[v], o.c2w[v], o.c2w[t], pix, 128)
                    target = o.rgb[t].reshape(-1, 3)[pix] / 255.0
                    row.update(colour_max_abs_diff=float(np.abs(ca - cb).max()),
                               psnr_cpu=psnr(ca, target), psnr_device=psnr(cb, target))
                rows.append(row)
        worst = {key: max(r[key] for r in rows) for key in rows[0] if key.endswith("diff") or key == "labels_flipped"}
        mean_gap = {f"{m}_mean_abs_gap": float(np.mean([abs(r[f"{m}_cpu"] - r[f"{m}_device"]) for r in rows]))
                    for m in ("iou", "psnr") if f"{m}_cpu" in rows[0]}
        out[name] = {"worst": worst, **mean_gap, "points": 20000 * len(rows), "rows": rows,
                     "nbv_field": field_parity(cpu_model, dev_model, objects)}
        print(f"parity {name}: {worst} {mean_gap}; nbv field: {out[name]['nbv_field']}", flush=True)
    return out


def field_parity(cpu_model, dev_model, objects) -> dict:
    """nbv's ModelField with the model on the CPU and on the device, the same dataset views: largest
    |difference| of the 32³ grid, of kept-feature answers on a point subset, and (2D) of pixel colours."""

    worst = {"grid": 0.0, "points": 0.0}
    for o in objects:
        fields = [CachedField(ModelField(m), 32) for m in (cpu_model, dev_model)]
        pts = torch.rand(5000, 3, generator=torch.Generator().manual_seed(0)) * 0.8 - 0.4
        for k in range(3):
            for f in fields:
                f.add_view(o.rgb[k], o.mask[k], o.c2w[k])
            a, b = (f.grid() for f in fields)
            worst["grid"] = max(worst["grid"], float((a - b).abs().max()))
            a, b = (f.field.occupancy_fixed("points", pts, torch.arange(0, 5000, 3)) for f in fields)
            worst["points"] = max(worst["points"], float((a - b).abs().max()))
            if cpu_model.cfg.colour_head:
                a, b = (f.field.render_pixels_fixed("pixels", o.c2w[5], np.arange(0, 16384, 97)) for f in fields)
                worst["pixels"] = max(worst.get("pixels", 0.0), float(np.abs(a - b).max()))
    return worst


def train_cli(device_name: str, work: Path) -> dict:
    """model.train on the device through its command line (3D and 2D), then best.pt opened on the CPU."""
    out = {}
    for sup in ("3d", "2d"):
        run = work / f"train-{sup}"
        t0 = time.perf_counter()
        proc = _python(["-m", "model.train", "--data", str(PREPARED / "abc"), "--supervision", sup,
                        "--profile", "tiny", "--steps", "30", "--val-every", "15", "--no-progress",
                        "--device", device_name, "--out", str(run)])
        seconds = time.perf_counter() - t0
        info = json.loads((run / "train.json").read_text()) if (run / "train.json").exists() else {}
        model, state = load_model(run / "best.pt")
        out[sup] = {"returncode": proc.returncode, "seconds": seconds, "device": info.get("device"),
                    "best_step": state.get("step"), "best": state.get("best"),
                    "opened_on": str(next(model.parameters()).device), "last_line": proc.stdout.strip().splitlines()[-1]}
        print(f"model.train {sup}: {out[sup]}", flush=True)
        if proc.returncode:
            raise RuntimeError(f"model.train {sup} failed: {proc.stderr.strip()[-500:]}")
    return out


def torchrun(device_name: str, work: Path) -> dict:
    proc = _python(["-m", "torch.distributed.run", "--nproc_per_node", "1", "--rdzv-backend", "c10d",
                    "--rdzv-endpoint", "localhost:0", "--nnodes", "1", "-m", "model.train",
                    "--data", str(PREPARED / "abc"), "--profile", "tiny", "--steps", "10", "--val-every", "10",
                    "--no-progress", "--device", device_name, "--out", str(work / "torchrun")])
    info = json.loads((work / "torchrun" / "train.json").read_text()) if proc.returncode == 0 else {}
    out = {"returncode": proc.returncode, "device": info.get("device"), "world_size": info.get("world_size")}
    print(f"torchrun: {out}", flush=True)
    if proc.returncode:
        raise RuntimeError(f"torchrun failed: {proc.stderr.strip()[-500:]}")
    return out


def bench(device_name: str) -> dict:
    proc = _python(["-m", "benchmarks.training", "--device", device_name, "--profiles", "cpu,paper", "--two-d"])
    print(proc.stdout, flush=True)
    if proc.returncode:
        raise RuntimeError(f"benchmarks.training failed: {proc.stderr.strip()[-500:]}")
    return {"table": proc.stdout}


def _python(args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [os.environ.get("PYTHONPATH"), str(ROOT)]))}
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=400)


def run(device_name: str, out: Path) -> int:

    out.mkdir(parents=True, exist_ok=True)
    work = Path("/tmp/device-check-work")
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    device = resolve_device(device_name)
    report = {"device": describe(device), "torch": torch.__version__, "python": sys.version.split()[0], "steps": {}}
    print(f"device check on {report['device']}, torch {report['torch']}", flush=True)
    for name, step in (("parity", lambda: parity(device)), ("train_cli", lambda: train_cli(device_name, work)),
                       ("torchrun", lambda: torchrun(device_name, work)), ("bench", lambda: bench(device_name))):
        t0 = time.perf_counter()
        try:
            report["steps"][name] = {"ok": True, **step()}
        except Exception as exc:   # reported, and the other steps still run
            traceback.print_exc()
            report["steps"][name] = {"ok": False, "error": f"{type(exc).__name__}: {exc}"}
        report["steps"][name]["seconds"] = time.perf_counter() - t0
        (out / "device_check.json").write_text(json.dumps(report, indent=1))
    failed = [n for n, s in report["steps"].items() if not s["ok"]]
    print(f"device check: {len(report['steps']) - len(failed)} of {len(report['steps'])} steps ok"
          + (f"; failed: {', '.join(failed)}" if failed else "") + f" -> {out / 'device_check.json'}")
    return 1 if failed else 0


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python benchmarks/device_check.py", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="mode", required=True)
    a = sub.add_parser("prepare", help="here: .device/ with a few dataset objects and the wheels")
    a.add_argument("--data", type=Path, default=ROOT / "data" / "abc")
    a.add_argument("--python-version", default="3.12", help="the device machine's Python (3.12 in 2026-11)")
    b = sub.add_parser("run", help="on the device machine")
    b.add_argument("--device", default="cuda")
    b.add_argument("--out", type=Path, default=Path(os.environ.get("OUT", "results/device-check")))
    args = p.parse_args(argv)
    if args.mode == "prepare":
        if not (args.data / "manifest.json").is_file():
            sys.exit(f"error: --data {args.data}: no manifest.json (build it with python -m render.build_abc)")
        prepare(args.data, PREPARED, args.python_version)
        return 0
    if not (PREPARED / "abc" / "manifest.json").is_file():
        sys.exit(f"error: {PREPARED}/abc missing: run `python benchmarks/device_check.py prepare` first and carry .device")
    return run(args.device, args.out)


if __name__ == "__main__":
    sys.exit(main())
