#!/usr/bin/env bash
# Fresh-machine set-up: a working libLLVM for drjit's LLVM backend, then .venv with the project.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}

find_llvm() {
    # drjit's LLVM backend needs LLVM >= 16 here; Debian 12 ships 14/15, which crash on this CPU.
    if [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && [ -f "$DRJIT_LIBLLVM_PATH" ]; then
        echo "$DRJIT_LIBLLVM_PATH"; return 0
    fi
    local f
    for f in $(ls /usr/lib/x86_64-linux-gnu/libLLVM.so.* /usr/lib/x86_64-linux-gnu/libLLVM-*.so* \
               /usr/lib/aarch64-linux-gnu/libLLVM.so.* /usr/lib/aarch64-linux-gnu/libLLVM-*.so* \
               /usr/lib/llvm-*/lib/libLLVM*.so* 2>/dev/null | sort -V -r); do
        local major
        major=$(basename "$f" | sed -E 's/^libLLVM[-.](so\.)?([0-9]+).*/\2/')
        if [[ "$major" =~ ^[0-9]+$ ]] && [ "$major" -ge 16 ]; then echo "$f"; return 0; fi
    done
    return 1
}

if llvm=$(find_llvm); then
    echo "setup: using libLLVM at $llvm"
else
    echo "setup: no libLLVM >= 16 found; installing Debian's libllvm19"
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -q
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q libllvm19
    llvm=$(find_llvm) || { echo "setup: libllvm19 installed but not found" >&2; exit 1; }
    echo "setup: using libLLVM at $llvm"
fi

# headless Chromium for the HTML report's browser test (rig report works without it)
if ! command -v chromium >/dev/null 2>&1; then
    echo "setup: installing Debian's chromium (for the report's browser test)"
    SUDO=""
    [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -q
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends chromium
fi

if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e '.[test]'
echo "setup: done ($VENV)"
