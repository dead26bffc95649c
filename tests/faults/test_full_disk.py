"""A disk that fills up mid-job (ENOSPC from every write past a quota): the job stops with one line
naming the file, and once there is room again the same command finishes the folder as if nothing
had happened."""
from __future__ import annotations

import builtins
import errno
import os
from pathlib import Path

from conftest import run_in_process, run_module
from faults.harness import BUILD, episodes, fingerprint, leftovers, one_line_error, run_args


class QuotaFile:
    """A file object whose writes fail with ENOSPC once the quota it shares is spent."""

    def __init__(self, f, quota: list[int]):
        self._f, self._quota = f, quota

    def write(self, data):
        if len(data) > self._quota[0]:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._quota[0] -= len(data)
        return self._f.write(data)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()

    def __getattr__(self, name):
        return getattr(self._f, name)


def full_disk_after(monkeypatch, folder: Path, quota_bytes: int) -> None:
    """Writes under ``folder`` (through ``open``) fail with ENOSPC after ``quota_bytes``."""
    real_open, quota = builtins.open, [quota_bytes]

    def quota_open(file, mode="r", *args, **kwargs):
        f = real_open(file, mode, *args, **kwargs)
        writing = any(c in mode for c in "wax+")
        if writing and isinstance(file, str | os.PathLike) and Path(folder) in Path(os.fspath(file)).resolve().parents:
            return QuotaFile(f, quota)
        return f

    monkeypatch.setattr(builtins, "open", quota_open)


def test_nbv_run_on_a_full_disk(small_dataset, tiny_checkpoint, fault_run, tmp_path, monkeypatch):
    out = tmp_path / "r"
    out.mkdir()
    args = run_args(small_dataset, tiny_checkpoint)
    with monkeypatch.context() as m:
        full_disk_after(m, out.resolve(), 2_500)   # config.json (1 kB), then in an episode's appends (3-4 kB)
        line = one_line_error(run_module("nbv.run", *args, "--out", out))
    assert "No space left on device" in line, line
    assert str(out / "candidates.csv") in line or str(out / "episodes.csv") in line, line
    r = run_module("nbv.run", *args, "--out", out)
    assert r.returncode == 0, r.stderr[-2000:]
    assert episodes(out) == episodes(fault_run)
    assert leftovers(out) == []


def test_build_abc_on_a_full_disk(fault_build, tmp_path, monkeypatch):
    out = tmp_path / "d"
    out.mkdir()
    with monkeypatch.context() as m:
        full_disk_after(m, out.resolve(), 4_000)   # inside the first object's files
        line = one_line_error(run_in_process("render.build_abc", ["--out", str(out), *BUILD]))   # (in here: patched)
    assert "No space left on device" in line and ".partial/part00000/" in line
    assert run_module("render.build_abc", "--out", out, *BUILD).returncode == 0
    assert fingerprint(out) == fingerprint(fault_build)
    assert leftovers(out) == []
