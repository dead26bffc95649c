"""Matplotlib axes on the non-interactive backend, labelled and saved the same way everywhere."""
from __future__ import annotations

import os
from pathlib import Path

from common.files import writing


def new_axes(size=(5, 3.4)):
    """A (figure, axes) pair on the non-interactive backend."""
    import matplotlib  # matplotlib is slow to import: loaded only when used
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib is slow to import: loaded only when used
    return plt.subplots(figsize=size)


def save_axes(fig, ax, xlabel: str, ylabel: str, xticks: list[int], path: Path) -> None:
    """Label, grid, legend, save at 150 dpi and close."""
    import matplotlib.pyplot as plt  # matplotlib is slow to import: loaded only when used
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_xticks(xticks)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=150)
    plt.close(fig)


def save_figure(fig, path: Path, dpi: int) -> None:
    """Save ``fig`` to ``path`` (its format from the suffix) whole or not at all: a temporary file, then a rename."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with writing(path):
            fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
