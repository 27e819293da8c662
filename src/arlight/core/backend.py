"""Compute backend: one Mitsuba 3 / Dr.Jit variant for the whole process.

``ARLIGHT_BACKEND`` chooses it: ``cpu`` is ``llvm_ad_rgb`` (Dr.Jit's LLVM backend, all cores,
SIMD, Embree), ``cuda`` is ``cuda_ad_rgb`` (NVIDIA GPU, OptiX), ``auto`` (the default) takes CUDA
when a usable GPU is present and the CPU otherwise. There is no silent fallback to a scalar
variant: if neither works, :class:`BackendError` says what to install.

Every other module imports Mitsuba and Dr.Jit from here, at module level::

    from arlight.core.backend import dr, mi     # variant and libLLVM set up on the first such import
    Float = mi.Float

``mi`` and ``dr`` are resolved lazily (PEP 562's module ``__getattr__``), so this module itself
imports without side effects and :class:`BackendError` can always be caught; the first import of
either name chooses the variant, once for the process, and raises :class:`BackendError` if none
works.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cache
from types import ModuleType

from arlight.core.libllvm import INSTALL_HELP, find_libllvm, version_of

VARIANTS = {"cpu": "llvm_ad_rgb", "cuda": "cuda_ad_rgb"}


class BackendError(RuntimeError):
    """No usable compute backend; the message says what to install or set."""


def requested() -> str:
    """The value of ``ARLIGHT_BACKEND`` (``auto``, ``cpu`` or ``cuda``), validated."""
    value = os.environ.get("ARLIGHT_BACKEND", "auto").strip().lower()
    if value not in ("auto", "cpu", "cuda"):
        raise BackendError(f"ARLIGHT_BACKEND={value!r} is not one of auto, cpu, cuda")
    return value


def _prepare_llvm() -> None:
    """Point Dr.Jit at a usable libLLVM before it initialises, or explain what is missing."""
    path = find_libllvm()
    if path is None:
        raise BackendError(INSTALL_HELP)
    os.environ["DRJIT_LIBLLVM_PATH"] = str(path)


def _try_variant(mi: ModuleType, name: str) -> str | None:
    """Set ``name`` and run a tiny kernel; return an error text, or None if it works."""
    try:
        mi.set_variant(name)
        import drjit as dr

        if dr.sum(mi.Float([1.0, 2.0]))[0] != 3.0:
            return f"{name} computed a wrong result"
        return None
    except (ImportError, RuntimeError, AttributeError) as error:
        return f"{name}: {error}"


@cache
def mitsuba() -> ModuleType:
    """The ``mitsuba`` module with arlight's variant set (chosen on the first call)."""
    choice = requested()
    if choice == "cpu":
        _prepare_llvm()
    elif choice == "auto":
        _prepare_llvm_quietly()
    import mitsuba as mi

    errors = []
    order = {"auto": ["cuda", "cpu"], "cpu": ["cpu"], "cuda": ["cuda"]}[choice]
    for kind in order:
        if kind == "cuda" and choice == "auto" and not _cuda_present():
            continue
        error = _try_variant(mi, VARIANTS[kind])
        if error is None:
            return mi
        errors.append(error)
    hint = INSTALL_HELP if "cpu" in order else "ARLIGHT_BACKEND=cuda needs an NVIDIA GPU with a working driver."
    raise BackendError("no compute backend works:\n  " + "\n  ".join(errors) + "\n" + hint)


def _prepare_llvm_quietly() -> None:
    """For ``auto``: set up libLLVM if one is found; CUDA may still work without it."""
    path = find_libllvm()
    if path is not None:
        os.environ["DRJIT_LIBLLVM_PATH"] = str(path)


def _cuda_present() -> bool:
    """Whether Dr.Jit sees a CUDA device (cheap: no variant is set)."""
    try:
        import drjit as dr

        return bool(dr.has_backend(dr.JitBackend.CUDA))
    except (ImportError, RuntimeError):
        return False


def variant() -> str:
    """The Mitsuba variant in use, e.g. ``llvm_ad_rgb``."""
    return mitsuba().variant()


@dataclass(frozen=True)
class BackendInfo:
    """What ``arlight info`` reports about the compute backend."""

    variant: str
    requested: str
    libllvm_path: str | None
    libllvm_version: int | None
    threads: int
    gpu: str | None


def info() -> BackendInfo:
    """Describe the active backend (sets the variant if that has not happened yet)."""
    import drjit as dr

    active = variant()
    llvm = os.environ.get("DRJIT_LIBLLVM_PATH") if active.startswith("llvm") else None
    gpu = None
    if active.startswith("cuda"):
        gpu = _gpu_name()
    return BackendInfo(
        variant=active,
        requested=requested(),
        libllvm_path=llvm,
        libllvm_version=version_of(llvm) if llvm else None,
        threads=dr.thread_count(),
        gpu=gpu,
    )


def _gpu_name() -> str | None:
    """Name of the first NVIDIA GPU as nvidia-smi reports it, if available."""
    import shutil
    import subprocess

    if shutil.which("nvidia-smi") is None:
        return "CUDA device"
    result = subprocess.run(
        ["nvidia-smi", "--query-gpu=name,memory.total", "--format=csv,noheader"],
        capture_output=True, text=True, check=False,
    )
    return result.stdout.strip().splitlines()[0] if result.stdout.strip() else "CUDA device"


def __getattr__(name: str):
    """``mi``: the ``mitsuba`` module with the variant set; ``dr``: ``drjit`` after that set-up."""
    if name == "mi":
        return mitsuba()
    if name == "dr":
        mitsuba()
        import drjit

        return drjit
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
