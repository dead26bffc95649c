"""A folder is resumed only by the job that started it: the same command with settings that change
its results is refused in one line, and the folder is left as it was."""
from __future__ import annotations

from conftest import run_module
from faults.harness import BUILD, fingerprint, one_line_error, run_args


def test_build_abc_with_other_settings(fault_build):
    before = fingerprint(fault_build)
    line = one_line_error(run_module("render.build_abc", "--out", fault_build, *BUILD[:-2], "--spp", "3"))
    assert "built with other settings (capture)" in line
    assert fingerprint(fault_build) == before


def test_nbv_run_with_another_budget(small_dataset, tiny_checkpoint, fault_run):
    before = fingerprint(fault_run)
    args = [a if a != "3" else "2" for a in run_args(small_dataset, tiny_checkpoint)]   # --budget 3 -> 2
    line = one_line_error(run_module("nbv.run", *args, "--out", fault_run))
    assert "holds a run with different budget" in line
    assert fingerprint(fault_run) == before


def test_model_train_resumed_on_fewer_objects(small_dataset, tmp_path):
    out = tmp_path / "t"
    train = ["--data", small_dataset, "--out", out, "--profile", "tiny", "--steps", "10", "--val-every", "10",
             "--val-split", "all", "--no-progress", "--threads", "1"]
    assert run_module("model.train", *train).returncode == 0
    before = fingerprint(out)
    line = one_line_error(run_module("model.train", *train, "--steps", "20", "--resume", "--train-objects", "1"))
    assert "--resume" in line and "--train-objects" in line
    assert fingerprint(out) == before
