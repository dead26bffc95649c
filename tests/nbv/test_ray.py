"""nbv.run --ray: the episodes on a Ray cluster (a local one the test starts, loopback only) give the
rows of a run with --workers 1 at the same threads, and the driver alone writes the folder."""
import pytest
from conftest import RUN, read_csv, run_module

ray = pytest.importorskip("ray", reason="Ray is not installed: pip install -e .[ray]")


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _rows(folder):
    rows = [{k: v for k, v in r.items() if k != "seconds"} for r in read_csv(folder / "episodes.csv")]
    return sorted(rows, key=lambda r: (r["object"], r["init"], r["policy"], int(r["step"])))


def test_ray_gives_the_rows_of_one_worker(cluster, small_dataset, tiny_checkpoint, tmp_path):
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN, "--policies",
            "candidate,gradient", "--threads", "1"]
    r = run_module("nbv.run", *args, "--out", str(tmp_path / "local"))
    assert r.returncode == 0, r.stderr[-2000:]
    r = run_module("nbv.run", *args, "--ray", "auto", "--workers", "2", "--out", str(tmp_path / "ray"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert _rows(tmp_path / "ray") == _rows(tmp_path / "local")
    assert len(_rows(tmp_path / "ray")) == 2 * 2 * 2 * 3
    again = run_module("nbv.run", *args, "--ray", "auto", "--workers", "2", "--out", str(tmp_path / "ray"))
    assert again.returncode == 0 and "0 episodes in" in again.stdout            # resumed: nothing left to run
