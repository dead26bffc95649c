"""Train the occupancy network: ``python -m model.train --data DIR --supervision 3d --profile cpu --out RUN``.

``--supervision 3d`` trains occupancy from the GT grid (BCE + soft IoU); ``--supervision 2d`` trains
occupancy and colour from renderings only: rays through random pixels of a separate target view,
rendered with alpha = occupancy over a white background, MSE to the Mitsuba capture (``--mask-loss``
adds a BCE term of the rendered silhouette to the exact mask; off by default).

Writes RUN/best.pt (best mean validation IoU over K = 1..5; mean PSNR for 2D), RUN/last.pt (resumable: optimizer and
RNG state), RUN/curve.csv, RUN/tb (TensorBoard) and RUN/train.json (command, dataset checksum; "stop" says how it ended).
Under ``torchrun --nproc_per_node N`` it trains with DistributedDataParallel (gloo on CPU, nccl
on GPUs); each rank draws its own batches, gradients are averaged. ``--device`` (default auto: a GPU
when torch sees one, ``model.device``) says where the network trains; the batches are drawn on the
CPU and moved there, and checkpoints hold CPU tensors wherever it trained.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from common.cli import claim_output_folder, command, fail, positive_float, positive_int
from common.faults import fault_point
from common.files import FileError
from common.hashing import sha256, stable_seed
from model.checkpoint import CheckpointError, read_checkpoint, save_checkpoint
from model.config import PROFILES, TRAIN_2D, config_to_dict
from model.data import grid_points, load_sequence_split, load_split, sample_batch, sample_ray_batch
from model.device import DEVICE_HELP, describe, device_arg, resolve_or_fail, to_device
from model.inference import iou, predict_occupancy, render_pixels
from model.losses import LogitsModule, RenderModule, batch_loss
from model.network import OccupancyNetwork
from model.records import read_train_record, write_train_record
from model.render2d import psnr
from render.dataset import read_manifest
from render.sequences import sequences_checksum, sequences_of_split


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m model.train", description=__doc__.splitlines()[0])
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--data", type=Path, help="dataset folder (python -m render.build_abc)")
    source.add_argument("--sequences", type=Path,
                        help="2D only: recorded posed sequences (CO3D v2 or transforms.json, normalised by "
                             "render.sequences; python -m render.build_sequences) in place of --data: every frame of "
                             "the train split's sequences is a view, the val split validates (PSNR)")
    p.add_argument("--supervision", choices=("3d", "2d"), default="3d")
    p.add_argument("--profile", choices=sorted(PROFILES), default="cpu")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    p.add_argument("--init", type=Path, metavar="CKPT",
                   help="start from the weights of CKPT (same profile and supervision; a fresh optimizer, steps from 0): "
                        "train a shipped checkpoint further")
    p.add_argument("--steps", type=positive_int, help="override the profile's max_steps")
    p.add_argument("--max-minutes", type=float, help="override the profile's wall-clock limit")
    p.add_argument("--val-every", type=positive_int, help="override the profile's validation interval")
    p.add_argument("--patience", type=positive_int,
                   help="override the profile's early stopping: validations without improvement before stopping")
    p.add_argument("--train-objects", type=positive_int, help="use only the first N training objects")
    p.add_argument("--extra-data", type=Path, action="append", default=[], metavar="DIR",
                   help="another dataset (repeatable) all of whose objects are added to the training objects, e.g. "
                        "parts generated with another --seed; captured with the same settings as --data")
    p.add_argument("--val-split", default="val", help="split used for validation (default val)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=positive_int, help="torch CPU threads")
    p.add_argument("--device", type=device_arg, default="auto", help=DEVICE_HELP)
    p.add_argument("--mask-loss", type=float, nargs="?", const=0.1, default=None, metavar="W",
                   help="2D only: add W * BCE(rendered silhouette, exact mask) (default W 0.1; off unless given)")
    p.add_argument("--lr", type=positive_float,
                   help="override the profile's (peak) learning rate, e.g. a lower one to train an --init checkpoint further")
    p.add_argument("--lr-decay", type=decay_window, metavar="START:END",
                   help="cosine decay of the learning rate to 5%% between these steps (also when resuming a run)")
    p.add_argument("--colour-only", action="store_true",
                   help="2D only: give the 3D checkpoint --init a colour head and train only that head from renderings, "
                        "its occupancy frozen (a 3D model that renders its own guess of a view; recorded as supervision "
                        "'3d+colour')")
    p.add_argument("--silhouette-input", action="store_true",
                   help="the views' exact masks as network inputs: per view the mask and signed boundary distance at "
                        "the point's projection, over the views the soft and hard visual hull (recorded in the checkpoint)")
    p.add_argument("--view-space", action="store_true",
                   help="no world-frame inputs (the point's world position, the camera code): the decoder sees only the "
                        "point in each view's own frame and what the view shows there (pixelNeRF)")
    p.add_argument("--random-rotation", action="store_true",
                   help="turn each training object with its cameras by a random rotation, so orientation is no prior")
    p.add_argument("--dry-run", action="store_true",
                   help="write nothing: time a few training steps on the first training objects, then print the steps "
                        "still to run (a --resume goes on from OUT/last.pt) and the hours they will take here")
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


DRY_RUN_STEPS = 6      # timed after one warm-up step
DRY_RUN_OBJECTS = 4    # the training objects a dry run loads


def dry_run(args, model_cfg, train_cfg, two_d: bool, device) -> int:
    """``--dry-run``: the cost of the run, from DRY_RUN_STEPS timed steps on the first DRY_RUN_OBJECTS
    training objects; nothing is written."""
    objs = (load_sequence_split(args.sequences, "train", DRY_RUN_OBJECTS, progress=False) if args.sequences
            else load_split(args.data, "train", DRY_RUN_OBJECTS, progress=False))
    model = OccupancyNetwork(replace(model_cfg, resolution=int(objs[0].rgb.shape[1]))).to(device)
    module = (RenderModule(model, train_cfg.ray_samples) if two_d else LogitsModule(model)).train()
    opt = torch.optim.Adam(model.parameters(), lr=train_cfg.lr)
    rng = np.random.default_rng(0)
    times = []
    for k in range(DRY_RUN_STEPS + 1):
        t0 = time.perf_counter()
        views = train_cfg.max_views if k % 2 else 1 + k % train_cfg.max_views   # a spread of K, as training draws
        batch = draw_batch(objs, rng, train_cfg, two_d, views)
        loss = batch_loss(module, to_device(batch, device), two_d, train_cfg)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        times.append(time.perf_counter() - t0)
    done = 0
    if args.resume and (args.out / "last.pt").is_file():
        try:
            done = int(read_checkpoint(args.out / "last.pt")["step"])
        except CheckpointError as exc:
            fail(f"--resume: {exc}")
    left = max(train_cfg.max_steps - done, 0)
    per_step = float(np.mean(times[1:]))
    hours = min(left * per_step / 3600, train_cfg.max_minutes / 60)
    limit = " (the --max-minutes limit)" if left * per_step / 3600 > train_cfg.max_minutes / 60 else ""
    print(f"dry run: {left} steps to run ({done} done) at {per_step:.2f} s/step with {torch.get_num_threads()} "
          f"thread(s) on {describe(device)} (validation every {train_cfg.val_every} steps not included): about "
          f"{left * per_step / 3600:.2f} h; this run stops after {hours:.2f} h{limit}; nothing written")
    return 0


def draw_batch(objects, rng: np.random.Generator, train_cfg, two_d: bool, views: int) -> dict[str, torch.Tensor]:
    """One training batch of ``views`` input views per object: target rays (2D) or query points (3D)."""
    if two_d:
        return sample_ray_batch(objects, rng, train_cfg.batch_objects, train_cfg.rays_per_object, views,
                                rotate=train_cfg.random_rotation)
    return sample_batch(objects, rng, train_cfg.batch_objects, train_cfg.points_per_object, train_cfg.surface_fraction,
                        views, rotate=train_cfg.random_rotation)


def extra_datasets(data: Path, manifest: dict, roots: list[Path]) -> list[dict]:
    """Check the --extra-data datasets against --data; returns [{dataset, checksum, objects}] for train.json.

    Raises ValueError (one line, naming the folder) for a folder that is not a dataset, one captured
    with other settings, or one sharing an object with --data (a copy would leak val/test objects)
    or with an earlier --extra-data (a copy would be trained on twice as often)."""
    holder = dict.fromkeys((v["checksum"] for v in manifest["objects"].values()), None)  # checksum -> extra set; None: --data
    out = []
    for root in roots:
        other = read_manifest(root)
        theirs, mine = other["config"]["capture"], manifest["config"]["capture"]
        if theirs != mine:
            diff = sorted(k for k in mine.keys() | theirs.keys() if theirs.get(k) != mine.get(k))
            raise ValueError(f"--extra-data {root}: captured with other settings than --data {data} ({', '.join(diff)})")
        shared = [k for k, v in other["objects"].items() if v["checksum"] in holder]
        if shared:
            first = holder[other["objects"][shared[0]]["checksum"]]
            where, fix = ((f"objects of --data {data}", "generate extra parts with another --seed") if first is None
                          else (f"also in --extra-data {first}", "pass each set once"))
            raise ValueError(f"--extra-data {root}: {len(shared)} of its objects are {where} (e.g. {shared[0]}); {fix}")
        holder.update((v["checksum"], root) for v in other["objects"].values())
        out.append({"dataset": str(root), "checksum": other["checksum"], "objects": len(other["objects"])})
    return out


def decay_window(text: str) -> tuple[int, int]:
    try:
        start, end = (int(v) for v in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected START:END steps, e.g. 4000:6000") from None
    if not 0 <= start < end:
        raise argparse.ArgumentTypeError(f"{text!r}: need 0 <= START < END")
    return start, end


def learning_rate(cfg, step: int) -> float:
    """The learning rate of optimizer step ``step`` (0-based): cfg.lr, cosine-decayed to
    cfg.lr * cfg.lr_final over [lr_decay_start, lr_decay_end] when lr_decay_end > 0."""
    if cfg.lr_decay_end <= 0 or step <= cfg.lr_decay_start:
        return cfg.lr
    x = min(1.0, (step - cfg.lr_decay_start) / (cfg.lr_decay_end - cfg.lr_decay_start))
    return cfg.lr * (cfg.lr_final + (1 - cfg.lr_final) * 0.5 * (1 + math.cos(math.pi * x)))


class Validator:
    """Fixed validation problems (views and grid points seeded per object) for IoU at K = 1..5."""

    def __init__(self, objects, n_points: int, max_views: int, samples: int | None = None, pixels: int = 400):
        """``samples``: also measure PSNR (2D models) on ``pixels`` pixels of a view not among the inputs."""
        self.items = []
        for o in objects:
            rng = np.random.default_rng(stable_seed(o.object_id, "validation"))
            flat = rng.integers(0, o.occupancy.size, size=n_points) if o.occupancy is not None else None
            order = rng.permutation(len(o.c2w))
            pix = rng.integers(0, o.rgb.shape[1] ** 2, size=pixels)
            self.items.append((o, order[:max_views], None if flat is None else grid_points(flat, o.occupancy.shape[0]),
                               None if flat is None else o.occupancy.reshape(-1)[flat], order[max_views], pix))
        self.max_views, self.samples = max_views, samples

    def __call__(self, model) -> dict[str, float]:
        """``iou_k{K}`` (and ``psnr_k{K}`` for 2D) for K = 1..max_views; no IoU for recorded sequences
        (they have no occupancy)."""
        was_training = model.training
        model.eval()
        out = {}
        for k in range(1, self.max_views + 1):
            scores = [iou(predict_occupancy(model, o.rgb[v[:k]], o.c2w[v[:k]], pts, masks=o.mask[v[:k]]) > 0.5, lab)
                      for o, v, pts, lab, _, _ in self.items if pts is not None]
            if scores:
                out[f"iou_k{k}"] = float(np.mean(scores))
            if self.samples:
                out[f"psnr_k{k}"] = float(np.mean([
                    psnr(render_pixels(model, o.rgb[v[:k]], o.c2w[v[:k]], o.c2w[t], pix, self.samples, masks=o.mask[v[:k]]),
                         o.rgb[t].reshape(-1, 3)[pix] / 255.0) for o, v, _, _, t, pix in self.items]))
        model.train(was_training)
        return out


def setup_distributed(device: torch.device) -> tuple[int, int]:
    """(rank, world size); under torchrun the process group, nccl when training on GPUs, else gloo."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        if device.type == "cuda":
            torch.cuda.set_device(device)
        dist.init_process_group("nccl" if device.type == "cuda" else "gloo")
    return (dist.get_rank(), world) if world > 1 else (0, 1)


