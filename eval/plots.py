"""Plots of the uncertainty-versus-error analysis (PNG, matplotlib, non-interactive)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from common.files import read_json
from common.plotting import new_axes, save_axes, save_figure


def spearman_plot(summary: dict, path: Path) -> None:
    vals = summary["decisions"]["spearman_values"]
    steps = sorted(vals, key=int)
    fig, ax = new_axes()
    for offset, key, label in ((-0.15, "error", "u vs true view error"), (0.15, "gain", "u vs IoU gain")):
        data = [[v for v in vals[s][key] if np.isfinite(v)] or [np.nan] for s in steps]
        ax.boxplot(data, positions=[int(s) + offset for s in steps], widths=0.25, manage_ticks=False)
        ax.plot([int(s) + offset for s in steps], [np.nanmean(d) for d in data], "o-", label=label)
    ax.axhline(0, color="k", lw=0.6)
    save_axes(fig, ax, "step (views acquired after the decision)", "Spearman rank correlation per decision",
              [int(s) for s in steps], path)


def ause_plot(decisions: list[dict], path: Path) -> None:
    fig, ax = new_axes((4, 4))
    u = np.array([r["ause_uncertainty"] for r in decisions])
    r = np.array([r["ause_random"] for r in decisions])
    ax.scatter(r, u, s=6, alpha=0.5, label=f"views ({(u < r).mean() * 100:.0f}% below the diagonal)")
    hi = float(max(u.max(), r.max())) if len(u) else 1.0
    ax.plot([0, hi], [0, hi], "k--", lw=0.8, label="uncertainty = random")
    ax.set_xlabel("AUSE of a random ordering")
    ax.set_ylabel("AUSE of the uncertainty ordering")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=150)
    import matplotlib.pyplot as plt  # matplotlib is slow to import: loaded only when used
    plt.close(fig)


def cosine_plot(grads: list[dict], path: Path) -> None:
    cos = np.array([g["cosine"] for g in grads], np.float64)
    cos = cos[np.isfinite(cos)]
    fig, ax = new_axes()
    ax.hist(cos, bins=np.linspace(-1, 1, 21), label=f"{len(cos)} positions, mean {cos.mean():+.2f}")
    save_axes(fig, ax, "cosine(grad uncertainty, grad true error) on the sphere", "positions",
              [-1, -0.5, 0, 0.5, 1], path)


def reliability_plot(calibration: dict, path: Path) -> None:
    """Reliability diagrams: validation raw, then test for each calibration fitted on validation per
    K (eval.calibration.methods_study), or test before and after the paper's beta for older studies."""
    import matplotlib  # matplotlib is slow to import: loaded only when used
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib is slow to import: loaded only when used
    panels = [(calibration["reliability"]["val"], "validation, raw")]
    methods = calibration.get("methods")
    if methods:
        for name, m in methods.items():
            worst = max(m["per_k"].values())
            panels.append((m["reliability"], f"test, {name} (fitted per K on val); ACE <= {worst:.3f} at every K"))
    else:
        panels += [(calibration["reliability"]["test_before"], "test, beta = 1"),
                   (calibration["reliability"]["test_after"], f"test, beta = {calibration['beta']}")]
    cols = min(len(panels), 3)
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.7 * cols, 3.5 * rows), squeeze=False)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    for ax, (b, title) in zip(axes.ravel(), panels, strict=False):
        edges = np.array(b["edges"])
        centres = (edges[:-1] + edges[1:]) / 2
        count = np.array(b["count"], np.float64)
        acc = np.array(b["accuracy"], np.float64)
        ax.bar(centres, np.where(count > 0, acc, 0), width=edges[1] - edges[0], edgecolor="k", alpha=0.7,
               label="accuracy")
        ax.plot([0, 1], [0, 1], "r--", lw=0.8, label="perfect calibration")
        ax2 = ax.twinx()
        ax2.plot(centres, count / max(count.sum(), 1), "g.", ms=4)
        ax2.set_yscale("log")
        ax2.set_ylabel("share of points (log)", fontsize=7)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("predicted occupancy (calibrated)")
        ax.set_ylabel("share occupied")
        ax.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    save_figure(fig, path, dpi=130)
    plt.close(fig)


def error_images_plot(pictures: list[dict], path: Path) -> None:
    import matplotlib  # matplotlib is slow to import: loaded only when used
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib is slow to import: loaded only when used
    cols = [("mask", "Mitsuba mask", "gray"), ("silhouette", "predicted silhouette", "gray"),
            ("error", "true error (combined)", "magma"), ("uncertainty", "view uncertainty", "viridis")]
    fig, axes = plt.subplots(len(pictures), 4, figsize=(8, 2 * len(pictures)), squeeze=False)
    for row, pic in zip(axes, pictures, strict=False):
        for ax, (key, title, cmap) in zip(row, cols, strict=False):
            ax.imshow(np.asarray(pic[key], np.float64), cmap=cmap)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(title if row is axes[0] else "", fontsize=8)
        row[0].set_ylabel(f"{pic['object']} i{pic['init']} s{pic['step']}", fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def analysis_plots(out: Path, summary: dict, decisions: list[dict], grads: list[dict], pictures: list[dict]) -> None:
    spearman_plot(summary, out / "spearman.png")
    ause_plot(decisions, out / "ause.png")
    if grads:
        cosine_plot(grads, out / "gradient_cosine.png")
    cal = out / "calibration.json"
    if cal.is_file():
        reliability_plot(read_json(cal, "a calibration study"), out / "reliability.png")
    if pictures:
        error_images_plot(pictures, out / "error_images.png")
