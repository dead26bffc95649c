"""model.train --dry-run: the cost of a run from a few timed steps, nothing written."""
from conftest import run_module


def test_dry_run_prints_the_cost_and_writes_nothing(small_dataset, tmp_path):
    out = tmp_path / "run"
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(out), "--profile", "tiny", "--steps", "40",
                   "--threads", "1", "--dry-run")
    assert r.returncode == 0, r.stderr[-2000:]
    line = r.stdout.strip().splitlines()[-1]
    assert line.startswith("dry run: 40 steps to run (0 done) at ") and "nothing written" in line
    assert float(line.split(" at ")[1].split(" s/step")[0]) > 0
    assert not out.exists()
