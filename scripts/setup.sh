#!/usr/bin/env bash
# Set up vlcsim on a fresh Debian/Ubuntu machine, then optionally run a job:
#   bash scripts/setup.sh          # set up only: libLLVM >= 16 for Dr.Jit, .venv with vlcsim
#   bash scripts/setup.sh demo     # set up, then the main job (vlcsim demo --out-dir renders)
#   bash scripts/setup.sh test     # set up, then the test suite
set -euo pipefail
cd "$(dirname "$0")/.."
job="${1:-}"
case "$job" in ""|demo|test) ;; *) echo "setup: unknown job '$job' (expected demo or test)" >&2; exit 2 ;; esac

apt_install() {  # apt_install PKG...: as root or through sudo; quiet unless it fails
  local run=()
  [ "$(id -u)" = 0 ] || run=(sudo)
  "${run[@]}" apt-get install -y -q "$@" >/tmp/vlcsim-apt.log 2>&1 \
    || { "${run[@]}" apt-get update -q >/dev/null 2>&1 && "${run[@]}" apt-get install -y -q "$@" >/tmp/vlcsim-apt.log 2>&1; }
}
can_apt() { command -v apt-get >/dev/null && { [ "$(id -u)" = 0 ] || command -v sudo >/dev/null; }; }

have_llvm() {
  [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && return 0
  local pattern
  for pattern in '/usr/lib/*/libLLVM-1[6-9]*' '/usr/lib/*/libLLVM-[2-9][0-9]*' \
                 '/usr/lib/*/libLLVM.so.1[6-9]*' '/usr/lib/*/libLLVM.so.[2-9][0-9]*' \
                 '/usr/lib/llvm-1[6-9]/lib/libLLVM*' '/usr/lib64/libLLVM-1[6-9]*'; do
    compgen -G "$pattern" >/dev/null && return 0
  done
  return 1
}
if ! have_llvm; then
  echo "setup: installing libLLVM >= 16 (Dr.Jit's LLVM backend aborts with libLLVM 14/15)" >&2
  can_apt || { echo "setup: no apt-get/root here: install libLLVM >= 16 or set DRJIT_LIBLLVM_PATH" >&2; exit 1; }
  for v in 19 18 17 16; do apt_install "libllvm$v" && break; done
  have_llvm || { echo "setup: could not install libLLVM >= 16 (see /tmp/vlcsim-apt.log)" >&2; exit 1; }
fi

if [ ! -x .venv/bin/python ]; then
  if ! python3 -m venv .venv 2>/dev/null; then
    rm -rf .venv
    can_apt && apt_install python3-venv
    python3 -m venv .venv
  fi
fi
stamp=.venv/.vlcsim-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e '.[test]'
  touch "$stamp"
fi

case "$job" in
  demo) exec .venv/bin/vlcsim demo --out-dir renders ;;
  test) exec .venv/bin/python -m pytest tests ;;
esac
