"""Which view score predicts a view's true error, and which its gain: ``python -m eval.scores TUNE``.

Reads the decisions of an ``nbv.tune`` search run with ``--true-error --features --baselines
--ablations PRESET`` (TUNE/episodes/: random trajectories, at every decision 20 admissible
candidates, each with its measured IoU gain, for a 2D model its PSNR gain, its true view error
against Mitsuba's exact mask and depth, and every uncertainty the project has). Nothing is measured
here: every score is a column of those files, so adding a score re-reads the decisions only, and
the decisions are the ones ``nbv.tune`` already caches per episode (resumable).

The scores, side by side on the very same decisions (:func:`decision_scores`): the paper's view
uncertainty under the presets on the search's grid (``paper-3d``, ``tuned-3d``), each of the
paper's ablations of ``PRESET``, occupancy entropy along the rays and the occlusion-aware visible
entropy (nbv.scoring.uncertainty.BASELINE_SCORES), the visual hull's excess over the predicted surface, the
learned scorer (``--scorer``), the distance to the nearest acquired view (what farthest view
sampling maximises) and random; and, as a reference, the true view error itself (it ranks the
true error perfectly; its gain measures say how much knowing the error would tell of the gain).

Per score and step, over decisions (:func:`score_table`): the mean Spearman with the true view
error (of the volume-rendered prediction and of its thresholded surface), with the gain, and with
the gain once the distance to the acquired views is held fixed (partial Spearman: what a score
knows beyond keeping views apart); the top-1 regret (the best candidate's gain minus the pick's)
and the share of picks among the 5 best. Every mean has a 95 % bootstrap interval over objects
(common.stats). Random's values are its expectations (Spearman 0, regret max - mean gain, top-5
share 1/4), exact rather than one draw.

Writes OUT (default TUNE/scores/, or TUNE itself when it is a scores folder): scores.json (every
number), scores.csv (one row per score, step and measure), spearman.png (per score and step, with
intervals), regret.png, and decisions.json.gz (the decisions it rests on: OUT can be scored again
without the search).
"""
from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path

import numpy as np

from common.cli import claim_output_folder, command, fail, shipped_path
from common.files import read_json
from common.io import write_bytes_atomic, write_json_atomic, write_rows_atomic
from common.plotting import new_axes, save_figure
from common.stats import format_interval, object_interval, spearman
from nbv.scoring.grid_search import TUNE_EPISODE, grid_index, settings
from nbv.scoring.scorer import FEATURES, SHIPPED_SCORERS, ScorerError, load_scorer
from nbv.scoring.uncertainty import PRESETS

TOP = 5
DISTANCE = "min_dist"   # the feature farthest view sampling maximises, held fixed by the partial Spearman
MEASURES = ("spearman_error", "spearman_error_surface", "spearman_gain", "partial_spearman_gain", "regret", "top5")
"""Per decision: Spearman(score, true view error), (score, the thresholded surface's error), (score,
gain), the latter with the distance to the acquired views held fixed, the top-1 regret of the
pick, and whether the pick is among the :data:`TOP` best by gain (1 or 0)."""
COLOUR_MEASURE = "spearman_error_colour"
"""Spearman(score, the view's colour error), measured too on the decisions of a 2D model's search."""
TRUE_ERRORS = (("spearman_error", "the true view error", "err@"), (COLOUR_MEASURE, "the true colour error", "col@"))
"""(measure, what it ranks against, column label) of each true error a table may hold."""
REFERENCE = "true view error (GT)"
COLOUR_REFERENCE = "true colour error (GT)"


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m eval.scores", description=__doc__.splitlines()[0])
    p.add_argument("tune", type=Path, help="an nbv.tune folder searched with --true-error --features --baselines "
                                           "--ablations, or an eval.scores folder (its decisions.json.gz)")
    p.add_argument("--scorer", type=Path, default=None,
                   help="the learned scorer to rank the candidates by (nbv.learn; default: the shipped one of the "
                        "decisions' supervision, checkpoints/view-scorer.json or view-scorer-2d.json)")
    p.add_argument("--gain", choices=("iou", "psnr"), default=None,
                   help="the gain to rank by (default: psnr for the decisions of a 2D model, else iou)")
    p.add_argument("--out", type=Path, default=None, help="default TUNE/scores (a scores folder: itself)")
    return p.parse_args(argv)


