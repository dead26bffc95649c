"""Every reader of a file names it when the file is bad: one ``FileError`` line with the path and
the reason, for JSON, PNG, EXR, NPZ and meshes, whatever the damage. And the command lines print
such errors, and a dataset without verification records (hand-made), as one line."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import run_module
from faults.harness import one_line_error

from common.files import FileError, read_json
from render.imageio import read_exr, read_png, write_exr, write_png
from render.meshes import load_mesh
from render.occupancy import load_occupancy, save_occupancy


def _good_files(tmp_path):
    write_png(tmp_path / "a.png", np.zeros((8, 8, 3), np.uint8))
    write_exr(tmp_path / "a.exr", np.zeros((8, 8), np.float32), "Z")
    save_occupancy(tmp_path / "a.npz", np.zeros((8, 8, 8), bool))
    (tmp_path / "a.json").write_text(json.dumps({"frames": [1, 2, 3]}))
    (tmp_path / "a.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")


READERS = {"a.png": read_png, "a.exr": read_exr, "a.npz": load_occupancy, "a.json": read_json, "a.obj": load_mesh}


@pytest.mark.parametrize("name", list(READERS))
@pytest.mark.parametrize("damage", ["missing", "truncated", "garbage", "empty"])
def test_a_bad_file_names_itself(tmp_path, name, damage):
    _good_files(tmp_path)
    path = tmp_path / name
    READERS[name](path)                                   # whole, it reads
    data = path.read_bytes()
    if damage == "missing":
        path.unlink()
    elif damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(bytes(range(256)) * 4)
    else:
        path.write_bytes(b"")
    if name == "a.obj" and damage == "truncated":        # (half an OBJ can still be a mesh: it must not be empty)
        path.write_bytes(b"v 0 0 0\nv 1 0")
    with pytest.raises(FileError) as info:
        READERS[name](path)
    message = str(info.value)
    assert message.startswith(str(path)) and "\n" not in message, message
    if damage == "missing":
        assert "missing" in message or "not readable" in message


def test_commands_print_a_truncated_file_in_one_line(small_dataset, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "episodes.csv").write_text("object\n")
    (run / "config.json").write_text('{"data": "x",')
    line = one_line_error(run_module("eval.analyse", run))
    assert "config.json" in line
    manifest = tmp_path / "abc"
    manifest.mkdir()
    (manifest / "manifest.json").write_text('{"objects": {')
    line = one_line_error(run_module("model.train", "--data", manifest, "--out", tmp_path / "t", "--profile", "tiny"))
    assert line.startswith(f"error: {manifest / 'manifest.json'}: not valid JSON"), line
