"""An interactive 3D view of one (object, init) of an nbv.run folder, every policy of it: plotly.

For each policy and step it shows the ground-truth mesh (faint), the reconstruction after the step
(marching cubes of nbv.run's decision grid, replayed from the recorded poses as chosen_views.png
is), the acquired cameras as numbered frustums with the step's IoU, the decision's candidates as
points on the camera sphere coloured by the policy's score (the uncertainty, the scorer's score,
the distance for fvs, the measured IoU for the oracle) with the pick marked, and the gradient
policy's iterates as a path. A menu switches policy, a slider steps through the episode, and a
toggle recolours the candidates by their measured IoU gain where the run measured it (the
oracle's finalists; the candidate policy's decisions that eval.analyse replayed).

The figure is plain plotly JSON; :func:`page` makes it a self-contained HTML file with plotly.js
embedded (nothing is loaded from the network).
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from common.protocol import FOV_DEG
from nbv.episodes.episode import Episode
from nbv.results.figures import replayed_steps
from nbv.results.run_folder import load_rows, read_candidates
from render.dataset import object_dir

FRUSTUM_DEPTH = 0.12          # how far a drawn camera's frustum reaches
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#7f7f7f")


def _round(a) -> list:
    return np.round(np.asarray(a, dtype=np.float64), 4).tolist()


def frustum_lines(c2w: np.ndarray) -> np.ndarray:
    """(16, 3) the line strip of a camera's frustum (None-free: drawn as one path): apex to each
    corner and back, then the far rectangle, ``FRUSTUM_DEPTH`` along the view, 60 degree field of view."""
    h = FRUSTUM_DEPTH * np.tan(np.radians(FOV_DEG / 2))
    corners = [np.array([x, y, -FRUSTUM_DEPTH]) for x, y in ((-h, -h), (h, -h), (h, h), (-h, h))]
    local = []
    for c in corners:
        local += [np.zeros(3), c]
    local += [corners[0], corners[1], corners[2], corners[3], corners[0], np.zeros(3), corners[0], corners[0]]
    pts = np.array(local)
    return pts @ c2w[:3, :3].T + c2w[:3, 3]


def measured_gains(results: Path, object_id: str, init: int) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """{step: (candidate positions (N, 3), IoU gain (N,))} of the candidate policy's decisions that
    eval.analyse replayed for (object, init) (RESULTS/analysis/decisions.csv), {} without it."""
    path = results / "analysis" / "decisions.csv"
    if not path.is_file():
        return {}
    out: dict[int, list] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            if r["object"] == object_id and int(r["init"]) == init:
                out.setdefault(int(r["step"]), []).append(([float(r[c]) for c in "xyz"], float(r["iou_gain"])))
    return {s: (np.array([p for p, _ in v]), np.array([g for _, g in v])) for s, v in out.items()}


def episode_figure(results: Path, data: Path, make_field, object_id: str | None = None, init: int | None = None,
                   mesh_resolution: int = 32, meshes: dict | None = None):
    """The plotly Figure of (object, init) (default: the run's first) of the run folder ``results``,
    reconstructions by fresh fields of ``make_field()`` (nbv.results.run_folder.run_field_factory);
    ``meshes``: nbv.results.figures.replayed_steps's cache, shared with chosen_views.png."""
    import plotly.graph_objects as go  # plotly is slow to import: loaded only when used
    rows = load_rows(results)
    object_id = object_id or rows[0]["object"]
    init = int(rows[0]["init"]) if init is None else init
    sel = [r for r in rows if r["object"] == object_id and int(r["init"]) == init]
    if not sel:
        raise ValueError(f"{results}: no episode of object {object_id} init {init}")
    policies = list(dict.fromkeys(r["policy"] for r in sel))
    steps = max(int(r["step"]) for r in sel)
    cands = read_candidates(results)
    ep = Episode(object_dir(data, object_id), 1)
    import trimesh  # trimesh is slow to import: loaded only when used
    gt = trimesh.load(object_dir(data, object_id) / "mesh.ply", force="mesh")
    traces = [go.Mesh3d(x=_round(gt.vertices[:, 0]), y=_round(gt.vertices[:, 1]), z=_round(gt.vertices[:, 2]),
                        i=gt.faces[:, 0].tolist(), j=gt.faces[:, 1].tolist(), k=gt.faces[:, 2].tolist(),
                        color="#bbbbbb", opacity=0.18, name="ground truth", hoverinfo="name", showlegend=True)]
    owner = [None]                    # per trace: (policy, step) that shows it, None: always shown
    meshes = {} if meshes is None else meshes
    for pi, p in enumerate(policies):
        colour = COLOURS[pi % len(COLOURS)]
        cams, labels = [], []
        for r, (_, _, c2w), mesh in replayed_steps(ep, init, [x for x in sel if x["policy"] == p], make_field,
                                                   mesh_resolution, meshes):
            s = int(r["step"])
            cams.append(c2w)
            labels.append(f"{s}: IoU {float(r['iou']):.3f}" if r["iou"] else str(s))
            if mesh is not None:
                v, f = mesh.vertices, mesh.faces
                traces.append(go.Mesh3d(x=_round(v[:, 0]), y=_round(v[:, 1]), z=_round(v[:, 2]), i=f[:, 0].tolist(),
                                        j=f[:, 1].tolist(), k=f[:, 2].tolist(), color=colour, opacity=0.55,
                                        name=f"reconstruction, {labels[-1]}", hoverinfo="name", showlegend=True))
                owner.append((p, s))
            lines = np.concatenate([np.vstack([frustum_lines(c), np.full((1, 3), np.nan)]) for c in cams])
            traces.append(go.Scatter3d(x=_round(lines[:, 0]), y=_round(lines[:, 1]), z=_round(lines[:, 2]),
                                       mode="lines", line={"color": colour, "width": 3}, name="acquired cameras",
                                       hoverinfo="skip", showlegend=True))
            owner.append((p, s))
            centres = np.array([c[:3, 3] for c in cams])
            traces.append(go.Scatter3d(x=_round(centres[:, 0]), y=_round(centres[:, 1]), z=_round(centres[:, 2]),
                                       mode="markers+text", text=[lb.split(":")[0] for lb in labels],
                                       hovertext=labels, hoverinfo="text", marker={"size": 3, "color": colour},
                                       textfont={"size": 12, "color": colour}, name="views in order", showlegend=False))
            owner.append((p, s))
            pos = cands.get((object_id, init, p, s))
            scores = np.asarray(json.loads(r["candidate_uncertainty"]), dtype=np.float64)
            if s > 1 and pos is not None and len(pos) and len(pos) == len(scores):
                hover = [f"score {a:.4g}" for a in scores]
                mode = "markers+lines" if p == "gradient" else "markers"   # the gradient's iterates, in order
                traces.append(go.Scatter3d(
                    x=_round(pos[:, 0]), y=_round(pos[:, 1]), z=_round(pos[:, 2]), mode=mode, hovertext=hover,
                    hoverinfo="text", line={"color": "#555555", "width": 2},
                    marker={"size": 5, "color": _colours(scores), "colorscale": "Viridis", "showscale": True,
                            "colorbar": {"title": {"text": "score"}, "len": 0.5}},
                    name=f"candidates of step {s}", showlegend=True,
                    meta={"policy": p, "step": s, "scores": _colours(scores)}))
                owner.append((p, s))
                pick = centres[-1]
                traces.append(go.Scatter3d(x=[pick[0]], y=[pick[1]], z=[pick[2]], mode="markers",
                                           marker={"size": 9, "symbol": "diamond-open", "color": "#d62728"},
                                           name="the pick", hoverinfo="name", showlegend=True))
                owner.append((p, s))
    fig = go.Figure(traces)
    title = f"{object_id}, init {init}"
    _controls(fig, policies, steps, owner, title)
    fig.update_layout(
        title={"text": f"{title}: {policies[0]}", "x": 0.02}, meta={"object": object_id, "init": init},
        height=640, margin={"l": 0, "r": 0, "t": 40, "b": 0}, legend={"x": 0.0, "y": 0.92},
        scene={"aspectmode": "cube", **{ax: {"range": [-1.0, 1.0], "showbackground": False} for ax in
                                        ("xaxis", "yaxis", "zaxis")}})
    colour_toggle(fig, results)
    return fig


def _measured_for(policy: str, step: int, pos: np.ndarray, scores: np.ndarray, gains: dict) -> np.ndarray:
    """(N,) measured IoU gain of a decision's candidates (NaN where not measured): the oracle's own
    scores (IoU after acquiring, relative to its best), or eval.analyse's gains of the same positions."""
    if policy == "oracle":
        return scores - np.nanmax(scores) if np.isfinite(scores).any() else scores
    out = np.full(len(pos), np.nan)
    if step in gains and policy in ("candidate", "candidate+scorer", "fvs"):
        gp, g = gains[step]
        for k, p in enumerate(pos):
            d = np.linalg.norm(gp - p, axis=1)
            if len(d) and d.min() < 1e-3:   # (the figure keeps 4 decimals; candidates lie far apart)
                out[k] = g[int(np.argmin(d))]
    return out


def _colours(values) -> list:
    """Marker colours: the values, with unmeasured (NaN) ones shown grey."""
    return [round(float(v), 5) if np.isfinite(v) else "#cccccc" for v in np.asarray(values, dtype=np.float64)]


def colour_toggle(fig, results: Path) -> None:
    """The buttons that colour the candidates by the policy's score or by their measured IoU gain (the
    oracle's own measurements; eval.analyse's replayed decisions in ``results``, when it has run):
    added, or brought up to date (eval.report calls it again after the analysis)."""
    idx = [k for k, t in enumerate(fig.data) if t.meta and "scores" in t.meta]
    if not idx:
        return
    object_id, init = fig.layout.meta["object"], fig.layout.meta["init"]
    gains = measured_gains(results, object_id, init)
    by_score, by_gain, hovers = [], [], []
    for k in idx:
        t = fig.data[k]
        pos = np.stack([np.asarray(t.x, dtype=np.float64), np.asarray(t.y, dtype=np.float64),
                        np.asarray(t.z, dtype=np.float64)], -1)
        scores = np.array([v if isinstance(v, int | float) else np.nan for v in t.meta["scores"]], dtype=np.float64)
        measured = _measured_for(t.meta["policy"], t.meta["step"], pos, scores, gains)
        by_score.append(t.meta["scores"])
        by_gain.append(_colours(measured))
        hovers.append([f"score {a:.4g}; measured gain {b:+.4g}" if np.isfinite(b) else f"score {a:.4g}; gain not measured"
                       for a, b in zip(scores, measured, strict=True)])
    for k, h in zip(idx, hovers, strict=True):
        fig.data[k].hovertext = h
    buttons = [{"label": "colour: policy's score", "method": "restyle",
                "args": [{"marker.color": by_score, "marker.colorbar.title.text": "score"}, idx]},
               {"label": "colour: measured IoU gain", "method": "restyle",
                "args": [{"marker.color": by_gain, "marker.colorbar.title.text": "IoU gain"}, idx]}]
    menus = [m for m in fig.layout.updatemenus if m.type != "buttons"]
    fig.update_layout(updatemenus=[*menus, {"buttons": buttons, "type": "buttons", "direction": "right", "x": 0.25,
                                            "y": 1.0, "xanchor": "left", "yanchor": "top"}])


def _controls(fig, policies: list[str], steps: int, owner: list, title: str) -> None:
    """The policy menu and one step slider per policy (the menu swaps them)."""
    def visible(policy: str, step: int) -> list[bool]:
        return [o is None or o == (policy, step) for o in owner]

    def slider(policy: str) -> dict:
        return {"active": steps - 1, "currentvalue": {"prefix": "step "}, "pad": {"t": 10},
                "steps": [{"label": str(s), "method": "restyle", "args": [{"visible": visible(policy, s)}]}
                          for s in range(1, steps + 1)]}

    for k, v in enumerate(visible(policies[0], steps)):
        fig.data[k].visible = v
    fig.update_layout(
        sliders=[slider(policies[0])],
        updatemenus=[{"buttons": [{"label": p, "method": "update",
                                   "args": [{"visible": visible(p, steps)},
                                            {"sliders": [slider(p)], "title.text": f"{title}: {p}"}]}
                                  for p in policies], "x": 0.0, "y": 1.0, "xanchor": "left", "yanchor": "top"}])


def page(fig, title: str) -> str:
    """A self-contained HTML page of the figure, plotly.js embedded (opens offline)."""
    return fig.to_html(include_plotlyjs=True, full_html=True, div_id="episode3d",
                       config={"displaylogo": False}).replace("<head>", f"<head><title>{title}</title>", 1)


def panel(fig) -> str:
    """The figure as an HTML fragment with plotly.js embedded, for a page of one's own."""
    return fig.to_html(include_plotlyjs=True, full_html=False, div_id="episode3d", config={"displaylogo": False})
