"""eval.ablation: the ablation table from eval.recon tables, checked on tables made by hand."""
import csv

import pytest

from eval.ablation import table


def _write(folder, rows):
    folder.mkdir(parents=True)
    with open(folder / "recon.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["object", "family", "method", "k", "iou"])
        w.writeheader()
        w.writerows(rows)


def _rows(model_iou, hull_iou):
    out = []
    for obj, (m, h) in enumerate(zip(model_iou, hull_iou, strict=True)):
        for k in (1, 5):
            out += [{"object": f"o{obj}", "family": "", "method": "model", "k": k, "iou": m * k / 5},
                    {"object": f"o{obj}", "family": "", "method": "model+carve", "k": k, "iou": m * k / 5},
                    {"object": f"o{obj}", "family": "", "method": "visual_hull", "k": k, "iou": h}]
    return out


def test_means_paired_differences_and_objects_below_the_hull(tmp_path):
    _write(tmp_path / "a" / "eval-outside", _rows([0.5, 0.6, 0.7], [0.55, 0.5, 0.5]))
    _write(tmp_path / "b" / "eval-outside", _rows([0.6, 0.7, 0.8], [0.55, 0.5, 0.5]))
    rows, text = table(tmp_path, ["a", "b"])
    cell = {(r["variant"], r["method"], r["k"]): r for r in rows}
    assert cell[("a", "model", 5)]["mean"] == pytest.approx(0.6)
    assert cell[("a", "model", 5)]["below_hull"] == 1 and cell[("b", "model", 5)]["below_hull"] == 0
    diff = cell[("b", "model - a", 5)]
    assert (diff["mean"], diff["lo"], diff["hi"]) == pytest.approx((0.1, 0.1, 0.1))
    assert "| b | 0.140 [" in text and "+0.100 [+0.100, +0.100]" in text and "1 of 3" in text
