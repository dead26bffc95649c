"""Merge the folders of a sharded run into one: ``python -m nbv.merge SHARD_DIR ... --out RUN``.

For launchers other than ``--workers`` (a SLURM array of ``python -m nbv.run --shard I/N --out
SHARD_DIR``): the shards' complete episodes go into one ``episodes.csv`` in the order an unsharded
run writes them, with the shards' config.json, then the summary, tables and plots as ``nbv.report``
makes them. Shards whose settings differ (the keys a resume checks, the split, the first views)
are refused. Episodes that two shards both hold are kept once when their rows agree and refused when
they differ; episodes missing from an object that is there, and objects of the split missing between
those that are there, are reported (merge.json lists both).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from common.cli import claim_output_folder, command, fail
from common.formats import FileFormat
from common.io import write_json_atomic, write_rows_atomic, write_text_atomic
from nbv.episodes.config_file import read_run_config
from nbv.episodes.episode import CANDIDATE_FIELDS, CANDIDATES_FILE, FIELDS
from nbv.episodes.run_config import RESUME_KEYS
from nbv.results.run_folder import candidate_rows, read_episodes
from nbv.results.summary import summarise_run
from render.dataset import object_ids

SAME_KEYS = (*RESUME_KEYS, "data", "split", "inits", "supervision")
"""config.json keys every shard of one run must agree on."""


MERGE_REPORT = FileFormat("an nbv.merge report", 1, writer="nbv.merge")
"""OUT/merge.json: the shards merged, their episodes, and the episodes missing or given twice."""


def _episode(row: dict) -> tuple[str, int, str]:
    return row["object"], int(row["init"]), row["policy"]


def read_shard(folder: Path) -> tuple[dict, dict[tuple, list[dict]]]:
    """(config.json, {(object, init, policy): its rows}) of one shard's complete episodes (read only)."""
    if not (folder / "config.json").is_file() or not (folder / "episodes.csv").is_file():
        fail(f"{folder}: not an nbv.run folder (no config.json or episodes.csv)")
    config = read_run_config(folder)
    episodes: dict[tuple, list[dict]] = {}
    for row in read_episodes(folder / "episodes.csv", int(config["budget"])):
        episodes.setdefault(_episode(row), []).append(row)
    return config, episodes


def _agree(a: list[dict], b: list[dict]) -> bool:
    """Two copies of one episode agree in every column but the clock."""
    def strip(rows):
        return sorted(({k: v for k, v in r.items() if k != "seconds"} for r in rows), key=lambda r: int(r["step"]))
    return strip(a) == strip(b)


def merge(shards: list[Path]) -> tuple[dict, list[dict], dict, list[dict]]:
    """(merged config.json, rows in an unsharded run's order, report {duplicates, missing, ...}, the
    candidates.csv rows of those episodes in the same order, each from the shard its episode came from)."""
    configs, episodes, duplicates = [], {}, []
    for folder in shards:
        config, found = read_shard(folder)
        if configs:
            old, new = configs[0], config   # (both upgraded: older runs' missing keys filled in)
            differ = [k for k in SAME_KEYS if old.get(k) != new.get(k)]
            if differ:
                fail(f"{folder}: another run than {shards[0]} (different {', '.join(differ)}); shards of one run only")
        configs.append(config)
        for key, rows in found.items():
            if key in episodes:
                if not _agree(episodes[key][1], rows):
                    fail(f"{folder}: episode {key[0]} init {key[1]} {key[2]} differs from the copy in {episodes[key][0]}")
                duplicates.append(f"{key[0]} init {key[1]} {key[2]} ({episodes[key][0].name}, {folder.name})")
                continue
            episodes[key] = (folder, rows)
    policies = []
    for config in configs:
        policies = list(dict.fromkeys([*policies, *config["policies"]]))
    first = configs[0]
    present = sorted({oid for oid, _, _ in episodes})
    order, missing_objects = present, []
    try:   # the split's order (the run's objects are its first N): gaps in it are whole shards missing
        split = object_ids(Path(first["data"]), first["split"])
        last = max(split.index(oid) for oid in present) if present and set(present) <= set(split) else -1
        if last >= 0:
            order = split[: last + 1]
            missing_objects = [oid for oid in order if oid not in present]
    except (OSError, ValueError):
        pass   # the dataset is not here: the objects are taken in sorted order, gaps not known
    missing = [f"{oid} init {i} {p}" for oid in order if oid in present
               for i in range(int(first["inits"])) for p in policies if (oid, i, p) not in episodes]
    rows = [r for oid in order for i in range(int(first["inits"])) for p in policies if (oid, i, p) in episodes
            for r in sorted(episodes[(oid, i, p)][1], key=lambda r: int(r["step"]))]
    merged = {**configs[0], "policies": policies}
    names = {c.get("device_name") for c in configs}
    if len(names) > 1:
        merged["device_names"] = sorted(n for n in names if n)
    report = {"shards": [str(s) for s in shards], "episodes": len({_episode(r) for r in rows}),
              "duplicates": duplicates, "missing_episodes": missing, "missing_objects": missing_objects}
    candidates = [c for key in dict.fromkeys(map(_episode, rows))
                  for c in candidate_rows(episodes[key][0], sorted(episodes[key][1], key=lambda r: int(r["step"])))]
    return merged, rows, report, candidates


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m nbv.merge", description=__doc__.splitlines()[0])
    p.add_argument("shards", type=Path, nargs="+", metavar="SHARD_DIR", help="nbv.run --shard I/N output folders")
    p.add_argument("--out", type=Path, required=True, help="the merged run folder (new)")
    args = p.parse_args(argv)
    if any(s.resolve() == args.out.resolve() for s in args.shards):
        fail(f"--out {args.out}: is one of the shards; merge into a new folder")
    if (args.out / "episodes.csv").exists():
        fail(f"--out {args.out}: holds a run already; merge into a new folder")
    merged, rows, report, candidates = merge(args.shards)
    if not rows:
        fail(f"{', '.join(map(str, args.shards))}: no complete episodes to merge")
    claim_output_folder(args.out, "--out")
    write_text_atomic(args.out / "config.json", json.dumps(merged, indent=1, default=str))
    write_rows_atomic(args.out / CANDIDATES_FILE, candidates, CANDIDATE_FIELDS)
    write_rows_atomic(args.out / "episodes.csv", rows, FIELDS)
    write_json_atomic(args.out / "merge.json", MERGE_REPORT.stamp(report))
    print(summarise_run(args.out, int(merged["budget"]))["tables"])
    print(f"merged {report['episodes']} episodes of {len(args.shards)} shards into {args.out}")
    for what in ("duplicates", "missing_episodes", "missing_objects"):
        if report[what]:
            shown = "; ".join(report[what][:5]) + (f"; ... ({len(report[what])})" if len(report[what]) > 5 else "")
            print(f"{what.replace('_', ' ')}: {shown}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
