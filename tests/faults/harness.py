"""The fault suite's tools: run a job that a fault point kills (or stops), fingerprint a folder, find leftovers."""
from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from conftest import ROOT, read_csv, run_module

from common.faults import FAULT_ENV
from common.lock import LOCK_NAME

BUILD = ["--objects", "2", "--views", "3", "--resolution", "32", "--spp", "2"]
"""render.build_abc flags of the suite's dataset (tests/conftest.py: fault_build)."""


def run_args(small_dataset: Path, tiny_checkpoint: Path) -> list:
    """nbv.run flags of the suite's run (tests/conftest.py: fault_run), less --out."""
    return ["--data", small_dataset, "--checkpoint", tiny_checkpoint, "--split", "all", "--objects", "2", "--inits", "1",
            "--budget", "3", "--iou-points", "2000", "--oracle-points", "500", "--grid", "16", "--threads", "1",
            "--policies", "candidate,random,oracle"]


def episodes(folder: Path) -> list[dict]:
    """An nbv.run folder's episodes.csv less its clock (``seconds``), in a fixed order."""
    rows = [{k: v for k, v in row.items() if k != "seconds"} for row in read_csv(folder / "episodes.csv")]
    return sorted(rows, key=lambda r: (r["object"], r["init"], r["policy"], int(r["step"])))


def killed(module: str, *args: str, fault: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python -m module args`` with ``AVT_FAULT=fault``: asserts the fault point killed it (SIGKILL)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), FAULT_ENV: fault}
    proc = subprocess.run([sys.executable, "-m", module, *map(str, args)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)
    assert proc.returncode == -signal.SIGKILL, \
        f"{module} with {fault} was not killed (exit {proc.returncode}):\n{proc.stderr[-2000:]}"
    return proc


def killed_then_resumed(module: str, *args, fault: str, resume_with: tuple = ()) -> subprocess.CompletedProcess:
    """``module args`` killed at ``fault`` (:func:`killed`), then run again to the end (with ``resume_with``
    added); asserts the second run succeeds and returns it."""
    killed(module, *args, fault=fault)
    resumed = run_module(module, *args, *resume_with)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    return resumed


def stopped(module: str, *args: str, fault: str, folder: Path, timeout: float = 300) -> subprocess.Popen:
    """``python -m module args`` started with ``AVT_FAULT=fault:stop``; returns once it is stopped at that
    point (holding ``folder``'s lock). The caller sends SIGCONT and waits."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), FAULT_ENV: f"{fault}:stop"}
    proc = subprocess.Popen([sys.executable, "-m", module, *map(str, args)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + timeout
    while time.time() < deadline:
        state = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        if state == "T":
            assert (folder / LOCK_NAME).is_file()
            return proc
        assert proc.poll() is None, f"{module} ended before its fault point:\n{proc.communicate()[1][-2000:]}"
        time.sleep(0.05)
    proc.kill()
    raise AssertionError(f"{module} never reached {fault}")


def fingerprint(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """{relative path: sha256} of every file under ``folder`` except those under a ``skip`` name."""
    out = {}
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder)
        if path.is_file() and not any(part in skip for part in rel.parts):
            out[str(rel)] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


def leftovers(folder: Path) -> list[str]:
    """Temporary files and folders, half-built objects and locks left under ``folder``."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if ".tmp" in p.name or p.name == ".partial" or p.name.startswith(LOCK_NAME))


def one_line_error(proc: subprocess.CompletedProcess) -> str:
    """The one ``error: ...`` line a refused command printed (asserts there is no traceback)."""
    assert proc.returncode != 0, proc.stdout[-1000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    lines = [line for line in proc.stderr.strip().splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, proc.stderr[-2000:]
    return lines[0]
