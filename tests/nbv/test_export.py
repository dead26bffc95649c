"""nbv.export: the acquired views as dataset folders, checked by rebuilding the recorded IoUs."""
import json
import shutil

import numpy as np
import torch
from conftest import read_csv, run_module


def test_export_writes_the_views_the_episodes_acquired(small_dataset, tiny_checkpoint, tmp_path):
    """nbv.export: each episode's folder opens with the dataset's own reader; its cameras are the
    recorded poses, its masks and depths agree, and its images are the ones the run acquired (fed
    to a fresh reconstruction in order they give back every recorded IoU to 6 decimals); one
    reconstruction mesh per step, the ground-truth mesh copied; a re-run skips what is complete and
    redoes an episode whose export was cut off; bad selections are one-line errors."""
    import trimesh

    from model.checkpoint import load_model
    from nbv.episodes.episode import Episode
    from nbv.fields.builtin import ModelField
    from render import camera
    from render.dataset import load_views
    out, exp = tmp_path / "run", tmp_path / "export"
    r = run_module("nbv.run", "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
                   "--objects", "1", "--inits", "1", "--budget", "3", "--iou-points", "3000", "--grid", "16",
                   "--iou-margin", "0.5", "--policies", "candidate,random", "--threads", "1", "--out", str(out))
    assert r.returncode == 0, r.stderr[-3000:]
    r = run_module("nbv.export", str(out), "--out", str(exp), "--meshes", "--mesh-resolution", "16")
    assert r.returncode == 0, r.stderr[-3000:]
    rows = read_csv(out / "episodes.csv")
    oid = rows[0]["object"]
    model, _ = load_model(tiny_checkpoint)
    ep = Episode(small_dataset / "objects" / oid, 3000)
    for policy in ("candidate", "random"):
        folder = exp / oid / f"init0-{policy}"
        mine = sorted((x for x in rows if x["policy"] == policy), key=lambda x: int(x["step"]))
        views = load_views(folder)
        assert len(views["rgb"]) == len(mine) == 3
        field_ = ModelField(model)
        for k, row in enumerate(mine):
            pos = np.array([float(row[c]) for c in "xyz"])
            assert np.allclose(views["c2w"][k], camera.look_at(torch.as_tensor(pos)).numpy(), atol=1e-6)
            assert views["mask"][k].any() and np.array_equal(views["depth"][k] > 0, views["mask"][k])
            field_.add_view(views["rgb"][k], views["mask"][k], views["c2w"][k])
            assert round(ep.iou(field_), 6) == float(row["iou"]), (policy, row["step"])
            mesh = trimesh.load(folder / "recon" / f"step{k + 1}.ply")
            assert len(mesh.faces) > 0 and np.abs(mesh.vertices).max() <= 0.5 + 1e-6
        frames = json.loads((folder / "transforms.json").read_text())["frames"]
        assert [f["iou"] for f in frames] == [float(x["iou"]) for x in mine] and [f["step"] for f in frames] == [1, 2, 3]
    assert (exp / oid / "ground_truth.ply").read_bytes() == (small_dataset / "objects" / oid / "mesh.ply").read_bytes()
    index = read_csv(exp / "episodes.csv")
    assert sorted(x["policy"] for x in index) == ["candidate", "random"] and all(x["meshes"] == "True" for x in index)
    # a re-run skips complete episodes; an export cut off (its .partial left, its folder missing) is redone
    kept = (exp / oid / "init0-random" / "rgb" / "step2.png").stat().st_mtime_ns
    shutil.rmtree(exp / oid / "init0-candidate")
    (exp / oid / ".partial-init0-candidate" / "rgb").mkdir(parents=True)
    r = run_module("nbv.export", str(out), "--out", str(exp), "--meshes", "--mesh-resolution", "16")
    assert r.returncode == 0 and "2 episodes (1 already exported)" in r.stdout, r.stdout + r.stderr[-2000:]
    assert (exp / oid / "init0-random" / "rgb" / "step2.png").stat().st_mtime_ns == kept
    assert len(load_views(exp / oid / "init0-candidate")["rgb"]) == 3 and not list((exp / oid).glob(".partial*"))
    for extra, needle in ((["--policies", "bogus"], "--policies: bogus not in the run"),
                          (["--objects", "nope"], "--objects: nope not in the run"),
                          (["--inits", "x"], "--inits x: not comma-separated integers")):
        r = run_module("nbv.export", str(out), "--out", str(tmp_path / "e2"), *extra)
        assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    r = run_module("nbv.export", str(tmp_path), "--out", str(tmp_path / "e2"))
    assert r.returncode == 2 and "no episodes.csv" in r.stderr
    assert not (tmp_path / "e2").exists()                    # nothing written on a bad selection
