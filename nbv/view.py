"""``python -m nbv.view RESULTS [--object ID --init I]``: an interactive 3D view of an nbv.run episode.

Writes one self-contained HTML page (plotly.js embedded, opens offline): every policy's episode of
the (object, init) with the ground truth, the reconstruction after each step, the acquired cameras,
the candidates coloured by the policy's score, and the gradient policy's iterates (nbv.results.view3d).
Needs the run's dataset and checkpoint (from its config.json, or --data and --checkpoint).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from common.cli import claim_output_folder, command, fail
from common.io import write_text_atomic
from nbv.results.run_folder import load_rows, run_config, run_field_factory
from nbv.results.view3d import episode_figure, page


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m nbv.view", description=__doc__.splitlines()[0])
    p.add_argument("results", type=Path, help="an nbv.run --out folder")
    p.add_argument("--object", help="the object (default: the run's first)")
    p.add_argument("--init", type=int, help="the first view's index (default: the run's first)")
    p.add_argument("--out", type=Path, help="the page (default: RESULTS/episode3d-OBJECT-INIT.html)")
    p.add_argument("--data", type=Path, help="the dataset (default: the run's config.json)")
    p.add_argument("--checkpoint", type=Path, help="the checkpoint (default: the run's config.json)")
    args = p.parse_args(argv)
    if not (args.results / "episodes.csv").is_file():
        fail(f"{args.results}: no episodes.csv (not an nbv.run --out folder)")
    rows = load_rows(args.results)
    if not rows:
        fail(f"{args.results / 'episodes.csv'}: no episodes yet")
    config = run_config(args.results)
    if config.get("sequences"):
        fail(f"{args.results}: a run on recorded sequences has no ground-truth mesh to show; the 3D view is for --data runs")
    data = args.data or (Path(config["data"]) if config.get("data") else None)
    if data is None:
        fail(f"{args.results}: no readable config.json naming the dataset; pass --data")
    object_id = args.object or rows[0]["object"]
    init = int(rows[0]["init"]) if args.init is None else args.init
    if not any(r["object"] == object_id and int(r["init"]) == init for r in rows):
        fail(f"--object {object_id} --init {init}: no such episode in {args.results / 'episodes.csv'}")
    if not (data / "objects" / object_id / "mesh.ply").is_file():
        fail(f"--data {data}: no object {object_id}")
    make_field = run_field_factory(args.results, config, args.checkpoint)
    out = args.out or args.results / f"episode3d-{object_id}-{init}.html"
    claim_output_folder(out.parent, "--out")   # (RESULTS: not while nbv.run writes it)
    fig = episode_figure(args.results, data, make_field, object_id, init, config.get("grid", 32))
    write_text_atomic(out, page(fig, f"{object_id}, init {init}"))
    print(f"3D view: {out.resolve()} ({out.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
