"""Making source meshes solid: ``python -m benchmarks.solids [--source DIR] [--parts N]``.

``render.dataset.source_mesh`` tries a mesh as it is, then after pymeshlab's clean-up, then through
its winding number. The cheap paths now check what they accept (bodies that intersect, a clean-up
that closed something with no inside), on a coarse grid. This measures what those checks cost on
meshes that the cheap paths accept, per mesh, against the cheap paths without them (the earlier
way: ``_is_solid`` as it is, else after ``_clean``), both timed in this run on the same meshes:
the procedural parts (``--parts``, exported as files the way a user's would be) and the meshes of
``--source`` that the cheap paths accept. Meshes only the winding number makes solid are listed
apart (the earlier way rejected them or made a hollow offset shell of them). The build ratio puts
each mean beside the rest of a build (``--builds`` meshes built whole, the solid step timed apart):
(rest + checked) / (rest + earlier), what a dataset build of such meshes costs more per mesh.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from common.cli import command, positive_int
from render.meshes import _clean, _is_solid, find_source_meshes, load_mesh, make_watertight
from render.shapes import FAMILY_SETS, make_part


def earlier_way(mesh) -> str | None:
    """The cheap paths without their checks: 'as-is', 'cleaned' or None."""
    if _is_solid(mesh):
        return "as-is"
    try:
        return "cleaned" if _is_solid(_clean(mesh)) else None
    except Exception:
        return None


def timed(fn, path: Path, repeats: int) -> tuple[float, object]:
    """The fastest of ``repeats`` timings of ``fn`` on a freshly loaded copy of the mesh each time
    (trimesh caches what it computes on a mesh: a second call on the same one would be free)."""
    best, out = float("inf"), None
    for _ in range(repeats):
        mesh = load_mesh(path)
        t0 = time.perf_counter()
        out = fn(mesh)
        best = min(best, time.perf_counter() - t0)
    return best, out


def rest_of_build(paths: list[Path], n: int) -> float:
    """Mean seconds per object of everything a build does after the solid (25 views at 128 px, 16 spp,
    and the occupancy grid), over the first ``n`` meshes: a build with the solid step timed apart."""
    from render.capture import CaptureConfig
    from render.dataset import ObjectSpec, build_object
    seconds = []
    with tempfile.TemporaryDirectory() as root:
        for k, path in enumerate(paths[:n]):
            t0 = time.perf_counter()
            build_object(ObjectSpec(f"m{k}", path=str(path)), Path(root), 25, CaptureConfig())
            total = time.perf_counter() - t0
            seconds.append(total - timed(make_watertight, path, 1)[0])
    return float(np.mean(seconds))


@command
def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.solids", description=__doc__.splitlines()[0])
    p.add_argument("--source", type=Path, help="a folder of meshes (e.g. data/test-meshes, docs/usage.md)")
    p.add_argument("--parts", type=int, default=160, help="procedural parts of every family, exported as OBJ")
    p.add_argument("--repeats", type=positive_int, default=1, help="timings per mesh (the fastest is kept)")
    p.add_argument("--builds", type=int, default=3,
                   help="meshes also built whole (25 views), to put the solid step's seconds beside a build's")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        families = FAMILY_SETS["all"]
        paths = []
        for i in range(args.parts):
            mesh, _ = make_part(1000 + i, families[i % len(families)])
            paths.append(Path(tmp) / f"part{i:04d}.obj")
            mesh.export(paths[-1])
        if args.source is not None:
            paths += find_source_meshes(args.source)
        rows, winding_only = [], []
        usable = []
        for path in paths:
            try:
                load_mesh(path)
            except Exception:
                continue
            t_old, old = timed(earlier_way, path, args.repeats)
            t_new, new = timed(make_watertight, path, args.repeats)
            if old is not None and new is not None:
                rows.append((path.name, old, t_old, t_new))
                usable.append(path)
            elif new is None:
                winding_only.append((path.name, old))
        rest = rest_of_build(usable, args.builds) if args.builds > 0 else float("nan")
    if not rows:
        print("no mesh accepted by the cheap paths")
        return 1
    old_s, new_s = np.array([r[2] for r in rows]), np.array([r[3] for r in rows])
    print(f"{'meshes':<34}{'n':>5}{'earlier s/mesh':>16}{'checked s/mesh':>16}{'ratio':>8}{'build ratio':>13}")
    for path in ("as-is", "cleaned", None):
        sel = [i for i, r in enumerate(rows) if path is None or r[1] == path]
        if sel:
            a, b = old_s[sel].mean(), new_s[sel].mean()
            print(f"{'accepted ' + (path or 'either way'):<34}{len(sel):>5}{a:>#16.3g}{b:>#16.3g}{b / a:>8.2f}"
                  f"{(rest + b) / (rest + a):>13.2f}")
    print(f"the rest of a build (25 views, 128 px, 16 spp, occupancy): {rest:.2f} s per object, mean of {args.builds}")
    print(f"{'to the winding number instead':<34}{len(winding_only):>5}  "
          + ", ".join(f"{n} (earlier {o or 'rejected or remeshed'})" for n, o in winding_only))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
