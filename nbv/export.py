"""``python -m nbv.export RESULTS --out DIR``: the views that nbv.run's episodes acquired, as
folders other reconstruction tools open.

Each episode (object, init, policy) of an ``nbv.run --out`` folder becomes
``DIR/<object>/init<I>-<policy>/`` in the dataset's own layout (render.dataset): ``transforms.json``
(nerfstudio / instant-ngp cameras, one frame per step in the order acquired, each with its ``step``
and the run's recorded ``iou``, and ``psnr`` for a 2D run) and ``rgb/``, ``mask/``, ``depth/``,
``normal/`` per step (``step1`` ...). The views are captured again with Mitsuba at the recorded poses
with the run's capture seeds: the very images the episode acquired. ``--meshes`` adds
``recon/stepN.ply``, the reconstruction after each step (marching cubes of the run's checkpoint
conditioned on the views so far, on a ``--mesh-resolution``^3 grid, by default the run's decision
grid). ``DIR/<object>/ground_truth.ply`` is the dataset's watertight mesh, ``DIR/episodes.csv`` lists what was exported.

An episode is written to ``.partial-*`` beside its folder and renamed when complete; a re-run skips
complete episodes (with other ``--meshes`` settings it writes them again).
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
from pathlib import Path

import torch
from tqdm import tqdm

from common.cli import claim_output_folder, command, fail, positive_int
from common.files import read_json
from common.grid import occupancy_to_mesh
from nbv.episodes.acquisition import capture_at
from nbv.episodes.episode import Episode
from nbv.fields.builtin import CachedField
from nbv.results.figures import row_position
from nbv.results.run_folder import load_rows, run_config, run_field_factory
from render import camera
from render.dataset import object_dir, write_frame, write_transforms


def episode_rows(rows: list[dict]) -> dict[tuple[str, int, str], list[dict]]:
    """(object, init, policy) -> that episode's rows by step, in the run's order of episodes."""
    out: dict[tuple[str, int, str], list[dict]] = {}
    for r in rows:
        out.setdefault((r["object"], int(r["init"]), r["policy"]), []).append(r)
    return {k: sorted(v, key=lambda r: int(r["step"])) for k, v in out.items()}


def _selection(text: str | None, flag: str, known: list, cast=str) -> list | None:
    """The comma-separated values of ``flag`` (None: all), each checked to be in the run."""
    if text is None:
        return None
    values = [cast(t.strip()) for t in text.split(",") if t.strip()]
    missing = [v for v in values if v not in known]
    if missing:
        fail(f"{flag}: {', '.join(map(str, missing))} not in the run (it has {', '.join(map(str, known))})")
    return values


def export_episode(ep, init: int, rows: list[dict], dest: Path, make_field=None, mesh_resolution: int = 32) -> None:
    """Write one episode's acquired views (and, with ``make_field``, a function making fresh base fields
    of the run (nbv.results.run_folder.run_field_factory), its reconstructions) into ``dest``.

    Args:
        ep: the object's ``nbv.run.Episode`` (capturer and capture cache); rows: the episode's
            episodes.csv rows, steps 1..budget; dest: the episode's folder (replaced atomically).
    """

    tmp = dest.parent / f".partial-{dest.name}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        field_ = None
        if make_field is not None:
            field_ = CachedField(make_field(), mesh_resolution)
            (tmp / "recon").mkdir()
        frames = []
        for r in rows:
            step = int(r["step"])
            position = row_position(r)
            rgb, mask, c2w = capture_at(ep, init, position)
            c2w64 = camera.look_at(torch.as_tensor(position, dtype=torch.float64)).numpy()   # as the capture's
            geo = ep.capturer.geometry(c2w64[None])
            extra = {"step": step, "iou": float(r["iou"])}
            if r.get("psnr") not in (None, ""):
                extra["psnr"] = float(r["psnr"])
            frames.append(write_frame(tmp, f"step{step}", rgb, mask, geo["depth"][0], geo["normal"][0], c2w64, **extra))
            if field_ is not None:
                _write_reconstruction(field_, rgb, mask, c2w, tmp / "recon" / f"step{step}.ply")
        write_transforms(tmp, ep.capturer.cfg.resolution, frames,
                         episode={"object": ep.object_id, "init": init, "policy": rows[0]["policy"],
                                  "reconstruction_resolution": mesh_resolution if make_field is not None else None})
        if dest.exists():
            shutil.rmtree(dest)
        os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _write_reconstruction(field_, rgb, mask, c2w, path: Path) -> None:
    """Add the view to ``field_`` (a CachedField) and write the marching-cubes mesh of its grid
    (an empty PLY when nothing is predicted occupied)."""
    import trimesh  # trimesh is slow to import: loaded only when used

    field_.add_view(rgb, mask, c2w)
    with torch.no_grad():
        mesh = occupancy_to_mesh(field_.grid().numpy())
    (mesh if mesh is not None else trimesh.Trimesh()).export(path)


def is_exported(dest: Path, mesh_resolution: int | None) -> bool:
    """Whether ``dest`` holds a complete export with the same reconstruction setting."""
    try:
        t = json.loads((dest / "transforms.json").read_text())
    except (OSError, ValueError):
        return False
    return t.get("episode", {}).get("reconstruction_resolution") == mesh_resolution


def write_index(out: Path) -> Path:
    """``out/episodes.csv``: every complete episode folder under ``out`` (written atomically)."""
    lines = []
    for t_path in sorted(out.glob("*/init*-*/transforms.json")):
        t = read_json(t_path, "an exported transforms.json")
        e, fr = t["episode"], t["frames"]
        lines.append({"object": e["object"], "init": e["init"], "policy": e["policy"],
                      "folder": str(t_path.parent.relative_to(out)), "steps": len(fr),
                      "final_iou": fr[-1]["iou"], "meshes": e["reconstruction_resolution"] is not None})
    path, tmp = out / "episodes.csv", out / ".episodes.csv.tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["object", "init", "policy", "folder", "steps", "final_iou", "meshes"])
        w.writeheader()
        w.writerows(lines)
    os.replace(tmp, path)
    return path


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m nbv.export", description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="an nbv.run --out folder")
    p.add_argument("--out", type=Path, required=True, help="the export folder (created; a re-run resumes)")
    p.add_argument("--policies", default=None, help="comma-separated (default: every policy of the run)")
    p.add_argument("--objects", default=None, help="comma-separated object ids (default: every object of the run)")
    p.add_argument("--inits", default=None, help="comma-separated inits (default: every init of the run)")
    p.add_argument("--meshes", action="store_true", help="also the reconstruction after each step (recon/stepN.ply)")
    p.add_argument("--mesh-resolution", type=positive_int, default=None,
                   help="--meshes: grid of the marching cubes (default: the run's decision grid, 32 by default; "
                        "64 gives finer meshes at about 6x the time)")
    p.add_argument("--data", type=Path, help="the dataset (default: the run's config.json)")
    p.add_argument("--checkpoint", type=Path, help="--meshes: the checkpoint (default: the run's config.json)")
    args = p.parse_args(argv)
    if not (args.results / "episodes.csv").is_file():
        fail(f"{args.results}: no episodes.csv (not an nbv.run --out folder)")
    episodes = episode_rows(load_rows(args.results))
    if not episodes:
        fail(f"{args.results / 'episodes.csv'}: no episodes yet")
    config = run_config(args.results)
    policies = _selection(args.policies, "--policies", list(dict.fromkeys(k[2] for k in episodes)))
    objects = _selection(args.objects, "--objects", list(dict.fromkeys(k[0] for k in episodes)))
    try:
        inits = _selection(args.inits, "--inits", sorted({k[1] for k in episodes}), int)
    except ValueError:
        fail(f"--inits {args.inits}: not comma-separated integers")
    chosen = [k for k in episodes if (policies is None or k[2] in policies) and (objects is None or k[0] in objects)
              and (inits is None or k[1] in inits)]
    if not chosen:
        fail("no episode of the run has that --objects, --inits and --policies")
    data = args.data or (Path(config["data"]) if "data" in config else None)
    if data is None:
        fail(f"{args.results}: no readable config.json naming the dataset; pass --data")
    for oid in dict.fromkeys(k[0] for k in chosen):
        if not (data / "objects" / oid / "mesh.ply").is_file():   # (read, and checked, below)
            fail(f"--data {data}: no object {oid} (in the run)")
    make_field = run_field_factory(args.results, config, args.checkpoint) if args.meshes else None
    claim_output_folder(args.out, "--out")

    mesh_resolution = args.mesh_resolution or int(config.get("grid", 32))
    resolution = mesh_resolution if args.meshes else None
    ep, done = None, 0
    for oid, init, policy in tqdm(chosen, desc="episodes", unit="ep", dynamic_ncols=True):
        dest = args.out / oid / f"init{init}-{policy}"
        if is_exported(dest, resolution):
            done += 1
            continue
        if ep is None or ep.object_id != oid:
            ep = Episode(object_dir(data, oid), 1)
            gt = args.out / oid / "ground_truth.ply"
            if not gt.is_file():
                gt.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(object_dir(data, oid) / "mesh.ply", gt.with_suffix(".ply.tmp"))
                os.replace(gt.with_suffix(".ply.tmp"), gt)
        export_episode(ep, init, episodes[(oid, init, policy)], dest, make_field, mesh_resolution)
    index = write_index(args.out)
    print(f"{len(chosen)} episodes ({done} already exported) in {args.out}; index {index}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
