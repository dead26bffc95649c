"""Files that are on disk whole or not at all: atomic rewrites and synced appends of CSV rows."""
from __future__ import annotations

import csv
import io
import os
from pathlib import Path


def write_rows_atomic(path: Path, rows: list[dict], fields: list[str]) -> None:
    """Rewrite the CSV ``path`` with ``rows`` under the header ``fields``: a temporary file, then a rename."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)


def append_rows(path: Path, rows: list[dict], fields: list[str]) -> None:
    """Append ``rows`` to the CSV ``path`` (the header ``fields`` first when it is new) in one write,
    flushed and synced: a group of rows (an episode) is on disk whole or not at all."""
    new = not path.exists()
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields)
    if new:
        w.writeheader()
    w.writerows(rows)
    with open(path, "a", newline="") as f:
        f.write(buf.getvalue())
        f.flush()
        os.fsync(f.fileno())