PACKED = "decisions.json.gz"
"""The decisions a scores folder rests on, every episode file of the search in one gzipped JSON list:
the folder can be scored again (``python -m eval.scores SCORES_FOLDER``) without the search."""


def read_tune_episodes(source: Path) -> list[dict]:
    """The search's episode files: SOURCE/episodes/*.json of an nbv.tune folder, or SOURCE/decisions.json.gz
    of a scores folder. Exits with a one-line error naming SOURCE otherwise."""
    packed = source / PACKED
    if packed.is_file():
        try:
            with gzip.open(packed, "rt") as f:
                return json.load(f)
        except (OSError, EOFError, json.JSONDecodeError) as exc:
            fail(f"{packed}: not a gzipped JSON list of tune episodes ({exc})")
    files = sorted((source / "episodes").glob("*.json")) if (source / "episodes").is_dir() else []
    if not files:
        fail(f"{source}: no episodes/*.json and no {PACKED} (not an nbv.tune or eval.scores folder, or nothing searched)")
    return [{**TUNE_EPISODE.read(read_json(path, "a saved tune episode"), path), "file": path.name} for path in files]


def read_decisions(episodes: list[dict], source: Path) -> list[dict]:
    """Every decision of the episodes, with its episode's search settings under ``search``. Exits
    with a one-line error when an episode lacks the records the scores need."""
    out = []
    for episode in episodes:
        missing = [flag for flag, key in (("--true-error", "true_error"), ("--features", "feature_names"),
                                          ("--baselines", "baselines"), ("--ablations", "ablations"))
                   if not episode.get(key)]
        if missing:
            fail(f"{source / 'episodes' / episode.get('file', '?')}: searched without {', '.join(missing)}; "
                 "eval.scores needs every record")
        search = {k: v for k, v in episode.items() if k != "decisions"}
        out += [{**d, "search": search} for d in episode["decisions"]]
    return out


def grid_column(search: dict, preset: str) -> int | None:
    """The column of the search's grid that holds ``preset``'s values (None when off the grid)."""
    return grid_index(settings(search["grid"]), PRESETS[preset])


def decision_scores(d: dict, scorer) -> dict[str, np.ndarray]:
    """Every score of one decision's candidates, (20,) each, higher meaning acquire first (the
    distance to the acquired views: farther first, as farthest view sampling picks)."""
    search, feats = d["search"], np.asarray(d["features"], np.float64)
    column = {name: i for i, name in enumerate(search["feature_names"])}
    scores = {}
    for preset in ("paper-3d", "tuned-3d", "paper-2d"):
        index = grid_column(search, preset)
        if index is not None:
            scores[preset] = np.asarray(d["uncertainty"][index], np.float64)
    for variant, values in d["ablation"].items():
        if variant != "full":   # (the preset itself: on the grid, or added here)
            scores[f"{search['ablations']}:{variant}"] = np.asarray(values, np.float64)
    scores.setdefault(search["ablations"], np.asarray(d["ablation"]["full"], np.float64))
    for name, values in d["baseline"].items():
        scores[name] = np.asarray(values, np.float64)
    scores["hull_excess"] = feats[:, column["hull_excess"]]
    if scorer is not None:
        x = np.full((len(feats), len(FEATURES)), np.nan)
        for name, j in column.items():
            if name in FEATURES:
                x[:, FEATURES.index(name)] = feats[:, j]
        scores["learned scorer"] = scorer.score(x)
    scores["distance to acquired (fvs)"] = feats[:, column[DISTANCE]]
    scores[REFERENCE] = np.asarray(d["true_error"]["view_error"], np.float64)
    if "colour_error" in d["true_error"]:
        scores[COLOUR_REFERENCE] = np.asarray(d["true_error"]["colour_error"], np.float64)
    return scores


