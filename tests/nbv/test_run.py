"""nbv.run: episodes, resume after a kill, bad input, refusing another run, the shipped defaults."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT, RUN, read_csv, run_module


def test_run_and_resume_after_kill(small_dataset, tiny_checkpoint, tmp_path):
    full = tmp_path / "full"
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN,
            "--policies", "candidate,random,even,odd,gradient,oracle", "--threads", "1",
            "--oracle-screen", "0.3", "--oracle-finalists", "2", "--band-grid", "8"]
    r = run_module("nbv.run", *args, "--out", str(full))
    assert r.returncode == 0, r.stderr[-3000:]
    config = json.loads((full / "config.json").read_text())
    assert (config["oracle_screen"], config["oracle_finalists"], config["band_grid"]) == (0.3, 2, 8)
    oracle_scores = [json.loads(row["candidate_uncertainty"]) for row in read_csv(full / "episodes.csv")
                     if row["policy"] == "oracle" and row["step"] != "1"]
    assert oracle_scores and all(np.isfinite(s).sum() == 2 for s in oracle_scores)   # only the finalists scored
    rows = read_csv(full / "episodes.csv")
    assert len(rows) == 2 * 2 * 6 * 3
    first = {}
    for row in rows:
        if row["step"] == "1":
            first.setdefault((row["object"], row["init"]), set()).add((row["x"], row["y"], row["z"]))
    assert all(len(v) == 1 for v in first.values()), "first view differs between policies"
    assert len({next(iter(v)) for v in first.values()}) == 4, "first views collide across objects/inits"
    summary = json.loads((full / "summary.json").read_text())
    for key in ("iou_mean", "iou_worst", "iou_std"):
        assert key in summary["policies"]["candidate"]["2"]
    assert {"diff_mean", "ci_low", "ci_high"} <= set(summary["vs_random"]["candidate"]["2"])
    assert (full / "iou_vs_views.png").is_file() and (full / "improvement_over_random.png").is_file()

    # the killed run uses two worker processes (the parent is killed; its workers die with it)
    killed = tmp_path / "killed"
    args = [*args, "--workers", "2"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "nbv.run", *args, "--out", str(killed)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline:
        if (killed / "episodes.csv").is_file() and len(read_csv(killed / "episodes.csv")) >= 9:
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL, "the run ended before it was killed"
    from nbv.results.run_folder import read_episodes
    done_then = read_episodes(killed / "episodes.csv", max(int(x["step"]) for x in rows))
    assert 9 <= len(done_then) < len(rows), "the kill must fall part-way through the run"
    r = run_module("nbv.run", *args, "--out", str(killed))
    assert r.returncode == 0, r.stderr[-3000:]
    already = len({(x["object"], x["init"], x["policy"]) for x in done_then})
    assert f"({already} already done)" in r.stdout, r.stdout[-500:]
    def key(row):
        return row["object"], row["init"], row["policy"], int(row["step"])
    assert sorted(map(key, read_csv(killed / "episodes.csv"))) == sorted(map(key, rows))
    a = {key(x): (x["iou"], x["x"], x["y"], x["z"]) for x in rows}
    b = {key(x): (x["iou"], x["x"], x["y"], x["z"]) for x in read_csv(killed / "episodes.csv")}
    assert a == b, "one process and two workers (with a kill between) disagree"


@pytest.mark.parametrize("extra, needle", [
    (["--policies", "candidate,bogus"], "bogus"),
    (["--budget", "99"], "--budget"),
    (["--iou-margin", "0.7"], "--iou-margin"),
    (["--oracle-screen", "-1"], "--oracle-screen"),
    (["--checkpoint", "/nonexistent.pt"], "not found"),
    (["--scorer", "/nonexistent.json"], "scorer file not found"),
    (["--split", "test", "--data", "EMPTY"], "split 'test'"),
])
def test_run_bad_input(small_dataset, tiny_checkpoint, tmp_path, extra, needle):
    empty = tmp_path / "empty"
    empty.mkdir()
    manifest = json.loads((small_dataset / "manifest.json").read_text())
    (empty / "manifest.json").write_text(json.dumps({**manifest, "objects": {}}))
    extra = [str(empty) if x == "EMPTY" else x for x in extra]
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--out", str(tmp_path / "o"), *extra]
    r = run_module("nbv.run", *args)
    assert r.returncode != 0 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]


@pytest.mark.parametrize("write, needle", [
    (lambda out: (out / "config.json").write_text(json.dumps({"grid": 99})), "holds a run with different"),
    (lambda out: (out / "episodes.csv").write_text("object,init,policy,step,iou\n"), "another version"),
])
def test_run_refuses_to_mix_with_another_run(small_dataset, tiny_checkpoint, tmp_path, write, needle):
    out = tmp_path / "o"
    out.mkdir()
    write(out)
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--out", str(out),
                   *RUN)
    assert r.returncode != 0 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]


def test_shipped_defaults_are_found_from_any_directory(tmp_path, monkeypatch, small_dataset):
    from pathlib import Path

    from common.cli import PROJECT_DIR, shipped_path
    from nbv.run import parse_args
    assert PROJECT_DIR == ROOT
    monkeypatch.chdir(ROOT)
    assert parse_args([]).checkpoint == Path("checkpoints/cpu3d.pt")        # as given, in the project's folder
    monkeypatch.chdir(tmp_path)
    assert parse_args([]).checkpoint == ROOT / "checkpoints" / "cpu3d.pt"   # elsewhere: the shipped file
    assert shipped_path("checkpoints/none.pt") == Path("checkpoints/none.pt")  # not shipped: as given
    (tmp_path / "checkpoints").mkdir()
    (tmp_path / "checkpoints" / "cpu3d.pt").write_bytes(b"x")
    assert parse_args([]).checkpoint == Path("checkpoints/cpu3d.pt")        # the working directory's own wins
    # end to end from another directory: the default checkpoint loads, the run gets as far as its output
    other = tmp_path / "elsewhere"
    other.mkdir()
    out = other / "runs"
    (out).write_text("a file where the output folder should be")
    r = subprocess.run([sys.executable, "-m", "nbv.run", "--data", str(small_dataset), "--split", "all", "--out", str(out)],
                       cwd=other,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert "checkpoint not found" not in r.stderr and "--out" in r.stderr, r.stderr


def test_dry_run_prices_the_episodes_and_writes_nothing(small_dataset, tiny_checkpoint, tmp_path):
    out = tmp_path / "never"
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--policies", "random,candidate",
            "--threads", "1", "--workers", "2", "--out", str(out)]
    r = run_module("nbv.run", *args, "--dry-run")
    assert r.returncode == 0, r.stderr[-2000:]
    assert not out.exists(), "a dry run writes nothing"
    table = {line.split()[0]: line.split()[1:] for line in r.stdout.splitlines() if line.split()}
    assert table["random"][0] == table["candidate"][0] == str(2 * 2)      # objects x inits per policy
    assert float(table["candidate"][1]) > 0 and table["all"][0] == "8"
    assert "dry run: 8 episodes to run (0 done) of 2 objects" in r.stdout and "with --workers 2" in r.stdout
