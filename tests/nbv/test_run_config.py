"""nbv.episodes.run_config: what config.json records and the resume checks."""
import argparse
import json
from pathlib import Path

import pytest
from conftest import ROOT

from nbv.episodes.run_config import RunFolderError


def test_another_run_is_moved_aside_only_when_asked(tmp_path, capsys):
    from nbv.episodes.run_config import RESUME_KEYS, check_same_run
    run = {k: 1 for k in RESUME_KEYS}
    out = tmp_path / "o"
    out.mkdir()
    (out / "config.json").write_text(json.dumps(run | {"grid": 99}))
    (out / "episodes.csv").write_text("old rows\n")
    with pytest.raises(RunFolderError, match="holds a run with different grid"):
        check_same_run(out / "config.json", run)
    assert (out / "episodes.csv").is_file()                               # untouched without the flag
    for k in (1, 2):
        (out / "config.json").write_text(json.dumps(run | {"grid": 99}))
        check_same_run(out / "config.json", run, move_aside=True)
        aside = tmp_path / ("o.old" if k == 1 else "o.old-2")
        assert json.loads((aside / "config.json").read_text())["grid"] == 99 and out.is_dir() and not any(out.iterdir())
    assert "moved it to" in capsys.readouterr().err
    (out / "config.json").write_text(json.dumps(run))
    check_same_run(out / "config.json", run, move_aside=True)          # the same run: resumed in place
    assert (out / "config.json").is_file() and not (tmp_path / "o.old-3").exists()


def test_config_lists_the_policies_of_every_run_into_a_folder(tmp_path):
    from nbv.episodes.run_config import policies_so_far
    cfg = tmp_path / "config.json"
    assert policies_so_far(cfg, ["candidate", "random"]) == ["candidate", "random"]
    cfg.write_text(json.dumps({"policies": ["candidate", "random"]}))
    assert policies_so_far(cfg, ["oracle", "random"]) == ["candidate", "random", "oracle"]


def test_resume_check_reads_old_configs_and_refuses_other_oracle_points(tmp_path, capsys):
    from nbv.episodes.run_config import RESUME_KEYS, check_same_run
    new = {k: 1 for k in RESUME_KEYS} | {"oracle_points": 20000}
    cfg = tmp_path / "config.json"
    cfg.write_text(json.dumps({k: v for k, v in new.items() if k != "oracle_points"}))  # before it was recorded
    check_same_run(cfg, new)                                       # the old default: same run
    with pytest.raises(RunFolderError, match="oracle_points"):
        check_same_run(cfg, new | {"oracle_points": 5000})


def test_resume_check_takes_old_configs_for_the_exact_oracle(tmp_path, capsys):
    from nbv.episodes.run_config import RESUME_KEYS, check_same_run
    exact = {k: 1 for k in RESUME_KEYS} | {"oracle_screen": 0.5, "oracle_finalists": None}
    cfg = tmp_path / "config.json"
    # as written before the oracle screen existed
    cfg.write_text(json.dumps({k: v for k, v in exact.items() if k not in ("oracle_screen", "oracle_finalists")}))
    check_same_run(cfg, exact)
    with pytest.raises(RunFolderError, match="oracle_screen"):
        check_same_run(cfg, exact | {"oracle_screen": 0.3, "oracle_finalists": 2})


def test_the_flags_defaults_are_the_run_configs():
    """nbv.run's flags take their defaults from RunConfig, so the library and the command line agree."""
    from nbv.episodes.run_config import RunConfig
    from nbv.run import parse_args
    parsed = parse_args([]).run
    assert parsed == RunConfig(checkpoint=parsed.checkpoint)          # the checkpoint is found from any directory
    assert parsed.checkpoint.name == RunConfig().checkpoint.name


@pytest.mark.parametrize("flags, message", [
    ({"policies": "candidate,nope"}, "--policies: unknown nope"),
    ({"policies": "random,random"}, "--policies: random given twice"),
    ({"budget": 41}, "--budget 41: at most 40"),
    ({"field": "visual-hull", "carve": True}, "--carve: carves the network"),
    ({"sequences": Path("seq"), "policies": "gradient,random"}, "--policies gradient"),
    ({"sequences": Path("seq"), "field": "visual-hull"}, "--sequences: the views are the recorded frames"),
    ({"field": "visual-hull", "direct": True, "policies": "gradient"}, "--direct: the gradient policy"),
])
def test_flags_that_do_not_make_a_run_raise_a_typed_error_naming_the_flag(flags, message):
    """The library raises RunConfigError (the command line turns it into its usage error); the same
    flags without the fault make a run."""
    from nbv.episodes.run_config import RunConfig, RunConfigError
    from nbv.run import parse_args
    defaults = vars(parse_args([]))
    with pytest.raises(RunConfigError, match=message):
        RunConfig.from_namespace(argparse.Namespace(**(defaults | flags)))
    fine = {k: v for k, v in flags.items() if k == "sequences"}
    assert RunConfig.from_namespace(argparse.Namespace(**(defaults | fine))).budget == RunConfig().budget


def test_config_json_records_the_scorer_of_candidate_plus_scorer_and_refuses_another(tmp_path, capsys):
    from nbv.episodes.run_config import RunConfig
    from nbv.scoring.scorer import load_scorer
    scorer = load_scorer(ROOT / "checkpoints" / "view-scorer.json")
    run = RunConfig(out=tmp_path, policies=("candidate", "candidate+scorer"), policy_scorer=scorer)
    record = run.record(dataset_checksum="x", checkpoint_sha256="y", device="cpu", device_name="cpu", preset="paper-3d",
                        uncertainty={}, two_d=False)
    assert record["policy_scorers"] == {"candidate+scorer": scorer.digest()} and record["scorer"] is None
    (tmp_path / "config.json").write_text(json.dumps(run.resume_record(record)))
    other = dict(record, policy_scorers={"candidate+scorer": "0123456789abcdef"})
    with pytest.raises(RunFolderError, match="candidate\\+scorer ran there with another scorer"):
        run.resume_record(other)
