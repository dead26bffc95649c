"""The documents stay true to the code: the command reference is generated from the argparse
definitions, the next-best-view tables of docs/results.md are those of the reference runs, and
the README stays a page that gets a user running."""
import subprocess
import sys

from conftest import ROOT


def test_usage_md_is_generated_from_the_current_command_lines():
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "usage.py"), "--check", str(ROOT / "docs" / "usage.md")],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:] or r.stdout[-2000:]


def test_results_md_holds_the_reference_runs_tables():
    r = subprocess.run([sys.executable, "-m", "benchmarks.report", "--check", str(ROOT / "docs" / "results.md")],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:] or r.stdout[-2000:]


def test_readme_is_short_and_names_the_two_commands():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    assert "bash scripts/setup.sh && bash scripts/main.sh" in readme
    assert "bash scripts/setup.sh && python3 -m pytest -q" in readme
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert "bash scripts/setup.sh" in ci and "python3 -m pytest -q" in ci and ci.index("bash scripts/setup.sh") < ci.index(
        "python3 -m pytest -q")
