"""Oracle benchmark of nbv.run: ``python -m benchmarks.oracle --data DIR --checkpoint CKPT [--episodes E]``.

The oracle tries each of the 20 candidates of a decision (Mitsuba capture, reconstruction with
the view added) and keeps the one with the highest true IoU on 20k points. A screen estimates
that IoU cheaply for every candidate and only its best M are scored on all points: the choice is
the exact oracle's unless the exact best misses the cut. Two screens:

* ``S`` points: the IoU on the first S of the oracle's points (a random subset);
* ``band m`` (nbv.run's): the network only where the current views' band grid (the decision grid
  unless ``--band-grid``) cannot decide a point by margin m (the points one more view is most
  likely to change), the grid elsewhere;
  ``band m @ s spp``: the same given a capture rendered with s samples per pixel instead of the
  dataset's (cheaper, noisier; the finalists are still scored on full captures).

On real decisions (test objects, init 0; each episode goes on with the exact oracle's choice, so
the states are the oracle's own) every candidate is scored by every screen and on all points;
the table gives, for each screen and M, how often the choice equals the exact one, the IoU (on
the oracle's points) given up when it does not (mean, worst), and the seconds of a decision
modelled from the measured parts (20 x (capture + screen) + M x full score; the band screen's
time includes adding the view again, so it is an upper bound). The exact oracle (no screen:
each capture rendered just before its evaluation) and nbv.run's default (captures of
all 20 rendered first, then the screen) are also timed as real calls of the policy, captures not
kept from before, and the default once more without rendering the captures first.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from benchmarks.inputs import model_and_objects
from common.cli import (
    command,
    margin_list,
    nonnegative_int_list,
    peak_memory_mib,
    positive_int,
    positive_int_list,
    shipped_path,
)
from nbv.episodes.acquisition import acquire, capture_all, capture_at, first_position
from nbv.episodes.episode import Episode, iou_after_each, oracle_band_screen, policy_rng, set_threads
from nbv.episodes.run_config import RunConfig
from nbv.fields.builtin import CachedField, ModelField
from nbv.policies.builtin import CANDIDATES, OracleConfig, OracleHooks, admissible_positions, oracle_policy
from render.camera import sphere_positions
from render.dataset import object_dir


def spin_table(args, captures: int = 12, points: int = 5000) -> int:
    """Why the oracle renders its captures first: seconds of one view's network evaluation on
    ``points`` IoU points right after a capture and after 50 ms idle, with Dr.Jit on as many
    threads as torch and on one (medians over ``captures`` fresh captures each)."""
    import drjit as dr  # Dr.Jit is slow to import: loaded only when used

    threads = torch.get_num_threads()
    set_threads(threads)
    model, ids = model_and_objects(args.checkpoint, args.data)
    ep = Episode(object_dir(args.data, ids[0]), points)
    field = ModelField(model)
    field.add_view(*capture_at(ep, 0, sphere_positions(1, 0)[0]))

    def network() -> float:
        field._fixed = {}
        t0 = time.perf_counter()
        field.occupancy_fixed("spin", ep.points)
        return time.perf_counter() - t0
    print(f"torch threads {threads}; medians over {captures} captures of {ep.object_id}, network on {points} points")
    print(f"{'Dr.Jit threads':>15}{'capture ms':>11}{'net after ms':>13}{'net idle ms':>12}{'capture+net':>12}")
    seed = 1
    for dr_threads in (threads, 1, threads, 1):
        dr.set_thread_count(dr_threads)
        cap, after, idle = [], [], []
        for pos in sphere_positions(captures, seed := seed + 1):
            t0 = time.perf_counter()
            capture_at(ep, seed, pos)
            cap.append(time.perf_counter() - t0)
            after.append(network())
            time.sleep(0.05)
            idle.append(network())
        c, a, i = (np.median(x) * 1000 for x in (cap, after, idle))
        print(f"{dr_threads:>15}{c:>11.1f}{a:>13.1f}{i:>12.1f}{c + a:>12.1f}")
    dr.set_thread_count(threads)
    return 0


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks.oracle", description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=Path("data/abc"))
    p.add_argument("--checkpoint", type=Path, default=shipped_path("checkpoints/cpu3d.pt"))
    p.add_argument("--episodes", type=positive_int, default=10, help="test objects, one episode each")
    p.add_argument("--budget", type=positive_int, default=5)
    p.add_argument("--oracle-points", type=positive_int, default=20000)
    p.add_argument("--screens", type=positive_int_list, default=[1000, 2000, 5000])
    p.add_argument("--finalists", type=positive_int_list, default=[1, 2, 3, 4, 6])
    p.add_argument("--bands", type=margin_list, default=[0.2, 0.3, 0.4], help="margins of the band screen")
    p.add_argument("--screen-spp", type=nonnegative_int_list, default=[4, 2],
                   help="samples per pixel of the band screen's captures, at nbv.run's margin (0: the dataset's)")
    p.add_argument("--band-grid", type=positive_int, default=None,
                   help="resolution of the grid that bands the screen (default: nbv.run's --band-grid)")
    p.add_argument("--spin", action="store_true",
                   help="instead: the network's time right after a Mitsuba render vs after an idle pause")
    return p.parse_args(argv)


def candidate_scores(ep, field, base, init: int, cands: np.ndarray, args, defaults: RunConfig) -> dict:
    """Every screen's and the full score of each candidate of one decision, and what each cost per
    candidate: the point-subset screens, the band screens at each margin, the band screen on captures
    of fewer samples per pixel, the full IoU on --oracle-points, and the capture."""
    P, n_cand = args.oracle_points, len(cands)
    screen = {S: np.zeros(n_cand) for S in args.screens}
    full, t_capture, t_screen, t_full = np.zeros(n_cand), 0.0, dict.fromkeys(args.screens, 0.0), 0.0
    band = {m: np.zeros(n_cand) for m in args.bands}
    t_band = dict.fromkeys(args.bands, 0.0)
    for k, c in enumerate(cands):
        t0 = time.perf_counter()
        acquire(ep, field, init, c)
        t_capture += time.perf_counter() - t0
        for S in args.screens:
            t0 = time.perf_counter()
            screen[S][k] = ep.iou(base, S)
            t_screen[S] += time.perf_counter() - t0
        t0 = time.perf_counter()
        full[k] = ep.iou(base, P)
        t_full += time.perf_counter() - t0
        field.pop_view()
    field.grid(field.band_resolution)  # as after nbv.run's IoU measurement: the band grid of the current views
    for m in args.bands:
        screen_fn = oracle_band_screen(ep, field, base, init, P, m)
        for k, c in enumerate(cands):  # captures kept from above: this times the screen itself
            t0 = time.perf_counter()
            band[m][k] = screen_fn(c)
            t_band[m] += time.perf_counter() - t0
    low = {spp: np.zeros(n_cand) for spp in args.screen_spp}
    t_low_capture, t_low = dict.fromkeys(args.screen_spp, 0.0), dict.fromkeys(args.screen_spp, 0.0)
    for spp in args.screen_spp:
        t0 = time.perf_counter()
        capture_all(ep, init, cands, spp)       # rendered first, as nbv.run's prefetch does
        t_low_capture[spp] = time.perf_counter() - t0
        screen_fn = oracle_band_screen(ep, field, base, init, P, defaults.oracle_screen, spp)
        for k, c in enumerate(cands):
            t0 = time.perf_counter()
            low[spp][k] = screen_fn(c)
            t_low[spp] += time.perf_counter() - t0
    return {"band": band, "band_s": {m: t / n_cand for m, t in t_band.items()}, "screen": screen,
            "low": low, "low_s": {spp: t / n_cand for spp, t in t_low.items()},
            "low_capture": {spp: t / n_cand for spp, t in t_low_capture.items()},
            "screen_s": {S: t / n_cand for S, t in t_screen.items()}, "full": full,
            "capture": t_capture / n_cand, "full_s": t_full / n_cand}


def timed_oracle(ep, field, base, init: int, acquired: list, rng, state, points: int, defaults: RunConfig,
                 screened: bool, prefetch: bool = True) -> tuple[float, np.ndarray]:
    """(seconds, chosen position) of the oracle policy as nbv.run calls it, from the rng ``state`` of
    the decision (the same candidates), its captures not kept yet."""
    ep._captures.clear()
    field.grid(field.band_resolution)
    rng.bit_generator.state = state

    def score(pos):
        return iou_after_each(ep, field, base, init, [pos], points)[0]
    screen_fn = oracle_band_screen(ep, field, base, init, points, defaults.oracle_screen) if screened else None
    t0 = time.perf_counter()
    hooks = OracleHooks(score, screen_fn, (lambda positions: capture_all(ep, init, positions)) if prefetch else None)
    d = oracle_policy(field, np.array(acquired), rng, None, hooks, OracleConfig(finalists=defaults.oracle_finalists))
    return time.perf_counter() - t0, d.position


def measure(args, defaults: RunConfig) -> list[dict]:
    """Per decision of the oracle's episodes (--episodes test objects): the candidates' scores and
    timings (:func:`candidate_scores`) and the real calls' seconds: exact, nbv.run's default, and the
    default without prefetching the captures. The exact call must choose the best-scored view."""
    set_threads(torch.get_num_threads())
    model, ids = model_and_objects(args.checkpoint, args.data)
    decisions = []
    bar = tqdm(total=args.episodes * (args.budget - 1), desc="decisions", unit="dec", dynamic_ncols=True)
    for e in range(args.episodes):
        oid, init = ids[e % len(ids)], e // len(ids)
        ep = Episode(object_dir(args.data, oid), args.oracle_points)
        base = ModelField(model)
        field = CachedField(base, defaults.grid, band_resolution=args.band_grid or defaults.band_grid)  # nbv.run's
        acquired = [first_position(oid, init, 0)]
        acquire(ep, field, init, acquired[0])
        rng = policy_rng(oid, init, "oracle", 0)
        for _ in range(2, args.budget + 1):
            state = rng.bit_generator.state
            cands = admissible_positions(rng, np.array(acquired), CANDIDATES)
            d = candidate_scores(ep, field, base, init, cands, args, defaults)
            call = (ep, field, base, init, acquired, rng, state, args.oracle_points, defaults)
            t_exact, pos_exact = timed_oracle(*call, screened=False, prefetch=False)   # no screen, no prefetch
            t_default, pos_default = timed_oracle(*call, screened=True)
            t_no_prefetch, _ = timed_oracle(*call, screened=True, prefetch=False)
            best = int(np.argmax(d["full"]))
            if not np.allclose(pos_exact, cands[best]):
                raise RuntimeError("the timed exact oracle chose another view than the scored one")
            decisions.append({**d, "exact_s": t_exact, "default_s": t_default, "no_prefetch_s": t_no_prefetch,
                              "default_agrees": bool(np.allclose(pos_default, cands[best]))})
            acquired.append(cands[best])
            acquire(ep, field, init, cands[best])
            bar.update(1)
    bar.close()
    return decisions


def report(args, decisions: list[dict], defaults: RunConfig) -> None:
    """The table: per screen and finalist count, how often the oracle keeps its view, the IoU it
    loses, and its model seconds against the exact oracle's; then the real calls' seconds."""
    P, n_cand = args.oracle_points, CANDIDATES
    n = len(decisions)
    cap = np.mean([d["capture"] for d in decisions])
    t_full = np.mean([d["full_s"] for d in decisions])
    print(f"\noracle on {P} points: {n} decisions ({args.episodes} test objects x {args.budget - 1}), "
          f"{n_cand} candidates, torch threads {torch.get_num_threads()}")
    print(f"per candidate: capture + add view {cap * 1000:.1f} ms, score on {P} points {t_full * 1000:.1f} ms, "
          + ", ".join(f"on {S}: {np.mean([d['screen_s'][S] for d in decisions]) * 1000:.1f} ms" for S in args.screens))
    print(f"{'screen S':>9}{'finalists':>10}{'same view':>10}{'IoU lost mean':>14}{'worst':>8}{'model s':>8}{'vs exact':>9}")
    exact_model = n_cand * (cap + t_full)
    print(f"{'(exact)':>9}{n_cand:>10}{'100%':>10}{0:>14.4f}{0:>8.4f}{exact_model:>8.2f}{1:>8.1f}x")
    def rows(label: str, scores: str, seconds: str, key, capture_s: float = cap, final_capture_s: float = 0.0) -> None:
        """One table row per finalist count for the screen ``decisions[*][scores][key]`` (its captures
        ``capture_s`` each; a finalist needs a full capture of ``final_capture_s`` more)."""
        t_s = np.mean([d[seconds][key] for d in decisions])
        for M in args.finalists:
            lost = np.array([d["full"].max() - d["full"][np.argsort(-d[scores][key], kind="stable")[:M]].max()
                             for d in decisions])
            model_s = n_cand * (capture_s + t_s) + M * (t_full + final_capture_s)
            print(f"{label:>9}{M:>10}{np.mean(lost == 0):>10.0%}{lost.mean():>14.4f}{lost.max():>8.4f}{model_s:>8.2f}"
                  f"{exact_model / model_s:>8.1f}x")
    for S in args.screens:
        rows(str(S), "screen", "screen_s", S)
    for m in args.bands:
        rows(f"band {m}", "band", "band_s", m)
    for spp in args.screen_spp:  # the band screen's time includes adding the view; the capture is its own
        rows(f"band {defaults.oracle_screen} @ {spp or 'full'} spp", "low", "low_s", spp,
             np.mean([d["low_capture"][spp] for d in decisions]), cap if spp else 0.0)
    t_exact = np.mean([d["exact_s"] for d in decisions])
    t_default = np.mean([d["default_s"] for d in decisions])
    print(f"\nreal calls: exact oracle {t_exact:.2f} s per decision; nbv.run's default (band {defaults.oracle_screen}, "
          f"{defaults.oracle_finalists} finalists) {t_default:.2f} s ({t_exact / t_default:.1f}x faster), "
          f"same view in {np.mean([d['default_agrees'] for d in decisions]):.0%} of decisions")
    print(f"the default without rendering the 20 captures first: "
          f"{np.mean([d['no_prefetch_s'] for d in decisions]):.2f} s per decision")
    print(f"peak memory (max RSS): {peak_memory_mib():.0f} MiB")


@command
def main(argv=None) -> int:
    args = parse_args(argv)
    if args.spin:
        return spin_table(args)
    defaults = RunConfig()
    report(args, measure(args, defaults), defaults)
    return 0

if __name__ == "__main__":
    raise SystemExit(main())
