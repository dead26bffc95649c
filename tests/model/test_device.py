"""Where the network runs (``--device``): the choice of device, one-line errors, and that training and
inference keep every tensor on the model's device.

CI has no GPU, so the device paths are checked on PyTorch's ``meta`` device: a
tensor there has a shape and no data, and an operation that mixes it with a CPU tensor (an addition,
a concatenation, a feature lookup) raises, as it would with a GPU tensor. A tensor left on the CPU
by the training step or the inference helpers therefore fails these tests. (Matrix products of meta
and CPU tensors do not raise, so the check is not complete; ``benchmarks/device_check.py`` is the real
one, for a machine with a GPU.)
"""
import argparse
import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from conftest import run_module

from model.config import PROFILES, TRAIN_2D
from model.data import load_split, sample_batch, sample_ray_batch
from model.device import DeviceError, device_arg, resolve_device, to_device
from model.inference import occupancy_probabilities, rendered_colours
from model.losses import LogitsModule, RenderModule, batch_loss
from model.network import OccupancyNetwork

META = torch.device("meta")


def test_device_names_resolve_and_a_missing_gpu_is_named(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == resolve_device("cpu") == torch.device("cpu")
    for name in ("cuda", "cuda:0"):
        with pytest.raises(DeviceError, match=f"^--device {name}: torch .*use --device cpu or auto$"):
            resolve_device(name)
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    monkeypatch.setenv("LOCAL_RANK", "1")               # what torchrun sets for its second process
    assert resolve_device("auto") == resolve_device("cuda") == torch.device("cuda", 1)
    assert resolve_device("cuda:0") == torch.device("cuda", 0)
    assert resolve_device("cpu") == torch.device("cpu")
    with pytest.raises(DeviceError, match="GPU 3 asked for, 2 visible"):
        resolve_device("cuda:3")
    for good in ("auto", "cpu", "cuda", "cuda:12"):
        assert device_arg(good) == good
    for bad in ("gpu", "cuda:", "cuda:x", "CPU"):
        with pytest.raises(argparse.ArgumentTypeError):
            device_arg(bad)


@pytest.mark.skipif(torch.cuda.is_available(), reason="a GPU is visible: --device cuda is valid here")
def test_cuda_without_a_gpu_is_a_one_line_error_that_writes_nothing(small_dataset, tiny_checkpoint, tmp_path):
    for module, args in (("model.train", ["--data", str(small_dataset), "--profile", "tiny", "--steps", "1"]),
                         ("eval.recon", ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all"]),
                         ("nbv.run", ["--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint), "--split", "all",
                                      "--objects", "1", "--inits", "1", "--budget", "2"])):
        out = tmp_path / module
        r = run_module(module, *args, "--out", str(out), "--device", "cuda")
        assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "--device cuda:" in lines[0] and "built without CUDA" in lines[0], r.stderr
        assert not out.exists() and not list(tmp_path.glob(f"{module}.partial-*"))
        r = run_module(module, *args, "--out", str(out), "--device", "gpu")
        assert r.returncode == 2 and "argument --device: unknown device 'gpu'" in r.stderr


def test_training_records_its_device(small_dataset, tmp_path):
    r = run_module("model.train", "--data", str(small_dataset), "--out", str(tmp_path / "run"), "--profile", "tiny",
                   "--steps", "2", "--val-split", "all", "--no-progress", "--threads", "1")
    assert r.returncode == 0, r.stderr
    recorded = json.loads((tmp_path / "run" / "train.json").read_text())["device"]
    if torch.cuda.is_available():          # "cuda:0 (NVIDIA ...)": the GPU auto picks, by its name
        assert recorded == f"cuda:0 ({torch.cuda.get_device_name(0)})"
    else:                                  # the CPU wheel of these machines
        assert recorded == "cpu"


@pytest.fixture(scope="module")
def objects(small_dataset):
    return load_split(small_dataset, "all", progress=False)


@pytest.mark.parametrize("two_d", [False, True], ids=["3d", "2d"])
def test_a_training_step_stays_on_the_models_device(objects, two_d):
    """The training loop's own loss (``batch_loss``) on batches moved by ``to_device``: the loss and
    every gradient end up on the model's device, and no operation on the way meets a CPU tensor."""
    mcfg, tcfg = PROFILES["tiny"]
    mcfg = replace(mcfg, resolution=int(objects[0].rgb.shape[1]), colour_head=two_d)
    if two_d:
        tcfg = replace(tcfg, **{**TRAIN_2D["tiny"], "rays_per_object": 16, "ray_samples": 8, "mask_weight": 0.1})
    rng = np.random.default_rng(0)
    batch = (sample_ray_batch(objects, rng, 2, tcfg.rays_per_object, 2) if two_d else
             sample_batch(objects, rng, 2, 64, tcfg.surface_fraction, 2))
    torch.manual_seed(0)
    net = OccupancyNetwork(mcfg)
    on_cpu = batch_loss(RenderModule(net, tcfg.ray_samples) if two_d else LogitsModule(net), batch, two_d, tcfg)
    assert on_cpu.device.type == "cpu" and torch.isfinite(on_cpu)
    net.to(META)
    module = RenderModule(net, tcfg.ray_samples) if two_d else LogitsModule(net)
    moved = to_device(batch, META)
    assert {v.device.type for v in moved.values()} == {"meta"} and {v.device.type for v in batch.values()} == {"cpu"}
    loss = batch_loss(module, moved, two_d, tcfg)
    assert loss.device == META and loss.shape == on_cpu.shape
    loss.backward()
    grads = [p.grad for p in net.parameters() if p.requires_grad]
    assert grads and all(g is not None and g.device == META for g in grads)


def test_inference_runs_on_the_models_device(objects, monkeypatch):
    """Validation's and eval.recon's helpers take numpy inputs and run where the model is. (The
    rendering asks the network only at the in-cube samples, a boolean selection, whose size a meta
    tensor cannot know: there PyTorch takes every sample as selected.)"""
    import torch.fx.experimental._config as fx_config
    monkeypatch.setattr(fx_config, "meta_nonzero_assume_all_nonzero", True)
    o = objects[0]
    mcfg = replace(PROFILES["tiny"][0], resolution=int(o.rgb.shape[1]), colour_head=True)
    net = OccupancyNetwork(mcfg).eval()
    points = np.random.default_rng(1).uniform(-0.4, 0.4, (300, 3)).astype(np.float32)
    on_cpu = occupancy_probabilities(net, o.rgb[:2], o.c2w[:2], points, chunk=128)
    colours_cpu = rendered_colours(net, o.rgb[:2], o.c2w[:2], o.c2w[2], np.arange(40), samples=8, chunk=16)
    net.to(META)
    occ = occupancy_probabilities(net, o.rgb[:2], o.c2w[:2], points, chunk=128)
    colours = rendered_colours(net, o.rgb[:2], o.c2w[:2], o.c2w[2], np.arange(40), samples=8, chunk=16)
    whole = rendered_colours(net, o.rgb[:2], o.c2w[:2], o.c2w[2], None, samples=4, chunk=1024)
    assert occ.device == colours.device == whole.device == META
    assert occ.shape == on_cpu.shape == (300,) and colours.shape == colours_cpu.shape == (40, 3)
    assert whole.shape == (o.rgb.shape[1] ** 2, 3)


def test_the_nbv_field_runs_the_network_where_the_model_is(objects):
    """nbv's ModelField with the model on the meta device and the caller's points on the CPU: the
    views are encoded there and every query gets as far as copying its answer back to the CPU (the
    one step a meta tensor cannot do: it has no data). A point set, camera or index left on the CPU
    would have failed earlier, with a device mismatch."""
    from nbv.fields.builtin import CachedField, ModelField
    o = objects[0]
    net = OccupancyNetwork(replace(PROFILES["tiny"][0], resolution=int(o.rgb.shape[1]), colour_head=True)).to(META)
    field_ = ModelField(net)
    for k in range(2):
        field_.add_view(o.rgb[k], o.mask[k], o.c2w[k])
    assert all(m.device == META for maps in field_._maps for m in maps)
    points = torch.rand(300, 3) * 0.8 - 0.4
    queries = {"kept features": lambda: field_.occupancy_fixed("all", points),
               "kept features, some rows": lambda: field_.occupancy_fixed("some", points, torch.arange(0, 300, 7)),
               "pooled features": lambda: field_.pooled_fixed("pooled", points),
               "direct": lambda: field_.occupancy(points),
               "direct, differentiable": lambda: field_.occupancy(points.clone().requires_grad_()),
               "2D pixels": lambda: field_.render_pixels_fixed("pixels", o.c2w[2], np.arange(30), samples=8),
               "grid": lambda: CachedField(field_, 8).grid()}
    for query in queries.values():
        with pytest.raises(NotImplementedError, match="Cannot copy out of meta tensor"):
            query()
