"""Loading a capture in each format: ``python -m benchmarks.formats [--frames 100]``.

One generated sequence (``render.build_sequences``) written in every layout, CO3D v2 (the
reference), its transforms.json, a COLMAP text model and its binary form, and a Blender /
NeRF-synthetic folder; each read and normalised by ``render.sequences.load_sequence`` (cameras,
images, masks, resampling, the object's placement), the fastest of ``--repeats`` runs, in this
process. The ratio is each layout's seconds over CO3D's, both measured here.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from benchmarks.inputs import generate_sequence
from common.cli import command, positive_int
from render.sequences import find_sequences, load_sequence


def load_seconds(root: Path, fmt: str, repeats: int) -> float:
    ref = find_sequences(root, fmt)[0]
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        load_sequence(ref)
        best = min(best, time.perf_counter() - t0)
    return best


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.formats", description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=positive_int, default=100)
    p.add_argument("--repeats", type=positive_int, default=3)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        roots = {layout: Path(tmp) / layout for layout in ("co3d", "colmap", "blender")}
        for layout, root in roots.items():
            generate_sequence(root, args.frames, layout)
        import pycolmap
        model = next(roots["colmap"].glob("*/*/sparse/0"))
        binary = Path(tmp) / "colmap-binary"
        for folder in next(roots["colmap"].glob("*/*")).iterdir():   # the same capture, its model in binary
            dest = binary / "cat" / "seq" / folder.name
            dest.parent.mkdir(parents=True, exist_ok=True)
            if folder.name != "sparse":
                dest.symlink_to(folder, target_is_directory=folder.is_dir())
        (binary / "cat" / "seq" / "sparse" / "0").mkdir(parents=True)
        pycolmap.Reconstruction(str(model)).write_binary(str(binary / "cat" / "seq" / "sparse" / "0"))
        cases = [("co3d", roots["co3d"], "co3d"), ("transforms.json", roots["co3d"], "transforms"),
                 ("colmap (text)", roots["colmap"], "colmap"), ("colmap (binary)", binary, "colmap"),
                 ("blender", roots["blender"], "blender")]
        seconds = {name: load_seconds(root, fmt, args.repeats) for name, root, fmt in cases}
    print(f"{'layout':<18}{'frames':>8}{'s/load':>10}{'vs co3d':>10}")
    for name, s in seconds.items():
        print(f"{name:<18}{args.frames:>8}{s:>10.3f}{s / seconds['co3d']:>10.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
