"""nbv.tune: scores by hand, held-out picks, the CLI, ensembles, ablations, replay."""
import json
import warnings

import numpy as np
import pytest
from conftest import run_module

from nbv.scoring.uncertainty import PRESETS


def test_tune_score_picks_by_uncertainty():
    from nbv.scoring.grid_search import score
    decisions = [{"gains": [0.1, 0.5, 0.0], "uncertainty": [[1, 2, 0], [3, 0, 0]]},
                 {"gains": [0.2, 0.0, 0.4], "uncertainty": [[0, 0, 1], [0, 5, 0]]}]
    s = score(decisions, 2)
    assert np.allclose(s["setting_gain"], [(0.5 + 0.4) / 2, (0.1 + 0.0) / 2])
    assert np.isclose(s["oracle_gain"], 0.45) and np.isclose(s["random_gain"], 1.2 / 6)


def test_tune_per_selection_table_by_hand():
    from nbv.scoring.grid_search import per_selection
    decisions = [{"step": 2, "gains": [0.1, 0.5, 0.0], "uncertainty": [[1, 2, 0], [3, 0, 1]]},   # rho +1, -0.5
                 {"step": 3, "gains": [0.2, 0.0, 0.4], "uncertainty": [[0, 1, 2], [0, 5, 1]]}]   # rho +0.5, -0.5
    two, three = per_selection(decisions, [{}, {}], chosen=1)
    assert (two["step"], two["decisions"]) == (2, 1) and np.isclose(two["random_gain"], 0.2)
    assert np.isclose(two["oracle_gain"], 0.5) and np.isclose(two["chosen_gain"], 0.1) and np.isclose(two["best_gain_here"], 0.5)
    assert np.isclose(two["chosen_spearman"], -0.5) and np.isclose(two["best_spearman_here"], 1.0)
    assert np.isclose(three["chosen_gain"], 0.0) and np.isclose(three["best_gain_here"], 0.4)
    assert np.isclose(three["chosen_spearman"], -0.5) and np.isclose(three["best_spearman_here"], 0.5)
    flat = [dict(d, uncertainty=[[1, 1, 1], [2, 2, 2]]) for d in decisions]   # no setting ranks: nan, not a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rows = per_selection(flat, [{}, {}], chosen=1)
    assert all(np.isnan(r["chosen_spearman"]) and np.isnan(r["best_spearman_here"]) for r in rows)


def test_tune_held_out_picks_each_fold_by_the_other_folds():
    from nbv.scoring.grid_search import held_out
    # setting 0 wins on objects a and c, setting 1 on b; three objects -> three folds of one object each
    decisions = [{"object": "a", "gains": [0.1, 0.5], "uncertainty": [[0, 1], [1, 0]]},   # s0 -> 0.5, s1 -> 0.1
                 {"object": "b", "gains": [0.2, 0.0], "uncertainty": [[0, 1], [1, 0]]},   # s0 -> 0.0, s1 -> 0.2
                 {"object": "c", "gains": [0.3, 0.6], "uncertainty": [[0, 1], [1, 0]]}]   # s0 -> 0.6, s1 -> 0.3
    h = held_out(decisions, 2, folds=5)
    # fold a: b+c say s0 (0.6 vs 0.5) -> 0.5; fold b: a+c say s0 -> 0.0; fold c: a+b say s0 (0.5 vs 0.3) -> 0.6
    assert h["folds"] == 3 and h["chosen_per_fold"] == [0, 0, 0]
    assert np.isclose(h["held_out_gain"], (0.5 + 0.0 + 0.6) / 3) and np.isclose(h["oracle_gain"], (0.5 + 0.2 + 0.6) / 3)
    decisions[2]["gains"] = [0.3, 0.0]                                                   # now c prefers s1 too
    h = held_out(decisions, 2, folds=2)                                                 # folds {a, c} and {b}
    assert h["chosen_per_fold"] == [1, 0] and np.isclose(h["held_out_gain"], (0.1 + 0.3 + 0.0) / 3)
    assert held_out(decisions[:1], 2, folds=5) is None


