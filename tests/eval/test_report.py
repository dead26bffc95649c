"""eval.report: the run's tables are HTML tables (sortable), built from the same cells as tables.txt."""
import re

from conftest import ROOT

from eval.report import build_report


def test_the_policy_tables_are_html_tables():
    page, _ = build_report(ROOT / "reference" / "nbv-test-3d", answers=[])
    policies = page.split("<h2>Policies</h2>", 1)[1].split("<h2>", 1)[0]
    assert "<pre>" not in policies
    tables = re.findall(r"<table class='sortable'>(.*?)</table>", policies)
    assert len(tables) == 6
    first = tables[0]
    assert first.startswith("<tr><th>policy</th><th>step 1</th>")
    assert "<tr><td>candidate</td><td>0.5041</td>" in first            # reference/nbv-test-3d's mean IoU at step 1
    assert "onclick" in page                                            # the sort
