"""Finding a system libLLVM that Dr.Jit's LLVM (CPU) backend can use.

Dr.Jit loads libLLVM at run time from ``DRJIT_LIBLLVM_PATH`` or a default name. On Debian 12
the default finds LLVM 14 (refused as too old) or LLVM 15, which aborts on the first render
(``LLVM ERROR: Cannot select ... fminimum``). LLVM 16 or newer works; 19 is the tested one.

Run as ``python -m arlight.core.libllvm [--quiet]``: exit status 0 when a usable library is found
(its path is printed unless ``--quiet``), 1 otherwise with install instructions.
"""

from __future__ import annotations

import glob
import os
import re
import sys
from pathlib import Path

MIN_VERSION = 16
TESTED_VERSION = 19

_PATTERNS = (
    "/usr/lib/*-linux-gnu/libLLVM-*.so*",
    "/usr/lib/*-linux-gnu/libLLVM.so.*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/lib64/libLLVM*.so*",
    "/opt/homebrew/opt/llvm/lib/libLLVM.dylib",
    "/usr/local/opt/llvm/lib/libLLVM.dylib",
    "C:/Program Files/LLVM/bin/LLVM-C.dll",
)

INSTALL_HELP = f"""no usable libLLVM ({MIN_VERSION} or newer) was found for Dr.Jit's CPU backend. Install one:
  Debian/Ubuntu: sudo apt-get install libllvm{TESTED_VERSION}
  macOS:         brew install llvm
  Windows:       install LLVM with its official installer (it provides LLVM-C.dll)
or point DRJIT_LIBLLVM_PATH at the library. With an NVIDIA GPU, ARLIGHT_BACKEND=cuda needs no libLLVM."""


def version_of(path: str | os.PathLike) -> int | None:
    """Major LLVM version encoded in a library path, e.g. ``libLLVM-19.so`` -> 19; None if unknown."""
    name = str(path)
    for pattern in (r"libLLVM[-.](?:so\.)?(\d+)", r"llvm-(\d+)/", r"llvm@(\d+)/"):
        match = re.search(pattern, name)
        if match:
            return int(match.group(1))
    return None


def candidates() -> list[Path]:
    """Existing libLLVM files on this machine, newest major version first (unknown versions last)."""
    found = {Path(p) for pattern in _PATTERNS for p in glob.glob(pattern)}
    return sorted(found, key=lambda p: (-(version_of(p) or 0), len(str(p))))


def find_libllvm() -> Path | None:
    """The library Dr.Jit should load: ``DRJIT_LIBLLVM_PATH`` if it exists, else the newest usable one.

    A versioned library older than :data:`MIN_VERSION` is never chosen. Returns None if none fits.
    """
    explicit = os.environ.get("DRJIT_LIBLLVM_PATH")
    if explicit and Path(explicit).exists():
        return Path(explicit)
    for path in candidates():
        version = version_of(path)
        if version is None or version >= MIN_VERSION:
            return path
    return None


def main(argv: list[str]) -> int:
    if os.environ.get("ARLIGHT_BACKEND", "auto").lower() == "cuda":
        return 0
    path = find_libllvm()
    if path is None:
        print(INSTALL_HELP, file=sys.stderr)
        return 1
    if "--quiet" not in argv:
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
