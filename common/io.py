"""Files that are on disk whole or not at all: atomic rewrites of text, JSON and CSV, synced appends.

Every rewrite goes to ``NAME.tmp`` beside the file and is renamed over it only when complete, so a
reader (or a resumed job) sees the old file or the new one, never half of one. The temporary name is
fixed: a folder has one writer (:mod:`common.lock`), and a temporary file left by a killed job is
overwritten by the resumed one. A failed write (a full disk) removes its temporary file and raises.
"""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np

from common.faults import fault_point
from common.files import writing


def _numpy_scalars(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    raise TypeError(f"{type(x).__name__} is not JSON serialisable")


def write_text_atomic(path: Path, text: str, newline: str | None = None) -> None:
    """Replace ``path`` with ``text``: a temporary file, then a rename."""
    _write_atomic(Path(path), text, "w", newline)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Replace ``path`` with ``data`` (e.g. a gzipped file): a temporary file, then a rename."""
    _write_atomic(Path(path), data, "wb", None)


def _write_atomic(path: Path, data, mode: str, newline: str | None) -> None:
    tmp = path.with_name(path.name + ".tmp")
    try:
        with writing(path), open(tmp, mode, newline=newline) as f:
            half = len(data) // 2
            f.write(data[:half])
            f.flush()
            fault_point("write")
            f.write(data[half:])
        with writing(path):
            os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, data, sort_keys: bool = False) -> None:
    """Replace ``path`` with ``data`` as indented JSON (numpy scalars as numbers)."""
    write_text_atomic(path, json.dumps(data, indent=1, sort_keys=sort_keys, default=_numpy_scalars))


def csv_text(rows: list[dict], fields: list[str], header: bool = True) -> str:
    """``rows`` as CSV text under ``fields`` (the header line first when ``header``)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    if header:
        w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def write_rows_atomic(path: Path, rows: list[dict], fields: list[str]) -> None:
    """Rewrite the CSV ``path`` with ``rows`` under the header ``fields``: a temporary file, then a rename."""
    write_text_atomic(path, csv_text(rows, fields), newline="")


def append_rows(path: Path, rows: list[dict], fields: list[str]) -> None:
    """Append ``rows`` to the CSV ``path`` (the header ``fields`` first when it is new) in one write,
    flushed and synced. A crash can leave only a torn last line, which the readers of such files drop
    (:func:`nbv.results.run_folder.read_episodes`): a group of rows (an episode) counts whole or not at all."""
    text = csv_text(rows, fields, header=not Path(path).exists())
    with writing(path), open(path, "a", newline="") as f:
        half = len(text) // 2
        f.write(text[:half])
        f.flush()
        fault_point("append")
        f.write(text[half:])
        f.flush()
        os.fsync(f.fileno())
