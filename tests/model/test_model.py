"""Occupancy network: shapes, permutation invariance, overfitting, checkpoints, training CLI."""
import csv
import itertools
import json
import os
import shutil
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import run_module

from common.hashing import stable_seed
from model.checkpoint import (
    FORMAT_VERSION,
    CheckpointError,
    load_model,
    save_checkpoint,
)
from model.config import PROFILES
from model.data import grid_points, load_split, sample_batch
from model.inference import iou, predict_occupancy
from model.losses import occupancy_loss
from model.network import OccupancyNetwork, rotation_to_quaternion
from render import camera

TINY = replace(PROFILES["tiny"][0], resolution=64)


def random_inputs(B=2, K=3, N=50, R=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    images = torch.randint(0, 256, (B, K, R, R, 3), dtype=torch.uint8, generator=g)
    eye = torch.tensor(camera.sphere_positions(B * K, seed), dtype=torch.float32)
    c2w = camera.look_at(eye).reshape(B, K, 4, 4)
    points = (torch.rand(B, N, 3, generator=g) - 0.5) * 0.8
    return images, c2w, points


def test_output_shape_and_range():
    model = OccupancyNetwork(TINY).eval()
    images, c2w, points = random_inputs()
    with torch.no_grad():
        occ = model(images, c2w, points)
    assert occ.shape == (2, 50)
    assert ((occ > 0) & (occ < 1)).all()


@pytest.mark.parametrize("K", [1, 2, 5])
def test_any_number_of_views(K):
    model = OccupancyNetwork(TINY).eval()
    images, c2w, points = random_inputs(K=K)
    with torch.no_grad():
        assert model(images, c2w, points).shape == (2, 50)


def test_permutation_invariance():
    model = OccupancyNetwork(TINY).eval()
    images, c2w, points = random_inputs(K=4)
    perm = torch.tensor([2, 0, 3, 1])
    with torch.no_grad():
        a = model(images, c2w, points)
        b = model(images[:, perm], c2w[:, perm], points)
    assert torch.allclose(a, b, atol=1e-6)
    assert not torch.allclose(a, model(images[:, :3], c2w[:, :3], points), atol=1e-6)  # views matter


def test_quaternion_matches_rotation():
    from scipy.spatial.transform import Rotation
    R = camera.look_at(torch.tensor(camera.sphere_positions(20, 1)))[:, :3, :3]
    q = rotation_to_quaternion(R)
    ref = Rotation.from_matrix(R.numpy()).as_quat()[:, [3, 0, 1, 2]]
    ref *= np.sign(ref[:, :1])
    assert np.allclose(q.numpy(), ref, atol=1e-6)


@pytest.fixture(scope="module")
def hex_nut(tmp_path_factory):
    """One procedural part (part00012 of the default dataset, a hex nut) at 64 px, 6 views."""
    from render.capture import CaptureConfig
    from render.dataset import ObjectSpec, build_object, object_checksum
    root = tmp_path_factory.mktemp("nut")
    meta = build_object(ObjectSpec("part00012", seed=stable_seed("part", 0, 12)), root, 6,
                        CaptureConfig(resolution=64, spp=4))
    assert meta["family"] == "hex_nut"
    entry = {"split": "train", "checksum": object_checksum(meta)}   # (a manifest of the one object)
    (root / "manifest.json").write_text(json.dumps({"objects": {"part00012": entry}, "checksum": "-"}))
    return root


def test_tiny_model_overfits_one_object(hex_nut):
    torch.manual_seed(0)
    objs = load_split(hex_nut, "train", progress=False)
    model = OccupancyNetwork(TINY)
    steps = 800
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        b = sample_batch(objs, rng, 1, 2048, 0.3, int(rng.integers(1, 4)))
        logits = model.occupancy_logits(model.encode_views(b["images"]), b["c2w"], b["points"])
        loss = occupancy_loss(logits, b["labels"], 1.0, 0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
        schedule.step()
    o = objs[0]
    flat = np.random.default_rng(1).integers(0, o.occupancy.size, 30000)
    pred = predict_occupancy(model.eval(), o.rgb[:3], o.c2w[:3], grid_points(flat, o.occupancy.shape[0]))
    score = iou(pred > 0.5, o.occupancy.reshape(-1)[flat])
    assert score > 0.9, score


def test_checkpoint_round_trip(tmp_path):
    model = OccupancyNetwork(TINY).eval()
    save_checkpoint(tmp_path / "c.pt", model, step=7)
    loaded, state = load_model(tmp_path / "c.pt")
    assert state["step"] == 7 and loaded.cfg == model.cfg
    images, c2w, points = random_inputs()
    with torch.no_grad():
        assert torch.equal(model(images, c2w, points), loaded(images, c2w, points))
    raw = torch.load(tmp_path / "c.pt", weights_only=True)  # plain tensors and primitives only
    assert raw["format_version"] == FORMAT_VERSION


def test_bad_checkpoints(tmp_path):
    with pytest.raises(CheckpointError, match="not found"):
        load_model(tmp_path / "missing.pt")
    (tmp_path / "garbage.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable checkpoint"):
        load_model(tmp_path / "garbage.pt")
    torch.save({"hello": 1}, tmp_path / "other.pt")
    with pytest.raises(CheckpointError, match="format_version"):
        load_model(tmp_path / "other.pt")
    model = OccupancyNetwork(TINY)
    save_checkpoint(tmp_path / "future.pt", model)
    state = torch.load(tmp_path / "future.pt", weights_only=True)
    state["format_version"] = 99
    torch.save(state, tmp_path / "future.pt")
    with pytest.raises(CheckpointError, match="format 99"):
        load_model(tmp_path / "future.pt")
    state["format_version"] = FORMAT_VERSION
    state["state_dict"].pop(next(iter(state["state_dict"])))
    torch.save(state, tmp_path / "mismatch.pt")
    with pytest.raises(CheckpointError, match="do not match"):
        load_model(tmp_path / "mismatch.pt")


def read_curve(run: Path) -> list[dict]:
    with open(run / "curve.csv") as f:
        return list(csv.DictReader(f))


TRAIN = ["--profile", "tiny", "--val-split", "all", "--no-progress", "--threads", "1"]


def test_train_resume_continues_exactly(small_dataset, tmp_path):
    full, part = tmp_path / "full", tmp_path / "part"
    a = run_module("model.train", "--data", str(small_dataset), "--out", str(full), "--steps", "40", *TRAIN)
    assert a.returncode == 0, a.stderr
    b = run_module("model.train", "--data", str(small_dataset), "--out", str(part), "--steps", "20", *TRAIN)
    assert b.returncode == 0, b.stderr
    c = run_module("model.train", "--data", str(small_dataset), "--out", str(part), "--steps", "40", "--resume", *TRAIN)
    assert c.returncode == 0, c.stderr
    sa, sc = torch.load(full / "last.pt", weights_only=True), torch.load(part / "last.pt", weights_only=True)
    assert sa["step"] == sc["step"] == 40
    for k in sa["state_dict"]:
        assert torch.allclose(sa["state_dict"][k].float(), sc["state_dict"][k].float(), atol=1e-5), k
    info = json.loads((full / "train.json").read_text())
    assert info["dataset_checksum"] == json.loads((small_dataset / "manifest.json").read_text())["checksum"]


def test_train_bad_input(small_dataset, tmp_path):
    r = run_module("model.train", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o"), *TRAIN)
    assert r.returncode != 0 and "no manifest.json" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()   # a wrong --data leaves no output folder behind
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "o2"), "--resume", *TRAIN)
    assert r.returncode != 0 and "--resume" in r.stderr and "Traceback" not in r.stderr


def test_train_init_starts_from_a_checkpoint(small_dataset, tmp_path):
    """--init: the weights of a checkpoint, trained further (one Adam step moves each weight by ~lr)."""
    a = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "a"), "--steps", "20", *TRAIN)
    assert a.returncode == 0, a.stderr
    b = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "b"), "--steps", "1",
                   "--init", str(tmp_path / "a" / "last.pt"), "--seed", "1", "--patience", "3", *TRAIN)
    assert b.returncode == 0, b.stderr
    c = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "c"), "--steps", "1", "--seed", "1",
                   *TRAIN)
    assert c.returncode == 0, c.stderr
    wa, wb, wc = (torch.load(tmp_path / r / "last.pt", weights_only=True)["state_dict"] for r in "abc")
    b_json = json.loads((tmp_path / "b" / "train.json").read_text())
    lr = b_json["train_config"]["lr"]
    assert max((wa[k].float() - wb[k].float()).abs().max().item() for k in wa) < 3 * lr
    assert max((wa[k].float() - wc[k].float()).abs().max().item() for k in wa) > 10 * lr   # without --init: far off
    info = b_json["init"]
    assert info["step"] == 20 and len(info["sha256"]) == 64
    assert b_json["train_config"]["patience"] == 3   # --patience overrides the profile's early stopping
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "d"), "--supervision", "2d",
                   "--init", str(tmp_path / "a" / "last.pt"), *TRAIN)
    assert r.returncode != 0 and "--init" in r.stderr and "3d checkpoint" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "d").exists()          # refused before --out is made
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "e"), "--profile", "cpu",
                   "--init", str(tmp_path / "a" / "last.pt"), "--val-split", "all", "--no-progress", "--threads", "1")
    assert r.returncode != 0 and "model config differs" in r.stderr and "Traceback" not in r.stderr
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "f"),
                   "--init", str(tmp_path / "nope.pt"), *TRAIN)
    assert r.returncode != 0 and "--init" in r.stderr and "not found" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "f").exists()


