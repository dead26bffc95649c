"""The documents stay true to the code: the command reference is generated from the argparse
definitions, the next-best-view tables of docs/results.md are those of the reference runs, and
the README stays a page that gets a user running."""
import importlib.util

from conftest import ROOT

from benchmarks.report import tables


def test_usage_md_is_generated_from_the_current_command_lines():
    spec = importlib.util.spec_from_file_location("usage", ROOT / "scripts" / "usage.py")
    usage = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(usage)
    assert (ROOT / "docs" / "usage.md").read_text() == usage.usage(), "run: python scripts/usage.py > docs/usage.md"


def test_results_md_holds_the_reference_runs_tables():
    document = (ROOT / "docs" / "results.md").read_text()
    stale = [part.splitlines()[0] for part in tables() if part not in document]
    assert not stale, f"paste these from python -m benchmarks.report: {stale}"


def test_readme_is_short_and_names_the_two_commands():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    assert "bash scripts/setup.sh && bash scripts/main.sh" in readme
    assert "bash scripts/setup.sh && python3 -m pytest -q" in readme
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert "bash scripts/setup.sh" in ci and "python3 -m pytest -q" in ci
    assert ci.index("bash scripts/setup.sh") < ci.index("python3 -m pytest -q")