def partial_spearman(score: np.ndarray, gain: np.ndarray, control: np.ndarray) -> float:
    """Spearman of ``score`` and ``gain`` with ``control`` held fixed: the partial correlation of
    their ranks, (r_sg - r_sc r_gc) / sqrt((1 - r_sc^2)(1 - r_gc^2)); nan where undefined."""
    r_sg, r_sc, r_gc = spearman(score, gain), spearman(score, control), spearman(gain, control)
    denominator = np.sqrt(max(1 - r_sc ** 2, 0) * max(1 - r_gc ** 2, 0))
    return float((r_sg - r_sc * r_gc) / denominator) if denominator > 1e-9 else float("nan")


def decision_measures(score: np.ndarray, d: dict, gain: np.ndarray) -> dict[str, float]:
    """The :data:`MEASURES` of one score on one decision (NaN scores are never picked), and
    :data:`COLOUR_MEASURE` where the decision holds colour errors."""
    distance = np.asarray(d["features"], np.float64)[:, d["search"]["feature_names"].index(DISTANCE)]
    pick = int(np.argmax(np.where(np.isnan(score), -np.inf, score)))
    rank = int((gain > gain[pick]).sum())
    out = {"spearman_error": spearman(score, d["true_error"]["view_error"]),
           "spearman_error_surface": spearman(score, d["true_error"]["view_error_surface"]),
           "spearman_gain": spearman(score, gain), "partial_spearman_gain": partial_spearman(score, gain, distance),
           "regret": float(gain.max() - gain[pick]), "top5": float(rank < TOP)}
    if "colour_error" in d["true_error"]:
        out[COLOUR_MEASURE] = spearman(score, d["true_error"]["colour_error"])
    return out


def random_measures(gain: np.ndarray, colour: bool = False) -> dict[str, float]:
    """Random's measures (those of :func:`decision_measures`; ``colour``: with :data:`COLOUR_MEASURE`)
    as expectations over a uniform pick and a random ranking."""
    out = {"spearman_error": 0.0, "spearman_error_surface": 0.0, "spearman_gain": 0.0, "partial_spearman_gain": 0.0,
           "regret": float(gain.max() - gain.mean()), "top5": TOP / len(gain)}
    return {**out, COLOUR_MEASURE: 0.0} if colour else out


def gains_of(d: dict, kind: str) -> np.ndarray:
    if kind == "psnr" and "psnr_gains" not in d:
        fail(f"{d['object']} init {d['init']} step {d['step']}: no PSNR gains (a 2D model's search has them)")
    return np.asarray(d["psnr_gains"] if kind == "psnr" else d["gains"], np.float64)


def per_decision(decisions: list[dict], scorer, kind: str) -> dict[str, list[dict]]:
    """Per score, one record per decision: object, init, step and its :data:`MEASURES`."""
    out: dict[str, list[dict]] = {}
    for d in decisions:
        gain, key = gains_of(d, kind), {"object": d["object"], "init": d["init"], "step": d["step"]}
        for name, score in decision_scores(d, scorer).items():
            out.setdefault(name, []).append({**key, **decision_measures(score, d, gain)})
        out.setdefault("random", []).append({**key, **random_measures(gain, "colour_error" in d["true_error"])})
    return out


def interval(records: list[dict], measure: str) -> dict:
    """Mean of ``measure`` over the records and its 95 % bootstrap interval over objects (each
    object's decisions averaged first, NaN left out: common.stats.object_interval)."""
    return object_interval([r["object"] for r in records], [r[measure] for r in records])


def score_table(records_of: dict[str, list[dict]]) -> dict[str, dict]:
    """Per score, per step ("all" too) and measure (:data:`MEASURES`, and :data:`COLOUR_MEASURE` when
    every decision has it): :func:`interval`; and per step the paired difference of each score's
    regret to random's (negative: better than random)."""
    steps = sorted({r["step"] for r in records_of["random"]})
    measures = [m for m in (*MEASURES, COLOUR_MEASURE) if all(m in r for r in records_of["random"])]
    table = {}
    random_regret = {(r["object"], r["init"], r["step"]): r["regret"] for r in records_of["random"]}
    for name, records in records_of.items():
        row = {}
        for step in [*steps, "all"]:
            here = [r for r in records if step == "all" or r["step"] == step]
            row[str(step)] = {m: interval(here, m) for m in measures}
            diff = [{"object": r["object"], "d": r["regret"] - random_regret[r["object"], r["init"], r["step"]]} for r in here]
            row[str(step)]["regret_minus_random"] = interval(diff, "d")
        table[name] = row
    return table


