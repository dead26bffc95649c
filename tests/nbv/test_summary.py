"""nbv.results.summary and nbv.report: tables over the objects every policy finished, wins and falls by hand, the report CLI."""
import csv
import json

import numpy as np
import pytest
from conftest import run_module


def test_summary_compares_policies_on_the_objects_all_of_them_finished(tmp_path):
    from nbv.episodes.episode import FIELDS
    from nbv.results.summary import summarise_run
    with (tmp_path / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for obj, policies in (("a", ("candidate", "random", "oracle")), ("b", ("candidate", "random"))):
            for p in policies:
                for s in (1, 2):
                    iou = {"a": 0.2, "b": 0.8}[obj] + 0.1 * (s - 1) * (p != "random")
                    w.writerow({"object": obj, "init": 0, "policy": p, "step": s, "iou": iou, "seconds": 0.1,
                                "x": 0, "y": 0, "z": 0.8, "uncertainty": "nan", "candidate_uncertainty": "[]",
                                "psnr": ""})
    summary = summarise_run(tmp_path, 2)
    assert summary["objects"] == 1 and summary["objects_left_out"] == ["b"]
    assert summary["policies"]["random"]["2"]["iou_mean"] == pytest.approx(0.2)  # object b not mixed in
    assert summary["candidate_gap_closed"]["2"] == pytest.approx(1.0)
    assert "1 objects left out" in summary["tables"]


def test_per_object_wins_sign_test_and_fell_by_hand(tmp_path):
    from common.stats import per_object_wins, share_fell, sign_test
    assert sign_test(16, 20) == pytest.approx(2 * (1 + 20 + 190 + 1140 + 4845) / 2 ** 20)   # 0.0118
    assert sign_test(10, 20) == 1.0 and sign_test(0, 3) == pytest.approx(0.25) and sign_test(3, 3) == pytest.approx(0.25)
    diff = np.array([[0.1, -0.05], [-0.2, -0.2], [0.01, 0.03], [0.0, 0.0], [np.nan, np.nan]])  # 5 objects x 2 inits
    w = per_object_wins(diff)          # per object: +0.025, -0.2, +0.02, 0 (a tie: not counted), nan (dropped)
    assert (w["wins"], w["losses"], w["objects"]) == (2, 1, 4)
    assert w["median"] == pytest.approx(0.01) and w["sign_p"] == pytest.approx(1.0)
    a = np.array([[[0.5, 0.4, 0.6], [0.5, 0.6, np.nan]]])                  # 1 object x 2 inits x 3 steps
    assert share_fell(a) == [0.5, 0.0]                                      # step 3: only the finite episode counts


def test_report_cli_rewrites_the_summary_and_per_object_table(tmp_path):
    from nbv.episodes.episode import FIELDS
    with (tmp_path / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for obj in "abc":
            for p in ("candidate", "random"):
                for s in (1, 2):
                    iou = 0.5 + (0.1 * (s - 1) * (1 if obj != "c" else -1) if p == "candidate" else 0.0)
                    w.writerow({"object": obj, "init": 0, "policy": p, "step": s, "iou": iou, "seconds": 0.1,
                                "x": 0, "y": 0, "z": 0.8, "uncertainty": "nan", "candidate_uncertainty": "[]", "psnr": ""})
    data = tmp_path / "data"                       # the run's dataset names each object's family
    data.mkdir()
    (data / "manifest.json").write_text(json.dumps({"objects": {o: {"family": f"fam_{o}"} for o in "abc"}}))
    (tmp_path / "config.json").write_text(json.dumps({"data": str(data)}))
    r = run_module("nbv.report", str(tmp_path), fresh=True)
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    vs = summary["vs_random"]["candidate"]["2"]
    assert (vs["wins"], vs["losses"], vs["objects"]) == (2, 1, 3) and vs["median"] == pytest.approx(0.1)
    assert summary["policies"]["candidate"]["2"]["iou_fell"] == pytest.approx(1 / 3)
    assert "2/3" in r.stdout and "fell" in r.stdout
    rows = list(csv.DictReader((tmp_path / "per_object.csv").open()))
    c2 = {x["object"]: float(x["iou_minus_random"]) for x in rows if x["policy"] == "candidate" and x["step"] == "2"}
    assert c2 == pytest.approx({"a": 0.1, "b": 0.1, "c": -0.1})
    assert {x["object"]: x["family"] for x in rows} == {"a": "fam_a", "b": "fam_b", "c": "fam_c"}
    r = run_module("nbv.report", str(tmp_path / "missing"))
    assert r.returncode != 0 and "episodes.csv" in r.stderr and "Traceback" not in r.stderr


def test_tables_rebuild_every_reference_runs_tables_text():
    """summary_tables (which the HTML report shows as tables) joined as text is, to the byte, the
    tables text every reference run's summary.json recorded when it was made."""
    import json

    from conftest import ROOT

    from nbv.results.summary import format_tables, summary_tables
    runs = sorted((ROOT / "reference").glob("*/summary.json"))
    assert len(runs) >= 5
    for path in runs:
        s = json.loads(path.read_text())
        policies = list(s["policies"])
        steps = max(int(k) for k in s["policies"][policies[0]] if k.isdigit())
        assert format_tables(s, policies, steps) == s["tables"], path
        tables = [t for t in summary_tables(s, policies, steps) if t[1]]
        assert all(len(r) == len(h) for _, h, rows in tables for r in rows)
        assert [r[0].strip() for r in tables[0][2]] == policies
