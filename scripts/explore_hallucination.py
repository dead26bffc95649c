"""Exploration: does a view the 2D model imagines tell which candidate helps?

    python scripts/explore_hallucination.py [--data data/abc-probe] [--decisions results/tune2d-probe-psnr-s19-s21]
                                            [--checkpoint checkpoints/cpu2d.pt] [--episodes 10] [--skip 0]
                                            [--resolution 32] [--out SIGNALS.npz]

For each decision of an nbv.tune --features search (replayed from its seeds: the same acquired
views, the candidates checked against the saved ones), every candidate's image is rendered by the
model itself (colour head, conditioned on the acquired views; rendered at --resolution and
upsampled to the capture size) and added as if acquired; the signal is how much that imagined
view changes the predicted occupancy on the decision grid (mean |change|, and the share of grid
points that cross 0.5). Prints, over the decisions, the IoU and PSNR gain of the pick by each
signal beside random, the oracle and u_tuned, each signal's mean Spearman with the gains, and
its pick minus random's mean with a paired bootstrap interval over objects.
An exploration (nothing is written).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from eval.decisions import spearman  # noqa: E402
from render.cli import fail  # noqa: E402


def imagined_image(model, field_, position: np.ndarray, resolution: int, size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rgb (size, size, 3) uint8, mask (size, size) bool, c2w (4, 4)) of the model's own rendering at ``position``."""
    from model.inference import render_pixels
    from render import camera
    c2w = camera.look_at(torch.as_tensor(position, dtype=torch.float64)).numpy().astype(np.float32)
    images = np.stack([v["rgb"] for v in field_.views])
    # the inputs at the render resolution: the model only needs the pixels it samples
    step = size // resolution
    small = images[:, step // 2::step, step // 2::step]
    colour = render_pixels(model, small, np.stack([v["c2w"] for v in field_.views]), c2w, None).reshape(resolution, resolution, 3)
    big = np.repeat(np.repeat(colour, step, 0), step, 1)
    rgb = (np.clip(big, 0, 1) * 255 + 0.5).astype(np.uint8)
    return rgb, (big < 0.97).any(-1), c2w


def print_signal_table(rows: list[dict], names) -> None:
    """Over the decisions ``rows`` (``gains``, ``psnr`` (NaN for 3D), ``object`` and each signal of
    ``names``: (20,) each), the IoU and PSNR gain of each signal's pick beside random and the
    oracle, its mean Spearman with the gains, and its pick minus random's (objects resampled)."""
    from nbv.learn import per_object_diffs
    from nbv.report import paired_bootstrap
    print(f"\n{len(rows)} decisions; pick by each signal (mean gain), mean Spearman with the gains")
    print(f"{'pick':>10}{'IoU':>9}{'PSNR':>9}{'rho IoU':>9}{'rho PSNR':>9}")
    print(f"{'random':>10}{np.mean([r['gains'].mean() for r in rows]):>+9.4f}{np.mean([r['psnr'].mean() for r in rows]):>+9.3f}")
    print(f"{'oracle':>10}{np.mean([r['gains'].max() for r in rows]):>+9.4f}{np.mean([r['psnr'].max() for r in rows]):>+9.3f}")
    objects = np.array([r["object"] for r in rows])
    keys = ("gains", "psnr") if not np.isnan([r["psnr"] for r in rows]).any() else ("gains",)   # 3D: no PSNR
    for name in names:
        best = [int(np.argmax(r[name])) for r in rows]
        diffs = ["n/a", "n/a"]
        for i, key in enumerate(keys):
            pick = np.array([r[key][b] for r, b in zip(rows, best)])
            d, lo, hi = paired_bootstrap(per_object_diffs(pick, np.array([r[key].mean() for r in rows]), objects))
            diffs[i] = f"{d:+.4f} [{lo:+.4f}, {hi:+.4f}]"
        print(f"{name:>10}{np.mean([r['gains'][b] for r, b in zip(rows, best)]):>+9.4f}"
              f"{np.mean([r['psnr'][b] for r, b in zip(rows, best)]):>+9.3f}"
              f"{np.nanmean([spearman(r[name], r['gains']) for r in rows]):>+9.3f}"
              f"{np.nanmean([spearman(r[name], r['psnr']) for r in rows]) if 'psnr' in keys else np.nan:>+9.3f}"
              f"   minus random (objects resampled): IoU {diffs[0]}, PSNR {diffs[1]}")


def episode_files(decisions: Path, skip: int, episodes: int) -> list[Path]:
    """The saved episodes of an nbv.tune --features search, sorted by name, ``skip`` on (fails if none)."""
    files = sorted((decisions / "episodes").glob("*.json"))[skip:skip + episodes]
    if not files:
        fail(f"--decisions {decisions}: no episodes/*.json (an nbv.tune --features output)")
    return files


def save_rows(rows: list[dict], out: Path | None) -> None:
    """Every decision's signals and gains to ``out`` (.npz; nothing when None)."""
    if out is not None:
        np.savez(out, **{k: np.array([r[k] for r in rows]) for k in rows[0]})
        print(f"signals -> {out}")


SCORER_OF_THE_SAVED_DECISIONS = Path("docs/results/learn-features-s18/view-scorer-s18.json")
"""The 3D scorer the replays compare with (shipped in sessions 18-25): it uses only features the
saved decisions recorded; session 26's shipped scorer also weights ``pred_occluded``, which they lack."""


def replay_decisions(files: list[Path], data: Path, model, grid: int, iou_points: int = 1000):
    """Replay nbv.tune --features episodes (saved ``files``) from their seeds: yields, per decision,
    (file, the saved decision, the decision field (a CachedField, the acquired views in), its
    candidates (20, 3), checked against the saved ones, the Episode (its ground truth, with
    ``iou_points`` IoU points), the init); the episode then goes on at random, as the search did.
    Prints each file's progress."""
    from nbv.fields import CachedField, ModelField
    from nbv.policies import admissible_positions
    from nbv.run import Episode, acquire, first_position, policy_rng
    t0, done = time.perf_counter(), 0
    for f in files:
        saved = json.loads(f.read_text())
        first = saved["decisions"][0]
        oid, init, seed = first["object"], first["init"], saved["seed"]
        ep = Episode(data / "objects" / oid, iou_points)
        field_ = CachedField(ModelField(model), grid)
        rng = policy_rng(oid, init, "tune", seed)
        pos = first_position(oid, init, seed)
        acquire(ep, field_, init, pos)
        acquired = [pos]
        for d in saved["decisions"]:
            cands = admissible_positions(rng, np.array(acquired), 20)
            if not np.allclose(cands, d["candidates"]):
                fail(f"{f}: step {d['step']}: the replayed candidates are not the saved ones")
            yield f, d, field_, cands, ep, init
            done += 1
            pick = cands[int(rng.integers(len(cands)))]
            acquire(ep, field_, init, pick)
            acquired.append(pick)
        print(f"{f.name}: {done} decisions, {time.perf_counter() - t0:.0f} s", flush=True)


def add_replay_args(p: argparse.ArgumentParser, data: str, decisions: str, checkpoint: str) -> None:
    """The arguments of every replay exploration: where the decisions, their parts and the model are,
    which episodes, the search's decision grid and the .npz to write."""
    p.add_argument("--data", type=Path, default=Path(data))
    p.add_argument("--decisions", type=Path, default=Path(decisions))
    p.add_argument("--checkpoint", type=Path, default=Path(checkpoint))
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--skip", type=int, default=0, help="start after this many episodes (sorted by name)")
    p.add_argument("--grid", type=int, default=32, help="the decision grid of the search (nbv.tune --grid)")
    p.add_argument("--out", type=Path, default=None, help="write every decision's signals and gains to this .npz")


def load_replay(args, scorer: Path | None = None):
    """(the episode files, the model, the scorer or None) of :func:`add_replay_args`' ``args``; a
    one-line error for a bad checkpoint or scorer. Sets two threads."""
    from model.checkpoint import CheckpointError, load_model
    from nbv.scorer import ScorerError, load_scorer
    files = episode_files(args.decisions, args.skip, args.episodes)
    try:
        model, _ = load_model(args.checkpoint)
        scorer_ = load_scorer(scorer) if scorer is not None else None
    except (CheckpointError, ScorerError) as exc:
        fail(str(exc))
    torch.set_num_threads(2)
    return files, model, scorer_


def saved_features(decision: dict) -> np.ndarray:
    """(20, F) a saved decision's features in this version's nbv.scorer.FEATURES, NaN for those
    recorded after it was searched."""
    from nbv.scorer import FEATURES
    x = np.array(decision["features"], np.float64)
    return np.concatenate([x, np.full((len(x), len(FEATURES) - x.shape[1]), np.nan)], 1)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_replay_args(p, "data/abc-probe", "results/tune2d-probe-psnr-s19-s21", "checkpoints/cpu2d.pt")
    p.add_argument("--resolution", type=int, default=32)
    args = p.parse_args(argv)
    from nbv.scorer import FEATURES
    files, model, _ = load_replay(args)
    rows = []
    n = args.grid
    c = torch.linspace(-0.4, 0.4, n)
    grid_pts = torch.stack(torch.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    for f, d, field_, cands, *_ in replay_decisions(files, args.data, model, args.grid):
        base = field_.field
        with torch.no_grad():
            before = base.occupancy_fixed("cached-grid", grid_pts)
            change, flips = [], []
            for cand in cands:
                base.add_view(*imagined_image(model, base, cand, args.resolution, base.views[0]["rgb"].shape[0]))
                after = base.occupancy_fixed("cached-grid", grid_pts)
                base.pop_view()
                change.append(float((after - before).abs().mean()))
                flips.append(float(((after > 0.5) != (before > 0.5)).double().mean()))
        x = saved_features(d)
        rows.append({"gains": np.array(d["gains"]), "psnr": np.array(d["psnr_gains"]), "change": np.array(change),
                     "flips": np.array(flips), "u_tuned": x[:, FEATURES.index("u_tuned")],
                     "u_sil": x[:, FEATURES.index("u_sil")], "step": d["step"], "object": d["object"]})
    print_signal_table(rows, ("u_tuned", "u_sil", "change", "flips"))
    save_rows(rows, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
