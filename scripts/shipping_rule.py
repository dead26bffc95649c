"""Apply a written shipping rule to 2D nbv.run folders (session 23's rule, RESULTS "Session 23").

    python scripts/shipping_rule.py --new RUN_B --baselines RUN_A[,RUN_A2...] [--shipped RUN_S] [--steps 2,3,4]
        [--iou-guard -0.002] [--psnr-guard -0.1]

(a) RUN_B's `candidate` is above random, even and odd (each from the first RUN_A that has it) in mean IoU and mean PSNR at every
step; (b) against RUN_S's `candidate` (the shipped scorer on the same episodes), the mean over the
steps of the difference is above --iou-guard in IoU and above --psnr-guard in PSNR. Prints every
difference and the verdict; exits 0 either way (the verdict is the printed line), 2 on bad input.
The runs must share their episodes (same objects and inits); the means are over those episodes.
"""
import argparse
import json
import sys
from pathlib import Path

METRICS = ("iou", "psnr")
BASELINES = ("random", "even", "odd")


def load_means(run: Path) -> tuple[dict, tuple[int, int]]:
    """({policy: {step: {metric: mean}}}, (objects, inits)) from RUN/summary.json; one-line exit
    when it is missing or not a 2D run."""
    path = run / "summary.json"
    if not path.is_file():
        sys.exit(f"error: {path}: no summary.json (not a finished nbv.run folder)")
    summary = json.loads(path.read_text())
    if summary.get("metrics") != list(METRICS):
        sys.exit(f"error: {path}: not a 2D run (metrics {summary.get('metrics')}, need iou and psnr)")
    return {policy: {int(step): {m: row[f"{m}_mean"] for m in METRICS}
                     for step, row in steps.items() if isinstance(row, dict)}
            for policy, steps in summary["policies"].items()}, (summary["objects"], summary["inits"])


def policy_means(means: dict, run: Path, policy: str, steps: list) -> dict:
    if policy not in means or any(s not in means[policy] for s in steps):
        sys.exit(f"error: {run}: no {policy} rows at steps {steps}")
    return means[policy]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--new", type=Path, required=True, help="run whose candidate policy is judged")
    p.add_argument("--baselines", required=True, help="comma-separated runs with random, even and odd")
    p.add_argument("--shipped", type=Path, default=None, help="run whose candidate is the shipped scorer")
    p.add_argument("--steps", default="2,3,4")
    p.add_argument("--iou-guard", type=float, default=-0.002)
    p.add_argument("--psnr-guard", type=float, default=-0.1)
    args = p.parse_args(argv)
    try:
        steps = [int(s) for s in args.steps.split(",")]
    except ValueError:
        sys.exit(f"error: --steps {args.steps!r}: comma-separated integers expected")
    new_means, shape = load_means(args.new)
    new = policy_means(new_means, args.new, "candidate", steps)
    def check_shape(run: Path, other: tuple[int, int]) -> None:
        if other != shape:
            sys.exit(f"error: {run}: {other[0]} objects x {other[1]} inits, {args.new} has {shape[0]} x {shape[1]}")

    baselines = {}
    for run in map(Path, args.baselines.split(",")):
        means, other = load_means(run)
        check_shape(run, other)
        for b in BASELINES:
            if b in means and b not in baselines:
                baselines[b] = (run, policy_means(means, run, b, steps))
    missing = [b for b in BASELINES if b not in baselines]
    if missing:
        sys.exit(f"error: --baselines {args.baselines}: no {', '.join(missing)} rows")
    print(f"{args.new} candidate ({shape[0]} objects x {shape[1]} inits) against "
          + ", ".join(f"{b} of {run}" for b, (run, _) in baselines.items()))
    print(f"{'metric':7s}{'baseline':10s}" + "".join(f"{'step ' + str(s):>11s}" for s in steps))
    below = []
    for m in METRICS:
        for b in BASELINES:
            ref = baselines[b][1]
            diffs = [new[s][m] - ref[s][m] for s in steps]
            below += [f"{m} vs {b} at step {s}" for s, d in zip(steps, diffs) if not d > 0]
            print(f"{m:7s}{b:10s}" + "".join(f"{d:+11.4f}" for d in diffs))
    verdict_a = not below
    print(f"(a) above random, even and odd at every step: {'yes' if verdict_a else 'no: ' + ', '.join(below)}")
    verdict_b = True
    if args.shipped is not None:
        ship_means, ship_shape = load_means(args.shipped)
        check_shape(args.shipped, ship_shape)
        ship = policy_means(ship_means, args.shipped, "candidate", steps)
        for m, guard in (("iou", args.iou_guard), ("psnr", args.psnr_guard)):
            d = sum(new[s][m] - ship[s][m] for s in steps) / len(steps)
            ok = d > guard
            verdict_b &= ok
            print(f"(b) {m} against the shipped scorer, mean over steps {args.steps}: {d:+.4f} "
                  f"({'above' if ok else 'not above'} {guard:+g})")
    print(f"verdict: {'ships' if verdict_a and verdict_b else 'does not ship'}")


if __name__ == "__main__":
    main()
