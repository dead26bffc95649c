"""Code of one's own that nbv.run calls: ``TARGET:FUNCTION``, TARGET a Python file or a module.

Shared by the policies (nbv.policies.user) and the reconstructions (nbv.fields.user) one can plug in.
"""
from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from functools import cache
from pathlib import Path


class PluginError(ValueError):
    """Code of one's own that cannot be used or failed; the message is one line naming it."""


def split_target(label: str, rest: str) -> tuple[str, str]:
    """``TARGET:FUNCTION`` (``rest``: a spec after any ``NAME=``) -> (TARGET, FUNCTION), a .py TARGET
    made absolute (relative to the working directory); PluginError starting with ``label`` (what the
    user wrote, e.g. ``policy 'x.py:f'``)."""
    target, _, function = rest.rpartition(":")
    if not target or not function.isidentifier():
        raise PluginError(f"{label}: expected FILE.py:FUNCTION or MODULE:FUNCTION")
    if target.endswith(".py"):
        path = Path(target).expanduser().resolve()
        if not path.is_file():
            raise PluginError(f"{label}: {target}: no such file")
        target = str(path)
    return target, function


def load_function(target: str, function: str, label: str):
    """(the function, the sha256 of its source file) of TARGET:FUNCTION; PluginError starting with ``label``."""
    try:
        module = import_target(target)
    except Exception as exc:   # whatever the user's module raises on import
        raise PluginError(f"{label}: importing {target} failed: {type(exc).__name__}: {exc}") from None
    fn = getattr(module, function, None)
    if not callable(fn):
        raise PluginError(f"{label}: {target} has no function {function!r}")
    source = getattr(module, "__file__", None)
    if source is None:
        raise PluginError(f"{label}: {target} has no source file to record")
    return fn, hashlib.sha256(Path(source).read_bytes()).hexdigest()


@cache
def import_target(target: str):
    """The module of a .py path (imported under a name of its own) or of a module name."""
    if not target.endswith(".py"):
        return importlib.import_module(target)
    name = "avt_plugin_" + hashlib.sha256(target.encode()).hexdigest()[:12]
    spec = importlib.util.spec_from_file_location(name, target)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module
