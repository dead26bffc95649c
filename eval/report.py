"""One self-contained HTML report of an nbv.run and its analysis: ``python -m eval.report RESULTS``.

Reads RESULTS/summary.json, tables.txt and the plots of nbv.run, and RESULTS/analysis/ of
eval.analyse when present; writes RESULTS/report.html (images embedded, readable offline) and
RESULTS/report.json (the same numbers). Missing analysis is stated on the page, not hidden. The
page ends with the project's answer at test-split scale, which a short run's analysis rests too
little on to give: every view score against the true error and the gain (``--answer``: eval.scores
folders, by default the shipped reference/uncertainty-3d and reference/uncertainty-2d), and the
gradient policy and calibration (``--answer-analysis``: an eval.analyse folder, by default
reference/nbv-test-3d/analysis).
"""
from __future__ import annotations

import argparse
import base64
import html
import json
import sys
from pathlib import Path

from common.cli import claim_output_folder, command, fail, shipped_path
from common.files import reading
from common.io import write_json_atomic, write_text_atomic
from common.stats import format_interval, too_few_note
from nbv.episodes.config_file import read_run_config
from nbv.results.summary import SUMMARY, summary_tables
from nbv.results.view3d import colour_toggle, panel

RUN_PLOTS = [("iou_vs_views.png", "Mean IoU against views acquired"),
             ("improvement_over_random.png", "IoU minus random, paired bootstrap 95% interval"),
             ("chosen_views.png", "Views chosen by each policy for the first object and init, each step's "
                                  "reconstruction under it (overview camera, the step's IoU; first column: ground truth)")]
ANALYSIS_PLOTS = [("spearman.png", "Spearman rank correlation per decision between view uncertainty and "
                                   "true view error / IoU gain, over the 20 candidates"),
                  ("ause.png", "Per-view AUSE of the uncertainty image against the true error image"),
                  ("error_images.png", "Chosen views: Mitsuba mask, predicted silhouette, true error, uncertainty"),
                  ("gradient_cosine.png", "Cosine between the ascent directions of uncertainty and of true error"),
                  ("reliability.png", "Reliability diagrams (20 bins)")]
ANSWER_PLOTS = [("spearman.png", "Spearman per decision of every score with the true view error and with the gain, "
                                 "per step, 95% interval over objects"),
                ("regret.png", "Top-1 regret of every score's pick against the best of the 20 candidates, per step")]
ANSWER_ANALYSIS_PLOTS = [("gradient_cosine.png", dict(ANALYSIS_PLOTS)["gradient_cosine.png"]),
                         ("reliability.png", "Reliability diagrams on test (20 bins) of each calibration, fitted on validation")]
ANSWER_SCORES_SHOWN = ("spearman_error", "spearman_error_surface", "spearman_error_colour", "spearman_gain",
                       "partial_spearman_gain", "regret", "regret_minus_random", "top5")
"""The measures of eval.scores shown per score (the colour error's where the decisions have it)."""
SUPERVISION_OF_GAIN = {"iou": "the 3D checkpoint", "psnr": "the 2D checkpoint"}