def check_flags(args, two_d: bool) -> None:
    """Exit in one line on flags that do not go together (before anything is read or written)."""
    if args.mask_loss is not None and not two_d:
        fail("--mask-loss: only with --supervision 2d")
    if args.colour_only and not (two_d and (args.init or args.resume)):
        fail("--colour-only: needs --supervision 2d and --init CKPT (a 3D checkpoint whose occupancy stays frozen)")
    if args.colour_only and args.mask_loss is not None:
        fail("--colour-only: --mask-loss would train nothing (the occupancy is frozen)")
    if args.sequences is not None and (not two_d or args.extra_data or args.colour_only):
        fail("--sequences: trains the 2D model from recorded frames (--supervision 2d, no --extra-data or --colour-only)")


def training_objects(args, manifest: dict, val_objects: int, rank: int) -> tuple[list, list, list[dict]]:
    """(training objects, validation objects (rank 0 only), the --extra-data records for train.json),
    from --data and --extra-data or from --sequences; exits in one line on a bad dataset."""
    progress = rank == 0 and not args.no_progress
    try:
        if args.sequences is not None:
            train = load_sequence_split(args.sequences, "train", args.train_objects, progress=progress)
            val = load_sequence_split(args.sequences, args.val_split, val_objects, False) if rank == 0 else []
            return train, val, []
        train = load_split(args.data, "train", args.train_objects, progress=progress)
        extra_info = extra_datasets(args.data, manifest, args.extra_data)
        for root in args.extra_data:
            train += load_split(root, "all", progress=progress)
        val = load_split(args.data, args.val_split, val_objects, progress=False) if rank == 0 else []
        return train, val, extra_info
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))


