"""An nbv.run folder's ``config.json``: the one reader, its format number and its one upgrade.

``nbv.run`` writes the run's settings stamped with :data:`CONFIG` (common.formats). Files written
before the number existed are format 1; :func:`upgrade_config` brings them to the current form (the
keys older runs left out, with the values they ran with), so readers see one shape. A file of a
newer format than this code knows is refused in one line.
"""
from __future__ import annotations

from pathlib import Path

from common.files import read_json
from common.formats import FileFormat
from nbv.scoring.uncertainty import renamed_fields

CONFIG_NAME = "config.json"

LEGACY_RUN = {"field": None, "device": "cpu", "band_grid": None, "oracle_points": 20000, "iou_margin": 0.5,
              "oracle_screen": 0.5, "oracle_finalists": None}
"""What config.json files of format 1 may leave out: they ran the exact oracle, banded the IoU on the
decision grid and ran the model on the CPU."""


def _upgrade(config: dict, found: int) -> dict:
    """Format 1 (no ``format`` key, some keys missing) -> 2 (every key written) -> 3 (the gradient
    policy's weights in ``uncertainty`` named distance_weight and sphere_weight, not lambda_D, lambda_S)."""
    if found < 2:
        config = {**LEGACY_RUN, **config}
    if found < 3 and isinstance(config.get("uncertainty"), dict):
        config = {**config, "uncertainty": renamed_fields(config["uncertainty"])}
    return config


CONFIG = FileFormat("an nbv.run config", 3, _upgrade, "nbv.run")
CONFIG_FORMAT = CONFIG.current


def upgrade_config(config: dict, path: Path | str = CONFIG_NAME) -> dict:
    """``config`` in the current format; FormatError for a newer one than CONFIG_FORMAT."""
    return CONFIG.read(config, path)


def read_run_config(folder: Path, missing_ok: bool = False) -> dict:
    """The upgraded config.json of the nbv.run folder ``folder``; {} when it has none and ``missing_ok``.
    A missing (unless ``missing_ok``), unreadable or newer file is a FileError naming it."""
    path = Path(folder) / CONFIG_NAME
    if missing_ok and not path.is_file():
        return {}
    return upgrade_config(read_json(path, "an nbv.run config.json"), path)
