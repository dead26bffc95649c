"""The leaderboard of several nbv.run folders (``python -m nbv.leaderboard``): entries read and checked
against each other, their episodes pooled to those every entry finished, ranked against random and
written as leaderboard.md/.csv, tables.txt and plots. Inputs that cannot be compared raise
:class:`LeaderboardError` with a one-line reason naming the run.
"""
from __future__ import annotations

import csv
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from common.cli import shipped_path
from common.files import FileError
from common.lock import LOCK_NAME, claim_folder, folder_moved, release_folder
from nbv.episodes.config_file import read_run_config
from nbv.results.figures import plot
from nbv.results.run_folder import load_rows
from nbv.results.summary import summarise_rows


class LeaderboardError(FileError):
    """Entries that cannot be ranked together (another split, other first views, a label twice, ...)."""


CONFIG_KEYS = ("split", "budget")
"""config.json keys every entry must agree on. The dataset checksum may differ: the same dataset built on
another CPU differs bit-wise (Dr.Jit compiles for the CPU it runs on); entries of the same reconstruction
are checked to agree on their first views' IoU instead."""

SAME_OBJECTS_IOU = 0.01
"""Largest mean |step-1 IoU difference| of two entries with the same reconstruction on the same first views
that still counts as the same objects. Measured: 1.9e-3 between the Intel Xeon's and the AMD EPYC's renders
of the default dataset (reference/nbv-test-3d against a rebuild on the other CPU); other objects differ by tenths."""


PUBLISHED = {
    "3d": ("reference/nbv-test-3d", "reference/nbv-test-3d-scorer:candidate=candidate+scorer",
           "reference/nbv-test-3d-visible-entropy", "reference/nbv-test-3d-coverage-gain",
           "reference/nbv-test-3d-max-entropy", "reference/nbv-test-3d-opposite"),
    "2d": ("reference/nbv-test-2d", "reference/nbv-test-2d-even-odd",
           "reference/nbv-test-2d-scorer:candidate=candidate+scorer"),
}
"""``--published``: the reference test-split runs of the shipped 3D and 2D checkpoints (reference/README.md)."""


@dataclass
class Entry:
    run: Path
    policies: dict[str, str]     # policy in the run -> label in the leaderboard (empty: all, unrenamed)
    config: dict


def parse_entry(text: str) -> tuple[Path, dict[str, str]]:
    """``RUN`` or ``RUN:POLICY[=LABEL],...`` -> (run, {policy: label})."""
    run, _, spec = text.partition(":")
    chosen = {}
    for item in filter(None, (x.strip() for x in spec.split(","))):
        policy, _, label = item.partition("=")
        chosen[policy.strip()] = label.strip() or policy.strip()
    if spec and not chosen:
        raise LeaderboardError(f"{text}: no policy after ':' (RUN:POLICY[=LABEL],...)")
    return Path(run), chosen


def load_entry(text: str) -> tuple[Entry, list[dict]]:
    """The entry ``RUN[:POLICY[=LABEL],...]`` and its rows (see :func:`load_run`)."""
    return load_run(*parse_entry(text))


def load_run(run: Path, chosen: dict[str, str]) -> tuple[Entry, list[dict]]:
    """The entry of ``run``'s policies ``chosen`` ({policy: label}; empty: all, unrenamed) and their rows
    (policy renamed to its label, ``source`` added)."""
    if not (run / "episodes.csv").is_file():
        raise LeaderboardError(f"{run}: no episodes.csv (not an nbv.run folder)")
    config = read_run_config(run, missing_ok=True)
    rows = load_rows(run)
    if not rows:
        raise LeaderboardError(f"{run / 'episodes.csv'}: no episodes yet")
    present = list(dict.fromkeys(r["policy"] for r in rows))
    missing = [p for p in chosen if p not in present]
    if missing:
        raise LeaderboardError(f"{run}: no policy {', '.join(missing)} (it holds {', '.join(present)})")
    labels = chosen or {p: p for p in present}
    out = [dict(r, policy=labels[r["policy"]], source=str(run)) for r in rows if r["policy"] in labels]
    return Entry(run, labels, config), out


