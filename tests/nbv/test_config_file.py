"""nbv.episodes.config_file: the one reader of a run's config.json, its format number and its upgrade."""
import json

import pytest

from common.files import FileError
from common.formats import FormatError
from nbv.episodes.config_file import CONFIG_FORMAT, LEGACY_RUN, read_run_config, upgrade_config


def test_a_format_1_file_is_upgraded_with_what_older_runs_ran():
    old = {"budget": 5, "oracle_points": 4000}           # no format key, some keys left out
    new = upgrade_config(old)
    assert new["format"] == CONFIG_FORMAT and new["budget"] == 5
    assert new["oracle_points"] == 4000                  # what the file says wins over the legacy value
    assert {k: new[k] for k in LEGACY_RUN if k != "oracle_points"} == {k: v for k, v in LEGACY_RUN.items()
                                                                        if k != "oracle_points"}
    current = {"format": CONFIG_FORMAT, "budget": 3}
    assert upgrade_config(current) == current            # the current format is read as it is (no legacy keys)


def test_newer_or_broken_files_are_refused_in_one_line(tmp_path):
    (tmp_path / "config.json").write_text(json.dumps({"format": CONFIG_FORMAT + 1}))
    with pytest.raises(FormatError, match=f"config.json: format {CONFIG_FORMAT + 1} is newer"):
        read_run_config(tmp_path)
    (tmp_path / "config.json").write_text("[1, 2]")
    with pytest.raises(FormatError, match="not an nbv.run config"):
        read_run_config(tmp_path)
    (tmp_path / "config.json").write_text("{ torn")
    with pytest.raises(FileError, match="config.json: not valid JSON"):
        read_run_config(tmp_path)
    (tmp_path / "config.json").unlink()
    assert read_run_config(tmp_path, missing_ok=True) == {}
    with pytest.raises(FileError, match="config.json: missing"):
        read_run_config(tmp_path)
