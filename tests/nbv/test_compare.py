"""nbv.compare: paired differences per step, per-object intervals and wins, pooling."""

import numpy as np
from conftest import run_module


def test_compare_reports_iou_and_pose_differences_per_step():
    from nbv.compare import compare

    def row(iou, x=0.0):
        return {"iou": str(iou), "x": str(x), "y": "0", "z": "1"}
    a = {("o", "0", "random", 1): row(0.5), ("o", "0", "random", 2): row(0.6), ("o", "1", "random", 2): row(0.7),
         ("p", "0", "random", 2): row(0.1)}                          # not in b: left out
    b = {("o", "0", "random", 1): row(0.5), ("o", "0", "random", 2): row(0.61, x=0.25), ("o", "1", "random", 2): row(0.7)}
    one, two = compare(a, b)
    assert (one["step"], one["n"], one["max_abs"], one["equal"], one["max_pose"]) == (1, 1, 0.0, 1.0, 0.0)
    assert two["n"] == 2 and np.isclose(two["max_abs"], 0.01) and np.isclose(two["mean_abs"], 0.005)
    assert two["equal"] == 0.5 and two["max_pose"] == 0.25 and np.isclose(two["mean_diff"], 0.005)
    assert two["same_pose"] == 0.5
    a[("o", "0", "oracle", 2)], b[("o", "0", "oracle", 2)] = row(0.9), row(0.8, x=0.5)
    (oracle,) = compare(a, b, ["oracle"])                                 # one policy's rows only
    assert (oracle["n"], oracle["same_pose"], oracle["max_pose"]) == (1, 0.0, 0.5) and np.isclose(oracle["mean_diff"], -0.1)
    assert compare(a, b, ["random"])[1]["n"] == 2


def test_compare_interval_and_wins_are_per_object():
    from common.stats import paired_bootstrap
    from nbv.compare import by_object, compare

    def row(iou):
        return {"iou": str(iou), "x": "0", "y": "0", "z": "1"}
    # B - A per row: object o +0.1 and -0.3 (mean -0.1, a loss), p +0.2, q +0.05 and +0.15 (a win)
    diffs = {("o", "0"): 0.1, ("o", "1"): -0.3, ("p", "0"): 0.2, ("q", "0"): 0.05, ("q", "1"): 0.15}
    a = {(o, i, "candidate", 2): row(0.5) for o, i in diffs}
    b = {(o, i, "candidate", 2): row(0.5 + d) for (o, i), d in diffs.items()}
    (two,) = compare(a, b)
    assert (two["wins"], two["objects"]) == (2, 3) and np.isclose(two["mean_diff"], 0.04)   # rows, not objects
    matrix = by_object(sorted(a), np.array([diffs[k[:2]] for k in sorted(a)]))
    assert matrix.shape == (3, 2) and np.isnan(matrix[1, 1]) and np.allclose(np.nanmean(matrix, 1), [-0.1, 0.2, 0.1])
    _, low, high = paired_bootstrap(matrix)
    assert np.allclose([two["ci_low"], two["ci_high"]], [low, high]) and -0.1 - 1e-9 <= low < high <= 0.2 + 1e-9


def test_compare_pairs_another_policy_of_run_a():
    from nbv.compare import as_policy, compare

    def row(iou):
        return {"iou": str(iou), "x": "0", "y": "0", "z": "1"}
    a = {("o", "0", "random", 2): row(0.5), ("o", "0", "candidate", 2): row(0.9), ("p", "0", "random", 2): row(0.4)}
    b = {("o", "0", "candidate", 2): row(0.6), ("p", "0", "candidate", 2): row(0.6)}
    paired = as_policy(a, "random", ["candidate"])
    assert set(paired) == {("o", "0", "candidate", 2), ("p", "0", "candidate", 2)}
    (two,) = compare(paired, b)
    assert two["n"] == 2 and np.isclose(two["mean_diff"], 0.15) and (two["wins"], two["objects"]) == (2, 2)


def test_compare_pools_runs_of_different_datasets_keeping_equal_object_ids_apart(tmp_path):
    from nbv.compare import load_pooled

    def write(run, rows):
        run.mkdir()
        lines = ["object,init,policy,step,iou,x,y,z"] + [f"{o},0,candidate,2,{v},0,0,1" for o, v in rows]
        (run / "episodes.csv").write_text("\n".join(lines) + "\n")
    # the same object id in two sets: B - A is +0.2 in set 0 and -0.1 in set 1 (two objects, not one)
    write(tmp_path / "a0", [("part0", 0.5)]), write(tmp_path / "b0", [("part0", 0.7)])
    write(tmp_path / "a1", [("part0", 0.6)]), write(tmp_path / "b1", [("part0", 0.5)])
    pooled = load_pooled([tmp_path / "a0", tmp_path / "a1"])
    assert sorted(k[0] for k in pooled) == ["0:part0", "1:part0"]
    r = run_module("nbv.compare", f"{tmp_path / 'a0'},{tmp_path / 'a1'}", f"{tmp_path / 'b0'},{tmp_path / 'b1'}", fresh=True)
    assert r.returncode == 0, r.stderr
    header, columns, line = r.stdout.splitlines()                       # one step: step 2, two rows
    assert header.startswith("2 shared rows") and line.split()[:2] == ["2", "2"] and "+5.00e-02" in line and line.endswith("1/2")
    r = run_module("nbv.compare", f"{tmp_path / 'a0'},{tmp_path / 'a1'}", str(tmp_path / "b0"))
    assert r.returncode != 0 and "pooling" in r.stderr and "Traceback" not in r.stderr


def test_compare_takes_the_psnr_column_and_skips_rows_without_it():
    from nbv.compare import compare
    a = {("o", "0", "candidate", 2): {"iou": "0.5", "psnr": "20.0", "x": "0", "y": "0", "z": "1"},
         ("p", "0", "candidate", 2): {"iou": "0.5", "psnr": "", "x": "0", "y": "0", "z": "1"}}
    b = {("o", "0", "candidate", 2): {"iou": "0.6", "psnr": "21.5", "x": "0", "y": "0", "z": "1"},
         ("p", "0", "candidate", 2): {"iou": "0.7", "psnr": "", "x": "0", "y": "0", "z": "1"}}
    (psnr,) = compare(a, b, metric="psnr")
    assert psnr["n"] == 1 and np.isclose(psnr["mean_diff"], 1.5)
    (iou,) = compare(a, b)
    assert iou["n"] == 2 and np.isclose(iou["mean_diff"], 0.15)