def configs_of(args, two_d: bool):
    """(ModelConfig, TrainConfig) of the profile with the flags' changes: the 2D head and its settings,
    the overridden schedule, the generalisation switches."""
    model_cfg, train_cfg = PROFILES[args.profile]
    if two_d:
        model_cfg = replace(model_cfg, colour_head=True)
        train_cfg = replace(train_cfg, **TRAIN_2D[args.profile])
        if args.mask_loss is not None:
            train_cfg = replace(train_cfg, mask_weight=args.mask_loss)
    overrides = {"max_steps": args.steps, "max_minutes": args.max_minutes, "val_every": args.val_every,
                 "patience": args.patience, "lr": args.lr}
    train_cfg = replace(train_cfg, **{k: v for k, v in overrides.items() if v})
    if args.random_rotation:
        train_cfg = replace(train_cfg, random_rotation=True)
    if args.silhouette_input or args.view_space:
        model_cfg = replace(model_cfg, decoder=replace(model_cfg.decoder, silhouette_input=args.silhouette_input,
                                                       world_inputs=not args.view_space))
    if args.lr_decay:
        train_cfg = replace(train_cfg, lr_decay_start=args.lr_decay[0], lr_decay_end=args.lr_decay[1])
    return model_cfg, train_cfg


def _clock(start: float, train_cfg, world: int) -> tuple[float, bool]:
    """(minutes since ``start``, whether the run is past its time limit by rank 0's clock: ranks that
    disagreed would enter the collectives of a validation apart)."""
    minutes = (time.time() - start) / 60
    out_of_time = minutes > train_cfg.max_minutes
    if world > 1:
        out_of_time = bool(_from_rank0([out_of_time])[0])
    return minutes, out_of_time


