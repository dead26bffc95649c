"""An nbv.run folder's ``config.json``: the one reader, its format number and its one upgrade.

``nbv.run`` writes the run's settings with ``"format": CONFIG_FORMAT``. Files written before the
number existed are format 1; :func:`upgrade_config` brings any older file to the current form
(the keys older runs left out, with the values they ran with), so readers see one shape. A file of a
newer format than this code knows is refused in one line, since its keys may mean something else.
"""
from __future__ import annotations

from pathlib import Path

from common.files import FileError, read_json

CONFIG_NAME = "config.json"
CONFIG_FORMAT = 2
"""1: no ``format`` key, some keys missing (LEGACY_RUN); 2: ``format``, every key written."""

LEGACY_RUN = {"field": None, "device": "cpu", "band_grid": None, "oracle_points": 20000, "iou_margin": 0.5,
              "oracle_screen": 0.5, "oracle_finalists": None}
"""What config.json files of format 1 may leave out: they ran the exact oracle, banded the IoU on the
decision grid and ran the model on the CPU."""


class ConfigFormatError(FileError):
    """A config.json this code cannot read (newer, or not an object); ``str()`` names the file."""


def upgrade_config(config: dict, path: Path | str = CONFIG_NAME) -> dict:
    """``config`` in the current format; ConfigFormatError for a newer one than CONFIG_FORMAT."""
    if not isinstance(config, dict):
        raise ConfigFormatError(f"{path}: not an nbv.run config (a JSON object expected)")
    found = config.get("format", 1)
    if not isinstance(found, int) or found > CONFIG_FORMAT:
        raise ConfigFormatError(f"{path}: config format {found} is newer than this nbv.run reads ({CONFIG_FORMAT}); "
                                "update the code or use the version that wrote it")
    if found < 2:
        config = {**LEGACY_RUN, **config}
    return {**config, "format": CONFIG_FORMAT}


def read_run_config(folder: Path, missing_ok: bool = False) -> dict:
    """The upgraded config.json of the nbv.run folder ``folder``; {} when it has none and ``missing_ok``.
    A missing (unless ``missing_ok``), unreadable or newer file is a FileError naming it."""
    path = Path(folder) / CONFIG_NAME
    if missing_ok and not path.is_file():
        return {}
    return upgrade_config(read_json(path, "an nbv.run config.json"), path)
