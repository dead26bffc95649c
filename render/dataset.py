"""The dataset layout, building one object atomically, and reading objects back.

Layout of a dataset folder::

    manifest.json                 build configuration, versions, counts, per-object checksums
    rejects.log                   one line per rejected source mesh: "<id>\t<reason>"
    objects/<id>/mesh.ply         watertight mesh normalised into [-0.4, 0.4]^3
    objects/<id>/occupancy.npz    128^3 bit-packed GT occupancy (see render.occupancy)
    objects/<id>/transforms.json  nerfstudio cameras (OpenGL camera-to-world) and file paths
    objects/<id>/rgb/NNN.png      path-traced sRGB, white background
    objects/<id>/mask/NNN.png     exact mask of the pixel-centre ray (255 = object)
    objects/<id>/depth/NNN.exr    float32 z-depth, channel "Z"; 0 where the ray misses
    objects/<id>/normal/NNN.exr   float32 world-space normal, channels "N.R/G/B"; 0 off the object
    objects/<id>/meta.json        id, split, source, repair, checksums (written last)

An object is built in ``.partial/<id>`` and renamed into ``objects/`` only when complete.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from common.faults import fault_point
from common.files import FileError, read_json, reading, writing
from common.formats import FileFormat
from common.hashing import sha256, stable_seed
from render import camera
from render.capture import CaptureConfig, Capturer, linear_to_srgb8
from render.imageio import read_exr, read_png, write_exr, write_png
from render.meshes import MeshRejected, check_volume, fit_to_cube, load_mesh, make_watertight, normalise
from render.occupancy import GRID, load_occupancy, occupancy_grid, save_occupancy
from render.shapes import FAMILY_SETS, make_part
from render.winding import agreement, agreement_problem, orient_outward, solid_from_winding, winding_grid

SPLITS = ("train", "val", "test", "holdout")
"""Splits: 80/10/10 % train/val/test by a hash of the id, and "holdout": every object of a family held
out of training (``build_abc --holdout-families``), the measure of shapes never trained on."""


@dataclass(frozen=True)
class ObjectSpec:
    """What to build: a procedural part (``seed``, its family drawn from ``families``) or a source mesh
    (``path``). A part of one of ``holdout_families`` goes to the "holdout" split."""
    object_id: str
    seed: int | None = None
    path: str | None = None
    families: tuple[str, ...] = FAMILY_SETS["classic"]
    holdout_families: tuple[str, ...] = ()
    provenance: tuple[tuple[str, str], ...] = ()   # a source mesh's (key, value) pairs: origin, licence, ...


def split_of(object_id: str, family: str | None = None, holdout_families: tuple[str, ...] = ()) -> str:
    """Deterministic split from the id: 80% train, 10% val, 10% test; "holdout" for a part of one of
    ``holdout_families``."""
    if family is not None and family in holdout_families:
        return "holdout"
    k = stable_seed(object_id, "split") % 10
    return "train" if k < 8 else ("val" if k == 8 else "test")


def view_positions(object_id: str, views: int) -> np.ndarray:
    """(V, 3) camera positions on the sphere, deterministic per object id."""
    return camera.sphere_positions(views, stable_seed(object_id, "views"))


@dataclass
class WindingSource:
    """A source mesh made solid by its winding number: the fitted source and its winding numbers on
    the occupancy grid, kept to measure the solid against (:func:`render.winding.agreement`)."""
    mesh: object            # trimesh.Trimesh, in the solid's frame
    winding: np.ndarray     # (GRID, GRID, GRID) float32


def source_mesh(spec: ObjectSpec) -> tuple:
    """(normalised watertight trimesh, provenance dict, WindingSource or None) for a spec; raises
    MeshRejected.

    A source mesh is tried cheapest first: as it is, after pymeshlab's clean-up, then the closed
    surface of its winding number > 1/2 on the occupancy grid (open, multi-body, non-manifold or
    badly wound meshes), which is already in the normalised frame."""
    if spec.path is None:
        mesh, family = make_part(int(spec.seed), families=spec.families)
        info = {"source": "procedural", "family": family, "seed": int(spec.seed), "repair": "as-is"}
        return normalise(mesh, spec.object_id), info, None
    mesh = load_mesh(Path(spec.path))
    closed = make_watertight(mesh)
    given = {"provenance": dict(spec.provenance)} if spec.provenance else {}
    if closed is not None:
        return normalise(closed[0], spec.path), {"source": spec.path, **given, "repair": closed[1]}, None
    fitted = fit_to_cube(orient_outward(mesh))
    winding = winding_grid(fitted, GRID)
    solid = solid_from_winding(winding)
    if solid is None:
        raise MeshRejected(f"{spec.path}: an open sheet with no inside (its winding number reaches 0.75 nowhere)")
    info = {"source": spec.path, **given, "repair": "winding-number"}
    return check_volume(solid, spec.path), info, WindingSource(fitted, winding)


def write_frame(folder: Path, name: str, rgb: np.ndarray, mask: np.ndarray, depth: np.ndarray,
                normal: np.ndarray, c2w: np.ndarray, **extra) -> dict:
    """Write one view's files under ``folder`` (rgb/NAME.png, mask/NAME.png, depth/NAME.exr,
    normal/NAME.exr) and return its ``transforms.json`` frame (``extra`` keys added to it).

    Args:
        rgb: (R, R, 3) uint8 sRGB; mask: (R, R) bool; depth: (R, R) float32 z-depth;
        normal: (R, R, 3) float32; c2w: (4, 4) OpenGL camera-to-world.
    """
    for sub in ("rgb", "mask", "depth", "normal"):
        (folder / sub).mkdir(exist_ok=True)
    write_png(folder / f"rgb/{name}.png", rgb)
    write_png(folder / f"mask/{name}.png", np.asarray(mask).astype(np.uint8) * 255)
    write_exr(folder / f"depth/{name}.exr", depth, "Z")
    write_exr(folder / f"normal/{name}.exr", normal, "N")
    return {"file_path": f"rgb/{name}.png", "mask_path": f"mask/{name}.png",
            "depth_file_path": f"depth/{name}.exr", "normal_file_path": f"normal/{name}.exr",
            "transform_matrix": np.asarray(c2w, dtype=np.float64).tolist(), **extra}


def write_transforms(folder: Path, resolution: int, frames: list[dict], **extra) -> Path:
    """``folder/transforms.json``: the cameras (nerfstudio / instant-ngp: OPENCV intrinsics without
    distortion, OpenGL camera-to-world) and the frames of :func:`write_frame`; ``extra`` top-level keys."""
    transforms = {"camera_model": "OPENCV", **camera.intrinsics(resolution),
                  "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
                  "depth_unit_scale_factor": 1.0, "background_depth": 0.0,
                  "convention": "OpenGL camera-to-world; z-depth; pixel centres at +0.5",
                  **extra, "frames": frames}
    path = folder / "transforms.json"
    with writing(path):
        path.write_text(json.dumps(transforms, indent=1))
    return path


@contextmanager
def staged_object(root: Path, object_id: str):
    """An empty folder ``root/.partial/<id>`` to build the object in, renamed to ``root/objects/<id>``
    when the block ends and removed, with whatever it holds, when the block raises: an object is in
    ``objects/`` whole or not at all."""
    final, tmp = root / "objects" / object_id, root / ".partial" / object_id
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def build_object(spec: ObjectSpec, root: Path, views: int, cfg: CaptureConfig) -> dict:
    """Build one object into ``root/objects/<id>`` atomically; returns its meta dict.

    Raises MeshRejected for unusable input (nothing is left behind).
    """
    with staged_object(root, spec.object_id) as tmp:
        mesh, info, winding = source_mesh(spec)
        with writing(tmp / "mesh.ply"):
            mesh.export(tmp / "mesh.ply", encoding="binary")
        cap = Capturer(str(tmp / "mesh.ply"), cfg)
        occupancy = occupancy_grid(cap.scene)    # (before rendering: a solid too far from its source ends here)
        if winding is not None:
            info["agreement"] = agreement(occupancy, winding.winding, winding.mesh, stable_seed(spec.object_id, "surface"))
            problem = agreement_problem(info["agreement"])
            if problem:
                raise MeshRejected(f"{spec.path}: {problem}")
        positions = view_positions(spec.object_id, views)
        c2ws = camera.look_at(torch.as_tensor(positions)).numpy()
        geo = cap.geometry(c2ws)
        frames = []
        for i, c2w in enumerate(c2ws):
            rgb = linear_to_srgb8(cap.rgb(c2w, stable_seed(spec.object_id, "rgb", i)))
            frames.append(write_frame(tmp, f"{i:03d}", rgb, geo["mask"][i], geo["depth"][i], geo["normal"][i], c2w))
            fault_point("work")
        write_transforms(tmp, cfg.resolution, frames)
        save_occupancy(tmp / "occupancy.npz", occupancy)
        del cap
        files = sorted(p for p in tmp.rglob("*") if p.is_file())
        meta = {"id": spec.object_id, "split": split_of(spec.object_id, info.get("family"), spec.holdout_families), **info,
                "views": views, "resolution": cfg.resolution, "volume": float(mesh.volume),
                "checksums": {str(p.relative_to(tmp)): sha256(p) for p in files}}
        with writing(tmp / "meta.json"):
            (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
    return meta


def pack_object(root: Path, object_id: str) -> dict[str, bytes]:
    """Every file of the built object ``root/objects/<id>``, by its path inside the object's folder
    (what a Ray worker sends back to the driver: :func:`place_object`)."""
    folder = Path(root) / "objects" / object_id
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def place_object(root: Path, object_id: str, files: dict[str, bytes]) -> dict:
    """Write a packed object (:func:`pack_object`) into ``root/objects/<id>`` atomically, as
    :func:`build_object` does (through ``root/.partial``); returns its meta. A file whose checksum is
    not the one its meta.json records raises ValueError, and nothing is left behind."""
    with staged_object(Path(root), object_id) as tmp:
        for name, data in files.items():
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            with writing(tmp / name):
                (tmp / name).write_bytes(data)
        meta = json.loads(files["meta.json"])
        wrong = sorted(name for name, digest in meta["checksums"].items() if sha256(tmp / name) != digest)
        if wrong:
            raise ValueError(f"object {object_id}: {', '.join(wrong)} arrived damaged (checksum differs)")
    return meta


def is_complete(root: Path, object_id: str) -> bool:
    return (root / "objects" / object_id / "meta.json").is_file()


def object_checksum(meta: dict) -> str:
    """One digest of all of an object's file checksums."""
    return hashlib.sha256(json.dumps(meta["checksums"], sort_keys=True).encode()).hexdigest()