def _stop_after_validation(stale: int, out_of_time: bool, step: int, train_cfg, world: int) -> tuple[str, str] | None:
    """(reason, kind) when the run stops after this validation, by rank 0's decision: early stopping,
    or the time limit (a run that reached its last step ended by that instead); None to go on."""
    flags = torch.tensor([stale >= train_cfg.patience, out_of_time], dtype=torch.int32)
    if world > 1:
        flags = _from_rank0(flags.tolist())
    if flags[0]:
        return f"early stopping (no improvement in {train_cfg.patience} validations)", "early_stopping"
    if flags[1] and step < train_cfg.max_steps:
        return f"time limit ({train_cfg.max_minutes:g} min)", "time_limit"
    return None


def _devices(args) -> tuple:
    """(this process's device, its rank, the world size), the torch threads set: one process, or one
    of torchrun's, each on its LOCAL_RANK's GPU."""
    device = resolve_or_fail(args.device)
    if args.device.startswith("cuda:") and int(os.environ.get("WORLD_SIZE", "1")) > 1:
        fail(f"--device {args.device}: under torchrun each process takes its LOCAL_RANK's GPU; pass --device cuda")
    rank, world = setup_distributed(device)
    if args.threads:
        torch.set_num_threads(args.threads)
    return device, rank, world