def check_configs(entries: list[Entry]) -> None:
    """Every entry's config.json agrees on :data:`CONFIG_KEYS` (entries without one are not checked)."""
    first = next((e for e in entries if e.config), None)
    for e in entries:
        for key in CONFIG_KEYS:
            if e.config and first.config.get(key) != e.config.get(key):
                raise LeaderboardError(
                    f"{e.run}: {key} {e.config.get(key)!r} differs from {first.run}'s {first.config.get(key)!r} "
                     "(a leaderboard pairs runs of one dataset, split and budget)")


def field_record(config: dict) -> dict | None:
    """config.json's ``field`` of a run with ``--field`` (nbv.fields.user's record); None for the network."""
    return config.get("field") if isinstance(config.get("field"), dict) else None


def reconstruction(config: dict) -> tuple:
    """What an entry's policies drove, as a key: entries with equal keys must give equal first-view IoUs."""
    field = field_record(config)
    if field is not None:
        return ("field", field.get("field"), field.get("sha256"))
    return ("network", config.get("checkpoint_sha256"), config.get("device") or "cpu")   # None: runs before --device


def check_same_objects(entries: list[Entry], rows: list[dict]) -> str:
    """Entries of the same reconstruction (config.json) must give the same step-1 IoU on the episodes they
    share, or their objects differ under the same ids (another generated set); refused in one line. Returns
    a note when the dataset checksums differ (else "")."""
    first_iou, spread = {}, []
    for r in rows:
        if int(r["step"]) == 1:
            first_iou.setdefault(r["source"], {})[(r["object"], r["init"])] = float(r["iou"])
    configured = [e for e in entries if e.config]
    for k, a in enumerate(configured):
        for b in configured[k + 1:]:
            if reconstruction(a.config) != reconstruction(b.config):
                continue
            ia, ib = first_iou.get(str(a.run), {}), first_iou.get(str(b.run), {})
            shared = set(ia) & set(ib)
            d = np.array([abs(ia[e] - ib[e]) for e in shared])
            if len(d) and d.mean() > SAME_OBJECTS_IOU:
                raise LeaderboardError(
                    f"{b.run}: its first views' IoU differs from {a.run}'s by {d.mean():.4f} on average with the same "
                     "reconstruction: not the same objects (another dataset under the same ids?)")
            spread += list(d)
    sums = {e.config.get("dataset_checksum") for e in configured} - {None}
    if len(sums) > 1:
        checked = (f"the same objects by their first views' IoU, mean |difference| {np.mean(spread):.1e}, largest "
                   f"{np.max(spread):.1e}: render noise the pairing carries" if spread else "not checked: no two entries "
                   "of the same reconstruction")
        return ("datasets differ bit-wise (checksums " + ", ".join(sorted(x[:12] for x in sums)) + ", as another CPU's "
                f"rebuild does); {checked}")
    return ""


def pooled_rows(entries: list[tuple[Entry, list[dict]]]) -> tuple[list[dict], int, int]:
    """The rows of the (object, init) episodes every label finished (steps 1..budget), after checking
    that every label's first view equals random's; also how many episodes that is and how many of
    random's were left out."""
    labels: dict[str, Path] = {}
    for entry, _ in entries:
        for label in entry.policies.values():
            if label in labels:
                raise LeaderboardError(
                    f"policy {label} given twice ({labels[label]} and {entry.run}): rename one, RUN:POLICY=LABEL")
            labels[label] = entry.run
    if "random" not in labels:
        raise LeaderboardError("no entry holds a policy named random: the leaderboard ranks every policy against it")
    rows = [r for _, rs in entries for r in rs]
    budget = max(int(r["step"]) for r in rows)
    steps: dict[tuple, set] = {}
    for r in rows:
        steps.setdefault((r["policy"], r["object"], r["init"]), set()).add(int(r["step"]))
    full = set(range(1, budget + 1))
    done = {label: {(o, i) for (p, o, i), s in steps.items() if p == label and s == full} for label in labels}
    episodes = set.intersection(*done.values())
    if not episodes:
        raise LeaderboardError(f"no (object, init) episode is finished to step {budget} by every policy ({', '.join(labels)})")
    first = {(r["policy"], r["object"], r["init"]): np.array([float(r[c]) for c in "xyz"])
             for r in rows if int(r["step"]) == 1}
    for label, run in labels.items():
        differ = sum(not np.allclose(first[(label, o, i)], first[("random", o, i)], rtol=0, atol=1e-9)
                     for o, i in episodes)
        if differ:
            raise LeaderboardError(
                f"{run}: policy {label}'s first view differs from random's in {differ} of {len(episodes)} episodes "
                 "(not the same seeds: run it with the same --inits on the same dataset)")
    kept = [r for r in rows if (r["object"], r["init"]) in episodes]
    return kept, len(episodes), len(done["random"]) - len(episodes)


