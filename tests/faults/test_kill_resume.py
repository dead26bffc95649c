"""Every batch job killed with SIGKILL at a fault point (inside a work item, in the middle of a write,
between items), then resumed with the same command: its outputs are those of an uninterrupted run,
and nothing temporary is left behind. (The points: common/faults.py.)"""
from __future__ import annotations

import json
import shutil

import pytest
import torch
from conftest import assert_same_decisions, read_csv, run_module
from faults.harness import BUILD, episodes, fingerprint, killed_then_resumed, leftovers, run_args


@pytest.mark.parametrize("fault", ["work:2", "item:1", "write:1"])   # mid-object, between objects, in the manifest
def test_build_abc(fault_build, tmp_path, fault):
    out = tmp_path / "d"
    r = killed_then_resumed("render.build_abc", "--out", out, *BUILD, fault=fault)
    assert "took over the lock left by pid" in r.stderr
    assert fingerprint(out) == fingerprint(fault_build)
    assert leftovers(out) == []


SEQUENCES = ["--sequences", "2", "--frames", "12", "--resolution", "32", "--spp", "1", "--no-progress"]


# mid-sequence, between sequences (after the first one's annotations), in a category's annotation file
@pytest.mark.parametrize("fault", ["work:5", "item:1", "write:1"])
def test_build_sequences(tmp_path, fault):
    whole = tmp_path / "whole"
    r = run_module("render.build_sequences", "--out", whole, *SEQUENCES)
    assert r.returncode == 0, r.stderr[-2000:]
    out = tmp_path / "s"
    killed_then_resumed("render.build_sequences", "--out", out, *SEQUENCES, fault=fault)
    assert fingerprint(out) == fingerprint(whole)
    assert leftovers(out) == []


TRAIN = ["--profile", "tiny", "--val-split", "all", "--no-progress", "--threads", "1", "--steps", "30", "--val-every", "10"]


@pytest.fixture(scope="module")
def trained(small_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "trained"
    r = run_module("model.train", "--data", small_dataset, "--out", out, *TRAIN)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def _curve(folder):   # the validation curve less its clock
    return [{k: v for k, v in row.items() if k != "minutes"} for row in read_csv(folder / "curve.csv")]


def _same_number_table(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        for k in x:
            assert float(x[k]) == pytest.approx(float(y[k]), rel=1e-4, abs=1e-6), (k, x[k], y[k])


# mid-interval (step 15), after the step-20 checkpoint, and in last.pt's first write (before any
# last.pt exists: --resume starts again from step 0)
@pytest.mark.parametrize("fault", ["work:15", "item:2", "write:2"])
def test_model_train(small_dataset, trained, tmp_path, fault):
    out = tmp_path / "t"
    killed_then_resumed("model.train", "--data", small_dataset, "--out", out, *TRAIN, fault=fault, resume_with=("--resume",))
    for name in ("last.pt", "best.pt"):
        a, b = (torch.load(f / name, weights_only=True) for f in (trained, out))
        assert a["step"] == b["step"]
        for k in a["state_dict"]:
            assert torch.allclose(a["state_dict"][k].float(), b["state_dict"][k].float(), atol=1e-5), (name, k)
    _same_number_table(_curve(out), _curve(trained))
    assert leftovers(out) == []


# inside the second episode; the third's rows half appended (a write cut short; each episode appends
# its candidates, then its rows); between episodes
@pytest.mark.parametrize("fault", ["work:3", "append:6", "item:4"])
def test_nbv_run(small_dataset, tiny_checkpoint, fault_run, tmp_path, fault):
    out = tmp_path / "r"
    args = run_args(small_dataset, tiny_checkpoint)
    killed_then_resumed("nbv.run", *args, "--out", out, fault=fault)
    assert episodes(out) == episodes(fault_run)
    assert json.loads((out / "config.json").read_text()) == json.loads((fault_run / "config.json").read_text())
    assert leftovers(out) == []


def tune_args(small_dataset, tiny_checkpoint):
    return ["--data", small_dataset, "--checkpoint", tiny_checkpoint, "--split", "all", "--objects", "2",
            "--budget", "2", "--iou-points", "1000", "--grid", "16"]


def _same_numbers(a, b, where="") -> None:
    """Nested JSON values equal, numbers to a relative 1e-3 (the network's float32 sums differ across
    processes in the last bits: tests/conftest.py FLOAT_NOISE_COLUMNS)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            _same_numbers(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same_numbers(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-3, abs=1e-9, nan_ok=True), where
    else:
        assert a == b, where


@pytest.fixture(scope="module")
def tuned(small_dataset, tiny_checkpoint, tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "tuned"
    r = run_module("nbv.tune", *tune_args(small_dataset, tiny_checkpoint), "--out", out)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


@pytest.mark.parametrize("fault", ["item:1", "work:2"])   # between episodes; inside the second one
def test_nbv_tune(small_dataset, tiny_checkpoint, tuned, tmp_path, fault):
    out = tmp_path / "t"
    args = tune_args(small_dataset, tiny_checkpoint)
    killed_then_resumed("nbv.tune", *args, "--out", out, fault=fault)
    assert sorted(p.name for p in (out / "episodes").iterdir()) == sorted(p.name for p in (tuned / "episodes").iterdir())
    for name in ("tune.json", "preset.json"):
        _same_numbers(json.loads((out / name).read_text()), json.loads((tuned / name).read_text()), name)
    assert leftovers(out) == []


ANALYSE = ["--episodes", "2", "--iou-points", "500", "--skip-calibration"]


@pytest.fixture(scope="module")
def analysed(fault_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "analysed"
    shutil.copytree(fault_run, out)
    r = run_module("eval.analyse", out, *ANALYSE)
    assert r.returncode == 0, r.stderr[-2000:]
    return out


@pytest.mark.parametrize("fault", ["item:1", "work:2"])   # between replays; inside the second one
def test_eval_analyse(fault_run, analysed, tmp_path, fault):
    out = tmp_path / "a"
    shutil.copytree(fault_run, out)
    killed_then_resumed("eval.analyse", out, *ANALYSE, fault=fault)
    assert_same_decisions((out / "analysis" / "decisions.csv").read_text(),
                          (analysed / "analysis" / "decisions.csv").read_text())
    assert leftovers(out) == []
