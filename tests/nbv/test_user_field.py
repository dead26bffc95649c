"""nbv.fields.user: the benchmark on the visual hull and on a field of one's own."""
import json

import pytest
from conftest import RUN, read_csv, run_module

OWN_FIELDS = """
import torch

from nbv.fields import Field


class Ball(Field):
    def _occupancy(self, points):
        return (points.norm(dim=-1) < RADIUS).float()


RADIUS = 0.25


def ball():
    return Ball()


def not_a_field():
    return 3
"""


def test_run_drives_a_field_other_than_the_network(small_dataset, tmp_path):
    """--field visual-hull and --field FILE.py:FACTORY replace the network (no checkpoint is opened):
    every recorded IoU equals the IoU computed here of the same field on the same captures (a fixed
    ball: the same at every step; the visual hull: rebuilt from the views re-captured at the recorded
    poses), and the report redraws the run's views with its field."""
    from model.inference import iou
    from nbv.episodes.acquisition import capture_at
    from nbv.episodes.episode import Episode
    from nbv.fields.builtin import VisualHullField
    own = tmp_path / "own.py"
    own.write_text(OWN_FIELDS)
    common = ["--data", str(small_dataset), "--checkpoint", str(tmp_path / "none.pt"), *RUN, "--iou-margin", "0.5"]
    r = run_module("nbv.run", *common, "--field", f"{own}:ball", "--policies", "random,even,oracle", "--out",
                   str(tmp_path / "ball"))
    assert r.returncode == 0, r.stderr[-3000:]
    config = json.loads((tmp_path / "ball" / "config.json").read_text())
    assert config["field"]["function"] == "ball" and config["checkpoint"] is None
    rows = read_csv(tmp_path / "ball" / "episodes.csv")
    assert len(rows) == 2 * 2 * 3 * 3
    for oid in {x["object"] for x in rows}:
        ep = Episode(small_dataset / "objects" / oid, 4000)
        expected = iou((ep.points.norm(dim=-1) < 0.25).numpy(), ep.labels)
        assert {float(x["iou"]) for x in rows if x["object"] == oid} == {round(expected, 6)}
    r = run_module("nbv.run", *common, "--field", "visual-hull", "--policies", "random,candidate", "--out", str(tmp_path / "vh"))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(tmp_path / "vh" / "episodes.csv")
    assert len(rows) == 2 * 2 * 2 * 3 and len({x["iou"] for x in rows}) > 4
    episodes = {}
    for x in rows:
        episodes.setdefault((x["object"], int(x["init"]), x["policy"]), []).append(x)
    for (oid, init, _), steps in episodes.items():
        ep, hull = Episode(small_dataset / "objects" / oid, 4000), VisualHullField()
        for x in sorted(steps, key=lambda x: int(x["step"])):
            hull.add_view(*capture_at(ep, init, [float(x[c]) for c in "xyz"]))
            assert round(ep.iou(hull), 6) == float(x["iou"]), (oid, init, x["policy"], x["step"])
    (tmp_path / "vh" / "chosen_views.png").unlink()
    r = run_module("nbv.report", str(tmp_path / "vh"), "--views")
    assert r.returncode == 0 and (tmp_path / "vh" / "chosen_views.png").is_file(), r.stderr[-2000:]
    r = run_module("eval.analyse", str(tmp_path / "vh"))
    assert r.returncode == 2 and "a run of --field visual-hull" in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    own.write_text(OWN_FIELDS.replace("RADIUS = 0.25", "RADIUS = 0.3"))
    r = run_module("nbv.run", *common, "--field", f"{own}:ball", "--policies", "random", "--out", str(tmp_path / "ball"))
    assert r.returncode == 2 and "holds a run with different field" in r.stderr, r.stderr[-2000:]


@pytest.mark.parametrize("field, needle", [
    ("bogus", "choose model or visual-hull"),
    ("OWN:nothere", "has no function 'nothere'"),
    ("OWN:not_a_field", "not_a_field() returned a int, not an nbv.fields.builtin.Field"),
    ("visual-hull --direct --policies gradient", "the gradient policy needs the occupancy's gradient"),
])
def test_run_bad_field_one_line(small_dataset, tmp_path, field, needle):
    own = tmp_path / "own.py"
    own.write_text(OWN_FIELDS)
    r = run_module("nbv.run", "--data", str(small_dataset), *RUN, "--policies", "random", "--field",
                   *field.replace("OWN", str(own)).split(), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "o").exists()


def test_a_field_answers_through_predict_or_its_older_name_and_refuses_neither():
    """``predict`` is the extension point; a field written against ``_occupancy`` answers the same
    through ``occupancy`` (with the cube protocol: 0 outside), and one with neither says so."""
    import torch

    from nbv.fields import Field

    class New(Field):
        def predict(self, points):
            return torch.full(points.shape[:1], 0.75)

    class Old(Field):
        def _occupancy(self, points):
            return torch.full(points.shape[:1], 0.75)

    points = torch.tensor([[0.0, 0.0, 0.0], [0.39, -0.2, 0.1], [0.5, 0.0, 0.0]])
    for field in (New(), Old()):
        assert field.occupancy(points).tolist() == [0.75, 0.75, 0.0]
    with pytest.raises(NotImplementedError, match="implement predict"):
        Field().occupancy(points)
