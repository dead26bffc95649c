"""nbv.results.figures: chosen_views.png rebuilds the runs' reconstructions."""

import numpy as np
from conftest import read_csv, run_module


def test_chosen_views_figure_rebuilds_the_runs_reconstructions(small_dataset, tiny_checkpoint, tmp_path, monkeypatch):
    """chosen_views.png re-captures each acquired view at its recorded pose with the run's capture
    seed: rebuilt that way, every episode of the figure's (object, init) gives back the recorded
    IoU to the row's 6 decimals (the run measured it exactly here, --iou-margin 0.5)."""
    from PIL import Image

    from model.checkpoint import load_model
    from nbv.episodes.acquisition import acquire, capture_at
    from nbv.episodes.episode import Episode, base_field_factory
    from nbv.fields.builtin import ModelField
    from nbv.results import figures
    out = tmp_path / "run"
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
                   "--objects", "1", "--inits", "1", "--budget", "3", "--iou-points", "3000", "--grid", "16",
                   "--iou-margin", "0.5", "--policies", "candidate,random", "--threads", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(out / "episodes.csv")
    legend = (out / "chosen_views.txt").read_text()
    assert legend.startswith(f"object {rows[0]['object']}, init 0; rows: candidate, random (each: the acquired view, "
                             "then the reconstruction after it") and legend.rstrip().endswith("columns: steps 1..3")
    width, height = Image.open(out / "chosen_views.png").size
    assert height > width > 300                       # 2 policies x (views, reconstructions) rows, 1 + 3 columns
    model, _ = load_model(tiny_checkpoint)
    ep = Episode(small_dataset / "objects" / rows[0]["object"], 3000)
    for policy in ("candidate", "random"):
        field_ = ModelField(model)
        for row in sorted((x for x in rows if x["policy"] == policy), key=lambda x: int(x["step"])):
            acquire(ep, field_, 0, np.array([float(row[c]) for c in "xyz"]))
            assert round(ep.iou(field_), 6) == float(row["iou"]), (policy, row["step"])
    # what the figure draws in each tile: the capture at the recorded pose, the IoU of the step, and
    # the reconstructions' images, one per distinct reconstruction (the shared first view's once)
    drawn = {}
    with monkeypatch.context() as patch:
        patch.setattr(figures, "_tile_figure", lambda policies, steps, tiles, gt, blank, first, path:
                      drawn.update(policies=policies, steps=steps, tiles=tiles, gt=gt))
        figures.chosen_views_grid(out, small_dataset, base_field_factory(model, None), rows)
    assert drawn["policies"] == ["candidate", "random"] and drawn["steps"] == 3
    for row in rows:
        view, recon, iou = drawn["tiles"][(row["policy"], int(row["step"]))]
        rgb, _, _ = capture_at(ep, 0, np.array([float(row[c]) for c in "xyz"]))
        assert np.array_equal(view, rgb) and iou == float(row["iou"])
    first = {p: drawn["tiles"][(p, 1)][1] for p in ("candidate", "random")}
    assert np.array_equal(first["candidate"], first["random"])                 # the shared first view
    assert not np.array_equal(drawn["tiles"][("random", 1)][1], drawn["tiles"][("random", 3)][1])
    assert drawn["gt"].shape == view.shape and drawn["gt"].std() > 0
    # nbv.report --views draws it again from the run's config.json: the same figure (up to the rounding of
    # another torch thread count in the reconstructions: the run had one thread)
    figure = np.asarray(Image.open(out / "chosen_views.png"), dtype=float)
    (out / "chosen_views.png").unlink()
    r = run_module("nbv.report", str(out), "--views")
    assert r.returncode == 0, r.stderr[-2000:]
    again = np.asarray(Image.open(out / "chosen_views.png"), dtype=float)
    assert again.shape == figure.shape and np.abs(again - figure).mean() < 0.01   # (4e-6 when written)
    r = run_module("nbv.report", str(out), "--views", "--data", str(tmp_path / "nothing"))
    want = f"error: --data {tmp_path / 'nothing'}: no object {rows[0]['object']} (the run's first object)"
    assert r.returncode == 2 and r.stderr.strip() == want