def measured_errors(table: dict) -> list[tuple[str, str, str]]:
    """The :data:`TRUE_ERRORS` the table holds (the colour error only for a 2D model's decisions)."""
    return [e for e in TRUE_ERRORS if e[0] in table["random"]["all"]]


def answer(table: dict, steps: list[int], paper: str) -> list[str]:
    """Plain sentences: the paper's uncertainty (``paper`` and the tuned preset where scored) against
    the true error, the best score's regret against random's, and what the scores know beyond
    keeping views apart."""
    lines = []
    for preset in dict.fromkeys([paper, "tuned-3d"] if paper.endswith("3d") else [paper]):
        if preset not in table:
            continue
        for measure, error, _ in measured_errors(table):
            rho = [table[preset][str(s)][measure] for s in steps]
            met = all(r["mean"] >= 0.5 and r["lo"] > 0 for r in rho)
            lines.append(f"{preset} against {error}, Spearman per step: "
                         + ", ".join(f"{s}: {format_interval(r, 2)}" for s, r in zip(steps, rho, strict=True))
                         + f"; target >= 0.5 with the interval above 0 at every step: {'met' if met else 'missed'}")
    scored = [n for n in table if n not in ("random", REFERENCE, COLOUR_REFERENCE)]
    best = min(scored, key=lambda n: table[n]["all"]["regret"]["mean"])
    diffs = [table[best][str(s)]["regret_minus_random"] for s in steps]
    below = all(d["hi"] < 0 for d in diffs)
    always = [n for n in scored if all(table[n][str(s)]["regret_minus_random"]["hi"] < 0 for s in steps)]
    lines.append(f"lowest top-1 regret: {best}; its regret minus random's per step: "
                 + ", ".join(f"{s}: {format_interval(d, 4)}" for s, d in zip(steps, diffs, strict=True))
                 + f"; target below random at every step (interval below 0): {'met' if below else 'missed'}; "
                 + (f"below random at every step: {', '.join(always)}" if always else "no score is below random at every step"))
    partial = {n: table[n]["all"]["partial_spearman_gain"] for n in scored}
    informative = [n for n in scored if partial[n]["lo"] > 0]
    fvs = table["distance to acquired (fvs)"]["all"]["spearman_gain"]
    lines.append("beyond keeping views apart (Spearman with the gain at a fixed distance to the acquired views; the "
                 f"distance alone: {fvs['mean']:+.3f} with the gain): "
                 + ", ".join(f"{n} {format_interval(partial[n], 3)}" for n in dict.fromkeys([paper, "tuned-3d"]) if n in partial)
                 + "; information of their own (interval above 0): " + (", ".join(informative) or "none"))
    return lines


def _style(k: int, name: str) -> dict:
    """A colour (tab20: every score its own) and marker per score; random in black."""
    import matplotlib
    if name == "random":
        return {"color": "k", "marker": "s"}
    return {"color": matplotlib.colormaps["tab20"](k % 20), "marker": "os^vD<>p*h"[k % 10]}


def _per_step(ax, table: dict, names: list[str], steps: list[int], measure: str) -> None:
    for k, name in enumerate(names):
        x = np.array(steps) + (k - len(names) / 2) * 0.045
        cells = [table[name][str(s)][measure] for s in steps]
        mean = np.array([c["mean"] for c in cells])
        err = np.array([[c["mean"] - c["lo"] for c in cells], [c["hi"] - c["mean"] for c in cells]])
        ax.errorbar(x, mean, yerr=err, ms=3.5, lw=1, capsize=2, label=name, **_style(k, name))
    ax.set_xlabel("step (views after the decision)")
    ax.set_xticks(steps)
    ax.grid(alpha=0.3)