def _img(path: Path, caption: str) -> str:
    if not path.is_file():
        return f"<p class='missing'>{html.escape(path.name)}: not produced</p>"
    data = base64.b64encode(path.read_bytes()).decode()
    return (f"<figure><img src='data:image/png;base64,{data}' alt='{html.escape(caption)}'>"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _episode_panel(results: Path) -> str:
    """The interactive 3D panel of nbv.run's episode3d.json (plotly.js embedded), its candidates'
    measured gains brought up to date with the analysis."""
    import plotly.io  # plotly is slow to import: loaded only when used
    with reading(results / "episode3d.json", "a plotly figure (nbv.run's episode3d.json)"):
        fig = plotly.io.from_json((results / "episode3d.json").read_text())
    colour_toggle(fig, results)
    return panel(fig)


def _policy_tables(summary: dict) -> list[str]:
    """The run's tables (nbv.results.summary.summary_tables, the cells of tables.txt) as sortable HTML tables;
    the notes as paragraphs."""
    policies = list(summary["policies"])
    steps = max(int(k) for k in summary["policies"][policies[0]] if k.isdigit())
    parts = []
    for title, header, rows in summary_tables(summary, policies, steps):
        parts.append(f"<h3>{html.escape(title)}</h3>" if header else f"<p>{html.escape(title)}</p>")
        if header:
            parts.append(_table([h.strip() for h in header], [[c.strip() for c in r] for r in rows], sortable=True))
    return parts


SORT_SCRIPT = ("<script>document.querySelectorAll('table.sortable th').forEach((th,i)=>th.onclick=()=>{"
               "const t=th.closest('table'),rows=[...t.querySelectorAll('tr')].slice(1),"
               "key=r=>{const v=r.children[i].textContent,n=parseFloat(v.replace(/^[^-+0-9.]*/,''));return isNaN(n)?v:n},"
               "up=th.dataset.up!=='1';th.dataset.up=up?'1':'0';"
               "rows.sort((a,b)=>{const x=key(a),y=key(b);return (x>y?1:x<y?-1:0)*(up?1:-1)});"
               "rows.forEach(r=>t.appendChild(r))})</script>")
"""Click a column's header to sort the table's rows by it (numbers by value), again to reverse."""


def _table(header: list[str], rows: list[list], sortable: bool = False) -> str:
    def cell(v):
        return f"{v:.4f}" if isinstance(v, float) else html.escape(str(v))
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{cell(v)}</td>" for v in r) + "</tr>" for r in rows)
    cls = " class='sortable'" if sortable else ""
    return f"<table{cls}><tr>{head}</tr>{body}</table>"


def _load(path: Path, what: str):
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        fail(f"{path}: {what} is not valid JSON ({exc.msg})")


def _answer_section(folder: Path) -> tuple[list[str], dict | None]:
    """The project's answer from an eval.scores folder: its sentences, one row per score (every
    measure over all steps, with intervals), the Spearman with the true error per step, the figures."""
    path = folder / "scores.json"
    if not path.is_file():
        return [f"<p class='missing'>{html.escape(str(path))}: missing; <code>python -m eval.scores TUNE --out "
                f"{html.escape(str(folder))}</code> writes it.</p>"], None
    s = _load(path, "the scores of eval.scores")
    steps = [str(k) for k in s["steps"]]
    first = next(iter(s["table"].values()))["all"]
    shown = [m for m in ANSWER_SCORES_SHOWN if m in first]
    errors = [(m, title) for m, title in (("spearman_error", "the true view error"),
                                          ("spearman_error_colour", "the true colour error")) if m in first]
    parts = [f"<p>{s['decisions']} decisions ({s['objects']} objects x {s['inits']} first views, steps "
             f"{steps[0]}-{steps[-1]}), {s['candidates_per_decision']} candidates each, every score on the same "
             f"candidates and captures; {html.escape(s['gain'].upper())} gain. From <code>{html.escape(str(folder))}</code>.</p>",
             "<ul>" + "".join(f"<li>{html.escape(line)}</li>" for line in s["answer"]) + "</ul>",
             _table(["score", *shown], [[name, *(format_interval(row["all"][m]) for m in shown)]
                                       for name, row in s["table"].items()])]
    for measure, title in errors:
        parts += [f"<p>Spearman with {title} per step:</p>",
                  _table(["score", *(f"step {k}" for k in steps)],
                         [[name, *(format_interval(row[k][measure]) for k in steps)] for name, row in s["table"].items()])]
    parts += [_img(folder / name, cap) for name, cap in ANSWER_PLOTS]
    return parts, {k: s[k] for k in ("decisions", "objects", "inits", "steps", "gain", "answer")}


def _answer_analysis_section(folder: Path) -> tuple[list[str], dict | None]:
    """The gradient policy and calibration at scale, from an eval.analyse folder: its paragraph,
    its calibration tables, the cosine histogram and the reliability diagrams."""
    path = folder / "analysis.json"
    if not path.is_file():
        return [f"<p class='missing'>{html.escape(str(path))}: missing; <code>python -m eval.analyse</code> writes it.</p>"], None
    a = _load(path, "the analysis")
    parts = [f"<p>From <code>{html.escape(str(folder))}</code>:</p>"]
    if a.get("gradients", {}).get("n"):
        parts.append(_gradient_paragraph(a["gradients"]))
    if a.get("calibration"):
        parts += _calibration_section(a["calibration"])
    parts += [_img(folder / name, cap) for name, cap in ANSWER_ANALYSIS_PLOTS]
    return parts, {k: a[k] for k in ("gradients", "calibration") if k in a}


def _calibration_section(c: dict) -> list[str]:
    parts = ["<h3>Calibration</h3>", _table(["beta"] + [str(b) for b in c["beta_table"]],
                                            [["validation ACE"] + list(c["beta_table"].values())]),
             f"<p>Chosen beta {c['beta']}; test ACE {c['test_ace_before']:.4f} before, "
             f"{c['test_ace_after']:.4f} after (paper: 0.064 -> 0.017).</p>"]
    methods = c.get("methods")
    if methods:
        ks = list(next(iter(methods.values()))["per_k"])
        def cells(v: dict, fit: str) -> list:
            spans = v.get(f"{fit}_interval", {})
            return [f"{v[fit][k]:.3f} [{spans[k][0]:.3f}, {spans[k][1]:.3f}]" if k in spans else v[fit][k] for k in ks]
        rows = [[m, *cells(v, "per_k")] for m, v in methods.items()]
        rows += [[f"{m}, fitted on all K pooled", *cells(v, "pooled")] for m, v in methods.items() if m != "raw"]
        parts += ["<p>Test ACE per K, each method fitted on validation at that K, or on all K pooled, with its 95 % "
                  "interval over test objects (target: 0.03 or below at every K):</p>",
                  _table(["method", *(f"K={k}" for k in ks)], rows)]
    return parts


def _gradient_paragraph(g: dict) -> str:
    few = f" ({too_few_note(g.get('decisions', 0))})" if too_few_note(g.get("decisions", 0)) else ""
    text = (f"Gradient policy: cosine between the uncertainty and true-error ascent directions on the sphere, mean "
            f"{g['cosine_mean']:+.3f} [{g.get('cosine_lo', float('nan')):+.3f}, {g.get('cosine_hi', float('nan')):+.3f}], "
            f"median {g['cosine_median']:+.3f}, positive at {100 * g['share_positive']:.0f}% of {g['n']} positions of "
            f"{g.get('decisions', '?')} decisions{few}. True-error gradient (Mitsuba AD + PyTorch) against central "
            f"finite differences: median relative error {g['fd_rel_error_median']:.3f} over {g['fd_checks']} checks.")
    if "steps" in g:
        st = g["steps"]
        text += (f" Of {st['n']} gradient steps, the view's true error rose at {100 * st['share_error_rose']:.0f}%; of the "
                 f"{st['moved']} that changed the IoU once acquired, {100 * st['share_lowered_error']:.0f}% lowered the "
                 f"reconstruction's error (IoU gain per step {format_interval(st['iou_gain'])}).")
    if "zero_step" in g:
        z = g["zero_step"]
        text += (f" A step of size 0, measured again at {z['n']} positions: IoU change at most {z['max_abs_iou_change']:.1e}, "
                 f"cosine change at most {z['max_abs_cosine_change']:.1e}.")
    return f"<p>{html.escape(text)}</p>"


def build_report(results: Path, answers: list[Path] = (), answer_analysis: Path | None = None) -> tuple[str, dict]:
    summary_path = results / "summary.json"
    if not summary_path.is_file():
        fail(f"{summary_path}: missing; RESULTS must be a folder written by python -m nbv.run")
    summary = SUMMARY.read(_load(summary_path, "the run summary"), summary_path)
    config = read_run_config(results, missing_ok=True)
    analysis_path = results / "analysis" / "analysis.json"
    analysis = _load(analysis_path, "the analysis") if analysis_path.is_file() else None
    parts = [f"<h1>Next-best-view report: {html.escape(str(results))}</h1>",
             f"<p>{summary['objects']} objects x {summary['inits']} initialisations; checkpoint "
             f"{html.escape(str(config.get('checkpoint', '?')))}, split {html.escape(str(config.get('split', '?')))}, "
             f"preset {html.escape(str(config.get('preset', '?')))}.</p>",
             "<h2>Policies</h2>", *_policy_tables(summary)]
    if "candidate_gap_closed" in summary:
        parts.append("<p>Share of the random-to-oracle gap closed by candidate: " + ", ".join(
            f"step {k}: {100 * v:.0f}%" for k, v in summary["candidate_gap_closed"].items()) + "</p>")
    parts += [_img(results / name, cap) for name, cap in RUN_PLOTS]
    if (results / "episode3d.json").is_file():
        parts += ["<h2>The first episode in 3D</h2>", "<p>Every policy's episode of the first object and init: the "
                  "ground truth (faint), the reconstruction after each step (the slider), the acquired cameras in order "
                  "with their IoU, and each decision's candidates coloured by the policy's score or, where measured, by "
                  "the IoU gain they bring (the buttons); the pick is the red diamond. Drag to turn, scroll to zoom. "
                  "<code>python -m nbv.view RESULTS --object ID --init I</code> draws any other.</p>", _episode_panel(results)]
    report = {"run": {k: v for k, v in summary.items() if k != "tables"}, "config": config}
    parts.append("<h2>Does uncertainty predict error?</h2>")
    if analysis is None:
        parts.append(f"<p class='missing'>No analysis: run <code>python -m eval.analyse {html.escape(str(results))}</code>.</p>")
    else:
        report["analysis"] = analysis
        d = analysis["decisions"]
        rows = []
        for step in d["spearman_uncertainty_error"]:
            rows.append([step] + [d[k][step].get(stat, float("nan"))
                                  for k in ("spearman_uncertainty_error", "spearman_uncertainty_error_surface",
                                            "spearman_uncertainty_gain") for stat in ("mean", "median")]
                        + [d["spearman_uncertainty_error"][step]["n"], too_few_note(d["spearman_uncertainty_error"][step]["n"])])
        parts.append(f"<p>{d['decisions']} decisions, {d['candidates']} candidates replayed (replayed uncertainty "
                     f"matches the recorded one to {d['replay_max_abs_diff']:.1e}). This is what this run's analysis rests "
                     "on: a few decisions per step swing a mean Spearman far. The answer at test-split scale, every "
                     "score on the same decisions, is the last section.</p>")
        parts.append(_table(["step", "u~error mean", "u~error median", "u~surface error mean",
                             "u~surface error median", "u~IoU gain mean", "u~IoU gain median", "decisions", "note"], rows))
        a = d["ause"]
        parts.append(f"<p>AUSE (lower is better): uncertainty {a['uncertainty_mean']:.4f}, random "
                     f"{a['random_mean']:.4f}; the uncertainty ordering beats random on "
                     f"{100 * a['share_below_random']:.0f}% of {a['views']} views.</p>")
        g = analysis.get("gradients", {})
        if g.get("n"):
            parts.append(_gradient_paragraph(g))
        if analysis.get("calibration"):
            parts += _calibration_section(analysis["calibration"])
        parts += [_img(results / "analysis" / name, cap) for name, cap in ANALYSIS_PLOTS]
    if answers:
        parts.append("<h2>The project's answer at test-split scale</h2>")
        report["answers"] = []
        for folder in answers:
            answer_parts, record = _answer_section(folder)
            title = SUPERVISION_OF_GAIN.get(record["gain"], record["gain"]) if record else str(folder)
            parts += [f"<h3>{html.escape(title[0].upper() + title[1:])}</h3>", *answer_parts]
            report["answers"].append(record)
    if answer_analysis is not None:
        parts.append("<h3>The gradient policy and calibration at scale</h3>")
        analysis_parts, report["answer_analysis"] = _answer_analysis_section(answer_analysis)
        parts += analysis_parts
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto}img{max-width:100%}"
             "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 6px;font-size:90%}"
             ".missing{color:#a00}pre{background:#f6f6f6;padding:8px}table.sortable th{cursor:pointer}")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>NBV report</title><style>{style}</style>"
            f"</head><body>{''.join(parts)}{SORT_SCRIPT}</body></html>")
    return page, report


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m eval.report", description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="an nbv.run output folder")
    p.add_argument("--answer", type=Path, nargs="+",
                   default=[shipped_path("reference/uncertainty-3d"), shipped_path("reference/uncertainty-2d")],
                   help="eval.scores folders: every view score against the true error and the gain at scale "
                        "(default: the shipped answers for the 3D and the 2D checkpoint)")
    p.add_argument("--answer-analysis", type=Path, default=shipped_path("reference/nbv-test-3d/analysis"),
                   help="an eval.analyse folder: the gradient policy and calibration at scale (default: the shipped one)")
    p.add_argument("--no-answer", action="store_true", help="leave the answers at scale out")
    args = p.parse_args(argv)
    if not args.results.is_dir():
        fail(f"{args.results}: not a folder")
    claim_output_folder(args.results, "RESULTS")
    page, report = build_report(args.results, *(([], None) if args.no_answer else (args.answer, args.answer_analysis)))
    write_text_atomic(args.results / "report.html", page)
    write_json_atomic(args.results / "report.json", report)
    print(f"report: {(args.results / 'report.html').resolve()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
