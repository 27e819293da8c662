"""``arlight bench NAME --out DIR``: run a benchmark, write DIR/NAME.json and print its table;
``arlight bench report DIR --to FILE``: write the results page from the JSON files in DIR."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import typer
from rich.console import Console

from arlight.eval.benches import BENCHES
from arlight.eval.results_page import results_page

LOG_WIDTH = 180  # columns of a benchmark's table and of log lines when the output is not a terminal


def bench(
    name: str = typer.Argument(..., help=f"One of: {', '.join(BENCHES)}; or `report`."),
    folder: Path = typer.Argument(None, help="For `report`: the folder of the NAME.json files (default: --out)."),
    out: Path = typer.Option(Path("out/bench"), "--out", help="Folder for NAME.json and its inputs."),
    to: Path = typer.Option(Path("docs/results.md"), "--to", help="For `report`: the Markdown file to write."),
) -> None:
    """Run a benchmark and write its figures (machine, backend and date included), or write the
    results page from the figures of earlier runs."""
    console = Console()
    if name == "report":
        try:
            page = results_page(folder or out)
            to.parent.mkdir(parents=True, exist_ok=True)
            to.write_text(page)
        except (OSError, ValueError, KeyError) as error:
            console.print(f"[red]error:[/red] {error}")
            raise typer.Exit(1) from error
        console.print(f"wrote {to}")
        return
    if name not in BENCHES:
        console.print(f"[red]error:[/red] unknown benchmark {name!r} (have {', '.join(BENCHES)}, report)")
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
