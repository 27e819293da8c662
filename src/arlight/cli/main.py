"""The ``arlight`` command: registers one sub-command per module of this package."""

from __future__ import annotations

import logging

import typer
from rich.console import Console
from rich.logging import RichHandler

from arlight.cli import augment, bench, capture, capture_info, demo, dnfi, groundtruth, info, serve, simulate

app = typer.Typer(no_args_is_help=True, add_completion=False,
                  help="arlight: physically based coherent augmented reality.")


@app.callback()
def _setup(verbose: bool = typer.Option(False, "--verbose", "-v", help="Print debug messages.")) -> None:
    console = Console()  # piped into a log, as wide as a benchmark's table: 80 columns wrapped each stage's line
    handler = RichHandler(show_time=False, show_path=False,
                          console=console if console.is_terminal else Console(width=bench.LOG_WIDTH))
    logging.basicConfig(level=logging.DEBUG if verbose else logging.WARNING, format="%(message)s", handlers=[handler])


app.command("info")(info.info)
app.command("capture-info")(capture_info.capture_info)
app.command("demo")(demo.demo)
app.command("simulate")(simulate.simulate)
app.command("groundtruth")(groundtruth.groundtruth)
app.command("capture")(capture.capture)
app.command("augment")(augment.augment)
app.command("bench")(bench.bench)
app.add_typer(dnfi.app, name="dnfi")
app.command("serve")(serve.serve)
app.command("client")(serve.client)


if __name__ == "__main__":
    app()
