"""Every third-party module the project imports is a declared dependency (pyproject.toml).

A module imported only inside a function (libigl, pycolmap: large extensions loaded when needed)
works on a machine where it happens to be installed and fails on a fresh one; this test reads the
imports from the source, so it fails on the first machine instead.
"""
import ast
import re
import sys
import tomllib
from importlib.metadata import distributions, packages_distributions
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("common", "render", "model", "nbv", "eval", "benchmarks")


def _normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _declared() -> set[str]:
    """The distributions pyproject.toml declares: the dependencies and every optional extra."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    specs = list(project["dependencies"])
    for extra in project.get("optional-dependencies", {}).values():
        specs += extra
    return {_normalise(re.match(r"[A-Za-z0-9_.\-]+", spec).group(0)) for spec in specs}


def _imported() -> dict[str, str]:
    """{top-level module: a file that imports it} over the project's packages, imports inside
    functions included; the standard library and the project's own packages left out."""
    found: dict[str, str] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if top not in sys.stdlib_module_names and top not in PACKAGES:
                        found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def _providers() -> dict[str, set[str]]:
    """{top-level module: the installed distributions providing it}: importlib's map, plus the
    single-file extension modules it misses (``OpenEXR.cpython-311-...so`` at the top level)."""
    providers = {module: set(dists) for module, dists in packages_distributions().items()}
    for dist in distributions():
        for file in dist.files or ():
            if len(file.parts) == 1 and file.suffix in (".so", ".pyd", ".py"):
                providers.setdefault(file.name.split(".")[0], set()).add(dist.metadata["Name"])
    return providers


def test_every_imported_module_is_declared():
    declared, providers = _declared(), _providers()
    imported = _imported()
    assert {"torch", "mitsuba", "igl", "pycolmap"} <= set(imported)    # the scan sees lazy imports too
    missing = {module: where for module, where in imported.items()
               if not {_normalise(d) for d in providers.get(module, [])} & declared}
    assert not missing, f"imported but not declared in pyproject.toml (module: a file importing it): {missing}"