def test_train_colour_only_gives_a_3d_checkpoint_a_colour_head_and_freezes_the_rest(small_dataset, tmp_path):
    """--colour-only: every weight of the 3D --init but the new colour head stays as it was (bit for bit), the
    head trains from renderings, the checkpoint says 3d+colour, and a resumed run keeps the occupancy frozen."""
    from model.checkpoint import load_model
    a = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "a"), "--steps", "20", *TRAIN)
    assert a.returncode == 0, a.stderr
    init = str(tmp_path / "a" / "last.pt")
    colour = ["--supervision", "2d", "--colour-only", "--val-every", "5", *TRAIN]
    b = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "b"), "--steps", "5",
                   "--init", init, *colour)
    assert b.returncode == 0, b.stderr[-2000:]
    w5 = torch.load(tmp_path / "b" / "last.pt", weights_only=True)["state_dict"]
    c = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "b"), "--steps", "10",
                   "--resume", *colour)
    assert c.returncode == 0, c.stderr[-2000:]
    w3, wb = (torch.load(p, weights_only=True) for p in (tmp_path / "a" / "last.pt", tmp_path / "b" / "last.pt"))
    assert wb["supervision"] == "3d+colour" and wb["step"] == 10
    heads = [k for k in wb["state_dict"] if k.startswith("colour_head.")]
    assert heads and set(wb["state_dict"]) - set(heads) == set(w3["state_dict"])
    for k, v in w3["state_dict"].items():
        assert torch.equal(v, wb["state_dict"][k]), k
    model, state = load_model(tmp_path / "b" / "best.pt")
    assert model.cfg.colour_head and state["supervision"] == "3d+colour"
    assert max((wb["state_dict"][k] - w5[k]).abs().max().item() for k in heads) > 0   # the head trained on
    info = json.loads((tmp_path / "b" / "train.json").read_text())["init"]
    assert info["colour_only"] and info["step"] == 20
    # without --colour-only a 3D init is refused
    for extra, message in ((["--init", init, "--supervision", "2d"], "--init"),
                           (["--colour-only", "--supervision", "2d"], "--colour-only: needs"),
                           (["--colour-only", "--init", init], "--colour-only: needs"),
                           (["--colour-only", "--supervision", "2d", "--init", str(tmp_path / "b" / "last.pt")],
                            "needs a 3d one")):
        r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "x"), *extra, *TRAIN)
        assert r.returncode != 0 and message in r.stderr and "Traceback" not in r.stderr, (extra, r.stderr[-500:])


