#!/usr/bin/env bash
# Set up vlcsim on a fresh Debian/Ubuntu machine: libLLVM >= 16 for Dr.Jit, a .venv with vlcsim.
set -euo pipefail
cd "$(dirname "$0")/.."

have_llvm() { ls /usr/lib/*/libLLVM-1[6-9]* /usr/lib/*/libLLVM.so.[2-9]* /usr/lib/*/libLLVM.so.1[6-9]* \
                 /usr/lib/*/libLLVM-[2-9][0-9]* >/dev/null 2>&1; }
if ! have_llvm && [ -z "${DRJIT_LIBLLVM_PATH:-}" ]; then
  echo "setup: installing libllvm19 (Dr.Jit's LLVM backend needs libLLVM >= 16)" >&2
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get install -y -q libllvm19 >/dev/null 2>&1 || { apt-get update -q >/dev/null && apt-get install -y -q libllvm19 >/dev/null; }
  elif command -v sudo >/dev/null && command -v apt-get >/dev/null; then
    sudo apt-get install -y -q libllvm19 >/dev/null
  else
    echo "setup: cannot install libLLVM >= 16 here; install it and/or set DRJIT_LIBLLVM_PATH" >&2
    exit 1
  fi
fi

if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
stamp=.venv/.vlcsim-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e '.[test]'
  touch "$stamp"
fi
