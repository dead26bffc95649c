#!/usr/bin/env bash
# Set up a fresh machine: libLLVM >= 16 for Dr.Jit's LLVM backend, Chromium for the report's browser
# test (Debian's chromium and chromium-driver; skipped where there is no apt-get), the CPU torch
# wheel, the project.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

have_llvm() { ls /usr/lib/*/libLLVM.so.1[6-9]* /usr/lib/*/libLLVM-1[6-9].so* /usr/lib/*/libLLVM.so.2[0-9]* >/dev/null 2>&1; }
if ! have_llvm && [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq libllvm19 >/dev/null
  else
    echo "error: no libLLVM >= 16 found and no apt-get: install LLVM >= 16 or set DRJIT_LIBLLVM_PATH" >&2
    exit 1
  fi
fi

if ! command -v chromedriver >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  { $SUDO apt-get update -qq && $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; } \
    || echo "note: Chromium could not be installed; the report's browser test will be skipped" >&2
fi

# torch first: the pinned CPU wheel (an unpinned torch pulls a multi-GB CUDA build)
"$PY" -c "import torch, sys; sys.exit(0 if torch.__version__.startswith(('2.13', '2.14')) else 1)" 2>/dev/null \
  || "$PY" -m pip install -q torch==2.13.0
"$PY" -m pip install -q -e ".[test]"
