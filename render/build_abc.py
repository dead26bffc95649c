"""Build an ABC-style dataset: ``python -m render.build_abc --out DIR [--source DIR] ...``.

Without ``--source`` the built-in generator of CAD-like parts is used. Objects are built
atomically (see :mod:`render.dataset`), complete ones are skipped on re-runs, ``--shard I/N``
builds every N-th object starting at I, and ``--workers`` uses spawned processes (Dr.Jit's LLVM
backend does not survive ``fork``).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from importlib import metadata
from pathlib import Path

from tqdm import tqdm

from common.cli import check_writable_dir, fail, positive_int, shard_arg
from common.hashing import stable_seed
from render.capture import CaptureConfig
from render.dataset import ObjectSpec, build_object, config_dict, is_complete, object_checksum, with_legacy_defaults
from render.meshes import MeshRejected, find_source_meshes, object_id_for

DEFAULT_OBJECTS = 200


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m render.build_abc", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="dataset folder (created; re-runs resume)")
    p.add_argument("--source", type=Path, help="folder of real meshes (.obj/.stl/.ply/.off, ABC chunks, objects/<id>.obj)")
    p.add_argument("--objects", type=positive_int,
                   help=f"number of objects (default {DEFAULT_OBJECTS} procedural, all source meshes)")
    p.add_argument("--views", type=positive_int, default=25)
    p.add_argument("--resolution", type=positive_int, default=128)
    p.add_argument("--spp", type=positive_int, default=16)
    p.add_argument("--integrator", choices=("path", "direct"), default="path",
                   help="RGB integrator: Mitsuba's path tracer, or the same light transport as one faster "
                        "kernel (render/capture.py); the shipped checkpoints were trained on 'path'")
    p.add_argument("--workers", type=positive_int, default=1)
    p.add_argument("--shard", type=shard_arg, default=(0, 1), help="I/N: build only objects with index %% N == I")
    p.add_argument("--seed", type=int, default=0, help="seed of the procedural generator")
    args = p.parse_args(argv)
    if args.resolution < 8 or args.resolution > 4096:
        p.error(f"--resolution {args.resolution}: expected 8..4096")
    if args.views > 1000:
        p.error(f"--views {args.views}: expected 1..1000")
    return args


def object_specs(args):
    if args.source is None:
        n = args.objects or DEFAULT_OBJECTS
        return [ObjectSpec(f"part{i:05d}", seed=stable_seed("part", args.seed, i)) for i in range(n)]
    files = find_source_meshes(args.source)
    specs = [ObjectSpec(object_id_for(f, args.source), path=str(f.resolve())) for f in files]
    ids = [s.object_id for s in specs]
    if len(set(ids)) != len(ids):
        fail(f"--source {args.source}: two files map to the same object id")
    return specs[: args.objects] if args.objects else specs


def build_config(args) -> dict:
    config = {"capture": config_dict(CaptureConfig(resolution=args.resolution, spp=args.spp,
                                                   integrator=args.integrator)),
              "views": args.views, "seed": args.seed,
              "source": str(args.source.resolve()) if args.source else "procedural"}
    return json.loads(json.dumps(config))  # the form it takes in manifest.json (tuples -> lists)


def _versions() -> dict:
    out = {"python": sys.version.split()[0]}
    for pkg in ("mitsuba", "drjit", "torch", "trimesh", "pymeshlab", "OpenEXR", "numpy", "manifold3d"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def _work(spec, root: str, views: int, capture: dict):
    """Worker entry point: build one object; returns ('built', meta) or ('rejected', reason)."""
    cfg = CaptureConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in capture.items()})
    try:
        return "built", build_object(spec, Path(root), views, cfg)
    except MeshRejected as exc:
        return "rejected", str(exc)


def write_json_atomic(path: Path, data) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    os.replace(tmp, path)


def write_manifest(root: Path, config: dict) -> dict:
    """Manifest of every complete object present (so shards built elsewhere merge)."""
    objects = {}
    for meta_path in sorted((root / "objects").glob("*/meta.json")):
        meta = json.loads(meta_path.read_text())
        objects[meta["id"]] = {"split": meta["split"], "source": meta["source"], "family": meta.get("family"),
                               "repair": meta["repair"], "checksum": object_checksum(meta)}
    rejects = {p.stem: p.read_text().strip() for p in sorted((root / ".rejects").glob("*.txt"))}
    (root / "rejects.log").write_text("".join(f"{k}\t{v}\n" for k, v in sorted(rejects.items())))
    counts = {s: sum(o["split"] == s for o in objects.values()) for s in ("train", "val", "test")}
    digest = hashlib.sha256(json.dumps({k: v["checksum"] for k, v in objects.items()}, sort_keys=True).encode())
    manifest = {"format": 1, "config": config, "versions": _versions(),
                "counts": {"objects": len(objects), "rejected": len(rejects), **counts},
                "checksum": digest.hexdigest(), "objects": objects}
    write_json_atomic(root / "manifest.json", manifest)
    return manifest


def main(argv=None) -> int:
    args = parse_args(argv)
    try:
        specs = object_specs(args)    # before --out is created: a wrong --source leaves nothing behind
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    check_writable_dir(args.out, "--out")
    config = build_config(args)
    old = args.out / "manifest.json"
    if old.is_file():
        previous = with_legacy_defaults(json.loads(old.read_text()).get("config"))
        if previous != config:
            fail(f"--out {args.out}: holds a dataset built with other settings ({_diff(previous, config)}); use a new folder")

    shard_i, shard_n = args.shard
    mine = [s for k, s in enumerate(specs) if k % shard_n == shard_i]
    todo = [s for s in mine if not is_complete(args.out, s.object_id)]
    skipped = len(mine) - len(todo)
    (args.out / ".rejects").mkdir(parents=True, exist_ok=True)
    built = rejected = 0
    start = time.time()
    bar = tqdm(total=len(todo), desc="objects", unit="obj", dynamic_ncols=True)

    def record(spec, status, payload):
        nonlocal built, rejected
        if status == "built":
            built += 1
            (args.out / ".rejects" / f"{spec.object_id}.txt").unlink(missing_ok=True)
        else:
            rejected += 1
            (args.out / ".rejects" / f"{spec.object_id}.txt").write_text(payload + "\n")
            tqdm.write(f"rejected {spec.object_id}: {payload}")
        bar.update(1)

    capture = config["capture"]
    if args.workers == 1:
        for spec in todo:
            record(spec, *_work(spec, str(args.out), args.views, capture))
    elif todo:
        with ProcessPoolExecutor(args.workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(_work, s, str(args.out), args.views, capture): s for s in todo}
            for fut in as_completed(futures):
                record(futures[fut], *fut.result())
    bar.close()
    manifest = write_manifest(args.out, config)
    elapsed = time.time() - start
    c = manifest["counts"]
    print(f"built {built}, skipped {skipped} (already complete), rejected {rejected} in {elapsed:.1f} s "
          f"({built / max(elapsed, 1e-9):.2f} objects/s); dataset {args.out}: {c['objects']} objects "
          f"(train {c['train']}, val {c['val']}, test {c['test']}), checksum {manifest['checksum'][:12]}")
    return 0


def _diff(a: dict | None, b: dict) -> str:
    if not isinstance(a, dict):
        return "unknown settings"
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    return ", ".join(keys) or "format"


if __name__ == "__main__":
    sys.exit(main())
