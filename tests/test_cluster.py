"""--ray on every batch job (common.cluster): on a local Ray cluster the test starts (loopback only),
render.build_abc, nbv.run, nbv.tune and eval.analyse give what the same job gives in one process
(dataset checksums, episode rows, tune scores, replayed decisions), the driver alone writes, and a
re-run resumes."""
import json
import shutil
import time

import pytest
from conftest import RUN, SMALL_BUILD, read_csv, run_module

ray = pytest.importorskip("ray", reason="Ray is not installed: pip install -e .[ray]")


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _rows(path, drop=("seconds",)):
    rows = [{k: v for k, v in r.items() if k not in drop} for r in read_csv(path)]
    return sorted(rows, key=lambda r: tuple(r.values()))


def _run_args(small_dataset, tiny_checkpoint) -> list[str]:
    return ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--policies",
            "candidate,gradient", "--threads", "1"]


@pytest.fixture(scope="module")
def local_run(small_dataset, tiny_checkpoint, tmp_path_factory):
    """The nbv.run of the tests below in one process (read only: a test that writes into it copies it)."""
    out = tmp_path_factory.mktemp("local") / "run"
    r = run_module("nbv.run", *_run_args(small_dataset, tiny_checkpoint), "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def test_ray_gives_the_rows_of_one_worker(cluster, small_dataset, tiny_checkpoint, local_run, tmp_path):
    args = _run_args(small_dataset, tiny_checkpoint)
    r = run_module("nbv.run", *args, "--ray", "auto", "--workers", "2", "--out", str(tmp_path / "ray"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert _rows(tmp_path / "ray" / "episodes.csv") == _rows(local_run / "episodes.csv")
    assert len(_rows(tmp_path / "ray" / "episodes.csv")) == 2 * 2 * 2 * 3
    again = run_module("nbv.run", *args, "--ray", "auto", "--workers", "2", "--out", str(tmp_path / "ray"))
    assert again.returncode == 0 and "0 episodes in" in again.stdout            # resumed: nothing left to run


def test_build_abc_on_ray_gives_the_same_dataset(cluster, small_dataset, tmp_path):
    """The objects come back through the object store and the driver writes them: the same checksums
    as the one-process build of the same settings; a re-run skips them all."""
    out = tmp_path / "abc"
    r = run_module("render.build_abc", "--out", str(out), *SMALL_BUILD, "--ray", "auto", "--workers", "2")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "object store" in r.stdout
    ours, theirs = (json.loads((d / "manifest.json").read_text()) for d in (out, small_dataset))
    assert ours["checksum"] == theirs["checksum"] and ours["counts"] == theirs["counts"]
    assert not (out / ".partial").exists()
    again = run_module("render.build_abc", "--out", str(out), *SMALL_BUILD, "--ray", "auto", "--workers", "2")
    assert again.returncode == 0 and "built 0, skipped 3" in again.stdout


def test_tune_on_ray_gives_the_same_scores(cluster, small_dataset, tiny_checkpoint, tmp_path):
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all", "--objects", "2",
            "--budget", "2", "--iou-points", "1000", "--grid", "16", "--threads", "1", "--features"]
    for where, extra in (("local", []), ("ray", ["--ray", "auto", "--workers", "2"])):
        r = run_module("nbv.tune", *args, *extra, "--out", str(tmp_path / where))
        assert r.returncode == 0, r.stderr[-2000:]
    local, on_ray = (json.loads((tmp_path / w / "tune.json").read_text()) for w in ("local", "ray"))
    assert on_ray["decisions"] == local["decisions"] == 2
    assert on_ray["table"] == local["table"] and on_ray["oracle_gain"] == local["oracle_gain"]


def test_analyse_on_ray_gives_the_same_decisions(cluster, local_run, tmp_path):
    run, copy = tmp_path / "run", tmp_path / "copy"
    shutil.copytree(local_run, run)
    shutil.copytree(local_run, copy)
    args = ["--episodes", "2", "--gradient-episodes", "1", "--iou-points", "1000", "--skip-calibration", "--threads", "1"]
    r = run_module("eval.analyse", str(run), *args)
    assert r.returncode == 0, r.stderr[-2000:]
    r = run_module("eval.analyse", str(copy), *args, "--ray", "auto", "--workers", "2")
    assert r.returncode == 0, r.stderr[-2000:]
    for name in ("decisions.csv", "gradients.csv"):
        assert _rows(copy / "analysis" / name, drop=()) == _rows(run / "analysis" / name, drop=())
    assert len(read_csv(copy / "analysis" / "decisions.csv")) == 2 * 2 * 20


def test_an_address_where_nothing_answers_fails_at_once(tmp_path):
    """Ray itself waits minutes on an address that does not answer; --ray says so in one line."""
    start = time.monotonic()
    r = run_module("render.build_abc", "--out", str(tmp_path / "abc"), *SMALL_BUILD, "--objects", "1",
                   "--ray", "127.0.0.1:9", timeout=120)
    assert r.returncode == 2 and time.monotonic() - start < 60
    (line,) = r.stderr.strip().splitlines()[-1:]
    assert line.startswith("error: --ray 127.0.0.1:9: nothing answers there") and "Traceback" not in r.stderr
