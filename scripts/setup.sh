#!/usr/bin/env bash
# Fresh-machine set-up (Debian 12, Python 3.11), as root or with sudo, from anywhere in the repository:
#
#   bash scripts/setup.sh demo   a libLLVM >= 16 for drjit's LLVM backend, then .venv with the package
#                                (pip install -e .): enough for `make demo` and every rig command
#   bash scripts/setup.sh test   the same, plus Debian's headless chromium (the HTML report's browser
#                                test) and the test and lint tools (pip install -e '.[test]')
#
# VENV (default .venv) and PYTHON (default python3) may be set in the environment. System packages
# are installed only when missing; running it again is quick.
set -euo pipefail

usage() {
    echo "usage: bash scripts/setup.sh demo|test" >&2
    echo "  demo: libLLVM and the package; test: also chromium and the test and lint tools" >&2
    exit 2
}

[ $# -eq 1 ] || usage
TARGET=$1
case "$TARGET" in
    demo | test) ;;
    *) usage ;;
esac

cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}

apt_install() {
    # apt-get install "$@" as root, or through sudo; apt-get update first, every time, since a fresh
    # machine's package lists may be empty or stale
    local sudo=""
    if [ "$(id -u)" -ne 0 ]; then
        if ! command -v sudo >/dev/null 2>&1; then
            echo "setup: installing ${*: -1} needs root or sudo; run this as root or install sudo" >&2
            exit 1
        fi
        sudo="sudo"
    fi
    $sudo apt-get update -q
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q "$@"
}

find_llvm() {
    # drjit's LLVM backend needs LLVM >= 16 here; Debian 12 ships 14/15, which crash on this CPU.
    if [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && [ -f "$DRJIT_LIBLLVM_PATH" ]; then
        echo "$DRJIT_LIBLLVM_PATH"
        return 0
    fi
    local f
    for f in $(ls /usr/lib/x86_64-linux-gnu/libLLVM.so.* /usr/lib/x86_64-linux-gnu/libLLVM-*.so* \
        /usr/lib/aarch64-linux-gnu/libLLVM.so.* /usr/lib/aarch64-linux-gnu/libLLVM-*.so* \
        /usr/lib/llvm-*/lib/libLLVM*.so* 2>/dev/null | sort -V -r); do
        local major
        major=$(basename "$f" | sed -E 's/^libLLVM[-.](so\.)?([0-9]+).*/\2/')
        if [[ "$major" =~ ^[0-9]+$ ]] && [ "$major" -ge 16 ]; then
            echo "$f"
            return 0
        fi
    done
    return 1
}

# --- both targets: Python with venv, libLLVM, the package ---------------------------------------

# a minimal Debian 12 may lack python3 or its venv module (ensurepip comes with python3-venv)
if ! command -v "$PYTHON" >/dev/null 2>&1 || ! "$PYTHON" -c "import ensurepip, venv" >/dev/null 2>&1; then
    if [ "$PYTHON" != python3 ]; then
        echo "setup: $PYTHON is missing or has no venv module; install it, or leave PYTHON unset" >&2
        exit 1
    fi
    echo "setup: installing Debian's python3 and python3-venv"
    apt_install --no-install-recommends python3 python3-venv
fi

if llvm=$(find_llvm); then
    echo "setup: using libLLVM at $llvm"
else
    echo "setup: no libLLVM >= 16 found; installing Debian's libllvm19"
    apt_install libllvm19
    llvm=$(find_llvm) || {
        echo "setup: libllvm19 installed but not found" >&2
        exit 1
    }
    echo "setup: using libLLVM at $llvm"
fi

# --- test only: headless Chromium for the HTML report's browser test (rig report works without it) ---

if [ "$TARGET" = test ] && ! command -v chromium >/dev/null 2>&1; then
    echo "setup: installing Debian's chromium (for the report's browser test)"
    apt_install --no-install-recommends chromium
fi

if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install -q --upgrade pip
if [ "$TARGET" = test ]; then
    "$VENV/bin/python" -m pip install -q -e '.[test]'
else
    "$VENV/bin/python" -m pip install -q -e .
fi
echo "setup: done ($TARGET, $VENV)"
