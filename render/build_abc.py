"""Build an ABC-style dataset: ``python -m render.build_abc --out DIR [--source DIR] ...``.

Without ``--source`` the built-in generator of CAD-like parts is used. Objects are built
atomically (see :mod:`render.dataset`), complete ones are skipped on re-runs, ``--shard I/N``
builds every N-th object starting at I, and ``--workers`` uses spawned processes (Dr.Jit's LLVM
backend does not survive ``fork``). ``--ray ADDRESS`` builds an object per task on a Ray cluster: a
worker builds in a temporary folder of its own and sends the object's files back through Ray's
object store, and this process writes them (checksums checked), so only it needs to see ``--out``.
"""
from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import multiprocessing as mp
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from functools import partial
from importlib import metadata
from pathlib import Path

from tqdm import tqdm

from common.cli import add_ray_arg, claim_output_folder, command, fail, positive_int, shard_arg
from common.cluster import ClusterError, connect, ray_map, stateless
from common.faults import fault_point
from common.files import read_json
from common.io import write_json_atomic, write_text_atomic
from common.lock import folder_mutex
from render.capture import CaptureConfig
from render.dataset import (
    MANIFEST,
    SPLITS,
    ObjectSpec,
    build_object,
    config_dict,
    is_complete,
    object_checksum,
    object_problems,
    pack_object,
    place_object,
    procedural_spec,
    read_manifest,
    with_legacy_defaults,
)
from render.meshes import MeshRejected, find_source_meshes, object_id_for
from render.shapes import FAMILY_SETS, families_arg, family_list

DEFAULT_OBJECTS = 200


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m render.build_abc", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="dataset folder (created; re-runs resume)")
    p.add_argument("--source", type=Path,
                   help="folder of real meshes (.obj/.stl/.ply/.off/.glb/.gltf, ABC chunks, objects/<id>.obj): each is "
                        "used as it is, after pymeshlab's clean-up, or as the solid of its winding number (render.winding), the "
                        "first that holds; meta.json records which and how far the solid is from its source")
    p.add_argument("--objects", type=positive_int,
                   help=f"number of objects (default {DEFAULT_OBJECTS} procedural, all source meshes)")
    p.add_argument("--views", type=positive_int, default=25)
    p.add_argument("--resolution", type=positive_int, default=128)
    p.add_argument("--spp", type=positive_int, default=16)
    p.add_argument("--integrator", choices=("path", "direct"), default="path",
                   help="RGB integrator: Mitsuba's path tracer, or the same light transport as one faster "
                        "kernel (render/capture.py); the shipped checkpoints were trained on 'path'")
    p.add_argument("--workers", type=positive_int, default=1, help="processes here, or Ray actors with --ray")
    add_ray_arg(p, "objects (one per task)", "--source meshes")
    p.add_argument("--shard", type=shard_arg, default=(0, 1), help="I/N: build only objects with index %% N == I")
    p.add_argument("--seed", type=int, default=0, help="seed of the procedural generator")
    p.add_argument("--families", type=families_arg, default="classic",
                   help="procedural families: 'classic' (the default dataset's 11, the shipped checkpoints'), 'all' "
                        f"({len(FAMILY_SETS['all'])}: {', '.join(FAMILY_SETS['all'])}) or a comma-separated list")
    p.add_argument("--holdout-families", type=family_list, default=(),
                   help="F1,F2,...: every part of these families goes to the 'holdout' split, none to train/val/test "
                        "(the IoU on shapes never trained on)")
    p.add_argument("--dry-run", action="store_true",
                   help="write nothing in --out: build the first object still to build in a temporary folder, time it, "
                        "and print how many objects are left and the hours they will take here and per worker")
    p.add_argument("--repair", action="store_true",
                   help="check every object of the dataset in --out against its build record (python -m render.verify) "
                        "and rebuild the damaged ones with the dataset's own settings; the others are left as they are")
    args = p.parse_args(argv)
    if args.dry_run and args.repair:
        p.error("--dry-run with --repair: python -m render.verify DIR lists what --repair would rebuild")
    chosen = FAMILY_SETS.get(args.families, args.families)
    if args.source is not None and (args.families != "classic" or args.holdout_families):
        p.error("--families and --holdout-families are for the procedural parts; --source meshes have no family")
    if set(args.holdout_families) - set(chosen):
        p.error(f"--holdout-families: {', '.join(sorted(set(args.holdout_families) - set(chosen)))} not among --families")
    if set(args.holdout_families) == set(chosen):
        p.error("--holdout-families: holds out every family (nothing left to train on)")
    if args.resolution < 8 or args.resolution > 4096:
        p.error(f"--resolution {args.resolution}: expected 8..4096")
    if args.views > 1000:
        p.error(f"--views {args.views}: expected 1..1000")
    return args


