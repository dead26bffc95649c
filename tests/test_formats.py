"""common.formats: every file the project reads back carries a format number; older files are
upgraded by their kind's one function, newer ones refused in one line naming the file."""
import json

import pytest

from common.formats import FileFormat, FormatError


def test_stamp_read_round_trip_upgrade_and_refusals():
    kind = FileFormat("a test file", 3, lambda r, found: {**r, "upgraded_from": found}, "the tests")
    stamped = kind.stamp({"a": 1, "format": 99})
    assert list(stamped) == ["format", "a"] and stamped["format"] == 3
    assert kind.read(stamped, "x.json") == stamped                         # current: as it is
    assert kind.read({"a": 1}, "x.json") == {"format": 3, "a": 1, "upgraded_from": 1}   # no number: format 1
    assert kind.read({"format": 2, "a": 1}, "x.json")["upgraded_from"] == 2
    with pytest.raises(FormatError, match=r"x.json: format 4 is newer than this the tests reads \(3\)"):
        kind.read({"format": 4}, "x.json")
    for bad in ({"format": "2"}, {"format": 0}, {"format": True}):
        with pytest.raises(FormatError, match="is not a format number of a test file"):
            kind.read(bad, "x.json")
    with pytest.raises(FormatError, match="x.json: not a test file"):
        kind.read([1, 2], "x.json")


def _newer(path, record):
    path.write_text(json.dumps({**record, "format": 1000}))
    return path


def test_each_reader_refuses_a_newer_file_naming_it(tmp_path):
    from nbv.episodes.config_file import read_run_config
    from nbv.scoring.scorer import ScorerError, load_scorer
    from render.dataset import read_manifest

    (tmp_path / "run").mkdir()
    _newer(tmp_path / "run" / "config.json", {"budget": 3})
    with pytest.raises(FormatError, match="run/config.json: format 1000 is newer"):
        read_run_config(tmp_path / "run")
    (tmp_path / "data").mkdir()
    _newer(tmp_path / "data" / "manifest.json", {"objects": {}})
    with pytest.raises(FormatError, match="manifest.json: format 1000 is newer"):
        read_manifest(tmp_path / "data")
    scorer = _newer(tmp_path / "scorer.json", {"kind": "nbv-linear-view-scorer", "features": ["u_tuned"], "weights": [1.0]})
    with pytest.raises(ScorerError, match="scorer.json: format 1000 is newer"):
        load_scorer(scorer)


def test_the_shipped_files_without_a_number_read_as_format_1_and_written_ones_carry_it(tmp_path):
    """The committed scorer (written before the numbers existed) loads, and writes back stamped; a
    scorer written and read again is the same scorer."""
    from pathlib import Path

    from nbv.scoring.scorer import SCORER, load_scorer
    shipped = Path(__file__).resolve().parents[1] / "checkpoints" / "view-scorer.json"
    assert "format" not in json.loads(shipped.read_text())
    scorer = load_scorer(shipped)
    written = scorer.to_json()
    assert written["format"] == SCORER.current
    (tmp_path / "again.json").write_text(json.dumps(written))
    again = load_scorer(tmp_path / "again.json")
    assert again.digest() == scorer.digest() and again.features == scorer.features
