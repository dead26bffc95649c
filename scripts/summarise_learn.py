"""One table of nbv.learn outputs fitted with --test: per scorer file, the test decisions' mean IoU
gain of the learned pick (all steps and per step), random's and the oracle's, and the share of the
random-to-oracle gap the pick closes.

    python scripts/summarise_learn.py SCORER.json [SCORER.json ...]
"""
import json
import sys
from pathlib import Path


def main(paths: list[Path]) -> None:
    if not paths:
        sys.exit("usage: python scripts/summarise_learn.py SCORER.json [SCORER.json ...] (nbv.learn --test outputs)")
    rows = []
    for path in paths:
        info = json.loads(path.read_text())["info"]
        if "test" not in info:
            sys.exit(f"{path}: fitted without --test (nothing held out to summarise)")
        rows.append((path, info))
    steps = [k for k in rows[0][1]["test"]["picks"]["learned"] if k.startswith("step")]
    print(f"{'scorer':>42} {'test':>30} {'alpha':>6} {'random':>8} {'learned':>8}" + "".join(f"{s:>8}" for s in steps)
          + f" {'oracle':>8} {'gap':>6}")
    for path, info in rows:
        t = info["test"]
        picks = t["picks"]
        print(f"{str(path)[-42:]:>42} {Path(info['test_dir']).name[-30:]:>30} {info['alpha']:>6g} "
              f"{picks['random']['gain']:>+8.4f} {picks['learned']['gain']:>+8.4f}"
              + "".join(f"{picks['learned'][s]:>+8.4f}" for s in steps)
              + f" {picks['oracle']['gain']:>+8.4f} {t['gap_closed']['learned']:>6.1%}")


if __name__ == "__main__":
    main([Path(a) for a in sys.argv[1:]])
