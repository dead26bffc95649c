"""scripts/shipping_rule.py (the written rule that decides whether a 2D scorer ships) on hand-made
summary.json files whose verdicts are known."""
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def write_run(folder: Path, policies: dict, objects=20, inits=10) -> Path:
    """policies: {name: {step: (iou_mean, psnr_mean)}} -> FOLDER/summary.json shaped like nbv.run's."""
    folder.mkdir(parents=True)
    summary = {"objects": objects, "inits": inits, "metrics": ["iou", "psnr"],
               "policies": {p: {str(s): {"iou_mean": i, "psnr_mean": q} for s, (i, q) in steps.items()}
                            | {"seconds_per_decision": 0.5} for p, steps in policies.items()}}
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def rule(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "shipping_rule.py"), *map(str, args)],
                          capture_output=True, text=True)


def test_the_rule_ships_only_when_every_difference_is_positive_and_the_guards_hold(tmp_path):
    base = {"random": {2: (0.30, 19.0), 3: (0.40, 20.0), 4: (0.50, 21.0)},
            "even": {2: (0.31, 19.1), 3: (0.41, 20.1), 4: (0.51, 21.1)}}
    runs = write_run(tmp_path / "base", base)
    odd = write_run(tmp_path / "odd", {"odd": {2: (0.30, 19.2), 3: (0.40, 20.2), 4: (0.50, 21.2)}})
    shipped = write_run(tmp_path / "shipped", {"candidate": {2: (0.32, 19.45), 3: (0.42, 20.45), 4: (0.52, 21.45)}})
    good = write_run(tmp_path / "good", {"candidate": {2: (0.32, 19.3), 3: (0.42, 20.3), 4: (0.52, 21.3)}})
    out = rule("--new", good, "--baselines", f"{runs},{odd}", "--shipped", shipped)
    assert out.returncode == 0, out.stderr
    assert "(a) above random, even and odd at every step: yes" in out.stdout
    assert "psnr against the shipped scorer, mean over steps 2,3,4: -0.1500 (not above -0.1)" in out.stdout
    assert out.stdout.strip().endswith("verdict: does not ship")
    out = rule("--new", good, "--baselines", f"{runs},{odd}", "--shipped", shipped, "--psnr-guard", -0.2)
    assert out.stdout.strip().endswith("verdict: ships")
    # one mean equal to odd's (not above it) is enough to fail (a)
    tie = write_run(tmp_path / "tie", {"candidate": {2: (0.32, 19.3), 3: (0.42, 20.2), 4: (0.52, 21.3)}})
    out = rule("--new", tie, "--baselines", f"{runs},{odd}")
    assert "no: psnr vs odd at step 3" in out.stdout and out.stdout.strip().endswith("verdict: does not ship")


def test_the_rule_refuses_mismatched_or_missing_runs_in_one_line(tmp_path):
    base = write_run(tmp_path / "base", {"random": {2: (0.3, 19.0)}, "even": {2: (0.3, 19.0)}})
    new = write_run(tmp_path / "new", {"candidate": {2: (0.4, 20.0)}}, inits=5)
    out = rule("--new", new, "--baselines", base, "--steps", "2")
    assert out.returncode != 0 and "20 objects x 10 inits" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    new10 = write_run(tmp_path / "new10", {"candidate": {2: (0.4, 20.0)}})
    out = rule("--new", new10, "--baselines", base, "--steps", "2")
    assert out.returncode != 0 and "no odd rows" in out.stderr
    out = rule("--new", tmp_path / "absent", "--baselines", base)
    assert out.returncode != 0 and "no summary.json" in out.stderr
