"""Dr.Jit / Mitsuba backend selection, in one place.

Dr.Jit's LLVM backend needs libLLVM >= 16 (with Debian's LLVM 14/15 it aborts on ``fminimum``), so
before drjit is first imported we look for a recent libLLVM and point ``DRJIT_LIBLLVM_PATH`` at it.
A CUDA variant is used when a GPU is visible, the LLVM one otherwise. Every module that needs
Mitsuba calls :func:`mitsuba` instead of importing it directly.
"""
from __future__ import annotations

import ctypes.util
import glob
import os
import re
import sys

MIN_LLVM = 16
_SEARCH_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
    "/usr/lib/aarch64-linux-gnu/libLLVM*.so*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/lib64/libLLVM*.so*",
    "/usr/local/lib/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM*.dylib",
)
FIX = "install a libLLVM >= 16 (Debian/Ubuntu: `apt-get install libllvm19`) or set DRJIT_LIBLLVM_PATH"


class BackendError(RuntimeError):
    """No usable Dr.Jit backend; the message names the fix."""


def _llvm_version(path: str) -> int:
    m = re.search(r"LLVM-?(\d+)", os.path.basename(path)) or re.search(r"\.so\.(\d+)", path)
    return int(m.group(1)) if m else 0


def find_libllvm() -> str | None:
    """Path of the newest libLLVM >= 16 on this machine, or None."""
    candidates = [p for g in _SEARCH_GLOBS for p in glob.glob(g)]
    found = ctypes.util.find_library("LLVM")
    if found:
        candidates.append(found)
    good = [p for p in candidates if _llvm_version(p) >= MIN_LLVM and os.path.exists(p)]
    return max(good, key=_llvm_version) if good else None


def cuda_available() -> bool:
    """True when an NVIDIA driver is visible (the CUDA variants then work)."""
    if os.environ.get("ACTIVE_VISION_FORCE_LLVM"):
        return False
    return bool(ctypes.util.find_library("cuda")) or os.path.exists("/dev/nvidia0")


def choose_variant() -> str:
    """``cuda_ad_rgb`` when a GPU is present, else ``llvm_ad_rgb`` (after locating libLLVM)."""
    if cuda_available():
        return "cuda_ad_rgb"
    if "drjit" not in sys.modules:
        current = os.environ.get("DRJIT_LIBLLVM_PATH")
        if current and (not os.path.exists(current) or _llvm_version(current) < MIN_LLVM):
            raise BackendError(f"DRJIT_LIBLLVM_PATH={current} is missing or older than LLVM {MIN_LLVM}: {FIX}")
        if not current:
            path = find_libllvm()
            if path is None:
                raise BackendError(f"no libLLVM >= {MIN_LLVM} found for Dr.Jit's LLVM backend: {FIX}")
            os.environ["DRJIT_LIBLLVM_PATH"] = path
    return "llvm_ad_rgb"


_MI = None


def mitsuba():
    """Import Mitsuba with the right variant set; returns the ``mitsuba`` module."""
    global _MI
    if _MI is not None:
        return _MI
    variant = choose_variant()
    try:
        import mitsuba as mi
    except ImportError as exc:  # pragma: no cover - install problem
        raise BackendError(f"mitsuba is not installed ({exc}); run the README's set-up command") from exc
    try:
        mi.set_variant(variant)
    except Exception as exc:
        if variant.startswith("cuda"):
            mi.set_variant(_fallback_llvm())
        else:
            raise BackendError(f"Mitsuba variant {variant} unusable ({exc}): {FIX}") from exc
    _MI = mi
    return mi


def _fallback_llvm() -> str:
    os.environ["ACTIVE_VISION_FORCE_LLVM"] = "1"
    if not os.environ.get("DRJIT_LIBLLVM_PATH"):
        path = find_libllvm()
        if path is None:
            raise BackendError(f"CUDA variant failed and no libLLVM >= {MIN_LLVM} found: {FIX}")
        os.environ["DRJIT_LIBLLVM_PATH"] = path
    return "llvm_ad_rgb"
