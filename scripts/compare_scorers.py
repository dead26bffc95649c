"""Two scorer files on the same decisions: the mean IoU gain of each one's pick and B minus A
with a paired bootstrap 95 % interval over objects (all steps and per step).

    python scripts/compare_scorers.py A.json B.json DECISIONS (an nbv.tune --features folder or an nbv.learn --export file)
"""
import sys
from pathlib import Path

from nbv.learn import features_used, learned_picks, load_decisions, per_object_diffs, require_features
from nbv.report import paired_bootstrap
from nbv.scorer import ScorerError, load_scorer


def main(a_path: Path, b_path: Path, decisions: Path) -> None:
    try:
        a, b = load_scorer(a_path), load_scorer(b_path)
    except ScorerError as exc:
        sys.exit(str(exc))
    data = load_decisions([decisions])
    for s in (a, b):
        require_features(features_used(s.weights, s.design), data, decisions)
    picks = [learned_picks(s.weights, s.design, data) for s in (a, b)]
    print(f"A = {a_path}, B = {b_path}; {len(data['x'])} decisions of {len(set(data['objects']))} objects in {decisions}")
    print(f"{'steps':>6}{'A':>9}{'B':>9}{'B - A':>9}  95 % (objects resampled)")
    for step in ["all", *sorted(set(data["steps"]))]:
        here = slice(None) if step == "all" else data["steps"] == step
        diff, lo, hi = paired_bootstrap(per_object_diffs(picks[1][here], picks[0][here], data["objects"][here]))
        print(f"{step:>6}{picks[0][here].mean():>+9.4f}{picks[1][here].mean():>+9.4f}{diff:>+9.4f}  [{lo:+.4f}, {hi:+.4f}]")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: python scripts/compare_scorers.py A.json B.json DECISIONS")
    main(*(Path(p) for p in sys.argv[1:]))