def test_tune_cli_writes_a_usable_preset(small_dataset, tiny_checkpoint, tmp_path):
    from nbv.scoring.uncertainty import load_preset
    args = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
            "--objects", "1", "--budget", "2", "--iou-points", "1000", "--grid", "16", "--out", str(tmp_path / "t")]
    r = run_module("nbv.tune", *args)
    assert r.returncode == 0, r.stderr[-3000:]
    result = json.loads((tmp_path / "t" / "tune.json").read_text())
    (episode,) = (tmp_path / "t" / "episodes").glob("*.json")
    written = episode.stat().st_mtime_ns
    r = run_module("nbv.tune", *args)                      # resumes: the saved episode is reused, not recomputed
    assert r.returncode == 0 and episode.stat().st_mtime_ns == written, r.stderr[-3000:]
    assert json.loads((tmp_path / "t" / "tune.json").read_text()) == result
    assert result["decisions"] == 1 and len(result["table"]) == 384
    assert result["oracle_gain"] >= result["best_gain"] >= min(row["mean_gain"] for row in result["table"])
    assert result["held_out"] is None                       # one object: nothing to hold out
    tuned = next(row["mean_gain"] for row in result["table"]
                 if all(row[k] == getattr(PRESETS["tuned-3d"], k)
                        for k in ("lambda_s", "lambda_u", "lambda_t", "lambda_d", "lam")))
    assert set(result["named"]) == {"paper-3d", "tuned-3d"} and result["named"]["tuned-3d"]["gain"] == tuned
    assert result["named"]["paper-3d"]["gain"] == result["base_gain"]
    cfg = load_preset(str(tmp_path / "t" / "preset.json"))
    assert all(getattr(cfg, k) == v for k, v in result["best"].items())
    with pytest.raises(ValueError, match="unknown"):
        load_preset("no-such-preset")