# ----------------------------------------------------------------------------- reading

MANIFEST = FileFormat("a dataset manifest", 1, writer="render.build_abc")
"""manifest.json of a dataset: its config, the versions that built it, its checksum and its objects
(render.build_abc is its only writer)."""


def read_manifest(root: Path) -> dict:
    """A dataset's manifest.json; a ``FileError`` naming the folder or the file when it is not one."""
    path = Path(root) / "manifest.json"
    if not path.is_file():
        raise FileError(f"{root}: no manifest.json (build it with python -m render.build_abc --out {root})")
    manifest = MANIFEST.read(read_json(path, "a dataset manifest"), path)
    if not isinstance(manifest.get("objects"), dict):
        raise FileError(f"{path}: not a dataset manifest (no objects)")
    return manifest


def object_ids(root: Path, split: str) -> list[str]:
    """Ids of complete objects in a split ('train', 'val', 'test', 'holdout' or 'all'), sorted."""
    if split not in (*SPLITS, "all"):
        raise ValueError(f"--split {split}: expected one of {', '.join(SPLITS)}, all")
    objects = read_manifest(root)["objects"]
    ids = sorted(k for k, v in objects.items() if split == "all" or v["split"] == split)
    if not ids:
        raise ValueError(f"{root}: the dataset has no objects in split '{split}'")
    return ids


