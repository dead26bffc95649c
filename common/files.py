"""Reading files so that a bad one names itself: :class:`FileError` and :func:`reading`.

Every reader of the project's inputs (JSON, PNG, EXR, NPZ, meshes, CSV) opens its file inside
``with reading(path, "what it should be"):``. Whatever goes wrong in there (missing, unreadable,
truncated, not the format, a key or shape that is not there) comes out as one ``FileError`` whose
text is one line: the path and the reason. Command lines print it as ``error: ...`` and exit
(:func:`common.cli.command`), so no reader's failure reaches the user as a traceback.
"""
from __future__ import annotations

import contextlib
import json
import zipfile
import zlib
from pathlib import Path


class FileError(ValueError):
    """A file that cannot be used; ``str()`` is one line naming the file and the reason."""


def _reason(exc: BaseException, what: str) -> str:
    """One line saying what is wrong with a file, from the exception its reader raised."""
    if isinstance(exc, FileNotFoundError):
        return "missing"
    if isinstance(exc, IsADirectoryError):
        return "a folder, not a file"
    if isinstance(exc, PermissionError):
        return "not readable (permission denied)"
    if isinstance(exc, json.JSONDecodeError):
        return f"not valid JSON (line {exc.lineno} column {exc.colno}: {exc.msg}; truncated?)"
    if isinstance(exc, UnicodeDecodeError):
        return "not a text file"
    if isinstance(exc, KeyError):
        return f"has no {exc.args[0]!r} entry" + (f" (not {what}?)" if what else "")
    if isinstance(exc, zipfile.BadZipFile | EOFError | zlib.error):
        detail = "truncated or another format"
    elif isinstance(exc, OSError) and exc.strerror:
        detail = exc.strerror
    else:
        text = str(exc).splitlines()[0][:160] if str(exc) else ""
        detail = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return f"not {what} ({detail})" if what else detail


@contextlib.contextmanager
def reading(path: Path, what: str = ""):
    """Turn any failure while reading ``path`` into one ``FileError`` ("PATH: reason").

    ``what`` says what the file should have been ("an EXR depth map"); a ``FileError`` raised inside
    passes through unchanged (it already names its file)."""
    if not Path(path).exists():   # (before a C reader gets to print its own complaint)
        raise FileError(f"{path}: missing")
    try:
        yield
    except FileError:
        raise
    except (OSError, ValueError, KeyError, IndexError, TypeError, EOFError, RuntimeError,
            zipfile.BadZipFile, zlib.error) as exc:
        raise FileError(f"{path}: {_reason(exc, what)}") from None


def read_json(path: Path, what: str = "a JSON file"):
    """The parsed contents of the JSON file ``path``; a ``FileError`` naming it otherwise."""
    with reading(path, what):
        return json.loads(Path(path).read_text())


@contextlib.contextmanager
def writing(path: Path):
    """Turn an OS error while writing ``path`` (a full disk, a read-only folder) into one ``FileError``
    ("PATH: cannot write (No space left on device)")."""
    try:
        yield
    except OSError as exc:
        raise FileError(f"{path}: cannot write ({exc.strerror or str(exc) or type(exc).__name__})") from None
