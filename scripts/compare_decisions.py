"""Check that replayed decisions are the committed ones: same decisions, gains and earlier features.

    python scripts/compare_decisions.py OLD_DIR NEW_DIR [PATTERN]

For every .npz of OLD_DIR matching PATTERN (default *.npz) (nbv.learn --export files), the file of the same name in NEW_DIR must
hold the same objects (ids without their folder), steps, IoU and PSNR gains (exactly), and the features OLD recorded must be
the same in NEW (the largest difference is printed; they are recomputed, so float32 rounding may
show); the columns NEW adds are reported finite or not. Exit status 1 when a check fails.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def part_names(objects: np.ndarray) -> np.ndarray:
    """Object ids without the source folder nbv.learn prefixes them with ("tune2d-x-s21/part00000" -> "part00000")."""
    return np.array([str(o).rsplit("/", 1)[-1] for o in objects])


def compare(old_path: Path, new_path: Path) -> bool:
    old, new = np.load(old_path), np.load(new_path)
    names_old, names_new = list(old["feature_names"]), list(new["feature_names"])
    ok = names_new[:len(names_old)] == names_old
    for k in ("objects", "steps", "gains", "psnr_gains"):
        a, b = (part_names(f[k]) if k == "objects" else f[k] for f in (old, new))
        same = a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
        ok &= same
        if not same:
            print(f"{new_path.name}: {k} differ")
    if old["x"].shape[:2] != new["x"].shape[:2]:
        print(f"{new_path.name}: {old['x'].shape[:2]} decisions x candidates against {new['x'].shape[:2]}")
        return False
    diff = np.abs(old["x"] - new["x"][..., :len(names_old)])
    scale = np.abs(old["x"]).max((0, 1)) + 1e-12
    worst = int(np.argmax(diff.max((0, 1)) / scale))
    rel = float(diff.max((0, 1))[worst] / scale[worst])
    ok &= rel < 1e-5
    added = names_new[len(names_old):]
    finite = {n: bool(np.isfinite(new["x"][..., names_new.index(n)]).all()) for n in added}
    print(f"{new_path.name}: {len(new['gains'])} decisions; {'gains and PSNR gains equal' if ok else 'NOT the same decisions'}; earlier {len(names_old)} features: "
          f"largest difference {rel:.1e} of the column's scale ({names_old[worst]}); new columns finite: {finite}")
    return ok and all(finite.values())


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) not in (2, 3):
        print(__doc__.split("\n\n")[1].strip(), file=sys.stderr)
        return 2
    old_dir, new_dir = map(Path, args[:2])
    files = sorted(old_dir.glob(args[2] if len(args) == 3 else "*.npz"))
    missing = [f.name for f in files if not (new_dir / f.name).is_file()]
    if not files or missing:
        print(f"error: {old_dir}: no .npz files" if not files else f"error: {new_dir}: lacks {', '.join(missing)}", file=sys.stderr)
        return 2
    ok = all([compare(f, new_dir / f.name) for f in files])
    print("all the same" if ok else "DIFFERENT")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
