"""``arlight bench NAME --out DIR``: run a benchmark, write DIR/NAME.json and print its table."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import typer
from rich.console import Console

from arlight.eval import bench_dnfi_client, bench_dnfi_net, bench_dnfi_server, bench_nei_capture, bench_nei_render

LOG_WIDTH = 180  # columns of a benchmark's table and of log lines when the output is not a terminal
BENCHES = {"nei-capture": bench_nei_capture, "nei-render": bench_nei_render, "dnfi-server": bench_dnfi_server,
           "dnfi-client": bench_dnfi_client, "dnfi-net": bench_dnfi_net}


def bench(
    name: str = typer.Argument(..., help=f"One of: {', '.join(BENCHES)}."),
    out: Path = typer.Option(Path("out/bench"), "--out", help="Folder for NAME.json and its inputs."),
) -> None:
    """Run a benchmark and write its figures (machine and backend included)."""
    console = Console()
    if name not in BENCHES:
        console.print(f"[red]error:[/red] unknown benchmark {name!r} (have {', '.join(BENCHES)})")
        raise typer.Exit(1)
    module = BENCHES[name]
    logging.getLogger("arlight.eval").setLevel(logging.INFO)  # the benchmark's stages, as they start
    with console.status(f"running {name} (this takes minutes)"):
        figures = module.run(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps(figures, indent=1))
    # piped into a log, a console is 80 columns wide and the tables' cells wrap into unreadable
    # stubs ("em/l…"); a terminal keeps its own width
    wide = console if console.is_terminal else Console(width=LOG_WIDTH)
    wide.print(module.table(figures))
    console.print(f"wrote {path}")
