"""A dataset damaged after its build (a file deleted, truncated or changed): every reader refuses it
in one line that names the object, the file and the command that repairs it; render.verify lists the
damage; build_abc --repair rebuilds just the damaged object, byte for byte."""
from __future__ import annotations

import json
import shutil

import pytest
from conftest import run_module
from faults.harness import fingerprint, one_line_error

OBJECT = "part00000"   # (in the small dataset's train split: every reader below opens it)


def truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


DAMAGE = {   # what is done to OBJECT, and the file the error must name
    "mask missing": (lambda d: (d / "mask" / "001.png").unlink(), "mask/001.png missing"),
    "transforms.json truncated": (lambda d: truncate(d / "transforms.json"), "transforms.json changed"),
    "occupancy.npz truncated": (lambda d: truncate(d / "occupancy.npz"), "occupancy.npz changed"),
    "depth map changed": (lambda d: (d / "depth" / "002.exr").write_bytes(b"not an exr"), "depth/002.exr changed"),
}


@pytest.fixture
def damaged(small_dataset, tmp_path, request):
    copy = tmp_path / "abc"
    shutil.copytree(small_dataset, copy)
    harm, named = DAMAGE[request.param]
    harm(copy / "objects" / OBJECT)
    return copy, named


def readers(data, checkpoint, out):
    return {
        "model.train": ["--data", data, "--out", out / "train", "--profile", "tiny", "--steps", "1", "--no-progress"],
        "eval.recon": ["--data", data, "--checkpoint", checkpoint, "--split", "all", "--out", out / "recon.csv",
                       "--points", "1000", "--meshes", "0"],
        "nbv.run": ["--data", data, "--checkpoint", checkpoint, "--split", "all", "--objects", "1", "--inits", "1",
                    "--budget", "2", "--policies", "random", "--grid", "16", "--out", out / "run"],
        "nbv.tune": ["--data", data, "--checkpoint", checkpoint, "--split", "all", "--objects", "1", "--budget", "2",
                     "--grid", "16", "--out", out / "tune"],
    }


@pytest.mark.parametrize("damaged", list(DAMAGE), indirect=True)
def test_readers_refuse_a_damaged_object_in_one_line(damaged, tiny_checkpoint, tmp_path):
    data, named = damaged
    for module, args in readers(data, tiny_checkpoint, tmp_path).items():
        line = one_line_error(run_module(module, *args))
        assert OBJECT in line and named in line, (module, line)
        assert f"python -m render.build_abc --out {data} --repair" in line, (module, line)


@pytest.mark.parametrize("damaged", ["depth map changed"], indirect=True)
def test_verify_lists_the_damage_and_repair_rebuilds_only_that_object(damaged, small_dataset):
    data, named = damaged
    r = run_module("render.verify", data)
    assert r.returncode == 1 and "3 objects, 2 ok, 1 damaged" in r.stdout, r.stdout
    row = next(line for line in r.stdout.splitlines() if line.startswith(OBJECT))
    assert "damaged" in row and named in row
    assert f"python -m render.build_abc --out {data} --repair" in r.stdout
    untouched = (data / "objects" / "part00001" / "meta.json").stat().st_mtime_ns
    r = run_module("render.build_abc", "--out", data, "--repair")
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"damaged {OBJECT}" in r.stderr + r.stdout and "built 1" in r.stdout
    assert (data / "objects" / "part00001" / "meta.json").stat().st_mtime_ns == untouched   # the rest left alone
    assert fingerprint(data) == fingerprint(small_dataset)
    r = run_module("render.verify", data)
    assert r.returncode == 0 and "3 objects, 3 ok, 0 damaged" in r.stdout, r.stdout
    r = run_module("render.build_abc", "--out", data, "--repair")       # an intact dataset: nothing to do
    assert r.returncode == 0 and "nothing to repair" in r.stdout
    assert fingerprint(data) == fingerprint(small_dataset)


def test_an_edited_manifest_or_meta_is_caught(small_dataset, tmp_path):
    data = tmp_path / "abc"
    shutil.copytree(small_dataset, data)
    meta_path = data / "objects" / OBJECT / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["checksums"]["mesh.ply"] = "0" * 64      # a record edited to match a swapped file
    meta_path.write_text(json.dumps(meta))
    r = run_module("render.verify", data)
    assert r.returncode == 1 and "meta.json differs from the manifest's record" in r.stdout


def test_repair_needs_a_dataset(tmp_path):
    assert one_line_error(run_module("render.build_abc", "--out", tmp_path / "none", "--repair")).endswith(
        "nothing to repair (build it without --repair)")
