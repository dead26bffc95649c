"""render.build_abc end to end: determinism, sharding, bad input (kills and resumes: tests/faults/)."""
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import SMALL_BUILD, run_module


def manifest(path: Path) -> dict:
    return json.loads((path / "manifest.json").read_text())


def test_build_is_deterministic(small_dataset, tmp_path):
    out = tmp_path / "again"
    proc = run_module("render.build_abc", "--out", str(out), *SMALL_BUILD)
    assert proc.returncode == 0, proc.stderr
    a, b = manifest(small_dataset), manifest(out)
    assert a["checksum"] == b["checksum"]
    assert a["counts"]["objects"] == 3
    assert "built 3" in proc.stdout


def test_rerun_skips_complete_objects(small_dataset):
    proc = run_module("render.build_abc", "--out", str(small_dataset), *SMALL_BUILD)
    assert proc.returncode == 0, proc.stderr
    assert "built 0, skipped 3" in proc.stdout


def test_shards_merge_into_the_same_dataset(small_dataset, tmp_path):
    out = tmp_path / "sharded"
    for shard in ("0/2", "1/2"):
        proc = run_module("render.build_abc", "--out", str(out), *SMALL_BUILD, "--shard", shard, "--workers", "2")
        assert proc.returncode == 0, proc.stderr
    assert manifest(out)["checksum"] == manifest(small_dataset)["checksum"]


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    assert lines, "no error message"
    return lines[-1]


@pytest.mark.parametrize("args, needle", [
    (["--views", "0"], "--views"),
    (["--resolution", "4"], "--resolution"),
    (["--spp", "x"], "--spp"),
    (["--shard", "2/2"], "--shard"),
    (["--objects", "-3"], "--objects"),
])
def test_bad_arguments(tmp_path, args, needle):
    msg = one_line_error(run_module("render.build_abc", "--out", str(tmp_path / "o"), *args))
    assert needle in msg


def test_missing_and_empty_source(tmp_path):
    assert "does not exist" in one_line_error(run_module("render.build_abc", "--out", str(tmp_path / "o"),
                                                         "--source", str(tmp_path / "nope")))
    assert not (tmp_path / "o").exists()   # a wrong --source leaves no output folder behind
    (tmp_path / "empty").mkdir()
    assert "no mesh files" in one_line_error(run_module("render.build_abc", "--out", str(tmp_path / "o"),
                                                        "--source", str(tmp_path / "empty")))


def test_unwritable_output(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert "--out" in one_line_error(run_module("render.build_abc", "--out", str(blocker / "sub")))
    assert "not a folder" in one_line_error(run_module("render.build_abc", "--out", str(blocker)))


def test_changed_settings_are_refused(small_dataset):
    msg = one_line_error(run_module("render.build_abc", "--out", str(small_dataset), *SMALL_BUILD[:-1], "8"))
    assert "other settings" in msg


def test_source_meshes_good_and_bad(tmp_path):
    src = tmp_path / "src" / "objects"
    src.mkdir(parents=True)
    trimesh.creation.box([1.0, 0.5, 0.3]).export(src / "good_box.obj")
    holey = trimesh.creation.icosphere(3)
    holey.update_faces(np.arange(len(holey.faces)) != 0)  # one missing triangle: repairable
    holey.export(src / "holey.stl")
    (src / "corrupt.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\n\x00\x01")
    (src / "empty.obj").write_text("# nothing\n")
    (src / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    (src / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    out = tmp_path / "out"
    proc = run_module("render.build_abc", "--out", str(out), "--source", str(tmp_path / "src"),
                      "--views", "2", "--resolution", "32", "--spp", "2")
    assert proc.returncode == 0, proc.stderr
    m = manifest(out)
    assert sorted(m["objects"]) == ["good_box", "holey"]
    assert m["objects"]["holey"]["repair"] in ("cleaned", "remeshed")
    rejects = dict(line.split("\t") for line in (out / "rejects.log").read_text().splitlines())
    assert sorted(rejects) == ["corrupt", "empty", "flat", "nan"]
    assert "NaN" in rejects["nan"] and "empty" in rejects["empty"]
    for oid in m["objects"]:
        mesh = trimesh.load(out / "objects" / oid / "mesh.ply", force="mesh")
        assert mesh.is_watertight and mesh.volume > 0
        assert np.abs(mesh.bounds).max() <= 0.4 + 1e-9
    assert not list((out / ".partial").glob("*")), "no half-written object may remain"


@pytest.mark.parametrize("module, args, needle", [
    ("benchmarks.training", ["--iou-chunks", "65536,x"], "--iou-chunks"),
    ("benchmarks.training", ["--profiles", "cpu,bogus"], "--profiles: unknown bogus"),
    ("benchmarks.iou", ["--margins", "0.1,0.9"], "--margins"),
    ("benchmarks.psnr", ["--inputs", "1,0"], "--inputs"),
])
def test_benchmark_list_arguments(module, args, needle):
    assert needle in one_line_error(run_module(module, *args))


def test_list_argument_types():
    import argparse

    from common.cli import margin_list, positive_int_list
    assert positive_int_list("65536, 8192,") == [65536, 8192]
    assert margin_list("0.05,0.5") == [0.05, 0.5]
    for parse, text in ((positive_int_list, "3,-1"), (margin_list, "0.6")):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)


def test_dry_run_times_one_object_and_writes_nothing(small_dataset, tmp_path):
    out = tmp_path / "never"
    r = run_module("render.build_abc", "--out", str(out), *SMALL_BUILD, "--workers", "2", "--dry-run")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "dry run: 3 objects to build (0 complete); part00000 took" in r.stdout and "with --workers 2" in r.stdout
    assert not out.exists()
    r = run_module("render.build_abc", "--out", str(small_dataset), *SMALL_BUILD, "--dry-run")
    assert r.returncode == 0 and "nothing to build (3 objects complete)" in r.stdout
    r = run_module("render.build_abc", "--out", str(small_dataset), "--repair", "--dry-run")
    assert r.returncode == 2 and "render.verify" in r.stderr
