"""``arlight info``: version, compute backend, libLLVM, threads, GPU."""

from __future__ import annotations

import platform

import typer
from rich.console import Console
from rich.table import Table

import arlight
from arlight.core import backend


def info() -> None:
    """Print the version and the compute backend in use."""
    console = Console()
    try:
        details = backend.info()
    except backend.BackendError as error:
        console.print(f"[red]backend unavailable:[/red] {error}")
        raise typer.Exit(1) from error
    table = Table(show_header=False, title="arlight")
    rows = [
        ("version", arlight.__version__),
        ("python", platform.python_version()),
        ("backend", f"{details.variant} (ARLIGHT_BACKEND={details.requested})"),
        ("mitsuba / drjit", f"{backend.mi.__version__} / {backend.dr.__version__}"),
        ("libLLVM", f"{details.libllvm_path} (LLVM {details.libllvm_version})" if details.libllvm_path else "not used"),
        ("threads", str(details.threads)),
        ("GPU", details.gpu or "none"),
        ("machine", f"{platform.machine()}, {platform.system()} {platform.release()}"),
    ]
    for key, value in rows:
        table.add_row(key, value)
    console.print(table)
