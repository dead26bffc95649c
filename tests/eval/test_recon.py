"""eval.recon end to end on the small dataset with an untrained tiny checkpoint."""
import json
from dataclasses import replace

import pytest
import torch
from conftest import run_module


def test_recon_writes_complete_results(small_dataset, tmp_path):
    from model.checkpoint import save_checkpoint
    from model.config import PROFILES
    from model.network import OccupancyNetwork
    torch.manual_seed(0)
    ckpt = tmp_path / "tiny.pt"
    save_checkpoint(ckpt, OccupancyNetwork(replace(PROFILES["tiny"][0], resolution=64)), step=0)
    out = tmp_path / "recon"
    r = run_module("eval.recon", "--data", str(small_dataset), "--checkpoint", str(ckpt), "--split", "all",
                   "--out", str(out), "--points", "3000", "--max-views", "3", "--mc-resolution", "16", "--meshes", "1",
                   fresh=True)   # one real command line end to end (the others run in-process: conftest.run_module)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads((out / "recon.json").read_text())
    for method in ("model", "visual_hull"):
        for k in ("1", "2", "3"):
            assert res[method][k]["n"] == 3 and 0 <= res[method][k]["iou_worst"] <= res[method][k]["iou_mean"] <= 1
    # the visual hull only carves: more masks never add volume, so its IoU here must be > 0
    assert res["visual_hull"]["3"]["iou_mean"] > 0
    for name in ("recon.csv", "iou_vs_k.png", "grid.png"):
        assert (out / name).is_file()
    assert not list(tmp_path.glob("recon.partial-*")), "no half-written output may remain"
    bad = run_module("eval.recon", "--data", str(small_dataset), "--checkpoint", str(tmp_path / "nope.pt"),
                     "--out", str(tmp_path / "r2"))
    assert bad.returncode != 0 and "not found" in bad.stderr and "Traceback" not in bad.stderr


def test_recon_reports_held_out_families_apart(small_dataset, tiny_checkpoint, tmp_path):
    from conftest import read_csv
    manifest = json.loads((small_dataset / "manifest.json").read_text())
    families = sorted({o["family"] for o in manifest["objects"].values()})
    held = families[0]
    out = tmp_path / "recon"
    r = run_module("eval.recon", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
                   "--out", str(out), "--points", "1000", "--max-views", "2", "--meshes", "0", "--holdout-families", held)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads((out / "recon.json").read_text())
    n_held = sum(o["family"] == held for o in manifest["objects"].values())
    groups = res["by_family"]
    assert groups["held-out families"]["objects"] == n_held
    assert groups.get("other families", {"objects": 0})["objects"] == len(manifest["objects"]) - n_held
    rows = read_csv(out / "recon.csv")
    held_ious = [float(x["iou"]) for x in rows if x["family"] == held and x["method"] == "model" and x["k"] == "1"]
    assert groups["held-out families"]["model"]["1"]["iou_mean"] == pytest.approx(sum(held_ious) / len(held_ious))
    assert f"held-out families ({held}):" in r.stdout
