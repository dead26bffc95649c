"""model.recipe: the shipped checkpoints' recipes match their records, and a recipe runs its stages
in order, each from the one before, resumes after a time limit or a kill, and skips what ended."""
import json
import shlex
from pathlib import Path

import pytest
from conftest import SMALL_BUILD, run_module

from common.files import FileError
from common.lock import release_all
from model import recipe as rc
from model.records import write_train_record
from model.train import parse_args

ROOT = Path(__file__).resolve().parents[2]
COMPARED = ("supervision", "profile", "data", "sequences", "extra_data", "lr", "lr_decay", "val_every", "patience")


def recorded_command(text: str) -> list[str]:
    """The ``python -m model.train ...`` of a record, without its trailing "(note)"."""
    return shlex.split(text.split(" (")[0])[3:]


@pytest.mark.parametrize("name", sorted(n for n, r in rc.RECIPES.items() if not r.levers))
def test_last_stage_is_the_shipped_checkpoints_recorded_run(name):
    """The recipe's last stage has the arguments, the best score and the best step that the shipped
    checkpoint's record names; its --steps is the last validated step of the shipped curve (a run
    stopped by hand ends there)."""
    recipe = rc.RECIPES[name]
    record = json.loads((ROOT / recipe.checkpoint).with_suffix(".json").read_text())
    last = recipe.stages[-1]
    ours = parse_args(recipe.train_args(last, Path("data")) + ["--out", "x"])
    theirs = parse_args(recorded_command(record["command_run"]))
    assert {k: getattr(ours, k) for k in COMPARED} == {k: getattr(theirs, k) for k in COMPARED}
    curve = (ROOT / record["curve"].split()[0]).read_text().splitlines()
    assert ours.steps == int(curve[-1].split(",")[0])
    score = record.get("best_mean_val_iou", record.get("best_mean_val_psnr"))
    assert (last.recorded_best, last.recorded_step) == (pytest.approx(score, abs=5e-4), record["step"])
    assert record["recipe"].startswith(f"python -m model.recipe {name} ")


def test_a_levers_recipe_is_its_checkpoints_schedule_with_the_levers_added_to_every_stage():
    general = rc.RECIPES["cpu3d-general"]
    shipped = next(r for r in rc.RECIPES.values() if r.checkpoint == general.checkpoint and not r.levers)
    assert general.datasets == shipped.datasets
    for ours, theirs in zip(general.stages, shipped.stages, strict=True):
        args = parse_args(general.train_args(ours, Path("data")) + ["--out", "x"])
        plain = parse_args(shipped.train_args(theirs, Path("data")) + ["--out", "x"])
        assert {k: getattr(args, k) for k in COMPARED + ("steps",)} == {k: getattr(plain, k) for k in COMPARED + ("steps",)}
        assert (args.silhouette_input, args.view_space, args.random_rotation) == (True, True, True)
        assert not (plain.silhouette_input or plain.view_space or plain.random_rotation)


@pytest.mark.parametrize("name", ["cpu3d", "cpu2d"])
def test_extra_datasets_are_built_as_recorded(name):
    recipe = rc.RECIPES[name]
    record = json.loads((ROOT / recipe.checkpoint).with_suffix(".json").read_text())
    builds = record["extra_data_build"]
    builds = [builds] if isinstance(builds, str) else builds
    recorded = {tuple(sorted(shlex.split(b.split(" (")[0])[2:])) for b in builds}
    ours = {tuple(sorted([*d.build, "--out", f"data/{d.folder}"])) for k, d in recipe.datasets.items() if k != "abc"}
    assert ours == recorded


def test_expected_hours_add_the_recipe_it_starts_from():
    seq, two_d = rc.RECIPES["cpu2d-sequences"], rc.RECIPES["cpu2d"]
    own = sum(s.minutes for s in seq.stages) + sum(d.minutes for d in seq.datasets.values())
    assert rc.expected_minutes(seq, with_start=False) == pytest.approx(own)
    assert rc.expected_minutes(seq) == pytest.approx(own + rc.expected_minutes(two_d))


def tiny_recipe(data: Path, time_limited: bool) -> rc.Recipe:
    """Two stages of the tiny profile on the small dataset; ``time_limited``: every run of stage 1 stops
    after its first step (a wall-clock limit of 1e-6 minutes), so the recipe must resume it step by step."""
    base = ("--supervision", "3d", "--profile", "tiny", "--data", "{abc}", "--val-every", "2")
    limit = ("--max-minutes", "1e-6") if time_limited else ()
    return rc.Recipe("tiny", "checkpoints/cpu3d.pt", {"abc": rc.Dataset(data.name, ("render.build_abc", *SMALL_BUILD), 0)}, (
        rc.Stage("1-first", base + ("--steps", "3") + limit, 1, 1, 0.0, 0),
        rc.Stage("2-second", base + ("--steps", "2", "--lr", "1e-3"), 1, 1, 0.0, 0)))


def run(recipe, out, data_root, capfd, until=None):
    try:
        record = rc.run_recipe(recipe, out, data_root, threads=1, progress=False, until=until)
    finally:
        release_all()
    return record, capfd.readouterr().out


