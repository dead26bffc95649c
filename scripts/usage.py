"""docs/usage.md, generated from the command lines' own argparse definitions.

    python scripts/usage.py > docs/usage.md        # rewrite it
    python scripts/usage.py --check docs/usage.md  # exit 1 when it is not current (a test runs this)

Each command's section is its module docstring and a table of its flags (default and help as
argparse holds them), so the reference cannot drift from the code.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

GROUPS = {
    "Ground truth": ["render.build_abc", "render.check_pose_grad"],
    "Reconstruction": ["model.train", "eval.recon"],
    "Next best view": ["nbv.run", "nbv.report", "nbv.export", "nbv.compare", "nbv.leaderboard", "nbv.tune", "nbv.learn"],
    "Analysis and report": ["eval.analyse", "eval.report", "eval.view_angles"],
    "Benchmarks": ["benchmarks.ground_truth", "benchmarks.training", "benchmarks.decision", "benchmarks.iou",
                   "benchmarks.oracle", "benchmarks.psnr", "benchmarks.features", "benchmarks.tune", "benchmarks.report"],
}

HEADER = """# Command reference

Every command of the project, its flags and what it writes. Run them from the project's folder
(a default `--checkpoint` that is not found from the working directory is taken from the
project's folder). Generated from the argparse definitions by `python scripts/usage.py`; a test
checks that this file is current.

Every batch command resumes: run it again with the same flags and it skips finished work. Bad
input gets a one-line `error: ...` naming the file or flag, and exit status 2.
"""


class _Captured(Exception):
    def __init__(self, parser: argparse.ArgumentParser):
        self.parser = parser


def parser_of(module_name: str) -> argparse.ArgumentParser:
    """The ArgumentParser that ``module.main`` builds, caught as it starts parsing (nothing runs)."""
    module = importlib.import_module(module_name)
    original = argparse.ArgumentParser.parse_args

    def capture(self, *args, **kwargs):
        raise _Captured(self)
    argparse.ArgumentParser.parse_args = capture
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            module.main([])
    except _Captured as caught:
        return caught.parser
    finally:
        argparse.ArgumentParser.parse_args = original
    raise RuntimeError(f"{module_name}.main parsed no arguments")


def cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def flags_table(parser: argparse.ArgumentParser) -> str:
    formatter = parser._get_formatter()
    rows = ["| flag | default | what it does |", "|---|---|---|"]
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = ", ".join(f"`{s}`" for s in action.option_strings) or f"`{action.dest.upper()}`"
        if action.option_strings and action.nargs != 0:
            name += f" {cell(action.metavar or action.dest.upper())}"
        if action.choices:
            name += f" ({', '.join(map(str, action.choices))})"
        hidden = action.default is None or action.default is False or action.default == argparse.SUPPRESS or action.nargs == 0
        default = "" if hidden else f"`{cell(action.default)}`"
        help_text = formatter._expand_help(action) if action.help else ""
        rows.append(f"| {name} | {default} | {cell(help_text)} |")
    return "\n".join(rows)


def section(module_name: str) -> str:
    module = importlib.import_module(module_name)
    parser = parser_of(module_name)
    doc = (module.__doc__ or "").strip().split("\n", 1)
    body = doc[1].strip() if len(doc) > 1 else ""
    return f"### `python -m {module_name}`\n\n{cell(doc[0])}\n\n{body}\n\n{flags_table(parser)}\n".replace("\n\n\n", "\n\n")


def usage() -> str:
    parts = [HEADER]
    for group, modules in GROUPS.items():
        parts.append(f"## {group}\n")
        parts.extend(section(m) for m in modules)
    return "\n".join(parts)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python scripts/usage.py", description=__doc__.splitlines()[0])
    p.add_argument("--check", type=Path, help="exit 1 unless this file is what would be generated")
    args = p.parse_args(argv)
    text = usage()
    if args.check is None:
        sys.stdout.write(text)
        return 0
    if args.check.read_text() != text:
        print(f"{args.check}: not current; run python scripts/usage.py > {args.check}", file=sys.stderr)
        return 1
    print(f"{args.check}: current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
