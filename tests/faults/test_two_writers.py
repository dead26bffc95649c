"""A second job on a folder another job is writing is refused in one line naming the holder; the
first finishes untouched. A folder's parts (the shards of one dataset) are written side by side."""
from __future__ import annotations

import signal
import socket

from conftest import read_csv, run_module
from faults.harness import BUILD, leftovers, one_line_error, run_args, stopped


def test_a_second_nbv_run_on_the_same_folder_is_refused(small_dataset, tiny_checkpoint, tmp_path):
    out = tmp_path / "r"
    args = run_args(small_dataset, tiny_checkpoint)
    first = stopped("nbv.run", *args, "--out", out, fault="item:2", folder=out)   # hangs after two episodes
    try:
        second = run_module("nbv.run", *args, "--out", out)
        line = one_line_error(second)
        assert f"pid {first.pid} on host {socket.gethostname()}" in line and "another process is writing" in line
        assert "nbv.run" in line                                    # the holder's command
        rows_then = read_csv(out / "episodes.csv")
    finally:
        first.send_signal(signal.SIGCONT)
        _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err[-2000:]
    rows = read_csv(out / "episodes.csv")
    keys = [(r["object"], r["init"], r["policy"], r["step"]) for r in rows]
    assert len(rows_then) == 2 * 3 and len(keys) == len(set(keys)) == 2 * 3 * 3   # nothing twice
    assert leftovers(out) == []


def test_a_second_build_is_refused_but_shards_build_side_by_side(tmp_path):
    out = tmp_path / "d"
    first = stopped("render.build_abc", "--out", out, *BUILD, "--shard", "0/2", fault="work:1", folder=out)
    try:
        same_shard = run_module("render.build_abc", "--out", out, *BUILD, "--shard", "0/2")
        line = one_line_error(same_shard)
        assert f"pid {first.pid}" in line and "--shard 0/2" in line
        whole = run_module("render.build_abc", "--out", out, *BUILD)
        assert f"pid {first.pid}" in one_line_error(whole)
        other_shard = run_module("render.build_abc", "--out", out, *BUILD, "--shard", "1/2")
        assert other_shard.returncode == 0, other_shard.stderr[-2000:]
    finally:
        first.send_signal(signal.SIGCONT)
        _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err[-2000:]
    assert leftovers(out) == []
    r = run_module("render.verify", out)
    assert r.returncode == 0 and "2 objects, 2 ok, 0 damaged" in r.stdout, r.stdout


def test_an_analysis_started_while_a_run_writes_leaves_its_rows_alone(small_dataset, tiny_checkpoint, tmp_path):
    """eval.analyse on a folder nbv.run is writing, caught with a write torn half-way (a partial last
    line): it is refused in one line before it reads anything, the file is not touched (an analysis that
    rewrote it clean would leave the writer appending to a file no longer in the folder), and every row
    of the run survives."""
    import os
    out = tmp_path / "r"
    args = run_args(small_dataset, tiny_checkpoint)
    first = stopped("nbv.run", *args, "--out", out, fault="item:2", folder=out)
    path = out / "episodes.csv"
    try:
        whole = path.stat().st_size
        with open(path, "a") as f:
            f.write("part00000,0,ran")                     # what a write in flight shows a reader
        before = (path.stat().st_ino, path.read_bytes())
        line = one_line_error(run_module("eval.analyse", str(out), "--episodes", "1"))
        assert f"pid {first.pid}" in line and "another process is writing" in line
        assert (path.stat().st_ino, path.read_bytes()) == before
        os.truncate(path, whole)                           # the write completes (here: the torn bytes go)
    finally:
        first.send_signal(signal.SIGCONT)
        _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err[-2000:]
    rows = read_csv(path)
    assert len({(r["object"], r["init"], r["policy"], r["step"]) for r in rows}) == len(rows) == 2 * 3 * 3
