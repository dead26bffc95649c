"""One writer per output folder: an advisory lock on ``FOLDER/.lock`` held while a command writes.

Every command that writes a folder claims it first (:func:`claim_folder`, through
:func:`common.cli.claim_output_folder`). The lock is the kernel's (``fcntl.flock``; over NFS, Linux
maps it onto the server's byte-range locks), so it goes when its holder goes, however it dies: a
killed job never leaves a folder locked. The file records who holds it (pid, host, start, command):
a second process is refused with those, and a process that finds the record of a holder that no
longer holds the lock (killed) takes it over and says so. The lock file is removed on release.

A process holds each folder once (claiming again is a no-op) and releases all of them when its
command returns (:func:`release_all`, called by :func:`common.cli.command`, also when the command
runs in-process, as in the tests). Worker processes never hold it: the file is opened close-on-exec
and the workers are spawned, and the driver is the only writer of the folder.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from common.files import FileError

LOCK_NAME = ".lock"


class FolderInUse(FileError):
    """Another process holds the folder; ``str()`` names the folder and the holder."""


@dataclass
class _Held:
    fd: int
    path: Path
    folder_fd: int | None = None   # a part's shared hold on the folder's own lock
    folder_path: Path | None = None


_held: dict[Path, _Held] = {}


def _holder(fd: int) -> dict:
    try:
        text = os.pread(fd, 4096, 0).decode()
        return json.loads(text) if text.strip() else {}
    except (OSError, ValueError):
        return {}


def describe(holder: dict) -> str:
    """"pid 123 on host h since 2026-01-01 10:00:00 (python -m nbv.run ...)" from a lock's record."""
    if not holder:
        return "a process that has not yet recorded itself"
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(holder.get("started", 0)))
    return f"pid {holder.get('pid')} on host {holder.get('host')} since {since} ({holder.get('command', '?')})"


def _record() -> bytes:
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)   # set under python -m
    command = " ".join(["python", "-m", spec.name, *sys.argv[1:]] if spec else sys.argv)
    return json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": time.time(),
                       "command": command[:300]}).encode()


def _lock_file(path: Path, mode: int) -> int | None:
    """An fd of ``path`` (created) holding ``mode`` (LOCK_EX or LOCK_SH), or None when another process
    holds a conflicting lock. Loops until the fd locked is the file at ``path`` (a releasing holder
    unlinks the file before it unlocks)."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:
            current = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            return fd
        os.close(fd)


def _peek(path: Path) -> dict:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return {}
    try:
        return _holder(fd)
    finally:
        os.close(fd)


def _is_held(path: Path) -> bool:
    """Whether some process holds ``path`` exclusively (a shared probe: it never blocks a holder)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        return True
    finally:
        os.close(fd)


def _busy(folder: Path, flag: str, lock: Path) -> FolderInUse:
    """The refusal when ``lock`` is held: its holder's record, or (the whole folder's lock held shared)
    the records of the parts that hold it."""
    parts = sorted(folder.glob(LOCK_NAME + "-*")) if lock.name == LOCK_NAME else []
    holders = [f"{p.name[len(LOCK_NAME) + 1:]} by {describe(_peek(p))}" for p in parts if _is_held(p)]
    return FolderInUse(f"{flag} {folder}: another process is writing this folder: "
                       f"{'; '.join(holders) or describe(_peek(lock))}; wait for it to finish or use another folder")


def _take(fd: int, flag: str, folder: Path) -> None:
    previous = _holder(fd)
    if previous and previous.get("pid") != os.getpid():
        print(f"note: {flag} {folder}: took over the lock left by {describe(previous)}, which no longer holds it "
              "(killed?); resuming", file=sys.stderr)
    os.ftruncate(fd, 0)
    os.pwrite(fd, _record(), 0)


def claim_folder(folder: Path, flag: str = "--out", part: str | None = None) -> None:
    """Hold ``folder``'s lock until :func:`release_folder` (the folder must exist).

    ``part`` (e.g. ``"shard-0-of-4"``) claims one part of the folder only: parts run side by side (each
    is refused a second holder), but not beside a writer of the whole folder. Raises ``FolderInUse``
    (one line naming the holder's pid and host) when another process holds what is asked for. A
    record left by a holder that was killed is taken over with a note on stderr."""
    folder = Path(folder)
    key = folder.resolve()
    if key in _held:
        return
    whole = folder / LOCK_NAME
    if part is None:
        fd = _lock_file(whole, fcntl.LOCK_EX)
        if fd is None:
            raise _busy(folder, flag, whole)
        _take(fd, flag, folder)
        _held[key] = _Held(fd, whole)
        return
    shared = _lock_file(whole, fcntl.LOCK_SH)
    if shared is None:
        raise _busy(folder, flag, whole)
    mine = folder / f"{LOCK_NAME}-{part}"
    fd = _lock_file(mine, fcntl.LOCK_EX)
    if fd is None:
        os.close(shared)
        raise _busy(folder, flag, mine)
    _take(fd, flag, folder)
    _held[key] = _Held(fd, mine, shared, whole)


def holds(folder: Path) -> bool:
    """Whether this process holds ``folder``'s lock."""
    return Path(folder).resolve() in _held


def folder_moved(old: Path, new: Path) -> None:
    """``old``, held by this process, was renamed to ``new`` (its lock went with it)."""
    held = _held.pop(Path(old).resolve(), None)
    if held is not None:
        _held[Path(new).resolve()] = _Held(held.fd, Path(new) / held.path.name, held.folder_fd,
                                           None if held.folder_path is None else Path(new) / LOCK_NAME)


def _unlink_if_ours(path: Path, fd: int) -> None:
    try:
        if os.stat(path).st_ino == os.fstat(fd).st_ino:
            os.unlink(path)
    except FileNotFoundError:
        pass


def release_folder(folder: Path) -> None:
    """Give ``folder``'s lock back: its file is removed, then unlocked (a part's shared hold on the
    whole folder's lock file removes that file only when no other part holds it)."""
    held = _held.pop(Path(folder).resolve(), None)
    if held is None:
        return
    _unlink_if_ours(held.path, held.fd)
    os.close(held.fd)
    if held.folder_fd is not None:
        try:
            fcntl.flock(held.folder_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)   # the last part out removes it
            _unlink_if_ours(held.folder_path, held.folder_fd)
        except BlockingIOError:
            pass
        os.close(held.folder_fd)


def release_all() -> None:
    """Give back every folder this process holds."""
    for key in list(_held):
        release_folder(key)


@contextlib.contextmanager
def folder_mutex(folder: Path):
    """Hold an exclusive lock on the folder itself for a short critical section between the parts
    of one job (the manifest that shards of a dataset rewrite). Where directories cannot be locked
    (some network file systems) it does nothing."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:
            pass
        yield
    finally:
        os.close(fd)