def _end_distributed(world: int) -> None:
    if world > 1:
        dist.barrier()   # no rank tears its connections down while another still uses them
        dist.destroy_process_group()


def _open_inputs(args, rank: int) -> tuple[dict, dict | None]:
    """(the dataset's manifest, or the sequences' checksum; the --init checkpoint's state), read before
    --out is created, so a wrong --data or --init leaves nothing behind. A --resume of a run stopped
    before its first checkpoint starts again (``args.resume`` turned off, with a note)."""
    try:
        manifest = (read_manifest(args.data) if args.sequences is None else
                    {"checksum": sequences_checksum(sequences_of_split(args.sequences, "all"))})
    except (FileNotFoundError, ValueError) as exc:
        fail(str(exc))
    if args.resume and not (args.out / "last.pt").is_file() and (args.out / "train.json").is_file():
        if rank == 0:   # the run started there was stopped before its first checkpoint: it starts again
            print(f"note: --resume: {args.out} has no last.pt yet (stopped before its first checkpoint); "
                  "starting from step 0", file=sys.stderr)
        args.resume = False
    init_state = _read_init(args.init, args.supervision, args.colour_only) if args.init and not args.resume else None
    return manifest, init_state


def _build_model(args, model_cfg, train_cfg, init_state: dict | None, device) -> tuple:
    """(the network on ``device``, its Adam optimizer, the --init record): seeded, loaded from --init
    (or, resumed, the record of the run's own start), only the colour head trainable with --colour-only."""
    torch.manual_seed(args.seed)
    model = OccupancyNetwork(model_cfg)
    init_info = (_load_init(model, args.init, init_state, args.colour_only) if init_state is not None
                 else _recorded_init(args.out) if args.resume else None)
    model.to(device)    # before the optimizer and any resumed state: they live where the parameters do
    if args.colour_only:
        for name, param in model.named_parameters():
            param.requires_grad_(name.startswith("colour_head."))
    opt = torch.optim.Adam([q for q in model.parameters() if q.requires_grad], lr=train_cfg.lr)
    return model, opt, init_info


def _resume(last_path: Path, model, opt, rng, rank: int, supervision: str, n_train: int) -> tuple:
    """Load the run's last.pt into ``model``, ``opt`` and the random streams; (step, best, stale,
    history, smoothed loss) to go on from. One-line exits for a last.pt of another run."""
    try:
        state = read_checkpoint(last_path)
    except CheckpointError as exc:
        fail(f"--resume: {exc}")
    if state.get("supervision", "3d") != supervision:
        fail(f"--resume: {last_path} is a {state.get('supervision', '3d')} run, these arguments give {supervision}")
    if state.get("train_objects", n_train) != n_train:   # older last.pt files lack the count
        fail(f"--resume: {last_path} was trained on {state['train_objects']} objects, these arguments give "
             f"{n_train}; pass the same --data, --extra-data and --train-objects")
    model.load_state_dict(state["state_dict"])
    opt.load_state_dict(state["optimizer"])
    rng.bit_generator.state = json.loads(state["rng"])[rank]
    torch.set_rng_state(state["torch_rng"])
    # (older last.pt files lack loss_ema: the smoothing starts again)
    return state["step"], state["best"], state["stale"], json.loads(state["history"]), state.get("loss_ema")


def _optimizer_step(opt, loss: torch.Tensor, lr: float) -> float:
    """One Adam step on ``loss`` at learning rate ``lr`` (returned)."""
    opt.zero_grad(set_to_none=True)
    loss.backward()
    for group in opt.param_groups:
        group["lr"] = lr
    opt.step()
    return lr


