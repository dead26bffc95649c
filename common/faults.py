"""Fault points: named places where a test can kill a job as a crash would (``tests/faults/``).

A batch job calls :func:`fault_point` at the places a real crash matters: inside a work item, in the
middle of a write and between items. When the environment variable ``AVT_FAULT`` is ``NAME:N``, the
N-th time the process reaches point ``NAME`` it sends itself SIGKILL: no ``finally``, no ``atexit``,
no flush, exactly what a killed job, a lost node or a pulled plug leaves behind. ``NAME:N:stop`` sends
SIGSTOP instead: the job hangs there, holding what it holds, until it gets SIGCONT (a second job
started beside a running one). Unset (always, outside the fault tests), a fault point is one
environment lookup.

Points: ``item`` (a work item is on disk, the next not started), ``work`` (inside a work item, some of
its files written), ``write`` (a file half written: the temporary file exists, the rename has not
happened), ``append`` (half of a group of CSV rows appended, unsynced).
"""
from __future__ import annotations

import os
import signal

FAULT_ENV = "AVT_FAULT"
POINTS = ("item", "work", "write", "append")

_counts: dict[str, int] = {}


def _armed() -> tuple[str, int, signal.Signals] | None:
    spec = os.environ.get(FAULT_ENV)
    if not spec:
        return None
    name, nth, *action = spec.split(":")
    if name not in POINTS or not nth.isdigit() or int(nth) < 1 or action not in ([], ["stop"]):
        raise ValueError(f"{FAULT_ENV}={spec}: expected NAME:N[:stop] with NAME one of {', '.join(POINTS)} and N >= 1")
    return name, int(nth), signal.SIGSTOP if action else signal.SIGKILL


def fault_point(name: str) -> None:
    """SIGKILL (or SIGSTOP) this process here if ``AVT_FAULT`` names this point and this is its N-th visit."""
    armed = _armed()
    if armed is None or armed[0] != name:
        return
    _counts[name] = _counts.get(name, 0) + 1
    if _counts[name] == armed[1]:
        os.kill(os.getpid(), armed[2])
