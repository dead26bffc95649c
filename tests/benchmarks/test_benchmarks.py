"""benchmarks/: one-line errors for bad input."""
import json

import pytest


@pytest.mark.parametrize("module", ["benchmarks.decision", "benchmarks.iou", "benchmarks.psnr", "benchmarks.oracle",
                                    "benchmarks.features"])
def test_benchmarks_bad_input_one_line(small_dataset, tiny_checkpoint, tmp_path, module):
    """Every nbv benchmark names a missing checkpoint, a folder without a dataset and a dataset
    without the test split in one line, before any work (no traceback)."""
    from conftest import run_in_process
    empty = tmp_path / "empty"
    empty.mkdir()
    manifest = json.loads((small_dataset / "manifest.json").read_text())
    (empty / "manifest.json").write_text(json.dumps({**manifest, "objects": {}}))
    cases = [(["--checkpoint", str(tmp_path / "none.pt"), "--data", str(small_dataset)],
              f"error: {tmp_path / 'none.pt'}: checkpoint not found"),
             (["--checkpoint", str(tiny_checkpoint), "--data", str(tmp_path / "nodata")],
              f"error: {tmp_path / 'nodata'}: no manifest.json"),
             (["--checkpoint", str(tiny_checkpoint), "--data", str(empty)], "no objects in split 'test'")]
    if module == "benchmarks.oracle":
        cases.append((["--spin", "--checkpoint", str(tiny_checkpoint), "--data", str(tmp_path / "nodata")], "no manifest.json"))
    for args, needle in cases:
        r = run_in_process(module, args)
        assert r.returncode == 2 and needle in r.stderr and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr[-2000:])
