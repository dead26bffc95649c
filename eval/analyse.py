"""Does uncertainty predict error? ``python -m eval.analyse RESULTS``.

Reads an nbv.run result folder (its config.json names the dataset, checkpoint, preset and seed)
and writes RESULTS/analysis/:

* decisions.csv: every candidate of every replayed ``candidate`` decision with its view
  uncertainty, true view error (silhouette, depth, combined), the IoU gain of acquiring it and the
  per-pixel AUSE of its uncertainty image (against the random and oracle orderings);
* gradients.csv: along replayed ``gradient`` episodes, the ascent directions of predicted
  uncertainty and of the true error (Mitsuba AD + PyTorch), their cosine on the sphere, and for the
  first position of each episode a central finite-difference check of the true-error gradient;
* calibration.json: reliability diagrams, the beta table on validation, test before/after;
* analysis.json: the summaries (read by ``python -m eval.report``), and error_images.png.

Per-episode results are kept in analysis/episodes/ (written atomically), so an interrupted
analysis resumes where it stopped.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from common.cli import claim_output_folder, command, fail, positive_int
from common.faults import fault_point
from common.files import read_json
from common.io import write_json_atomic, write_rows_atomic
from common.stats import too_few_note
from eval.calibration import calibration_study
from eval.error_gradients import TrueErrorGradient, cosine, tangent, uncertainty_gradient
from eval.plots import analysis_plots
from model.cli import open_checkpoint_and_split
from model.device import device_arg, resolve_or_fail
from nbv.acquisition import acquire, first_position
from nbv.decisions import CANDIDATE_FIELDS, replay_episode, summarise_decisions
from nbv.episode import Episode, policy_rng
from nbv.fields import CachedField, ModelField
from nbv.policies import GradientConfig, PolicySettings, builtin_policy, decide
from nbv.run_folder import read_episodes
from nbv.uncertainty import load_preset
from render.dataset import object_dir, object_ids

GRADIENT_FIELDS = ["object", "init", "step", "iterate", "x", "y", "z", "uncertainty", "true_error",
                   "cosine", "grad_u_x", "grad_u_y", "grad_u_z", "grad_e_x", "grad_e_y", "grad_e_z",
                   "fd_rel_error"]


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m eval.analyse", description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="an nbv.run output folder")
    p.add_argument("--episodes", type=positive_int, default=10, help="candidate episodes to replay (first N)")
    p.add_argument("--gradient-episodes", type=positive_int, default=3, help="gradient episodes to replay")
    p.add_argument("--iou-points", type=positive_int, default=20000, help="points for the IoU gain of a candidate")
    p.add_argument("--calibration-points", type=positive_int, default=10000, help="points per object and K")
    p.add_argument("--calibration-objects", type=positive_int, default=21, help="objects per split")
    p.add_argument("--skip-calibration", action="store_true")
    p.add_argument("--data", type=Path, help="override the dataset of config.json")
    p.add_argument("--checkpoint", type=Path, help="override the checkpoint of config.json")
    p.add_argument("--device", type=device_arg, default=None,
                   help="where the network runs (default: the run's, from config.json: cpu for older runs); another "
                        "device than the run's replays it up to float rounding")
    return p.parse_args(argv)


def read_run(results: Path) -> tuple[dict, list[dict]]:
    cfg_path, ep_path = results / "config.json", results / "episodes.csv"
    for path in (cfg_path, ep_path):
        if not path.is_file():
            fail(f"{path}: missing; RESULTS must be a folder written by python -m nbv.run")
    try:
        cfg = json.loads(cfg_path.read_text())
    except json.JSONDecodeError as exc:
        fail(f"{cfg_path}: not valid JSON ({exc.msg})")
    return cfg, read_episodes(ep_path, int(cfg["budget"]))


def episodes_of(rows: list[dict], policy: str, limit: int) -> list[tuple[str, int, list[dict]]]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        if r["policy"] == policy:
            groups.setdefault((r["object"], int(r["init"])), []).append(r)
    keys = sorted(groups, key=lambda k: (k[1], k[0]))[:limit]   # spread over objects first
    return [(o, i, groups[(o, i)]) for o, i in keys]


def replay_gradient_episode(ep, init, episode_rows, decision_field, cfg_base, run_cfg, teg) -> list[dict]:
    """Rows for every iterate of every decision of one gradient episode."""
    rng = policy_rng(ep.object_id, init, "gradient", run_cfg["seed"])
    decision_field.reset()
    first = first_position(ep.object_id, init, run_cfg["seed"])
    acquire(ep, decision_field, init, first)
    acquired, out = [first], []
    gradient = builtin_policy("gradient", PolicySettings(gradient=GradientConfig(steps=int(run_cfg.get("gradient_steps", 5)))))
    for step in range(2, run_cfg["budget"] + 1):
        cfg = cfg_base.for_selection(step - 1)
        d = decide(gradient, decision_field, np.array(acquired), rng, cfg)
        for it, (pos, u) in enumerate(zip(d.candidates, d.candidate_uncertainty, strict=False)):
            gu = tangent(uncertainty_gradient(decision_field, pos, cfg), pos)
            E, ge = teg.value_and_grad(decision_field, pos, cfg)
            fd_rel = float("nan")
            if step == 2 and it == 0:
                fd = teg.finite_difference(decision_field, pos, cfg)
                fd_rel = float(np.linalg.norm(ge - fd) / max(np.linalg.norm(fd), 1e-12))
            ge_t = tangent(ge, pos)
            out.append({"object": ep.object_id, "init": init, "step": step, "iterate": it,
                        "x": float(pos[0]), "y": float(pos[1]), "z": float(pos[2]), "uncertainty": float(u),
                        "true_error": E, "cosine": cosine(gu, ge_t),
                        **{f"grad_u_{a}": float(v) for a, v in zip("xyz", gu, strict=False)},
                        **{f"grad_e_{a}": float(v) for a, v in zip("xyz", ge_t, strict=False)}, "fd_rel_error": fd_rel})
        acquire(ep, decision_field, init, d.position)
        acquired.append(d.position)
    return out


def _episode_file(folder: Path, kind: str, object_id: str, init: int) -> Path:
    return folder / f"{kind}-{object_id}-{init}.json"


def run_replays(kind: str, episodes, folder: Path, make_rows) -> list[dict]:
    """Rows of every episode, computing (and saving atomically) only those not saved yet."""

    rows = []
    for oid, init, ep_rows in tqdm(episodes, desc=f"{kind} episodes", unit="ep", dynamic_ncols=True):
        path = _episode_file(folder, kind, oid, init)
        if path.is_file():
            try:
                rows += json.loads(path.read_text())
                continue
            except json.JSONDecodeError:
                pass  # never written whole (atomic rename): recompute
        new = make_rows(oid, init, ep_rows)
        write_json_atomic(path, new)
        fault_point("item")
        rows += new
    return rows


def write_csv(path: Path, rows: list[dict], fields: list[str]) -> None:
    write_rows_atomic(path, [{k: r.get(k) for k in fields} for r in rows], fields)


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    run_cfg, rows = read_run(args.results)
    data = args.data or Path(run_cfg["data"])
    if run_cfg.get("field") and args.checkpoint is None:
        fail(f"{args.results}: a run of --field {run_cfg['field']['field']}, not of a checkpoint: the analysis replays "
             "the network's uncertainty (pass --checkpoint to analyse a network on the run's episodes)")
    checkpoint = args.checkpoint or Path(run_cfg["checkpoint"])
    model, state, _, manifest = open_checkpoint_and_split(checkpoint, data, run_cfg["split"], None)
    model.to(resolve_or_fail(args.device or run_cfg.get("device", "cpu")))
    if manifest["checksum"] != run_cfg.get("dataset_checksum", manifest["checksum"]):
        fail(f"{data}: dataset checksum differs from the one the run in {args.results} used")
    try:
        cfg = load_preset(run_cfg["preset"])
    except ValueError as exc:
        fail(str(exc))
    claim_output_folder(args.results, "RESULTS")   # the run's folder: not while nbv.run writes it
    out = args.results / "analysis"
    (out / "episodes").mkdir(parents=True, exist_ok=True)
    base = ModelField(model)
    decision_field = base if run_cfg.get("direct") else CachedField(base, int(run_cfg["grid"]))
    cache: dict[str, Episode] = {}

    def episode(oid):
        if oid not in cache:
            cache.clear()
            cache[oid] = Episode(object_dir(data, oid), args.iou_points)
        return cache[oid]

    pictures = []

    def candidate_rows(oid, init, ep_rows):
        r, pics = replay_episode(episode(oid), init, ep_rows, base, decision_field, cfg, run_cfg,
                                 args.iou_points, keep_images=len(pictures) < 8)
        pictures.extend(pics[: 8 - len(pictures)])
        return r

    cand_eps = episodes_of(rows, "candidate", args.episodes)
    if not cand_eps:
        fail(f"{args.results}/episodes.csv: no complete 'candidate' episodes to analyse")
    decisions = run_replays("candidate", cand_eps, out / "episodes", candidate_rows)
    write_csv(out / "decisions.csv", decisions, CANDIDATE_FIELDS)
    summary = {"decisions": summarise_decisions(decisions)}

    grad_eps = episodes_of(rows, "gradient", args.gradient_episodes)
    tegs: dict[str, TrueErrorGradient] = {}

    def gradient_rows(oid, init, ep_rows):
        if oid not in tegs:
            tegs.clear()
            tegs[oid] = TrueErrorGradient(str(object_dir(data, oid) / "mesh.ply"), cfg.resolution)
        return replay_gradient_episode(episode(oid), init, ep_rows, decision_field, cfg, run_cfg, tegs[oid])

    grads = run_replays("gradient", grad_eps, out / "episodes", gradient_rows) if grad_eps else []
    if grads:
        write_csv(out / "gradients.csv", grads, GRADIENT_FIELDS)
    summary["gradients"] = summarise_gradients(grads)

    if not args.skip_calibration:
        cal_path = out / "calibration.json"
        if cal_path.is_file():
            cal = read_json(cal_path, "a calibration study")
        else:
            try:
                ids = {s: object_ids(data, s)[: args.calibration_objects] for s in ("val", "test")}
            except ValueError as exc:
                fail(f"{exc} (calibration uses the val and test splits; --skip-calibration skips it)")
            cal = calibration_study(model, data, ids["val"], ids["test"], args.calibration_points)
            write_json_atomic(cal_path, cal)
        summary["calibration"] = {k: v for k, v in cal.items() if k != "reliability"}
    summary["source"] = {"results": str(args.results), "checkpoint": str(checkpoint), "data": str(data),
                         "preset": run_cfg["preset"], "episodes": len(cand_eps), "gradient_episodes": len(grad_eps)}
    analysis_plots(out, summary, decisions, grads, pictures)
    write_json_atomic(out / "analysis.json", summary)
    print(format_summary(summary))
    print(f"analysis in {out}")
    return 0


def summarise_gradients(rows: list[dict]) -> dict:
    cos = np.array([r["cosine"] for r in rows], np.float64)
    cos = cos[np.isfinite(cos)]
    fd = np.array([r["fd_rel_error"] for r in rows], np.float64)
    fd = fd[np.isfinite(fd)]
    if not len(cos):
        return {"n": 0}
    decisions = len({(r["object"], r["init"], r["step"]) for r in rows})
    return {"n": int(len(cos)), "decisions": decisions, "cosine_mean": float(cos.mean()), "cosine_median": float(np.median(cos)),
            "share_positive": float((cos > 0).mean()), "cosines": cos.tolist(),
            "fd_checks": int(len(fd)), "fd_rel_error_max": float(fd.max()) if len(fd) else float("nan"),
            "fd_rel_error_median": float(np.median(fd)) if len(fd) else float("nan")}


def format_summary(s: dict) -> str:
    d = s["decisions"]
    lines = [f"mean Spearman over decisions (n decisions); {d['decisions']} decisions of {d['candidates']} candidates in all",
             "step  u vs error (volume)  u vs error (surface)  u vs IoU gain"]
    for step, e in d["spearman_uncertainty_error"].items():
        cells = [d[k][step] for k in ("spearman_uncertainty_error", "spearman_uncertainty_error_surface",
                                      "spearman_uncertainty_gain")]
        note = too_few_note(e["n"])
        lines.append(f"{step:>4}  " + "  ".join(f"{c.get('mean', float('nan')):+.3f} (n={c['n']})".ljust(20)
                                               for c in cells) + (f"  [{note}]" if note else ""))
    a = d["ause"]
    lines.append(f"AUSE: uncertainty {a['uncertainty_mean']:.4f}, random {a['random_mean']:.4f}; "
                 f"uncertainty below random on {100 * a['share_below_random']:.0f}% of {a['views']} views")
    lines.append(f"replayed vs recorded candidate uncertainty: max |diff| {d['replay_max_abs_diff']:.2e}")
    g = s["gradients"]
    if g.get("n"):
        note = too_few_note(g.get("decisions", 0))
        lines.append(f"gradient cosine(u, true error): mean {g['cosine_mean']:+.3f}, median {g['cosine_median']:+.3f}, "
                     f"positive {100 * g['share_positive']:.0f}% of {g['n']} iterates of {g.get('decisions', '?')} decisions"
                     + (f" [{note}]" if note else "") + "; true-error gradient vs FD: "
                     f"median rel. error {g['fd_rel_error_median']:.3f} over {g['fd_checks']}")
    c = s.get("calibration")
    if c:
        lines.append(f"calibration: val ACE {c['val_ace_beta1']:.3f} at beta 1 -> {c['val_ace_best']:.3f} at beta "
                     f"{c['beta']}; test {c['test_ace_before']:.3f} -> {c['test_ace_after']:.3f}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