def ranking(summary: dict, budget: int, metric: str = "iou") -> list[dict]:
    """Per label: the mean ``metric`` (iou, or psnr for 2D runs), the difference to random with its interval,
    and the gap share at each step 2..budget, the mean difference over those steps (the rank key, best first)
    and seconds per decision. The row keys say ``iou_*`` whichever the metric."""
    pols, vs = summary["policies"], summary["vs_random" if metric == "iou" else f"vs_random_{metric}"]
    m = metric
    steps = [str(s) for s in range(2, budget + 1)]
    out = []
    for label, per_step in pols.items():
        row = {"policy": label, "seconds": per_step["seconds_per_decision"], "steps": {}}
        for s in steps:
            d = vs.get(label, {}).get(s, {"diff_mean": 0.0, "ci_low": 0.0, "ci_high": 0.0})
            gap = float("nan")
            if "oracle" in pols:
                span = pols["oracle"][s][f"{m}_mean"] - pols["random"][s][f"{m}_mean"]
                gap = d["diff_mean"] / span if span > 1e-9 else float("nan")
            row["steps"][s] = {"iou_mean": per_step[s][f"{m}_mean"], "iou_worst": per_step[s][f"{m}_worst"],
                               "iou_std": per_step[s][f"{m}_std"], "iou_fell": per_step[s][f"{m}_fell"],
                               "diff_mean": d["diff_mean"], "ci_low": d["ci_low"], "ci_high": d["ci_high"],
                               "gap_closed": gap}
        row["mean_diff"] = float(np.mean([row["steps"][s]["diff_mean"] for s in steps]))
        out.append(row)
    return sorted(out, key=lambda r: -r["mean_diff"])


