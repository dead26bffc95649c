"""Check a dataset against its build record: ``python -m render.verify DIR``.

Every object of the manifest is checked file by file (the sha256 that meta.json records at build
time, and meta.json against the manifest). Prints one row per object (``--damaged-only``: only the
damaged ones) and a total; exits 1 when something is damaged, with the command that rebuilds just
those objects (``python -m render.build_abc --out DIR --repair``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from common.cli import command, fail
from render.dataset import object_problems, read_manifest, repair_command


def verify(root: Path, progress: bool = True) -> list[dict]:
    """One row per object of the dataset: id, split, files recorded, status ('ok' or 'damaged'), problems."""
    manifest = read_manifest(root)
    rows = []
    for oid, entry in tqdm(sorted(manifest["objects"].items()), desc="verifying", unit="obj", leave=False,
                           dynamic_ncols=True, disable=not progress):
        problems = object_problems(root, oid, entry)
        rows.append({"object": oid, "split": entry.get("split", "?"), "status": "damaged" if problems else "ok",
                     "problems": "; ".join(problems)})
    return rows


def table(rows: list[dict]) -> str:
    """The rows as an aligned text table."""
    cols = ("object", "split", "status", "problems")
    width = {c: max(len(c), *(len(r[c]) for r in rows)) for c in cols} if rows else {c: len(c) for c in cols}
    lines = ["  ".join(c.ljust(width[c]) for c in cols).rstrip()]
    lines += ["  ".join(str(r[c]).ljust(width[c]) for c in cols).rstrip() for r in rows]
    return "\n".join(lines)


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m render.verify", description=__doc__.splitlines()[0])
    p.add_argument("data", type=Path, help="a dataset folder (python -m render.build_abc --out DIR)")
    p.add_argument("--damaged-only", action="store_true", help="list only the damaged objects")
    args = p.parse_args(argv)
    if not args.data.is_dir():
        fail(f"{args.data}: not a folder")
    rows = verify(args.data)
    damaged = [r for r in rows if r["status"] != "ok"]
    shown = damaged if args.damaged_only else rows
    if shown:
        print(table(shown))
    print(f"{args.data}: {len(rows)} objects, {len(rows) - len(damaged)} ok, {len(damaged)} damaged")
    if damaged:
        print(f"rebuild the damaged objects with: {repair_command(args.data)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
