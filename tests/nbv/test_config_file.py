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


def test_format_2_configs_and_presets_name_the_gradient_weights_as_they_are_named_now(tmp_path):
    """A config.json of format 2 (lambda_D, lambda_S in its uncertainty) reads with the fields'
    names of today, so a folder written then resumes; a preset file with the old names loads."""
    from nbv.scoring.uncertainty import PRESETS, load_preset
    old = {"format": 2, "budget": 5, "uncertainty": {"lambda_s": 2.0, "lambda_D": 0.01, "lambda_S": 4.0}}
    assert upgrade_config(old)["uncertainty"] == {"lambda_s": 2.0, "distance_weight": 0.01, "sphere_weight": 4.0}
    preset = tmp_path / "old.json"
    preset.write_text(json.dumps({"base": "paper-3d", "values": {"lambda_D": 0.2, "lambda_u": 3.0}}))
    cfg = load_preset(str(preset))
    assert (cfg.distance_weight, cfg.lambda_u, cfg.lambda_s) == (0.2, 3.0, PRESETS["paper-3d"].lambda_s)