def object_specs(args, config: dict):
    """The objects of the build: procedural parts of ``config`` (build_config), or the --source meshes."""
    if args.source is None:
        n = args.objects or DEFAULT_OBJECTS
        return [procedural_spec(f"part{i:05d}", config) for i in range(n)]
    files = find_source_meshes(args.source)
    provenance = source_provenance(args.source)
    specs = [ObjectSpec(object_id_for(f, args.source), path=str(f.resolve()),
                        provenance=tuple(sorted(provenance.get(f.relative_to(args.source).as_posix(), {}).items())))
             for f in files]
    ids = [s.object_id for s in specs]
    if len(set(ids)) != len(ids):
        fail(f"--source {args.source}: two files map to the same object id")
    return specs[: args.objects] if args.objects else specs


SOURCES_FILE = "sources.json"
"""In a --source folder: {"relative/path.obj": {"origin": ..., "licence": ..., ...}}, recorded per object."""


def source_provenance(source: Path) -> dict[str, dict[str, str]]:
    """The --source folder's SOURCES_FILE (where each mesh came from, its licence), {} without one;
    ValueError (one line) for one that is not such a JSON object."""
    path = source / SOURCES_FILE
    if not path.is_file():
        return {}
    data = read_json(path, f"a {SOURCES_FILE} of mesh origins")
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"{path}: expected {{\"file\": {{\"origin\": ..., \"licence\": ...}}}}")
    return {k: {str(a): str(b) for a, b in v.items()} for k, v in data.items()}


