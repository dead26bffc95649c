"""nbv.view / nbv.results.view3d: the 3D view of an episode from a run folder, for new folders and for
folders written before candidates.csv existed."""
import json

import pytest
from conftest import RUN, run_module


@pytest.fixture(scope="module")
def run(small_dataset, tiny_checkpoint, tmp_path_factory):
    out = tmp_path_factory.mktemp("view") / "run"
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), *RUN,
                   "--policies", "candidate,gradient,oracle", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    return out


def _traces(page: str) -> list[dict]:
    start = page.index("Plotly.newPlot(")
    body = page[start:]
    data = body[body.index("["):]
    depth, end = 0, 0
    for k, ch in enumerate(data):   # the first JSON array after newPlot's div id: the traces
        depth += ch == "["
        depth -= ch == "]"
        if depth == 0:
            end = k + 1
            break
    return json.loads(data[:end])


def test_view_of_an_episode(run, tmp_path):
    """Every policy's step has its reconstruction and cameras; every decision after the first its
    candidates, one point per recorded score; the gradient's drawn as a path of its iterates; the
    page embeds plotly.js (no script from the network)."""
    page = tmp_path / "v.html"
    r = run_module("nbv.view", str(run), "--init", "1", "--out", str(page))
    assert r.returncode == 0, r.stderr[-2000:]
    text = page.read_text()
    assert "<script src=" not in text and "plotly.js" in text.lower()
    traces = _traces(text)
    cands = [t for t in traces if t.get("name", "").startswith("candidates of step")]
    assert len(cands) == 3 * 2                                              # 3 policies x steps 2..3
    assert {t["meta"]["policy"] for t in cands} == {"candidate", "gradient", "oracle"}
    assert all(len(t["x"]) == len(t["meta"]["scores"]) for t in cands)
    assert all(t["mode"] == ("markers+lines" if t["meta"]["policy"] == "gradient" else "markers") for t in cands)
    assert sum(t.get("name") == "acquired cameras" for t in traces) == 3 * 3      # per policy and step
    assert 1 <= sum(t.get("name", "").startswith("reconstruction") for t in traces) <= 3 * 3   # (those with a surface)
    assert json.loads((run / "episode3d.json").read_text())["layout"]["meta"]["init"] == 0   # nbv.run's: the first


def test_view_of_a_folder_without_candidates(run, tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    for name in ("episodes.csv", "config.json"):
        (old / name).write_bytes((run / name).read_bytes())
    r = run_module("nbv.view", str(old), "--out", str(tmp_path / "v.html"))
    assert r.returncode == 0, r.stderr[-2000:]
    traces = _traces((tmp_path / "v.html").read_text())
    assert not [t for t in traces if t.get("name", "").startswith("candidates")]
    assert sum(t.get("name") == "acquired cameras" for t in traces) == 3 * 3


def test_view_refuses_in_one_line(run, tmp_path):
    r = run_module("nbv.view", str(run), "--object", "nothere", "--out", str(tmp_path / "v.html"))
    assert r.returncode == 2 and "no such episode" in r.stderr.strip().splitlines()[-1]