def test_tune_ensemble_of_one_checkpoint_twice_has_no_disagreement(small_dataset, tiny_checkpoint, tmp_path):
    from nbv.scoring.grid_search import parse_search, settings
    search = "lambda_s=2;lambda_u=2;lambda_t=4;lambda_d=0.5;lam=1"             # paper-3d alone
    common = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all", "--objects", "1",
              "--budget", "3", "--iou-points", "1000", "--grid", "16", "--search", search]
    r = run_module("nbv.tune", *common, "--ensemble", str(tiny_checkpoint), "--out", str(tmp_path / "t"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "epistemic" in r.stdout
    (episode,) = (tmp_path / "t" / "episodes").glob("*.json")
    saved = json.loads(episode.read_text())
    assert saved["ensemble"] == [str(tiny_checkpoint)] and len(saved["decisions"]) == 2
    assert settings(parse_search(search)) == [dict(lambda_s=2.0, lambda_u=2.0, lambda_t=4.0, lambda_d=0.5, lam=1.0)]
    for d in saved["decisions"]:
        # the same network twice: the members' mean is the base's occupancy, so "mean" is its paper uncertainty
        assert np.allclose(d["epistemic"]["mean"], d["uncertainty"][0], rtol=1e-5, atol=0)
        for k in ("variance", "std", "bald", "silhouette-variance", "variance-unweighted"):
            assert max(abs(x) for x in d["epistemic"][k]) < 1e-6, k
    result = json.loads((tmp_path / "t" / "tune.json").read_text())
    assert result["ensemble"] == [str(tiny_checkpoint)]
    assert np.isclose(result["epistemic"]["mean"]["gain"], result["table"][0]["mean_gain"])
    assert [r["step"] for r in result["epistemic"]["variance"]["per_selection"]] == [2, 3]
    # without --ensemble the saved episode (searched with one) is not reused: searched again, no epistemic part
    r = run_module("nbv.tune", *common, "--out", str(tmp_path / "t"))
    assert r.returncode == 0 and json.loads((tmp_path / "t" / "tune.json").read_text())["epistemic"] is None
    paper = json.loads(episode.read_text())
    r = run_module("nbv.tune", *common, "--base", "code-3d", "--out", str(tmp_path / "t"))   # another base: searched again
    again = json.loads(episode.read_text())
    assert r.returncode == 0 and again["base"] == "code-3d" and paper["base"] == "paper-3d", r.stderr[-2000:]
    assert again["decisions"][0]["gains"] == paper["decisions"][0]["gains"]                  # same trajectory, same gains
    assert again["decisions"][0]["uncertainty"] != paper["decisions"][0]["uncertainty"]      # code-3d weights by t^2
    r = run_module("nbv.tune", *common, "--ensemble", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "u"))
    assert r.returncode != 0 and "--ensemble" in r.stderr and "missing.pt" in r.stderr and "Traceback" not in r.stderr


def test_tune_scores_the_papers_ablations_and_the_true_error(small_dataset, tiny_checkpoint, tmp_path):
    search = "lambda_s=4;lambda_u=1;lambda_t=8;lambda_d=0.5;lam=0"              # tuned-3d alone
    common = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all", "--objects", "1",
              "--budget", "3", "--iou-points", "1000", "--grid", "16", "--search", search]
    r = run_module("nbv.tune", *common, "--out", str(tmp_path / "a"))
    assert r.returncode == 0, r.stderr[-3000:]
    r = run_module("nbv.tune", *common, "--ablations", "tuned-3d", "--true-error", "--gains-from", str(tmp_path / "a"),
                   "--out", str(tmp_path / "b"))
    assert r.returncode == 0 and "ablations of tuned-3d" in r.stdout and "true view error" in r.stdout, r.stderr[-3000:]
    (episode,) = (tmp_path / "b" / "episodes").glob("*.json")
    for d in json.loads(episode.read_text())["decisions"]:
        err = d["true_error"]
        assert all(len(v) == 20 for v in err.values())
        for kind in ("silhouette_error", "silhouette_error_surface"):                  # a share of the 32 x 32 pixels
            assert all(0 <= x <= 1 and abs(x * 1024 - round(x * 1024)) < 1e-6 for x in err[kind]), kind
        for a, b, c in zip(err["view_error"], err["silhouette_error"], err["depth_error"], strict=True):
            assert a >= b - 1e-12                                                      # combined = silhouette + depth part
            assert c != c or c >= 0                                                    # NaN where no ray hits in both
        assert np.allclose(d["ablation"]["full"], d["uncertainty"][0], rtol=1e-6, atol=0)   # the grid's tuned-3d
        for name in ("no-silhouette", "no-depth", "standard-T", "no-rate-of-change"):
            assert not np.allclose(d["ablation"][name], d["ablation"]["full"]), name        # each switch changes scores
            assert min(d["ablation"][name]) >= 0
    result = json.loads((tmp_path / "b" / "tune.json").read_text())
    assert result["ablations"] == "tuned-3d" and np.isclose(result["ablation"]["full"]["gain"], result["best_gain"])
    decisions = json.loads(episode.read_text())["decisions"]
    by_hand = np.mean([d["gains"][int(np.argmax(d["true_error"]["view_error_surface"]))] for d in decisions])
    assert np.isclose(result["true_error"]["view_error_surface"]["gain"], by_hand)
    from common.stats import spearman
    chain = {r["step"]: r for r in result["error_chain"]}
    assert sorted(chain) == [2, 3] and set(chain[2]) == {"step", "error_vs_gain", "best_vs_error", "tuned-3d_vs_error"}
    d2 = next(d for d in decisions if d["step"] == 2)
    assert np.isclose(chain[2]["error_vs_gain"], spearman(d2["true_error"]["view_error"], d2["gains"]), equal_nan=True)
    assert np.isclose(chain[2]["tuned-3d_vs_error"], spearman(d2["uncertainty"][0], d2["true_error"]["view_error"]),
                      equal_nan=True)
    r = run_module("nbv.tune", *common, "--ablations", "no-such", "--out", str(tmp_path / "c"))
    assert r.returncode != 0 and "--ablations" in r.stderr and "Traceback" not in r.stderr


def test_replay_difference_is_relative_over_the_shared_settings():
    from nbv.scoring.grid_search import REPLAY_RTOL, replay_difference
    saved = [[1e-3, 2e-3], [0.5, 0.25]]
    assert replay_difference([], []) == 0.0
    assert replay_difference(saved, saved) == 0.0
    jitter = [[1e-3 * (1 + 3e-6), 2e-3], [0.5, 0.25 * (1 - 2e-6)]]       # float32 rounding of a replay: accepted
    assert 2.9e-6 < replay_difference(jitter, saved) < 3.1e-6 < REPLAY_RTOL
    other = [[2e-3, 1e-3], [0.5, 0.25]]                                    # another trajectory's candidates
    assert replay_difference(other, saved) == pytest.approx(1.0)


