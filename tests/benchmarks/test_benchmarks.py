"""benchmarks/: one-line errors for bad input."""
import json

import numpy as np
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


def test_solids_benchmark_smoke(tmp_path):
    """benchmarks.solids at a tiny size: its table's columns, and each ratio the quotient of the two
    timings printed beside it (measured in the same run, not a constant)."""
    import trimesh
    from conftest import run_in_process
    box = trimesh.creation.box([1.0, 0.6, 0.4])
    box.export(tmp_path / "box.obj")
    holey = trimesh.creation.icosphere(3)
    holey.update_faces(np.arange(len(holey.faces)) != 0)
    holey.export(tmp_path / "holey.stl")
    r = run_in_process("benchmarks.solids", ["--source", str(tmp_path), "--parts", "2", "--builds", "0"])
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    assert lines[0].split() == ["meshes", "n", "earlier", "s/mesh", "checked", "s/mesh", "ratio", "build", "ratio"]
    rows = {line[:34].strip(): line[34:].split() for line in lines[1:] if line.startswith("accepted")}
    assert rows["accepted either way"][0] == "4" and rows["accepted cleaned"][0] == "1"
    for _n, earlier, checked, ratio, _build in rows.values():
        assert float(earlier) > 0 and float(ratio) == pytest.approx(float(checked) / float(earlier), rel=0.02, abs=0.01)


def test_formats_benchmark_smoke():
    """benchmarks.formats at 11 frames: a row per layout, each ratio its seconds over CO3D's."""
    from conftest import run_in_process
    r = run_in_process("benchmarks.formats", ["--frames", "11", "--repeats", "1"])
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("layout"))
    rows = {line[:18].strip(): line[18:].split() for line in lines[start + 1:]}
    assert list(rows) == ["co3d", "transforms.json", "colmap (text)", "colmap (binary)", "blender"]
    assert rows["co3d"][2] == "1.00"
    for frames, seconds, ratio in rows.values():
        assert frames == "11" and _quotient_fits(ratio, seconds, rows["co3d"][1])


def _decimals(text: str) -> int:
    return len(text.split(".")[1]) if "." in text else 0


def _quotient_fits(ratio: str, num: str, den: str) -> bool:
    """Whether the printed ``ratio`` ("1.6x") is num / den of the two printed measurements, allowing
    for each one's rounding to the digits it was printed with."""
    r, a, b = float(ratio.rstrip("x")), float(num), float(den)
    ea, eb, er = (0.5 * 10 ** -_decimals(t) for t in (num, den, ratio.rstrip("x")))
    lo = max(a - ea, 0.0) / (b + eb)
    hi = (a + ea) / (b - eb) if b - eb > 0 else float("inf")     # (a timing printed as 0.00 bounds nothing above)
    return lo - er <= r <= hi + er and r > 0


@pytest.fixture(scope="module")
def test_split(small_dataset, tmp_path_factory):
    """The small dataset with two of its objects as the test split (the benchmarks measure on it)."""
    out = tmp_path_factory.mktemp("bench") / "data"
    out.mkdir()
    (out / "objects").symlink_to(small_dataset / "objects")
    manifest = json.loads((small_dataset / "manifest.json").read_text())
    manifest["objects"] = {k: {**v, "split": "test"} for k, v in list(manifest["objects"].items())[:2]}
    (out / "manifest.json").write_text(json.dumps(manifest))
    return out