def build_config(args) -> dict:
    config = {"capture": config_dict(CaptureConfig(resolution=args.resolution, spp=args.spp,
                                                   integrator=args.integrator)),
              "views": args.views, "seed": args.seed,
              "families": args.families if isinstance(args.families, str) else list(args.families),
              "holdout_families": list(args.holdout_families),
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


def _work_packed(spec, views: int, capture: dict):
    """Ray worker entry point: build one object in a temporary folder of this worker's; returns
    (status, meta or reason, the object's files (render.dataset.pack_object) or None)."""
    with tempfile.TemporaryDirectory(prefix="build-abc-") as tmp:
        status, payload = _work(spec, tmp, views, capture)
        return status, payload, pack_object(Path(tmp), spec.object_id) if status == "built" else None


def write_manifest(root: Path, config: dict) -> dict:
    """Manifest of every complete object present (so shards built elsewhere merge)."""
    objects = {}
    for meta_path in sorted((root / "objects").glob("*/meta.json")):
        meta = read_json(meta_path)
        objects[meta["id"]] = {"split": meta["split"], "source": meta["source"], "family": meta.get("family"),
                               "repair": meta["repair"], "checksum": object_checksum(meta),
                               **{k: meta[k] for k in ("agreement", "provenance") if k in meta}}
    rejects = {p.stem: p.read_text().strip() for p in sorted((root / ".rejects").glob("*.txt"))}
    write_text_atomic(root / "rejects.log", "".join(f"{k}\t{v}\n" for k, v in sorted(rejects.items())))
    counts = {s: sum(o["split"] == s for o in objects.values()) for s in SPLITS}
    digest = hashlib.sha256(json.dumps({k: v["checksum"] for k, v in objects.items()}, sort_keys=True).encode())
    manifest = {"format": MANIFEST.current, "config": config, "versions": _versions(),
                "counts": {"objects": len(objects), "rejected": len(rejects), **counts},
                "checksum": digest.hexdigest(), "objects": objects}
    write_json_atomic(root / "manifest.json", manifest, sort_keys=True)
    return manifest


def repair_specs(root: Path) -> tuple[dict, list[ObjectSpec]]:
    """(the dataset's build configuration, specs of its damaged objects, whose folders are removed):
    what ``--repair`` rebuilds, from the manifest alone."""
    manifest = read_manifest(root)
    config = with_legacy_defaults(manifest.get("config"))
    problems = {oid: object_problems(root, oid, entry) for oid, entry in
                tqdm(sorted(manifest["objects"].items()), desc="verifying", unit="obj", leave=False, dynamic_ncols=True)}
    specs = []
    for oid in (oid for oid, found in problems.items() if found):
        source = manifest["objects"][oid]["source"]
        if source != "procedural" and not Path(source).is_file():
            fail(f"{root}: object {oid} is damaged and its source mesh {source} is gone; it cannot be rebuilt")
        specs.append(procedural_spec(oid, config) if source == "procedural" else ObjectSpec(oid, path=source))
    for spec in specs:
        tqdm.write(f"damaged {spec.object_id}: {', '.join(problems[spec.object_id])}; rebuilding")
        shutil.rmtree(root / "objects" / spec.object_id, ignore_errors=True)
    return config, specs


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    if args.ray is not None and not args.dry_run:   # before --out is claimed: a cluster that is not there leaves nothing
        try:
            connect(args.ray, args.workers)
        except ClusterError as exc:
            fail(str(exc))
    if args.repair:
        return repair(args)
    config = build_config(args)
    try:
        specs = object_specs(args, config)    # before --out is created: a wrong --source leaves nothing behind
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    shard_i, shard_n = args.shard
    if not args.dry_run:   # (a dry run writes nothing in --out)
        claim_output_folder(args.out, "--out", part=f"shard-{shard_i}-of-{shard_n}" if shard_n > 1 else None)
    old = args.out / "manifest.json"
    if old.is_file():
        previous = with_legacy_defaults(read_manifest(args.out).get("config"))
        if previous != config:
            fail(f"--out {args.out}: holds a dataset built with other settings ({_diff(previous, config)}); use a new folder")

    mine = [s for k, s in enumerate(specs) if k % shard_n == shard_i]
    todo = [s for s in mine if not is_complete(args.out, s.object_id)]
    if args.dry_run:
        return dry_run(config, todo, len(mine) - len(todo), args.workers)
    return build(args.out, config, todo, skipped=len(mine) - len(todo), workers=args.workers, ray=args.ray)


def dry_run(config: dict, todo: list[ObjectSpec], skipped: int, workers: int) -> int:
    """``--dry-run``: the first object of ``todo`` built and timed in a temporary folder, the cost of all of them."""
    if not todo:
        print(f"nothing to build ({skipped} objects complete)")
        return 0
    with tempfile.TemporaryDirectory(prefix="build-dry-run-") as tmp:
        start = time.perf_counter()
        status, _ = _work(todo[0], tmp, config["views"], config["capture"])
        seconds = time.perf_counter() - start
    hours = seconds * len(todo) / 3600
    print(f"dry run: {len(todo)} objects to build ({skipped} complete); {todo[0].object_id} took {seconds:.1f} s "
          f"({status}): about {hours:.2f} h with one worker, {hours / workers:.2f} h with --workers {workers}; "
          "nothing written")
    return 0


def repair(args) -> int:
    """``--repair``: rebuild the damaged objects of the dataset in ``--out`` with its own settings."""
    if not (args.out / "manifest.json").is_file():
        fail(f"--out {args.out}: no manifest.json: nothing to repair (build it without --repair)")
    claim_output_folder(args.out, "--out")
    config, specs = repair_specs(args.out)
    if not specs:
        print(f"{args.out}: every object matches its build record; nothing to repair")
        return 0
    return build(args.out, config, specs, skipped=0, workers=args.workers, ray=args.ray)


def build(root: Path, config: dict, todo: list[ObjectSpec], skipped: int, workers: int, ray: str | None = None) -> int:
    """Build ``todo`` into the dataset ``root`` (claimed), then rewrite its manifest; prints the counts.
    ``ray``: a cluster address (common.cluster) whose ``workers`` actors build the objects."""
    (root / ".rejects").mkdir(parents=True, exist_ok=True)
    built = rejected = 0
    start = time.time()
    bar = tqdm(total=len(todo), desc="objects", unit="obj", dynamic_ncols=True)

    def record(spec, status, payload):
        nonlocal built, rejected
        if status == "built":
            built += 1
            (root / ".rejects" / f"{spec.object_id}.txt").unlink(missing_ok=True)
        else:
            rejected += 1
            write_text_atomic(root / ".rejects" / f"{spec.object_id}.txt", payload + "\n")
            tqdm.write(f"rejected {spec.object_id}: {payload}")
        bar.update(1)
        fault_point("item")

    capture, views = config["capture"], config["views"]
    if ray is not None and todo:
        connect(ray, workers)   # (joined by main already: a no-op)
        tqdm.write(f"Ray: {workers} actors; each object comes back through Ray's object store and is written here")
        try:
            for spec, (status, payload, files) in ray_map(stateless(partial(_work_packed, views=views, capture=capture)),
                                                           todo, workers):
                if files is not None:
                    place_object(root, spec.object_id, files)
                record(spec, status, payload)
        except ClusterError as exc:   # the objects written so far stay: a re-run resumes
            bar.close()
            fail(str(exc))
    elif workers == 1:
        for spec in todo:
            record(spec, *_work(spec, str(root), views, capture))
    elif todo:
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(_work, s, str(root), views, capture): s for s in todo}
            for fut in as_completed(futures):
                record(futures[fut], *fut.result())
    bar.close()
    for spec in todo:   # what a killed build of these objects left half-built
        shutil.rmtree(root / ".partial" / spec.object_id, ignore_errors=True)
    with contextlib.suppress(OSError):
        (root / ".partial").rmdir()   # (unless another shard is building into it)
    with folder_mutex(root):   # shards of one dataset rewrite its manifest one at a time
        manifest = write_manifest(root, config)
    elapsed = time.time() - start
    c = manifest["counts"]
    print(f"built {built}, skipped {skipped} (already complete), rejected {rejected} in {elapsed:.1f} s "
          f"({built / max(elapsed, 1e-9):.2f} objects/s); dataset {root}: {c['objects']} objects "
          f"(train {c['train']}, val {c['val']}, test {c['test']}"
          + (f", holdout {c['holdout']}" if c["holdout"] else "") + f"), checksum {manifest['checksum'][:12]}")
    return 0


def _diff(a: dict | None, b: dict) -> str:
    if not isinstance(a, dict):
        return "unknown settings"
    keys = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    return ", ".join(keys) or "format"


if __name__ == "__main__":
    sys.exit(main())
