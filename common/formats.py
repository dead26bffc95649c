"""Format numbers of the files the project writes and reads back, and their one upgrade each.

Every such file (an nbv.run folder's config.json and summary.json, a view scorer, nbv.tune's
tune.json, nbv.merge's merge.json, a dataset's manifest.json) is a JSON object with a ``"format"``
number. Its :class:`FileFormat` stamps what is written (:meth:`FileFormat.stamp`) and reads back
what was (:meth:`FileFormat.read`): a file without the number is format 1 (it was written before
the number existed); an older file goes through the kind's one upgrade function, so readers see
one shape; a file of a newer format than this code knows is refused in one line, since its keys
may mean something else.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from common.files import FileError


class FormatError(FileError):
    """A file of a kind this code cannot read (newer, or not a JSON object); ``str()`` names it."""


def _as_is(record: dict, found: int) -> dict:
    return record


@dataclass(frozen=True)
class FileFormat:
    """One kind of file: what it is (for messages), its current format and its upgrade.

    ``upgrade(record, found)`` turns a record of format ``found`` (< ``current``) into the current
    shape; kinds whose every format so far reads the same have none."""
    what: str
    current: int
    upgrade: Callable[[dict, int], dict] = _as_is
    writer: str = ""   # the command that writes it, for the message of a newer file

    def stamp(self, record: dict) -> dict:
        """``record`` with the current format number first."""
        return {"format": self.current, **{k: v for k, v in record.items() if k != "format"}}

    def read(self, record, path: Path | str) -> dict:
        """``record`` (as read from ``path``) in the current format; FormatError when it is not an
        object or is newer than ``current``."""
        if not isinstance(record, dict):
            raise FormatError(f"{path}: not {self.what} (a JSON object expected)")
        found = record.get("format", 1)
        if not isinstance(found, int) or isinstance(found, bool) or found < 1:
            raise FormatError(f"{path}: format {found!r} is not a format number of {self.what}")
        if found > self.current:
            by = f" {self.writer}" if self.writer else ""
            raise FormatError(f"{path}: format {found} is newer than this{by} reads ({self.current}); update the "
                              "code or use the version that wrote it")
        upgraded = self.upgrade(dict(record), found) if found < self.current else record
        return self.stamp(upgraded)
