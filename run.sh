#!/usr/bin/env bash
# One entry point for set-up and the two jobs of the README:
#   ./run.sh demo   set up .venv (and libLLVM for Dr.Jit's CPU backend), then run `arlight demo`
#   ./run.sh test   set up the same way, then run the test suite
# Anything after the verb is passed on (to `arlight demo` or to pytest).
set -euo pipefail
cd "$(dirname "$0")"

say() { printf '[arlight setup] %s\n' "$*" >&2; }
die() { say "$*"; exit 1; }
as_root() { if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else return 1; fi; }

find_python() {
    for py in python3.13 python3.12 python3.11 python3; do
        if command -v "$py" >/dev/null && "$py" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
            echo "$py"; return 0
        fi
    done
    return 1
}

# Dr.Jit's LLVM backend loads a system libLLVM at run time; arlight.core.libllvm knows which
# versions work and where they live. Install one through apt where we can.
ensure_libllvm() {
    .venv/bin/python -m arlight.core.libllvm --quiet && return 0
    if command -v apt-get >/dev/null; then
        say "installing libLLVM 19 for Dr.Jit's CPU backend (apt-get)"
        if as_root apt-get update -qq && as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19 >/dev/null; then
            .venv/bin/python -m arlight.core.libllvm --quiet && return 0
        fi
    fi
    .venv/bin/python -m arlight.core.libllvm   # prints what to install, per platform
    exit 1
}

ensure_venv() {
    local py
    py=$(find_python) || die "Python 3.11 or newer is needed (Debian/Ubuntu: sudo apt-get install python3 python3-venv)"
    if [ ! -x .venv/bin/python ]; then
        say "creating .venv with $py"
        if ! "$py" -m venv .venv 2>/dev/null; then
            rm -rf .venv
            command -v apt-get >/dev/null && as_root apt-get install -y -qq python3-venv >/dev/null \
                || die "python -m venv failed; install the venv module (Debian/Ubuntu: sudo apt-get install python3-venv)"
            "$py" -m venv .venv
        fi
    fi
    local stamp=.venv/.arlight-installed want
    want=$(cat pyproject.toml constraints.txt | sha256sum | cut -c1-16)
    if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
        say "installing arlight and its pinned dependencies into .venv"
        .venv/bin/python -m pip install -q --upgrade pip
        .venv/bin/python -m pip install -q -c constraints.txt -e ".[test]"
        echo "$want" > "$stamp"
    fi
}

verb=${1:-}
[ $# -gt 0 ] && shift
case "$verb" in
    demo) ensure_venv; ensure_libllvm; exec .venv/bin/arlight demo "$@" ;;
    test) ensure_venv; ensure_libllvm; exec .venv/bin/python -m pytest "$@" ;;
    setup) ensure_venv; ensure_libllvm ;;
    *) die "usage: ./run.sh demo|test|setup [args...]" ;;
esac
