"""Parsers for command-line values shared by several verbs (errors become Typer's usage errors)."""

from __future__ import annotations

import os
from pathlib import Path

import typer


def resolution(text: str) -> tuple[int, int]:
    """``WxH`` -> (width, height)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError as error:
        raise typer.BadParameter(f"{text!r} is not WIDTHxHEIGHT, e.g. 320x240") from error
    if width <= 0 or height <= 0:
        raise typer.BadParameter(f"{text!r}: width and height must be positive")
    return width, height


def vector3(text: str) -> tuple[float, float, float]:
    """``X,Y,Z`` -> three floats."""
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError as error:
        raise typer.BadParameter(f"{text!r} is not X,Y,Z, e.g. 1.5,0,1.2") from error
    return x, y, z


def indices(text: str) -> list[int]:
    """``3,7,10-12`` -> [3, 7, 10, 11, 12]."""
    out: list[int] = []
    try:
        for part in text.split(","):
            if "-" in part:
                first, last = (int(v) for v in part.split("-"))
                out += range(first, last + 1)
            else:
                out.append(int(part))
    except ValueError as error:
        raise typer.BadParameter(f"{text!r} is not a list of frame numbers like 0,5,10-12") from error
    if not out or min(out) < 0:
        raise typer.BadParameter(f"{text!r}: frame numbers must be non-negative")
    return out


def index_ranges(numbers: list[int]) -> str:
    """The inverse of :func:`indices` for sorted unique numbers: [3, 7, 10, 11, 12] -> ``3,7,10-12``."""
    runs: list[list[int]] = []
    for number in numbers:
        if runs and number == runs[-1][-1] + 1:
            runs[-1].append(number)
        else:
            runs.append([number])
    return ",".join(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}" for run in runs)


def writable_folder(path: Path, option: str = "--out") -> Path:
    """Create ``path`` (with its parents) and check that a file can be written in it, before any
    long work whose results would go there; a usage error naming the folder otherwise."""
    probe = Path(path) / f".arlight-write-test-{os.getpid()}"
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as error:
        raise typer.BadParameter(f"{path}: cannot write there ({error.strerror or error})", param_hint=option) from error
    return Path(path)