# ----------------------------------------------------------------------------- verifying

class DatasetDamaged(FileError):
    """An object whose files are not those its build recorded; ``str()`` names the object, the files
    and the command that rebuilds it."""


def repair_command(root: Path) -> str:
    return f"python -m render.build_abc --out {root} --repair"


def object_problems(root: Path, object_id: str, entry: dict) -> list[str]:
    """What differs between an object's files and its build's record (``entry``: its manifest entry):
    ``[]`` when every file is there with the digest meta.json records, and meta.json is the one the
    manifest records; else one short phrase per problem ("mask/003.png missing")."""
    folder = Path(root) / "objects" / object_id
    try:
        meta = read_json(folder / "meta.json")
        recorded = meta["checksums"]
    except (FileError, KeyError, TypeError):
        return ["meta.json missing" if not (folder / "meta.json").is_file() else "meta.json unreadable"]
    if object_checksum(meta) != entry.get("checksum"):
        return ["meta.json differs from the manifest's record"]
    problems = []
    for rel, digest in sorted(recorded.items()):
        path = folder / rel
        if not path.is_file():
            problems.append(f"{rel} missing")
        elif sha256(path) != digest:
            problems.append(f"{rel} changed")
    return problems


_verified: set[tuple[Path, str, str]] = set()