def test_recipe_chains_stages_resumes_after_time_limits_and_skips_finished_ones(small_dataset, tmp_path, capfd,
                                                                                monkeypatch):
    monkeypatch.chdir(ROOT)
    out = tmp_path / "recipe"
    record, printed = run(tiny_recipe(small_dataset, time_limited=True), out, small_dataset.parent, capfd)
    first = [line for line in printed.splitlines() if f"--out {out / '1-first'} " in line]
    assert len(first) == 3 and ["--resume" in line for line in first] == [False, True, True]
    curve = (out / "1-first" / "curve.csv").read_text().splitlines()
    assert [int(line.split(",")[0]) for line in curve[1:]] == [1, 2, 3]   # one validation per run, none lost
    second = json.loads((out / "2-second" / "train.json").read_text())
    assert second["format"] == 1 and second["init"]["checkpoint"] == str(out / "1-first" / "best.pt")
    assert "--lr 1e-3" in second["command"] and "--threads 1" in second["command"]
    assert (out / "tiny.pt").read_bytes() == (out / "2-second" / "best.pt").read_bytes()
    assert [s["stop"]["kind"] for s in record["stages"]] == ["max_steps", "max_steps"]
    assert json.loads((out / "tiny.json").read_text())["stages"][1]["command"] == second["command"]
    assert record["same_data_as_shipped"] is False   # the small dataset is not the shipped model's data

    again, printed = run(tiny_recipe(small_dataset, time_limited=True), out, small_dataset.parent, capfd)
    assert "python -m" not in printed and again["stages"] == record["stages"]   # nothing built or trained


def test_until_stops_after_a_stage_and_the_next_run_goes_on(small_dataset, tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(ROOT)
    out, recipe = tmp_path / "recipe", tiny_recipe(small_dataset, time_limited=False)
    record, printed = run(recipe, out, small_dataset.parent, capfd, until="1-first")
    assert [s["stage"] for s in record["stages"]] == ["1-first"] and "stopped after stage 1-first" in printed
    assert not (out / "2-second").exists() and not (out / "tiny.pt").exists()
    record, printed = run(recipe, out, small_dataset.parent, capfd)
    assert f"--out {out / '1-first'} " not in printed and (out / "tiny.pt").is_file()
    assert [s["stage"] for s in record["stages"]] == ["1-first", "2-second"]


def test_killed_stage_resumes_from_its_last_checkpoint(small_dataset, tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(ROOT)
    out, recipe = tmp_path / "recipe", tiny_recipe(small_dataset, time_limited=False)
    monkeypatch.setenv("AVT_FAULT", "work:3")   # model.train is SIGKILLed at its 3rd step (after step 2's checkpoint)
    with pytest.raises(SystemExit):
        run(recipe, out, small_dataset.parent, capfd)
    assert "stop" not in json.loads((out / "1-first" / "train.json").read_text())
    assert rc.stage_state(out / "1-first") == "unfinished"
    monkeypatch.delenv("AVT_FAULT")
    record, printed = run(recipe, out, small_dataset.parent, capfd)
    assert "1-first --threads 1 --no-progress --resume" in printed
    curve = (out / "1-first" / "curve.csv").read_text().splitlines()
    assert [int(line.split(",")[0]) for line in curve[1:]] == [2, 3]
    assert record["stages"][0]["stop"]["step"] == 3


def test_dry_run_writes_nothing_and_from_needs_a_recipe_that_starts_from_another(tmp_path):
    out = tmp_path / "r"
    proc = run_module("model.recipe", "cpu2d-sequences", "--dry-run", "--out", str(out))
    assert proc.returncode == 0 and not out.exists()
    assert f"starts from recipe cpu2d, trained in {out / 'cpu2d'}" in proc.stdout
    assert f"--init {out / 'cpu2d' / 'cpu2d.pt'}" in proc.stdout
    proc = run_module("model.recipe", "cpu3d", "--from", "checkpoints/cpu2d.pt", "--dry-run")
    assert proc.returncode == 2 and proc.stderr.strip() == "error: --from: recipe cpu3d starts from scratch"
    proc = run_module("model.recipe", "cpu2d", "--until", "9-none", "--dry-run")
    assert proc.returncode == 2 and proc.stderr.strip() == ("error: --until 9-none: recipe cpu2d has the stages "
                                                            "1-scratch, 2-decay, 3-extra800")


def test_a_train_record_without_a_format_reads_as_format_1_and_a_newer_one_is_refused(tmp_path):
    """Stages trained before train.json carried a format number still count as done; a record of a
    format this code does not know stops the recipe in one line naming the file."""
    done = {"command": "python -m model.train", "stop": {"kind": "max_steps", "reason": "max steps", "step": 3}}
    (tmp_path / "stamped").mkdir()
    write_train_record(tmp_path / "stamped", done)
    assert json.loads((tmp_path / "stamped" / "train.json").read_text())["format"] == 1
    for name, record in [("unstamped", done), ("going", {"command": "x"}), ("newer", {**done, "format": 2})]:
        (tmp_path / name).mkdir()
        (tmp_path / name / "train.json").write_text(json.dumps(record))
    assert [rc.stage_state(tmp_path / n) for n in ("stamped", "unstamped", "going", "missing")] == [
        "done", "done", "unfinished", "new"]
    with pytest.raises(FileError, match=r"newer/train.json: format 2 is newer than this model.train reads \(1\)"):
        rc.stage_state(tmp_path / "newer")
