"""``python -m nbv.report RESULTS``: the tables, summary and plots of an nbv.run folder again from its episodes.csv."""
from __future__ import annotations

import argparse
from pathlib import Path

from common.cli import claim_output_folder, command, fail
from nbv.results.figures import chosen_views_grid
from nbv.results.run_folder import load_rows, run_config, run_field_factory
from nbv.results.summary import summarise_run


@command
def main(argv=None) -> int:
    """``python -m nbv.report RESULTS``: summary.json, tables.txt, per_object.csv and the plots again
    from RESULTS/episodes.csv (e.g. for a folder written by an older version); with ``--views`` also
    chosen_views.png, with its reconstructions, from the run's checkpoint and dataset."""
    p = argparse.ArgumentParser(prog="python -m nbv.report", description=main.__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="an nbv.run --out folder")
    p.add_argument("--views", action="store_true",
                   help="also draw chosen_views.png again (views and reconstructions; needs the run's dataset and checkpoint)")
    p.add_argument("--data", type=Path, help="with --views: the dataset (default: the run's config.json)")
    p.add_argument("--checkpoint", type=Path, help="with --views: the checkpoint (default: the run's config.json)")
    args = p.parse_args(argv)
    if not (args.results / "episodes.csv").is_file():
        fail(f"{args.results}: no episodes.csv (not an nbv.run --out folder)")
    claim_output_folder(args.results, "RESULTS")   # not while nbv.run writes it
    rows = load_rows(args.results)
    if not rows:
        fail(f"{args.results / 'episodes.csv'}: no episodes yet")
    if args.views:   # checked before anything is rewritten
        config = run_config(args.results)
        data = args.data or (Path(config["data"]) if "data" in config else None)
        if data is None or (args.checkpoint or config.get("checkpoint") or config.get("field")) is None:
            fail(f"{args.results}: no readable config.json naming the dataset and checkpoint; pass --data and --checkpoint")
        if not (data / "objects" / rows[0]["object"] / "mesh.ply").is_file():   # (read, and checked, by the figure)
            fail(f"--data {data}: no object {rows[0]['object']} (the run's first object)")
        make_field = run_field_factory(args.results, config, args.checkpoint)
    print(summarise_run(args.results)["tables"])
    if args.views:
        print(f"wrote {chosen_views_grid(args.results, data, make_field, rows, mesh_resolution=config.get('grid', 32))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