def test_torchrun_two_processes(small_dataset, tmp_path):
    """DDP with gloo on 2 CPU processes trains and its loss falls like the single-process run; a
    time limit ends both ranks together."""
    import subprocess
    import sys

    from conftest import ROOT
    out = tmp_path / "ddp"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}


    def torchrun(*args, timeout=600):
        def once():
            return subprocess.run([sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
                                   # the OS picks a free port: a fixed one can be taken by another run (EADDRINUSE)
                                   "--rdzv-backend", "c10d", "--rdzv-endpoint", "localhost:0", "--nnodes", "1",
                                   "-m", "model.train", "--data", str(small_dataset), *args, *TRAIN],
                                  cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
        r = once()
        if r.returncode != 0 and "(SIGABRT)" in r.stderr:
            # A rank aborted inside gloo's C++ threads twice in about 40 runs of this test,
            # never when run alone since; one more try, said out loud, and the second must pass.
            warnings.warn("torchrun: a rank died of SIGABRT; ran again. Its output:\n" + r.stderr[:4000], stacklevel=1)
            shutil.rmtree(args[args.index("--out") + 1], ignore_errors=True)
            r = once()
        return r
    r = torchrun("--out", str(out), "--steps", "60", "--val-every", "20")
    # (the ranks' own messages come before torchrun's summary of a failure: both are shown)
    assert r.returncode == 0, r.stderr[:4000] + "\n...\n" + r.stderr[-1500:]
    # a time limit stops both ranks at the same step (each rank's own clock had them part ways:
    # rank 1, which loads no validation objects, ran out of time first and the two hung in different collectives)
    r = torchrun("--out", str(tmp_path / "ddp-timed"), "--steps", "100000", "--val-every", "1000", "--max-minutes", "0.05",
                 timeout=240)
    assert r.returncode == 0 and "time limit (0.05 min)" in r.stdout, r.stderr[:4000] + "\n...\n" + r.stderr[-1500:]
    single = tmp_path / "single"
    s = run_module("model.train", "--data", str(small_dataset), "--out", str(single), "--steps", "60", "--val-every", "20",
                   *TRAIN)
    assert s.returncode == 0, s.stderr
    info = json.loads((out / "train.json").read_text())
    assert info["world_size"] == 2
    for run in (out, single):
        hist = json.loads(torch.load(run / "last.pt", weights_only=True)["history"])
        losses = [h["loss"] for h in hist]
        assert len(losses) == 3 and losses[-1] < losses[0], (run, losses)


def test_learning_rate_decay_window():
    from model.config import TrainConfig
    from model.train import learning_rate
    cfg = TrainConfig(lr=1e-3, lr_decay_start=100, lr_decay_end=200, lr_final=0.05)
    lrs = [learning_rate(cfg, s) for s in range(0, 260)]
    assert lrs[0] == lrs[100] == 1e-3 and lrs[200] == lrs[259] == pytest.approx(5e-5)
    assert lrs[150] == pytest.approx(1e-3 * (0.05 + 0.95 * 0.5))        # half way down the cosine
    assert all(a >= b for a, b in itertools.pairwise(lrs))
    assert learning_rate(TrainConfig(lr=1e-3), 10 ** 6) == 1e-3         # no window: constant


def test_train_lr_decay_resumes_exactly_and_is_logged(small_dataset, tmp_path):
    full, part = tmp_path / "full", tmp_path / "part"
    decay = ["--lr-decay", "10:30", "--val-every", "10"]
    a = run_module("model.train", "--data", str(small_dataset), "--out", str(full), "--steps", "40", *decay, *TRAIN)
    assert a.returncode == 0, a.stderr
    b = run_module("model.train", "--data", str(small_dataset), "--out", str(part), "--steps", "20", *decay, *TRAIN)
    c = run_module("model.train", "--data", str(small_dataset), "--out", str(part), "--steps", "40", "--resume", *decay,
                   *TRAIN)
    assert b.returncode == 0 and c.returncode == 0, b.stderr + c.stderr
    sa, sc = torch.load(full / "last.pt", weights_only=True), torch.load(part / "last.pt", weights_only=True)
    for k in sa["state_dict"]:
        assert torch.allclose(sa["state_dict"][k].float(), sc["state_dict"][k].float(), atol=1e-5), k
    lr = json.loads((full / "train.json").read_text())["train_config"]["lr"]
    lrs = [float(r["lr"]) for r in read_curve(full)]                  # steps 10, 20, 30, 40
    assert lrs[0] == pytest.approx(lr) and lrs[3] == pytest.approx(0.05 * lr) and lrs[0] > lrs[1] > lrs[2] > lrs[3]
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "x"), "--lr-decay", "9:3", *TRAIN)
    assert r.returncode != 0 and "--lr-decay" in r.stderr and "Traceback" not in r.stderr
    low = tmp_path / "low"   # --lr overrides the profile's peak rate; the decay window scales with it
    d = run_module("model.train", "--data", str(small_dataset), "--out", str(low), "--steps", "20", "--lr", "2.5e-4",
                   *decay, *TRAIN)
    assert d.returncode == 0, d.stderr
    assert json.loads((low / "train.json").read_text())["train_config"]["lr"] == 2.5e-4 != lr
    assert [float(r["lr"]) for r in read_curve(low)] == pytest.approx([v * 2.5e-4 / lr for v in lrs[:2]])
    for bad in ("0", "-1e-3", "fast"):
        r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "y"), "--lr", bad, *TRAIN)
        assert r.returncode != 0 and "--lr" in r.stderr and "Traceback" not in r.stderr


