"""The shipped checkpoints load, and their records (checkpoints/cpu3d.json, cpu2d.json,
cpu2d-sequences.json) describe
these files; the shipped view scorers (checkpoints/view-scorer*.json) load.

A checkpoint copied in without its record (or the other way round) fails here: the record's step,
best validation score, supervision, profile and dataset checksum must be the checkpoint's own.
"""
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]  # the project folder


@pytest.mark.parametrize("name, supervision, score", [("cpu3d", "3d", "best_mean_val_iou"),
                                                       ("cpu2d", "2d", "best_mean_val_psnr"),
                                                       ("cpu2d-sequences", "2d", "best_mean_val_psnr")])
def test_shipped_checkpoint_matches_its_record(name, supervision, score):
    import torch

    from model.checkpoint import load_model
    model, state = load_model(ROOT / "checkpoints" / f"{name}.pt")
    record = json.loads((ROOT / "checkpoints" / f"{name}.json").read_text())
    assert state["supervision"] == record["supervision"] == supervision
    assert state["profile"] == record["profile"] == "cpu"
    assert state["step"] == record["step"]
    assert state["best"] == pytest.approx(record[score], rel=1e-9)
    assert state["dataset_checksum"] == record["dataset_checksum"]
    assert model.cfg.colour_head == (supervision == "2d")
    assert all(torch.isfinite(p).all() for p in model.parameters())
    curve_path = record.get("curve", f"checkpoints/{name}_curve.csv").split()[0]   # "PATH (a note)" allowed
    curve = (ROOT / curve_path).read_text().splitlines()
    assert any(line.startswith(f"{record['step']},") for line in curve[1:]), "the record's step is not on its curve"


@pytest.mark.parametrize("name", ["view-scorer", "view-scorer-2d"])
def test_shipped_view_scorers_load_and_record_how_they_were_fitted(name):
    import numpy as np

    from nbv.scoring.scorer import FEATURES, load_scorer
    scorer = load_scorer(ROOT / "checkpoints" / f"{name}.json")
    assert scorer.features == FEATURES and np.isfinite(scorer.weights).all() and np.abs(scorer.weights).max() > 0
    info = scorer.info
    assert info["objective"] == "listwise" and info["train_decisions"] > 0
    assert "test" not in info or info["test"]["decisions"] > 0


@pytest.mark.parametrize("scorer, run", [("checkpoints/view-scorer.json", "nbv-test-3d-scorer"),
                                         ("checkpoints/view-scorer-2d.json", "nbv-test-2d-scorer")])
def test_scorer_digests_are_the_ones_their_test_split_runs_recorded(scorer, run):
    """nbv.run records the scorer's digest (a resumed run must match it): the shipped scorers hash to
    what their reference test-split runs recorded, whatever features were added after them."""
    from nbv.scoring.scorer import load_scorer
    config = json.loads((ROOT / "reference" / run / "config.json").read_text())
    assert load_scorer(ROOT / scorer).digest() == config["scorer"]


@pytest.mark.parametrize("path", ["checkpoints/view-scorer.json", "checkpoints/view-scorer-2d.json"])
def test_view_scorers_refit_from_their_committed_decisions(path):
    """The shipped 3D and 2D scorers are nbv.learn's listwise fits of the decisions they name
    (reference/scorer-decisions-*/, nbv.learn --export files), to their targets: refitting at their
    cross-validated penalties gives their weights."""
    import numpy as np

    from nbv.learn import fit_at, load_decisions
    from nbv.scoring.scorer import load_scorer
    scorer = load_scorer(ROOT / path)
    sources = [ROOT / s for s in scorer.info["train"].split(",")]
    assert all(s.suffix == ".npz" and s.is_file() for s in sources), sources
    data = load_decisions(sources)
    assert len(data["x"]) == scorer.info["train_decisions"]
    info = scorer.info      # the features nbv.learn was given (--features), its objective, target and penalty
    weights = fit_at(data, info["features_used"], info["objective"], scorer.design, info.get("target", "iou"), info["alpha"])
    np.testing.assert_allclose(weights, scorer.weights, atol=1e-9)
