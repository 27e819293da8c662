"""A rich progress bar whose ``advance`` can be handed to long-running library functions."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn


@contextmanager
def progress_bar(console: Console, description: str, total: int) -> Iterator[Callable[[], None]]:
    """Show a bar for ``total`` steps; yields the function that advances it by one."""
    with progress_bars(console) as bar:
        yield bar(description, total)


@contextmanager
def progress_bars(console: Console) -> Iterator[Callable[[str, int], Callable[[], None]]]:
    """Bars shown one under the other: yields ``bar(description, total)``, which returns the function
    that advances that bar by one; a bar appears when first advanced (work that was cached and
    never runs shows none)."""
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        def bar(description: str, total: int) -> Callable[[], None]:
            task = []

            def advance() -> None:
                if not task:
                    task.append(progress.add_task(description, total=total))
                progress.advance(task[0])
            return advance

        yield bar