def _validation(validator, model, writer, step: int, loss_ema: float, lr: float, minutes: float,
                two_d: bool) -> tuple[dict, float]:
    """(the curve's entry of a validation at ``step``, the score the best checkpoint is chosen on: PSNR
    for 2D models, what they are trained for, IoU for 3D ones); logged to TensorBoard and the terminal."""
    scores = validator(model)
    ious = [v for kk, v in scores.items() if kk.startswith("iou")]
    mean_iou = float(np.mean(ious)) if ious else float("nan")
    entry = {"step": step, "loss": loss_ema, "lr": lr, "val_iou_mean": mean_iou}
    if two_d:
        entry["val_psnr_mean"] = float(np.mean([v for kk, v in scores.items() if kk.startswith("psnr")]))
    entry.update({f"val_{kk}": v for kk, v in scores.items()}, minutes=minutes)
    for kk, v in scores.items():
        writer.add_scalar(f"val/{kk}", v, step)
    tqdm.write(f"step {step}: loss {loss_ema:.4f}, val " + " ".join(f"{kk}={v:.3f}" for kk, v in scores.items()))
    return entry, (entry["val_psnr_mean"] if two_d else mean_iou)


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    two_d = args.supervision == "2d"
    check_flags(args, two_d)
    device, rank, world = _devices(args)
    model_cfg, train_cfg = configs_of(args, two_d)
    manifest, init_state = _open_inputs(args, rank)
    if args.dry_run:   # before --out is created: a dry run writes nothing
        return dry_run(args, model_cfg, train_cfg, two_d, device)
    if rank == 0:
        claim_output_folder(args.out, "--out")
    train_objs, val_objs, extra_info = training_objects(args, manifest, train_cfg.val_objects, rank)
    model_cfg = replace(model_cfg, resolution=int(train_objs[0].rgb.shape[1]))

    model, opt, init_info = _build_model(args, model_cfg, train_cfg, init_state, device)
    supervision = "3d+colour" if args.colour_only else args.supervision
    rng = np.random.default_rng(stable_seed("train", args.seed, rank))
    last_path, best_path = args.out / "last.pt", args.out / "best.pt"
    step, best, stale, history, loss_ema = (_resume(last_path, model, opt, rng, rank, supervision, len(train_objs))
                                            if args.resume else (0, -1.0, 0, [], None))
    ddp = RenderModule(model, train_cfg.ray_samples) if two_d else LogitsModule(model)
    if world > 1:
        ddp = torch.nn.parallel.DistributedDataParallel(ddp, device_ids=[device.index] if device.type == "cuda" else None)
    validator = (Validator(val_objs, train_cfg.val_points, train_cfg.max_views,
                           samples=train_cfg.ray_samples if two_d else None, pixels=200) if rank == 0 else None)
    writer = SummaryWriter(str(args.out / "tb")) if rank == 0 else None
    run_record = {
        "command": "python -m model.train " + " ".join(sys.argv[1:] if argv is None else argv),
        "world_size": world, "device": describe(device), "profile": args.profile, "supervision": supervision,
        "dataset": str(args.data if args.sequences is None else args.sequences),
        "dataset_checksum": manifest["checksum"], "extra_data": extra_info, "train_objects": len(train_objs),
        "init": init_info, "model_config": config_to_dict(model_cfg), "train_config": config_to_dict(train_cfg)}
    if rank == 0:   # (rewritten with "stop" when the run ends: a train.json without it is a run still going or killed)
        write_train_record(args.out, run_record)

    def checkpoint(path, with_state: bool):
        extra = {"supervision": supervision, "profile": args.profile, "step": step, "best": best,
                 "dataset_checksum": manifest["checksum"], "train_objects": len(train_objs),
                 "history": json.dumps(history)}
        if with_state:
            rng_states = [rng.bit_generator.state] * world
            if world > 1:
                dist.all_gather_object(rng_states, rng.bit_generator.state)
            extra.update(optimizer=opt.state_dict(), rng=json.dumps(rng_states), torch_rng=torch.get_rng_state(),
                         stale=stale, loss_ema=loss_ema)   # (the curve's smoothed loss goes on where it was)
        if rank == 0:
            save_checkpoint(path, model, **extra)

    bar = tqdm(total=train_cfg.max_steps, initial=step, desc="train", unit="step", dynamic_ncols=True,
               disable=rank != 0 or args.no_progress)
    start, seen = time.time(), 0
    stop_reason, stop_kind = "max steps", "max_steps"
    ddp.train()
    while step < train_cfg.max_steps:
        k = int(rng.integers(1, train_cfg.max_views + 1))
        batch = draw_batch(train_objs, rng, train_cfg, two_d, k)
        units = (batch["origins"].shape[0] * batch["origins"].shape[1] * world if two_d   # rays
                 else batch["points"].numel() // 3 * k * world)                         # point-view pairs
        loss = batch_loss(ddp, to_device(batch, device), two_d, train_cfg)
        if not torch.isfinite(loss):
            bar.close()
            fail(f"loss became {loss.item()} at step {step}; stopped, {last_path} keeps the last good state", code=3)
        lr = _optimizer_step(opt, loss, learning_rate(train_cfg, step))
        step += 1
        fault_point("work")
        seen += units
        loss_ema = loss.item() if loss_ema is None else 0.98 * loss_ema + 0.02 * loss.item()
        bar.update(1)
        bar.set_postfix({"loss": f"{loss_ema:.4f}", "rays_s" if two_d else "pv_s": f"{seen / (time.time() - start):.0f}"})
        if writer:
            writer.add_scalar("train/loss", loss.item(), step)
            writer.add_scalar("train/lr", lr, step)
        minutes, out_of_time = _clock(start, train_cfg, world)
        if step % train_cfg.val_every == 0 or step == train_cfg.max_steps or out_of_time:
            if rank == 0:
                entry, mean = _validation(validator, model, writer, step, loss_ema, lr, minutes, two_d)
                history.append(entry)
                if mean > best:
                    best, stale = mean, 0
                    checkpoint(best_path, with_state=False)
                else:
                    stale += 1
                _write_curve(args.out / "curve.csv", history)
            checkpoint(last_path, with_state=True)
            fault_point("item")
            stop = _stop_after_validation(stale, out_of_time, step, train_cfg, world)
            if stop is not None:
                stop_reason, stop_kind = stop
                break
    bar.close()
    if rank == 0:
        writer.close()
        run_record["stop"] = {"kind": stop_kind, "reason": stop_reason, "step": step, "best": best}
        write_train_record(args.out, run_record)
        print(f"done: {step} steps, {stop_reason}; best mean val {'PSNR' if two_d else 'IoU'} {best:.4f} -> {best_path}")
    _end_distributed(world)
    return 0


def _from_rank0(values: list) -> torch.Tensor:
    """Rank 0's ``values`` (a few flags or integers) on every rank, as an int32 tensor."""
    flags = torch.tensor([int(v) for v in values], dtype=torch.int32)
    dist.broadcast(flags, 0)
    return flags


def _read_init(path: Path, supervision: str, colour_only: bool = False) -> dict:
    """``--init``'s checkpoint state, read before anything is written: a one-line error when it cannot be
    read or is of the other setting (``colour_only``: it must be a 3D one)."""
    try:
        state = read_checkpoint(path)
    except CheckpointError as exc:
        fail(f"--init: {exc}")
    wanted = "3d" if colour_only else supervision
    if state.get("supervision", "3d") != wanted:
        fail(f"--init {path}: a {state.get('supervision', '3d')} checkpoint, this run "
             + ("(--colour-only) needs a 3d one" if colour_only else f"is --supervision {supervision}"))
    return state


def _load_init(model: OccupancyNetwork, path: Path, state: dict, colour_only: bool = False) -> dict:
    """Load ``--init``'s weights (``state``, :func:`_read_init`) into ``model`` (one-line error when they
    do not fit); what train.json records.

    ``colour_only``: ``path`` is a 3D checkpoint without a colour head; everything but ``model``'s
    colour head is loaded from it (the head keeps its fresh initialisation)."""
    own = config_to_dict(replace(model.cfg, colour_head=False) if colour_only else model.cfg)
    if state["model_config"] != own:
        fail(f"--init {path}: its model config differs from this --profile's (dataset resolution included)")
    missing, unexpected = model.load_state_dict(state["state_dict"], strict=not colour_only)
    if colour_only and (unexpected or any(not k.startswith("colour_head.") for k in missing)):
        fail(f"--init {path}: its weights do not fit this --profile's network")
    return {"checkpoint": str(path), "sha256": sha256(path), "step": state.get("step"), "best": state.get("best"),
            "dataset_checksum": state.get("dataset_checksum"), "colour_only": colour_only}


def _recorded_init(out: Path) -> dict | None:
    """The --init record of the run being resumed (a resumed run keeps where it started from)."""
    try:
        return read_train_record(out).get("init")
    except FileError:
        return None


def _write_curve(path: Path, history: list[dict]) -> None:
    keys = list(dict.fromkeys(k for entry in history for k in entry))  # a resumed older run lacks newer columns
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys, restval="")
        w.writeheader()
        w.writerows(history)


if __name__ == "__main__":
    sys.exit(main())
