"""``train.json``, the record of one ``model.train`` run, and how it is read back.

model.train writes it when a run starts (the command, device, dataset checksum, the extra data, the
--init it started from, the model and training configs) and rewrites it with ``"stop"`` when the run
ends ({kind, reason, step, best}; a record without it is a run still going, or killed). model.recipe
reads it to know which stages are done, and a resumed run reads its --init record back. Format 1 is
the only one so far (records written before the number existed read as format 1).
"""
from __future__ import annotations

import json
from pathlib import Path

from common.files import read_json
from common.formats import FileFormat
from common.io import write_text_atomic

TRAIN_RECORD = FileFormat("a training record (train.json)", 1, writer="model.train")


def write_train_record(folder: Path, record: dict) -> None:
    """Write ``folder``/train.json atomically, stamped with its format number."""
    write_text_atomic(folder / "train.json", json.dumps(TRAIN_RECORD.stamp(record), indent=1))


def read_train_record(folder: Path) -> dict:
    """``folder``/train.json in the current format; FileError (one line naming it) when it is
    missing, unreadable or newer than this code."""
    path = folder / "train.json"
    return TRAIN_RECORD.read(read_json(path), path)
