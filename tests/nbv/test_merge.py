"""nbv.merge: the shards of a run merge into the folder an unsharded run writes; other runs,
disagreeing copies and gaps are refused or reported."""
import json
import shutil

import pytest
from conftest import RUN, read_csv, run_module


@pytest.fixture(scope="module")
def runs(small_dataset, tiny_checkpoint, tmp_path_factory):
    root = tmp_path_factory.mktemp("merge")
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--policies", "candidate,random",
            "--threads", "1"]
    for name, extra in (("whole", []), ("s0", ["--shard", "0/2"]), ("s1", ["--shard", "1/2"])):
        r = run_module("nbv.run", *args, *extra, "--out", str(root / name))
        assert r.returncode == 0, r.stderr[-2000:]
    return root


def _without_clock(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_merged_shards_are_the_unsharded_run(runs):
    out = runs / "merged"
    r = run_module("nbv.merge", str(runs / "s1"), str(runs / "s0"), "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    assert _without_clock(read_csv(out / "episodes.csv")) == _without_clock(read_csv(runs / "whole" / "episodes.csv"))
    assert (out / "candidates.csv").read_text() == (runs / "whole" / "candidates.csv").read_text()
    assert json.loads((out / "config.json").read_text()) == json.loads((runs / "whole" / "config.json").read_text())
    merged, whole = (json.loads((f / "summary.json").read_text()) for f in (out, runs / "whole"))
    for summary in (merged, whole):   # (the clock aside)
        for steps in summary["policies"].values():
            steps.pop("seconds_per_decision")
    assert merged["policies"] == whole["policies"] and merged["vs_random"] == whole["vs_random"]
    report = json.loads((out / "merge.json").read_text())
    assert report["episodes"] == 2 * 2 * 2 and not report["duplicates"] and not report["missing_episodes"]
    assert not report["missing_objects"]


def test_duplicates_are_kept_once_and_gaps_reported(runs, tmp_path):
    copy = tmp_path / "s0-again"
    shutil.copytree(runs / "s0", copy)
    r = run_module("nbv.merge", str(runs / "s0"), str(copy), "--out", str(tmp_path / "m"))
    assert r.returncode == 0, r.stderr[-2000:]
    report = json.loads((tmp_path / "m" / "merge.json").read_text())
    assert len(report["duplicates"]) == 2 * 2 and report["episodes"] == 2 * 2
    r = run_module("nbv.merge", str(runs / "s1"), "--out", str(tmp_path / "gap"))   # shard 0's object is missing
    assert r.returncode == 0 and "missing objects: part00000" in r.stderr, r.stderr[-2000:]


def test_other_runs_and_disagreeing_copies_are_refused(runs, tmp_path):
    other = tmp_path / "other"
    shutil.copytree(runs / "s1", other)
    config = json.loads((other / "config.json").read_text())
    (other / "config.json").write_text(json.dumps({**config, "grid": 32}))
    r = run_module("nbv.merge", str(runs / "s0"), str(other), "--out", str(tmp_path / "m"))
    assert r.returncode == 2 and "different grid" in r.stderr and "Traceback" not in r.stderr
    changed = tmp_path / "changed"
    shutil.copytree(runs / "s0", changed)
    text = (changed / "episodes.csv").read_text().splitlines()
    cells = text[2].split(",")
    cells[4] = "0.123456"   # one IoU
    text[2] = ",".join(cells)
    (changed / "episodes.csv").write_text("\n".join(text) + "\n")
    r = run_module("nbv.merge", str(runs / "s0"), str(changed), "--out", str(tmp_path / "m2"))
    assert r.returncode == 2 and "differs from the copy" in r.stderr
    assert not (tmp_path / "m").exists() and not (tmp_path / "m2").exists()   # nothing written