def object_dir(root: Path, object_id: str, manifest: dict | None = None) -> Path:
    """``root/objects/<object_id>``, checked against the dataset's manifest the first time this process
    uses it (every file's digest; ``manifest`` saves reading it again). Raises ``DatasetDamaged``, one
    line naming the object, what is wrong and the command that rebuilds just the damaged objects."""
    root = Path(root)
    manifest = manifest if manifest is not None else read_manifest(root)
    entry = manifest["objects"].get(object_id)
    if entry is None:
        raise FileError(f"{root}: the dataset has no object {object_id}")
    key = (root.resolve(), object_id, str(entry.get("checksum")))
    if key not in _verified:
        problems = object_problems(root, object_id, entry)
        if problems:
            shown = ", ".join(problems[:3]) + (f" and {len(problems) - 3} more" if len(problems) > 3 else "")
            raise DatasetDamaged(f"{root}: object {object_id} is damaged ({shown}); rebuild it with: "
                                 f"{repair_command(root)}")
        _verified.add(key)
    return root / "objects" / object_id


def check_objects(root: Path, object_ids: list[str], manifest: dict | None = None) -> None:
    """:func:`object_dir` for each of ``object_ids``: a reader checks all the objects it will use before it
    uses the first, so a damaged dataset stops it before it writes anything."""
    manifest = manifest if manifest is not None else read_manifest(root)
    for object_id in object_ids:
        object_dir(root, object_id, manifest)


# ----------------------------------------------------------------------------- reading objects

def load_views(obj_dir: Path) -> dict[str, np.ndarray]:
    """All captures of one object.

    Returns:
        rgb (V, R, R, 3) uint8, mask (V, R, R) bool, depth (V, R, R) float32, c2w (V, 4, 4) float32.
    """
    path = obj_dir / "transforms.json"
    with reading(path, "a transforms.json of this project"):
        fr = read_json(path)["frames"]
        files = [(f["file_path"], f["mask_path"], f["depth_file_path"]) for f in fr]
        c2w = np.array([f["transform_matrix"] for f in fr], dtype=np.float32).reshape(len(fr), 4, 4)
    depth = []
    for _, _, name in files:
        with reading(obj_dir / name, "a depth map (channel Z)"):
            depth.append(read_exr(obj_dir / name)["Z"])
    return {"rgb": np.stack([read_png(obj_dir / rgb) for rgb, _, _ in files]),
            "mask": np.stack([read_png(obj_dir / mask) > 127 for _, mask, _ in files]),
            "depth": np.stack(depth), "c2w": c2w}


def load_object_occupancy(obj_dir: Path) -> np.ndarray:
    return load_occupancy(obj_dir / "occupancy.npz")


# Settings added after datasets were built without them, with the value those builds used.
LEGACY_CAPTURE = {"integrator": "path"}
LEGACY_BUILD = {"families": "classic", "holdout_families": []}


def with_legacy_defaults(config: dict | None) -> dict | None:
    """A manifest's build configuration with the keys it predates filled in as they were then."""
    if not isinstance(config, dict) or not isinstance(config.get("capture"), dict):
        return config
    return {**LEGACY_BUILD, **config, "capture": {**LEGACY_CAPTURE, **config["capture"]}}


def capture_config_of(root: Path) -> CaptureConfig:
    capture = with_legacy_defaults(read_manifest(root)["config"])["capture"]
    return CaptureConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in capture.items()})


def config_dict(cfg: CaptureConfig) -> dict:
    return asdict(cfg)


def procedural_spec(object_id: str, config: dict) -> ObjectSpec:
    """The spec of procedural part ``partNNNNN`` of a dataset built with the build ``config``."""
    families = config["families"]
    return ObjectSpec(object_id, seed=stable_seed("part", config["seed"], int(object_id[4:])),
                      families=FAMILY_SETS[families] if isinstance(families, str) else tuple(families),
                      holdout_families=tuple(config["holdout_families"]))
