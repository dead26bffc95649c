"""The run folder of ``nbv.run``: episodes.csv (complete episodes only), config.json, and the checks
that let a folder be resumed only by the same run."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from common.cli import shipped_path
from common.files import FileError, reading
from common.io import write_rows_atomic
from model.checkpoint import CheckpointError, load_model
from nbv.episodes.config_file import read_run_config
from nbv.episodes.episode import CANDIDATE_FIELDS, CANDIDATES_FILE, FIELDS, base_field_factory
from nbv.fields.user import FieldError, field_spec_of, make_field


def read_episodes(path: Path, budget: int | None = None) -> list[dict]:
    """The rows of the complete episodes of an episodes.csv (steps 1..``budget`` of an (object, init,
    policy)); a torn last line and unfinished episodes are left out, and the file is never changed
    (it may be another command's, still being written). ``budget`` None: the folder's config.json
    budget, or without one the largest step in the file. A file without the columns that name an
    episode and its IoU is a FileError."""
    rows, _ = _complete_episodes(path, budget)
    return rows


def repair_episodes(path: Path, budget: int) -> list[dict]:
    """:func:`read_episodes`, then the file rewritten without the torn line and unfinished episodes it
    held. Only for the writer of the folder (nbv.run, holding its claim), before it appends: the file
    must have nbv.run's columns exactly (FileError otherwise)."""
    complete, clean = _complete_episodes(path, budget, exact=True)
    if not clean:
        write_rows_atomic(path, complete, FIELDS)
    return complete


EPISODE_COLUMNS = ("object", "init", "policy", "step", "iou")
"""What a reader needs of an episodes.csv row (nbv.run writes FIELDS; other tools may write fewer)."""


def _complete_episodes(path: Path, budget: int | None, exact: bool = False) -> tuple[list[dict], bool]:
    """(rows of the complete episodes of ``path``, whether the file holds nothing else); ``exact``:
    the header must be nbv.run's FIELDS, else it must hold EPISODE_COLUMNS."""
    if not path.is_file():
        return [], True
    with reading(path, "an nbv.run episodes.csv"):
        text = path.read_text()
    header = text.split("\n", 1)[0].strip()
    columns = header.split(",")
    if exact and columns != FIELDS:
        raise FileError(f"{path}: written by another version of nbv.run (columns differ); use a new --out folder")
    missing = [c for c in EPISODE_COLUMNS if c not in columns]
    if missing:
        raise FileError(f"{path}: not an nbv.run episodes.csv (no {', '.join(missing)} column)")
    torn = not text.endswith("\n")  # a write cut short: its last line is incomplete
    if torn:
        text = text[: text.rfind("\n") + 1]
    rows = [r for r in csv.DictReader(io.StringIO(text, newline="")) if r.get(columns[-1]) is not None and r["step"]]
    if budget is None:
        budget = int(read_run_config(path.parent, missing_ok=True).get("budget") or
                     max((int(r["step"]) for r in rows), default=0))
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["object"], r["init"], r["policy"]), []).append(r)
    complete = [r for g in groups.values() if sorted(int(x["step"]) for x in g) == list(range(1, budget + 1)) for r in g]
    return complete, not torn and len(complete) == len(rows)


def read_candidates(results: Path) -> dict[tuple, np.ndarray]:
    """{(object, init, policy, step): (N, 3) candidate positions} of a run folder's candidates.csv;
    {} for a folder written before it existed. A torn last line is dropped; a decision recorded twice
    (an episode run again after a kill) keeps its last copy, the same as the first."""
    path = results / CANDIDATES_FILE
    if not path.is_file():
        return {}
    text = path.read_text()
    text = text[: text.rfind("\n") + 1]
    out = {}
    for r in csv.DictReader(io.StringIO(text, newline="")):
        try:
            pos = np.asarray(json.loads(r["candidate_positions"]), dtype=np.float64).reshape(-1, 3)
            out[(r["object"], int(r["init"]), r["policy"], int(r["step"]))] = pos
        except (TypeError, ValueError, KeyError):
            continue
    return out


def candidate_rows(results: Path, episodes: list[dict]) -> list[dict]:
    """candidates.csv rows of ``episodes`` (episodes.csv rows), in their order; those not recorded left out."""
    cands = read_candidates(results)
    out = []
    for r in episodes:
        key = (r["object"], int(r["init"]), r["policy"], int(r["step"]))
        if key in cands:
            out.append({**{k: r[k] for k in CANDIDATE_FIELDS[:4]},
                        "candidate_positions": json.dumps(cands[key].tolist())})
    return out


def run_config(results: Path) -> dict:
    """An nbv.run folder's config.json, upgraded (nbv.episodes.config_file; {} when it is missing or unreadable)."""
    try:
        return read_run_config(results)
    except FileError:
        return {}


def run_field_factory(results: Path, config: dict, checkpoint: Path | None):
    """A function making fresh base fields of the run: the network of ``checkpoint``, else of the
    checkpoint the run's ``config`` names, or the run's ``--field`` (nbv.fields.user); FileError (one line,
    which a command prints) when there is none or it cannot be loaded."""
    if config.get("field") and checkpoint is None:
        spec = field_spec_of(config["field"])
        try:
            make_field(spec)   # fails here, in one line, rather than inside the drawing
        except FieldError as exc:
            raise FileError(str(exc)) from None
        return base_field_factory(None, spec)
    ckpt = checkpoint or (shipped_path(config["checkpoint"]) if config.get("checkpoint") else None)
    if ckpt is None:
        raise FileError(f"{results}: no readable config.json naming the checkpoint; pass --checkpoint")
    try:
        return base_field_factory(load_model(ckpt)[0], None, bool(config.get("carve")))
    except CheckpointError as exc:
        raise FileError(str(exc)) from None


def load_rows(out: Path) -> list[dict]:
    """The complete episodes of the run folder ``out`` (:func:`read_episodes` of its episodes.csv)."""
    return read_episodes(out / "episodes.csv")