def write_plots(table: dict, steps: list[int], out: Path, gain_name: str) -> None:
    """spearman.png: per score, Spearman with the true error (and the colour error, where measured) and
    with the gain per step (intervals);
    regret.png: per score, the top-1 regret per step."""
    import matplotlib  # matplotlib is slow to import: loaded only when used
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    names = [n for n in table if n != "random"]
    panels = [(m, f"Spearman with {error}") for m, error, _ in measured_errors(table)]
    panels.append(("spearman_gain", f"Spearman with the {gain_name} gain"))
    fig, axes = plt.subplots(1, len(panels), figsize=(6.5 * len(panels), 4.4), sharey=True)
    for ax, (measure, title) in zip(axes, panels, strict=True):
        _per_step(ax, table, names, steps, measure)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_title(title, fontsize=9)
    axes[0].set_ylabel("mean Spearman per decision, 95% interval")
    axes[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    save_figure(fig, out / "spearman.png", dpi=150)
    plt.close(fig)
    fig, ax = new_axes((8.5, 4))
    _per_step(ax, table, [*names, "random"], steps, "regret")
    ax.set_ylabel(f"top-1 regret ({gain_name} gain), 95% interval")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    save_figure(fig, out / "regret.png", dpi=150)
    plt.close(fig)


def print_table(table: dict, steps: list[int]) -> None:
    columns = [(label, m) for m, _, label in measured_errors(table)] + [("gain@", "spearman_gain")]
    cols = "".join(f"{label + str(s):>8}" for label, _ in columns for s in steps)
    print(f"{'score':<30}{cols}{'partial':>9}{'regret':>9}{'top5':>7}")
    for name, row in table.items():
        a = row["all"]
        print(f"{name:<30}" + "".join(f"{row[str(s)][m]['mean']:>+8.3f}" for _, m in columns for s in steps)
              + f"{a['partial_spearman_gain']['mean']:>+9.3f}{a['regret']['mean']:>9.4f}{a['top5']['mean']:>7.2f}")


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    episodes = read_tune_episodes(args.tune)
    decisions = read_decisions(episodes, args.tune)
    two_d = all("psnr_gains" in d for d in decisions)
    kind = args.gain or ("psnr" if two_d else "iou")
    scorer_path = args.scorer or shipped_path(SHIPPED_SCORERS["2d" if two_d else "3d"])
    try:
        scorer = load_scorer(scorer_path)
    except ScorerError as exc:
        fail(f"--scorer: {exc}")
    out = args.out or (args.tune if (args.tune / PACKED).is_file() else args.tune / "scores")   # a scores folder: in place
    claim_output_folder(out, "--out")
    records = per_decision(decisions, scorer, kind)
    table = score_table(records)
    steps = sorted({d["step"] for d in decisions})
    paper = decisions[0]["search"]["ablations"]
    lines = answer(table, steps, paper)
    objects = sorted({d["object"] for d in decisions})
    result = {"tune": str(args.tune), "scorer": str(scorer_path), "gain": kind, "decisions": len(decisions),
              "objects": len(objects), "inits": len({d["init"] for d in decisions}), "steps": steps,
              "candidates_per_decision": len(decisions[0]["gains"]), "table": table, "answer": lines}
    out.mkdir(parents=True, exist_ok=True)
    rows = [{"score": name, "step": step, "measure": m, **cell}
            for name, row in table.items() for step, cells in row.items() for m, cell in cells.items()]
    write_rows_atomic(out / "scores.csv", rows, ["score", "step", "measure", "mean", "lo", "hi", "n"])
    write_plots(table, steps, out, "IoU" if kind == "iou" else "PSNR")
    if out.resolve() != args.tune.resolve() or not (out / PACKED).is_file():
        write_bytes_atomic(out / PACKED, gzip.compress(json.dumps(episodes).encode(), mtime=0))
    write_json_atomic(out / "scores.json", result)
    print(f"{len(decisions)} decisions of {len(objects)} objects, {result['candidates_per_decision']} candidates each; "
          f"gain: {kind}")
    print_table(table, steps)
    print("\n".join(lines))
    print(f"scores in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