@pytest.mark.parametrize("module, args, header, ratios", [
    # (the ratio column, its numerator's, its denominator's) in the table's rows
    ("benchmarks.decision", ["--skip-direct"], ["object", "K", "fast", "s", "regrid"], [(5, 3, 2)]),
    ("benchmarks.features", [], ["object", "K", "without", "s", "+visibility"], [(4, 3, 2)]),
    ("benchmarks.psnr", ["--inputs", "1", "--candidates", "2", "--psnr-views", "2", "--psnr-pixels", "50"],
     ["K", "reuse", "s", "direct", "s"], [(3, 2, 1)]),
])
def test_nbv_benchmarks_smoke(test_split, tiny_checkpoint, tiny_2d_checkpoint, module, args, header, ratios):
    """Each benchmark at a tiny size: its table's columns, and each ratio the quotient of the two
    timings measured in the same run and printed beside it."""
    from conftest import run_in_process
    checkpoint = tiny_2d_checkpoint if module == "benchmarks.psnr" else tiny_checkpoint   # PSNR: a 2D model
    steps = [] if module == "benchmarks.psnr" else ["--budget", "2", "--grid", "16"]
    r = run_in_process(module, ["--data", str(test_split), "--checkpoint", str(checkpoint), "--episodes", "1",
                                *steps, *args])
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    start = next(i for i, line in enumerate(lines) if line.split()[:len(header)] == header)
    rows = [line.split() for line in lines[start + 1:] if line.split() and line.split()[0].startswith(("part", "1"))]
    assert rows, r.stdout
    for row in rows:
        for ratio, num, den in ratios:
            assert _quotient_fits(row[ratio], row[num], row[den]), (row, ratio)


def test_ground_truth_and_tune_benchmarks_smoke():
    """benchmarks.ground_truth (one object, two views) and benchmarks.tune (two candidates, four
    settings): their tables, each speed-up the quotient of the two timings it compares."""
    from conftest import run_in_process
    r = run_in_process("benchmarks.ground_truth", ["--objects", "1", "--views", "2", "--resolution", "32", "--spp", "2"])
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.strip().splitlines()
    start = next(i for i, line in enumerate(lines) if line.split()[:3] == ["object", "views/s", "(path)"])
    row = lines[start + 1].split()
    assert len(row) == 10 and _quotient_fits(row[8], row[7], row[6])          # contains s / occupancy s
    r = run_in_process("benchmarks.tune", ["--candidates", "2", "--settings", "4", "--threads", "1"])
    assert r.returncode == 0, r.stderr[-2000:]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in r.stdout.splitlines() if line.startswith("| ")]
    assert rows[0] == ["way", "seconds", "kernel seconds", "minor page faults", "speed-up", "values"]
    naive = rows[1]
    assert naive[4] == "1.0x" and len(rows) == 4
    for row in rows[2:]:
        assert _quotient_fits(row[4], naive[1], row[1]) and row[5] == "equal", row


def test_oracle_benchmark_smoke(test_split, tiny_checkpoint):
    """benchmarks.oracle on one decision: a row per screen and finalist count, each 'vs exact' the
    exact oracle's model seconds over the row's, and the exact oracle choosing the best-scored view."""
    from conftest import run_in_process
    r = run_in_process("benchmarks.oracle", ["--data", str(test_split), "--checkpoint", str(tiny_checkpoint),
                                             "--episodes", "1", "--budget", "2", "--oracle-points", "1000",
                                             "--screens", "200", "--finalists", "1,2", "--bands", "0.3",
                                             "--screen-spp", "2"])
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split()[:3] == ["screen", "S", "finalists"])
    rows = [line.split() for line in lines[start + 1:start + 8]]
    assert [row[0] for row in rows] == ["(exact)", "200", "200", "band", "band", "band", "band"]
    exact = rows[0][-2]
    for row in rows:
        assert _quotient_fits(row[-1], exact, row[-2]), row
    assert "same view in" in r.stdout and "real calls: exact oracle" in r.stdout


def test_iou_benchmark_smoke(test_split, tiny_checkpoint):
    """benchmarks.iou on one object at K = 1..2: a row per margin, each 'vs exact' the exact IoU's
    seconds over the banded ones printed beside it, and the banded IoU within the printed bound."""
    from conftest import run_in_process
    r = run_in_process("benchmarks.iou", ["--data", str(test_split), "--checkpoint", str(tiny_checkpoint),
                                          "--episodes", "1", "--budget", "2", "--grid", "16", "--points", "20000",
                                          "--margins", "0.1,0.3"])
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    exact = next(line for line in lines if line.startswith("IoU on 20000 points")).split("exact ")[1].split()[0]
    start = next(i for i, line in enumerate(lines) if line.split()[:2] == ["margin", "asked"])
    rows = [line.split() for line in lines[start + 1:start + 3]]
    for margin, (m, asked, differ_max, differ_all, d_iou, banded, with_grid, vs_exact, vs_with_grid) in zip(
            ("0.10", "0.30"), rows, strict=True):
        assert m == margin and 0 <= float(asked.rstrip("%")) <= 100 and int(differ_max) <= int(differ_all)
        assert 0 <= float(d_iou) <= 1
        assert _quotient_fits(vs_exact, exact, banded) and _quotient_fits(vs_with_grid, exact, with_grid)
    assert float(rows[1][1].rstrip("%")) >= float(rows[0][1].rstrip("%"))   # a wider margin asks the network more