def test_train_extra_data_adds_every_object_of_another_dataset(small_dataset, tmp_path):
    """--extra-data: all objects of a second dataset (another generator seed) join the training
    objects; a copy of --data, a set passed twice, or a dataset captured with other settings, is
    refused in one line."""
    from conftest import SMALL_BUILD
    extra = tmp_path / "extra"
    built = run_module("render.build_abc", "--out", str(extra), *SMALL_BUILD[2:], "--objects", "2", "--seed", "7")
    assert built.returncode == 0, built.stderr
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "a"), "--steps", "2",
                   "--extra-data", str(extra), *TRAIN)
    assert r.returncode == 0, r.stderr
    info = json.loads((tmp_path / "a" / "train.json").read_text())
    manifest = json.loads((small_dataset / "manifest.json").read_text())
    n_train = sum(o["split"] == "train" for o in manifest["objects"].values())
    assert info["train_objects"] == n_train + 2
    assert info["extra_data"] == [{"dataset": str(extra), "objects": 2,
                                   "checksum": json.loads((extra / "manifest.json").read_text())["checksum"]}]
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "a"), "--steps", "4",
                   "--resume", *TRAIN)   # resuming without the extra objects would silently train on fewer
    assert r.returncode != 0 and "--resume" in r.stderr and "--extra-data" in r.stderr and "Traceback" not in r.stderr
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "a"), "--steps", "4",
                   "--resume", "--extra-data", str(extra), *TRAIN)
    assert r.returncode == 0, r.stderr
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "b"),
                   "--extra-data", str(small_dataset), *TRAIN)
    assert r.returncode != 0 and "--extra-data" in r.stderr and "objects of --data" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "b" / "last.pt").exists()
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "b"),
                   "--extra-data", str(extra), "--extra-data", str(extra), *TRAIN)   # the same set twice
    assert r.returncode != 0 and f"also in --extra-data {extra}" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "b" / "last.pt").exists()
    other = tmp_path / "other"
    other.mkdir()
    m = json.loads((extra / "manifest.json").read_text())
    m["config"]["capture"]["spp"] = 64
    (other / "manifest.json").write_text(json.dumps(m))
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "c"),
                   "--extra-data", str(other), *TRAIN)
    assert r.returncode != 0 and "other settings" in r.stderr and "spp" in r.stderr and "Traceback" not in r.stderr
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "d"),
                   "--extra-data", str(tmp_path / "nope"), *TRAIN)
    assert r.returncode != 0 and "no manifest.json" in r.stderr and "Traceback" not in r.stderr