def markdown(board: list[dict], sources: dict[str, str], budget: int, episodes: int, objects: int,
             metric: str = "iou") -> str:
    steps = [str(s) for s in range(2, budget + 1)]
    name, digits = ("PSNR", 2) if metric == "psnr" else ("IoU", 4)
    has_gap = any(np.isfinite(r["steps"][s]["gap_closed"]) for r in board for s in steps)
    head = ["rank", "policy"] + [f"{name} step {s}" for s in steps] + [f"minus random, step {s} [95% CI]" for s in steps]
    head += (["gap closed, steps " + "/".join(steps)] if has_gap else []) + ["s/decision", "rows from"]
    lines = [f"{episodes} episodes ({objects} objects) every policy finished, steps 1..{budget}; ranked by the mean "
             "difference to random over steps 2..%d (paired: the same first views and capture seeds)." % budget, "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, r in enumerate(board, start=1):
        cells = [str(k), r["policy"]] + [f"{r['steps'][s]['iou_mean']:.{digits}f}" for s in steps]
        cells += [f"{r['steps'][s]['diff_mean']:+.{digits}f} [{r['steps'][s]['ci_low']:+.{digits}f}, "
                  f"{r['steps'][s]['ci_high']:+.{digits}f}]"
                  if r["policy"] != "random" else "0" for s in steps]
        if has_gap:
            cells.append(" / ".join(f"{r['steps'][s]['gap_closed']:.0%}".replace("-0%", "0%") for s in steps)
                         if r["policy"] not in ("random", "oracle") else "")
        cells += [f"{r['seconds']:.2f}", sources[r["policy"]]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def provenance(config: dict) -> str:
    """What a run's policies drove and with which settings, from its config.json (one line)."""
    if not config:
        return "no config.json"
    field = field_record(config)
    if field is None or field.get("field") == "model":
        sha = config.get("checkpoint_sha256") or ""
        what = f"network {config.get('checkpoint')} ({sha[:12]})" if config.get("checkpoint") else "network"
    else:
        target = field.get("target")
        what = f"field {field.get('field')}" + (f" ({target}:{field.get('function')})" if target else "")
    extra = [f"preset {config['preset']}"] if config.get("preset") else []
    if config.get("scorer_file"):
        extra.append(f"scorer {config['scorer_file']} ({config.get('scorer')})")
    return ", ".join([what] + extra)


def write_csv(board: list[dict], sources: dict[str, str], path: Path, metric: str = "iou") -> None:
    cols = ["policy", "rank", "step", "iou_mean", "iou_worst", "iou_std", "iou_fell", "diff_mean", "ci_low", "ci_high",
            "gap_closed", "seconds_per_decision", "source"]
    header = [c.replace("iou_", f"{metric}_") for c in cols]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for k, r in enumerate(board, start=1):
            for s, v in r["steps"].items():
                values = [f"{v[c]:.6f}" for c in cols[3:11]]
                w.writerow([r["policy"], k, s, *values, f"{r['seconds']:.3f}", sources[r["policy"]]])


def published_entries(which: str, taken: set[str]) -> list[tuple[Entry, list[dict]]]:
    """:data:`PUBLISHED` runs of ``which``, without the labels in ``taken`` (the user's own run of a
    policy, random included, stands for it); entries left with no label are dropped."""
    out = []
    for text in PUBLISHED[which]:
        run, chosen = parse_entry(text)
        entry, rows = load_run(shipped_path(str(run)), chosen)
        keep = {p: q for p, q in entry.policies.items() if q not in taken}
        if keep:
            out.append((Entry(entry.run, keep, entry.config), [r for r in rows if r["policy"] in keep.values()]))
    return out


def build(entries_text: list[str], out: Path | None, metric: str = "iou", published: str | None = None) -> str:
    """Check, pool, rank; write ``out`` (when given) aside and move it into place; the markdown table."""
    entries = [load_entry(t) for t in entries_text]
    if published:
        entries += published_entries(published, {q for e, _ in entries for q in e.policies.values()})
    check_configs([e for e, _ in entries])
    rows, episodes, left_out = pooled_rows(entries)
    note = check_same_objects([e for e, _ in entries], rows)
    summary, _, objects = summarise_rows(rows)
    budget = max(int(r["step"]) for r in rows)
    sources = {label: str(e.run) for e, _ in entries for label in e.policies.values()}
    if metric not in summary["metrics"]:
        raise LeaderboardError(f"the runs have no {metric} values (a 2D model's runs measure psnr)")
    board = ranking(summary, budget, metric)
    table = markdown(board, sources, budget, episodes, len(objects), metric)
    if left_out:
        table += f"\n\n({left_out} of random's episodes left out: not every policy finished them.)"
    if note:
        table += f"\n\n({note}.)"
    table += "\n\n" + "\n".join(f"- {e.run}: {provenance(e.config)}" for e, _ in entries)
    if out is not None:
        tmp = out.with_name(out.name + ".tmp")   # the board is staged whole, then replaces OUT
        tmp.mkdir(parents=True, exist_ok=True)
        claim_folder(tmp, "--out")   # (a second leaderboard on OUT is refused before it clears anything)
        for old in tmp.iterdir():
            if old.name != LOCK_NAME:
                shutil.rmtree(old) if old.is_dir() else old.unlink()
        (tmp / "leaderboard.md").write_text(table + "\n")
        write_csv(board, sources, tmp / "leaderboard.csv", metric)
        (tmp / "tables.txt").write_text(summary["tables"] + "\n")
        plot(tmp, summary, list(summary["policies"]), budget)
        shutil.rmtree(out, ignore_errors=True)
        tmp.rename(out)
        folder_moved(tmp, out)
        release_folder(out)
    return table