def test_pool_benchmark_smoke(tiny_2d_checkpoint):
    """benchmarks.pool on a generated sequence of 30 frames: a row per policy, and the printed speed-up
    of candidate's 10 candidates the quotient of the two rows it compares."""
    from conftest import run_in_process
    r = run_in_process("benchmarks.pool", ["--frames", "30", "--checkpoint", str(tiny_2d_checkpoint),
                                           "--grid", "16"])
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split() == ["policy", "s/decision", "max", "s"])
    rows = {line[:24].strip(): line[24:].split() for line in lines[start + 1:start + 8]}
    assert list(rows) == ["candidate", "fvs", "random", "even", "odd", "candidate, grid built", "candidate, every frame"]
    assert all(float(mean) <= float(peak) for mean, peak in rows.values())
    ratio = next(line for line in lines if line.startswith("candidate's 10 candidates")).split(": ")[1].split()[0]
    assert _quotient_fits(ratio, rows["candidate, every frame"][0], rows["candidate, grid built"][0])


def test_training_benchmark_smoke():
    """benchmarks.training at the tiny profile with the 2D row and two IoU chunk sizes: its tables,
    each chunk's speed-up the first chunk's total seconds over its own, and every chunk size giving
    the same occupancy."""
    from conftest import run_in_process
    r = run_in_process("benchmarks.training", ["--profiles", "tiny", "--repeats", "1", "--two-d",
                                               "--iou-chunks", "500,4000", "--iou-points", "4000"])
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("profile"))
    name, params, train, queries, peak = lines[start + 1].split()
    assert name == "tiny" and all(float(v.replace(",", "")) > 0 for v in (params, train, queries, peak))
    start = next(i for i, line in enumerate(lines) if line.split()[:2] == ["chunk", "K=1"])
    chunks = [line.split() for line in lines[start + 1:start + 3]]
    assert [row[0] for row in chunks] == ["500", "4000"] and chunks[0][7] == "1.00x"
    assert _quotient_fits(chunks[1][7], chunks[0][6], chunks[1][6]) and float(chunks[1][8]) < 1e-4
    two_d = lines[next(i for i, line in enumerate(lines) if line.startswith("2D supervision")) + 1].split()
    assert two_d[0] == "tiny" and float(two_d[3].replace(",", "")) > 0


def test_cluster_benchmark_smoke(small_dataset, tiny_checkpoint):
    """benchmarks.cluster on one episode: both runs' rows identical, and the ratio Ray's wall seconds
    over one process's, as printed beside it."""
    pytest.importorskip("ray", reason="Ray is not installed: pip install -e .[ray]")
    from conftest import run_in_process
    r = run_in_process("benchmarks.cluster", ["--objects", "1", "--inits", "1", "--threads", "1",
                                              "--data", str(small_dataset), "--checkpoint", str(tiny_checkpoint),
                                              "--split", "all", "--budget", "2", "--policies", "random",
                                              "--iou-points", "1000", "--grid", "16"])
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    lines = r.stdout.splitlines()
    assert "1 episodes" in lines[0]
    start = next(i for i, line in enumerate(lines) if line.split() == ["how", "wall", "s", "s/episode", "ratio"])
    local, on_ray = (lines[start + i][34:].split() for i in (1, 2))
    assert local[2] == "1.000" and _quotient_fits(on_ray[2], on_ray[0], local[0])
    assert "rows identical" in lines[start + 3]
