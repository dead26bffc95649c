"""eval.ablation: the ablation table from eval.recon tables, checked on tables made by hand."""
import csv

import pytest

from eval.ablation import table


def _write_with(fields):
    def write(folder, rows):
        folder.mkdir(parents=True)
        with open(folder / "recon.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            w.writeheader()
            w.writerows(rows)
    return write


_write = _write_with(["object", "family", "method", "k", "iou"])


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


def test_psnr_table_of_the_2d_variants_only(tmp_path):
    """A variant whose network rows hold a PSNR (a 2D model) gets a PSNR table; a 3D one does not."""
    def with_psnr(rows, psnr):
        for r in rows:
            r["psnr"] = psnr[int(r["object"][1:])] + r["k"] if r["method"] == "model" else float("nan")
        return rows

    _write_psnr = _write_with(["object", "family", "method", "k", "iou", "psnr"])
    _write_psnr(tmp_path / "two" / "eval-holdout", with_psnr(_rows([0.5, 0.6], [0.4, 0.4]), [20.0, 22.0]))
    _write_psnr(tmp_path / "two-b" / "eval-holdout", with_psnr(_rows([0.5, 0.6], [0.4, 0.4]), [20.5, 23.5]))
    _write(tmp_path / "three" / "eval-holdout", _rows([0.5, 0.6], [0.4, 0.4]))
    rows, text = table(tmp_path, ["three", "two", "two-b"])
    psnr = {(r["variant"], r["method"], r["k"]): r for r in rows if "psnr" in r["method"]}
    assert psnr[("two", "model psnr", 5)]["mean"] == pytest.approx(26.0)
    assert psnr[("two-b", "model psnr - two", 5)]["mean"] == pytest.approx(1.0)
    assert not any(v == "three" for v, _, _ in psnr)
    assert "mean PSNR (dB)" in text and "| two-b | 23.00 [21.50, 24.50] | 27.00 [25.50, 28.50] | +1.00 [" in text
