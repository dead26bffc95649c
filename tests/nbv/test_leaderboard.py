"""nbv.leaderboard: policies of several nbv.run folders in one ranked table (synthetic runs whose
differences are known, the committed runs against nbv.compare, and every refusal)."""
import csv
import json
import shutil

import pytest
from conftest import ROOT, run_module

COLUMNS = ["object", "init", "policy", "step", "iou", "seconds", "x", "y", "z"]
OFFSET = {"random": 0.0, "candidate": 0.01, "oracle": 0.1, "mine": -0.005, "scored": 0.02}
"""Each synthetic policy's IoU minus random's at every step after the first."""


def base_iou(o: int, i: int, s: int) -> float:
    return 0.3 + 0.1 * s + 0.01 * o + 0.003 * i * (s % 2)


def write_run(path, policies, objects=3, inits=2, budget=3, config=None, first_view=None, drop=(), psnr=False,
              first_iou=lambda o, i: 0.0):
    """An nbv.run folder: episodes.csv (IoU base_iou + OFFSET[policy] from step 2; with ``psnr`` a PSNR
    column, 20 dB + 10 x IoU minus 20 x OFFSET: the reverse order; the first view at ``first_view(o, i)``,
    the same for every policy by default, its IoU shifted by ``first_iou(o, i)``) and config.json."""
    path.mkdir(parents=True)
    first_view = first_view or (lambda o, i: (0.8, 0.0, 0.0) if (o + i) % 2 else (0.0, 0.8, 0.0))
    with open(path / "episodes.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS + ["psnr"] * psnr)
        for p in policies:
            name = "candidate" if p == "scored" else p
            for o in range(objects):
                for i in range(inits):
                    for s in range(1, budget + 1):
                        if (p, o, i, s) in drop:
                            continue
                        iou = base_iou(o, i, s) + (OFFSET[p] if s > 1 else first_iou(o, i))
                        x, y, z = first_view(o, i) if s == 1 else (0.0, 0.0, 0.8)
                        row = [f"part{o:03d}", i, name, s, f"{iou:.6f}", 0.5 if s > 1 else 0.0, x, y, z]
                        dp = -20 * OFFSET[p] if s > 1 else 0.0
                        w.writerow(row + [f"{20 + 10 * base_iou(o, i, s) + dp:.6f}"] * psnr)
    (path / "config.json").write_text(json.dumps(config or {"dataset_checksum": "abc", "split": "test", "budget": budget}))
    return path


def read_board(out):
    with open(out / "leaderboard.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_leaderboard_ranks_known_differences(tmp_path):
    """Two runs (one with random, candidate and oracle; one with a scored candidate renamed and a policy
    of one's own): every difference to random, the gap share and the ranking come out as constructed;
    an episode one policy did not finish is left out for all of them."""
    a = write_run(tmp_path / "a", ["random", "candidate", "oracle"])
    b = write_run(tmp_path / "b", ["scored", "mine"], drop={("mine", 2, 1, 3)})
    out = tmp_path / "board"
    r = run_module("nbv.leaderboard", str(a), f"{b}:candidate=candidate+scorer,mine", "--out", str(out))
    assert r.returncode == 0, r.stderr[-2000:]
    rows = read_board(out)
    order = list(dict.fromkeys(x["policy"] for x in rows))
    assert order == ["oracle", "candidate+scorer", "candidate", "random", "mine"]
    want = {"oracle": 0.1, "candidate+scorer": 0.02, "candidate": 0.01, "random": 0.0, "mine": -0.005}
    for x in rows:
        assert abs(float(x["diff_mean"]) - want[x["policy"]]) < 2e-6
        if x["policy"] in ("candidate+scorer", "candidate", "mine"):
            assert abs(float(x["gap_closed"]) - want[x["policy"]] / 0.1) < 1e-4
            assert float(x["ci_low"]) <= float(x["diff_mean"]) <= float(x["ci_high"])
    assert {x["step"] for x in rows} == {"2", "3"}
    assert {x["source"] for x in rows if x["policy"] == "mine"} == {str(b)}
    assert "5 episodes (3 objects)" in r.stdout and "1 of random's episodes left out" in r.stdout
    for name in ("leaderboard.md", "tables.txt", "iou_vs_views.png", "improvement_over_random.png"):
        assert (out / name).stat().st_size > 0
    assert not (tmp_path / "board.tmp").exists()
    assert f"- {a}: network" in r.stdout and f"- {b}: network" in r.stdout


def test_leaderboard_pairs_a_rebuild_on_another_cpu(tmp_path):
    """A run on the same dataset rebuilt on another CPU (another checksum, first-view IoUs a little apart)
    pairs, with a note saying so; its render noise is in the differences."""
    a = write_run(tmp_path / "a", ["random", "candidate"])
    b = write_run(tmp_path / "b", ["mine"], first_iou=lambda o, i: 0.002 * (-1) ** (o + i),
                  config={"dataset_checksum": "xyz", "split": "test", "budget": 3})
    r = run_module("nbv.leaderboard", str(a), str(b))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "datasets differ bit-wise (checksums abc, xyz" in r.stdout and "mean |difference| 2.0e-03" in r.stdout


def test_leaderboard_names_what_each_run_drove():
    from nbv.results.leaderboard import provenance
    assert provenance({"field": {"field": "visual-hull", "target": None}, "preset": "paper-3d"}) == \
        "field visual-hull, preset paper-3d"
    assert provenance({"field": {"field": "mine", "target": "/x/f.py", "function": "ball"}}) == "field mine (/x/f.py:ball)"
    assert provenance({"field": None, "checkpoint": "c.pt", "checkpoint_sha256": "0123456789abcdef", "preset": "tuned-3d",
                       "scorer_file": "s.json", "scorer": "ff"}) == \
        "network c.pt (0123456789ab), preset tuned-3d, scorer s.json (ff)"
    assert provenance({}) == "no config.json"
    from nbv.results.leaderboard import (
        reconstruction,  # runs from before --device recorded None: the CPU
    )
    assert reconstruction({"checkpoint_sha256": "x", "device": None}) == reconstruction({"checkpoint_sha256": "x",
                                                                                         "device": "cpu"})
    assert reconstruction({"checkpoint_sha256": "x"}) != reconstruction({"checkpoint_sha256": "y"})


def test_leaderboard_ranks_2d_runs_by_psnr(tmp_path):
    """--metric psnr ranks by a 2D run's PSNR (here the reverse of its IoU order); runs without PSNR are
    refused in one line."""
    a = write_run(tmp_path / "a", ["random", "candidate", "mine"], psnr=True)
    r = run_module("nbv.leaderboard", str(a), "--metric", "psnr", "--out", str(tmp_path / "board"))
    assert r.returncode == 0, r.stderr[-2000:]
    rows = read_board(tmp_path / "board")
    assert list(dict.fromkeys(x["policy"] for x in rows)) == ["mine", "random", "candidate"]
    want = {"mine": 0.1, "random": 0.0, "candidate": -0.2}
    assert all(abs(float(x["diff_mean"]) - want[x["policy"]]) < 2e-5 for x in rows) and "psnr_mean" in rows[0]
    assert "PSNR step 2" in r.stdout
    b = write_run(tmp_path / "b", ["random", "candidate"])
    r = run_module("nbv.leaderboard", str(b), "--metric", "psnr")
    assert r.returncode == 2 and r.stderr.strip().endswith("the runs have no psnr values (a 2D model's runs measure psnr)")


def test_leaderboard_published_runs_around_ones_own(tmp_path):
    """--published 3d adds the committed runs around one's own: a run holding the reference coverage_gain rows
    of inits 0 and 1 as policy 'mine' ranks on those 40 episodes, with exactly coverage_gain's numbers; a
    policy one ran oneself (here random) replaces the published one."""
    src = ROOT / "reference/nbv-test-3d-coverage-gain"
    run = tmp_path / "mine"
    run.mkdir()
    shutil.copy(src / "config.json", run / "config.json")
    with open(src / "episodes.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["init"] in ("0", "1")]
    with open(run / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(dict(r, policy="mine") for r in rows)
    r = run_module("nbv.leaderboard", str(run), "--published", "3d", "--out", str(tmp_path / "b"))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "40 episodes (20 objects)" in r.stdout
    board = {(x["policy"], x["step"]): x for x in read_board(tmp_path / "b")}
    assert {p for p, _ in board} == {"mine", "coverage_gain", "random", "candidate", "gradient", "even", "odd", "oracle",
                                     "candidate+scorer", "visible_entropy", "max_entropy", "opposite"}
    for step in "2345":
        assert board[("mine", step)]["diff_mean"] == board[("coverage_gain", step)]["diff_mean"]
        assert board[("mine", step)]["ci_low"] == board[("coverage_gain", step)]["ci_low"]
    own_random = tmp_path / "random"
    shutil.copytree(run, own_random)
    text = (own_random / "episodes.csv").read_text().replace(",mine,", ",random,")
    (own_random / "episodes.csv").write_text(text)
    r = run_module("nbv.leaderboard", str(own_random), "--published", "3d")
    assert r.returncode == 0, r.stderr[-2000:]
    line = next(x for x in r.stdout.splitlines() if x.startswith("| ") and "| coverage_gain |" in x)
    cells = [c.strip() for c in line.split("|")]
    assert cells[7:11] == ["+0.0000 [+0.0000, +0.0000]"] * 4      # against its own rows: the published random is out
    assert cells[-2].endswith("nbv-test-3d-coverage-gain")


def test_leaderboard_equals_nbv_compare_on_the_committed_runs(tmp_path):
    """On the committed test-split runs (the six policies of reference/nbv-test-3d, coverage_gain), the
    leaderboard's paired differences to random are nbv.compare's, which pairs rows by key instead of
    through per-policy arrays."""
    from nbv.compare import as_policy, compare, load
    default, coverage = ROOT / "reference/nbv-test-3d", ROOT / "reference/nbv-test-3d-coverage-gain"
    r = run_module("nbv.leaderboard", str(default), str(coverage), "--out", str(tmp_path / "b"))
    assert r.returncode == 0, r.stderr[-2000:]
    board = {(x["policy"], int(x["step"])): x for x in read_board(tmp_path / "b")}
    for policy, run in (("coverage_gain", coverage), ("candidate", default), ("odd", default)):
        for step in compare(as_policy(load(default), "random", [policy]), load(run), [policy]):
            if step["step"] == 1:
                continue
            x = board[(policy, step["step"])]
            for key in ("mean_diff", "ci_low", "ci_high"):
                assert abs(float(x["diff_mean" if key == "mean_diff" else key]) - step[key]) < 1e-6, (policy, step)


@pytest.mark.parametrize("case, needle", [
    ("clash", "policy candidate given twice"),
    ("no-random", "no entry holds a policy named random"),
    ("first-view", "policy mine's first view differs from random's in 2 of 6 episodes"),
    ("split", "split 'val' differs"),
    ("other-objects", "first views' IoU differs from"),
    ("unknown", "no policy nope (it holds candidate)"),
    ("not-a-run", "no episodes.csv"),
    ("empty", "episodes.csv: no episodes yet"),
])
def test_leaderboard_refuses_in_one_line(tmp_path, case, needle):
    a = write_run(tmp_path / "a", ["random", "candidate"])
    b = {"clash": lambda: write_run(tmp_path / "b", ["scored"]),
         "no-random": lambda: write_run(tmp_path / "b", ["mine"]),
         "first-view": lambda: write_run(tmp_path / "b", ["mine"], first_view=lambda o, i: (0.0, 0.0, -0.8) if o % 2
                                          else ((0.8, 0.0, 0.0) if (o + i) % 2 else (0.0, 0.8, 0.0))),
         "other-objects": lambda: write_run(tmp_path / "b", ["mine"], first_iou=lambda o, i: 0.1 * (o + 1),
                                            config={"dataset_checksum": "xyz", "split": "test", "budget": 3}),
         "split": lambda: write_run(tmp_path / "b", ["mine"], config={"dataset_checksum": "abc", "split": "val", "budget": 3}),
         "unknown": lambda: write_run(tmp_path / "b", ["scored"]),
         "not-a-run": lambda: (tmp_path / "b").mkdir() or tmp_path / "b",
         "empty": lambda: write_run(tmp_path / "b", [])}[case]()
    entries = {"no-random": [f"{b}"], "unknown": [str(a), f"{b}:nope"]}.get(case, [str(a), str(b)])
    r = run_module("nbv.leaderboard", *entries, "--out", str(tmp_path / "board"))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr, r.stderr
    assert not (tmp_path / "board").exists()


def test_leaderboard_without_runs_says_so():
    r = run_module("nbv.leaderboard")
    assert r.returncode == 2 and r.stderr.strip() == "error: no run given (RUN[:POLICY[=LABEL],...] ..., or --published 3d|2d)"