def test_tune_widened_grid_reuses_the_measured_gains(small_dataset, tiny_checkpoint, tmp_path):
    from nbv.scoring.grid_search import REPLAY_RTOL, parse_search, settings
    common = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
              "--objects", "1", "--budget", "3", "--iou-points", "1000", "--grid", "16"]
    assert run_module("nbv.tune", *common, "--out", str(tmp_path / "a")).returncode == 0
    (first,) = (tmp_path / "a" / "episodes").glob("*.json")
    search = "lambda_s=4,8;lambda_u=0.5,1;lambda_t=2;lambda_d=0.5;lam=0"
    r = run_module("nbv.tune", *common, "--search", search, "--gains-from", str(tmp_path / "a"), "--out", str(tmp_path / "b"))
    assert r.returncode == 0, r.stderr[-3000:]
    a = json.loads(first.read_text())
    b = json.loads((tmp_path / "b" / "episodes" / first.name).read_text())
    grid_a, grid_b = settings(), settings(parse_search(search))
    assert len(grid_b) == 4 and len(b["decisions"]) == 2
    for da, db in zip(a["decisions"], b["decisions"], strict=True):
        assert db["gains"] == da["gains"] and db["step"] == da["step"]
        for j, g in enumerate(grid_b):                  # lambda_s=4, lambda_u=1 is on both grids: recomputed alike
            if g in grid_a:
                assert np.allclose(db["uncertainty"][j], da["uncertainty"][grid_a.index(g)], rtol=REPLAY_RTOL, atol=0)
    result = json.loads((tmp_path / "b" / "tune.json").read_text())
    assert result["gains_from"] == str(tmp_path / "a") and len(result["table"]) == 4
    assert result["measured_not_in_gains_from"] == []
    # a larger set than the earlier search's: its episode reused, the other one measured
    more = [a if a != "1" else "2" for a in common]
    r = run_module("nbv.tune", *more, "--search", search, "--gains-from", str(tmp_path / "a"), "--out", str(tmp_path / "m"))
    assert r.returncode == 0, r.stderr[-3000:]
    assert "1 episodes not there, measured" in r.stdout
    episodes = sorted((tmp_path / "m" / "episodes").glob("*.json"))
    assert len(episodes) == 2 and json.loads((tmp_path / "m" / "tune.json").read_text())["measured_not_in_gains_from"] \
        == [p.stem for p in episodes if p.name != first.name]
    assert [d["gains"] for d in json.loads((tmp_path / "m" / "episodes" / first.name).read_text())["decisions"]] \
        == [d["gains"] for d in json.loads(first.read_text())["decisions"]]
    # an earlier search whose uncertainties do not replay is refused, naming the flag; nothing half-written
    a["decisions"][0]["uncertainty"][grid_a.index(grid_b[1])][0] += 1.0
    first.write_text(json.dumps(a))
    r = run_module("nbv.tune", *common, "--search", search, "--gains-from", str(tmp_path / "a"), "--out", str(tmp_path / "c"))
    assert r.returncode != 0 and "--gains-from" in r.stderr and "replay" in r.stderr and "Traceback" not in r.stderr
    assert "relative" in r.stderr and not (tmp_path / "c" / "tune.json").exists()
    r = run_module("nbv.tune", *common, "--base", "code-3d", "--search", search, "--gains-from", str(tmp_path / "b"),
                   "--out", str(tmp_path / "e"))                           # another base: other uncertainties, refused up front
    assert r.returncode != 0 and "base paper-3d" in r.stderr and "code-3d" in r.stderr and "Traceback" not in r.stderr
    for bad, needle in [("lambda_q=1", "unknown key"), ("lambda_s=a", "numbers"), ("lambda_s=1,1", "distinct")]:
        r = run_module("nbv.tune", *common, "--search", bad, "--out", str(tmp_path / "d"))
        assert r.returncode != 0 and needle in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
