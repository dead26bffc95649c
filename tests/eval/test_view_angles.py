"""eval.view_angles: angles of chosen views to acquired views and their antipodes, against hand values."""
import csv

import numpy as np
import pytest

from eval.view_angles import CAP_DEG, band_table, main, picks, summarise
from nbv.episodes.episode import FIELDS


def _write(path, episodes):
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for (obj, policy), steps in episodes.items():
            for s, (pos, iou) in enumerate(steps, 1):
                w.writerow({"object": obj, "init": 0, "policy": policy, "step": s, "iou": iou, "seconds": 0.0,
                            "x": pos[0], "y": pos[1], "z": pos[2], "uncertainty": "nan",
                            "candidate_uncertainty": "[]", "psnr": ""})


def test_angles_and_gains_match_hand_values(tmp_path, capsys):
    top, side, bottom = (0, 0, 0.8), (0.8, 0, 0), (0, 0, -0.8)
    _write(tmp_path / "episodes.csv", {("a", "p"): [(top, 0.3), (side, 0.5), (bottom, 0.55)],
                                       ("a", "q"): [(top, 0.3), (bottom, 0.35), (side, 0.6)]})
    rec = {(r["policy"], r["step"]): r for r in picks(tmp_path / "episodes.csv")}
    assert rec["p", 2]["angle_acquired"] == pytest.approx(90) and rec["p", 2]["angle_antipode"] == pytest.approx(90)
    assert rec["q", 2]["angle_acquired"] == pytest.approx(180) and rec["q", 2]["angle_antipode"] == pytest.approx(0)
    assert rec["p", 3]["angle_acquired"] == pytest.approx(90)  # bottom: 90 from side, 180 from top
    assert rec["p", 3]["angle_antipode"] == pytest.approx(0)  # it is the antipode of top
    assert rec["q", 2]["gain"] == pytest.approx(0.05) and rec["q", 3]["gain"] == pytest.approx(0.25)
    rows = {(r["policy"], r["step"]): r for r in summarise(list(rec.values()))}
    assert rows["q", 2]["in_antipode_cap"] == 1.0 and rows["p", 2]["in_antipode_cap"] == 0.0
    assert np.isnan(rows["p", 2]["gain_in_cap"]) and rows["p", 2]["gain_outside_cap"] == pytest.approx(0.2)
    labels, table = band_table(list(rec.values()), 2)
    assert table["p"][labels.index("80-100")] == (1, pytest.approx(0.2))
    assert table["q"][labels.index("160-180")] == (1, pytest.approx(0.05))
    assert 60 < CAP_DEG < 66
    assert main([str(tmp_path)]) == 0
    assert (tmp_path / "view_angles.csv").is_file() and (tmp_path / "view_angles.png").is_file()


def test_missing_results_is_a_one_line_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path / "nowhere")])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "episodes.csv" in err and len(err.splitlines()) == 1
