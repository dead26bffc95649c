"""The tests' in-process runner (conftest.run_module) against the command line it stands in for."""
import os
import textwrap

import pytest
import torch
from conftest import IN_PROCESS, ROOT, run_in_process, run_module


@pytest.mark.parametrize("module", sorted(IN_PROCESS))
def test_in_process_run_answers_as_the_command_line(module, monkeypatch):
    """A bad option: the same exit code and the same usage and error lines from ``python -m`` in a fresh
    interpreter as from ``main(argv)`` here (so every tool the tests run in-process also runs as a command)."""
    monkeypatch.setenv("COLUMNS", "100")   # argparse wraps its usage to the terminal's width
    fresh = run_module(module, "--no-such-option", fresh=True)
    here = run_module(module, "--no-such-option")
    assert fresh.returncode == here.returncode == 2, (fresh.stderr, here.stderr)
    # (or a missing required one)
    assert fresh.stderr == here.stderr and "error:" in here.stderr and "Traceback" not in fresh.stderr
    assert fresh.stdout == here.stdout == ""


def test_in_process_run_reports_like_the_interpreter_and_restores_its_state(tmp_path, monkeypatch):
    (tmp_path / "toy_tool.py").write_text(textwrap.dedent("""
        import os, sys, torch
        def main(argv):
            print("cwd", os.getcwd())
            torch.set_num_threads(1)
            if argv == ["raise"]:
                raise RuntimeError("boom")
            if argv == ["message"]:
                sys.exit("stopped: a message")
            return int(argv[0])
        """))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    threads = torch.get_num_threads()
    r = run_in_process("toy_tool", ["raise"])
    assert r.returncode == 1 and "Traceback" in r.stderr and "RuntimeError: boom" in r.stderr
    assert r.stdout == f"cwd {ROOT}\n"          # runs from the repository root, like run_module's subprocesses
    r = run_in_process("toy_tool", ["message"])
    assert r.returncode == 1 and r.stderr == "stopped: a message\n"
    assert run_in_process("toy_tool", ["3"]).returncode == 3 and run_in_process("toy_tool", ["0"]).returncode == 0
    assert torch.get_num_threads() == threads and os.getcwd() == str(tmp_path)
