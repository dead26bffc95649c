"""eval.scores: the partial Spearman against a regression of ranks, the measures by hand, the CLI on
a small search."""
import json

import numpy as np
from conftest import run_module
from scipy import stats

from eval.scores import decision_measures, interval, partial_spearman, random_measures


def test_partial_spearman_is_the_correlation_of_rank_residuals():
    rng = np.random.default_rng(3)
    control = rng.normal(size=20)
    score = control + rng.normal(size=20)
    gain = 2 * control + rng.normal(size=20)
    ranks = [stats.rankdata(x) for x in (score, gain, control)]
    design = np.stack([np.ones(20), ranks[2]], 1)
    residual = [r - design @ np.linalg.lstsq(design, r, rcond=None)[0] for r in ranks[:2]]   # less the control
    assert np.isclose(partial_spearman(score, gain, control), np.corrcoef(*residual)[0, 1])
    assert abs(partial_spearman(score, gain, control)) < abs(stats.spearmanr(score, gain).statistic)   # the shared part is gone


def test_measures_by_hand():
    gain = np.array([0.1, 0.4, 0.0, 0.3, 0.2, 0.05])
    d = {"features": np.arange(6)[:, None].tolist(), "search": {"feature_names": ["min_dist"]},
         "true_error": {"view_error": [1, 2, 3, 4, 5, 6], "view_error_surface": [6, 5, 4, 3, 2, 1]}}
    m = decision_measures(np.array([0, 0, 0, 9, 0, np.nan]), d, gain)      # picks the 4th, NaN never picked
    assert np.isclose(m["regret"], 0.4 - 0.3) and m["top5"] == 1.0
    assert np.isclose(m["spearman_error"], stats.spearmanr([0, 0, 0, 9, 0], [1, 2, 3, 4, 5]).statistic)
    m = decision_measures(np.array([0, 0, 9, 0, 0, 0]), d, gain)           # the worst candidate: rank 6 of 6
    assert np.isclose(m["regret"], 0.4) and m["top5"] == 0.0
    r = random_measures(gain)
    assert np.isclose(r["regret"], 0.4 - gain.mean()) and np.isclose(r["top5"], 5 / 6)


def test_interval_averages_each_object_first():
    records = [{"object": "a", "v": 1.0}, {"object": "a", "v": 3.0}, {"object": "b", "v": 10.0}, {"object": "b", "v": np.nan}]
    cell = interval(records, "v")
    assert np.isclose(cell["mean"], (2.0 + 10.0) / 2) and cell["n"] == 3 and cell["lo"] <= cell["mean"] <= cell["hi"]


def test_scores_cli_on_a_small_search(small_dataset, tiny_checkpoint, tmp_path):
    search = "lambda_s=2,4;lambda_u=1,2;lambda_t=4,8;lambda_d=0.5;lam=0,1"   # holds paper-3d and tuned-3d
    common = ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all", "--objects", "2",
              "--budget", "3", "--iou-points", "1000", "--grid", "16", "--search", search]
    r = run_module("nbv.tune", *common, "--out", str(tmp_path / "bare"))
    assert r.returncode == 0, r.stderr[-3000:]
    r = run_module("eval.scores", str(tmp_path / "bare"))
    assert r.returncode != 0 and "--true-error" in r.stderr and "Traceback" not in r.stderr
    r = run_module("nbv.tune", *common, "--ablations", "paper-3d", "--true-error", "--features", "--baselines",
                   "--gains-from", str(tmp_path / "bare"), "--out", str(tmp_path / "full"))
    assert r.returncode == 0, r.stderr[-3000:]
    r = run_module("eval.scores", str(tmp_path / "full"))
    assert r.returncode == 0 and "lowest top-1 regret" in r.stdout, r.stderr[-3000:]
    out = tmp_path / "full" / "scores"
    result = json.loads((out / "scores.json").read_text())
    assert result["decisions"] == 4 and result["steps"] == [2, 3] and (out / "spearman.png").is_file()
    table = result["table"]
    assert {"paper-3d", "tuned-3d", "paper-3d:no-depth", "entropy", "visible_entropy", "hull_excess", "learned scorer",
            "distance to acquired (fvs)", "random", "true view error (GT)"} <= set(table)
    episodes = [json.loads(p.read_text()) for p in sorted((tmp_path / "full" / "episodes").glob("*.json"))]
    decisions = [d for e in episodes for d in e["decisions"]]
    from nbv.scoring.grid_search import grid_index, settings
    from nbv.scoring.uncertainty import PRESETS
    column = grid_index(settings(episodes[0]["grid"]), PRESETS["paper-3d"])
    regret = [max(d["gains"]) - d["gains"][int(np.argmax(d["uncertainty"][column]))] for d in decisions]
    assert np.isclose(table["paper-3d"]["all"]["regret"]["mean"],
                      np.mean([np.mean([r for r, d in zip(regret, decisions, strict=True) if d["object"] == o])
                               for o in sorted({d["object"] for d in decisions})]))
    assert np.allclose([d["ablation"]["full"] for d in decisions], [d["uncertainty"][column] for d in decisions], rtol=1e-6)
    assert table["true view error (GT)"]["all"]["spearman_error"]["mean"] > 0.99   # the bound ranks itself perfectly
