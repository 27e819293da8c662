"""The results page (``docs/results.md``), written from the benchmarks' JSON files by
``arlight bench report DIR``: for each ``DIR/NAME.json`` its machine, backend and date, and the
same table ``arlight bench NAME`` printed, as Markdown."""

from __future__ import annotations

import json
from datetime import datetime, timezone
from pathlib import Path
from types import ModuleType

from rich.table import Table
from rich.text import Text

from arlight.eval.benches import BENCHES

HEADER = """# Results

Written by `arlight bench report` from the benchmarks' JSON files; do not edit by hand. Each
section is one `arlight bench NAME` run: the machine and backend it ran on, when, and the table
the bench printed. How each figure is measured is in the bench's module docstring
(`arlight.eval.bench_*`) and the user documentation of its part.
"""


def plain(cell) -> str:
    """A table cell as plain text (rich markup removed), with Markdown's table separators escaped."""
    text = Text.from_markup(cell).plain if isinstance(cell, str) else str(cell)
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_table(table: Table) -> str:
    """``table``'s header and rows as a Markdown table (its title left out)."""
    headers = [plain(column.header) for column in table.columns]
    columns = [list(column.cells) for column in table.columns]
    rows = [[plain(column[i]) if i < len(column) else "" for column in columns] for i in range(table.row_count)]
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def section(name: str, module: ModuleType, path: Path) -> str:
    """The page's section for one bench's JSON file at ``path``."""
    figures = json.loads(path.read_text())
    machine = figures.get("machine", {})
    date = machine.get("date") or datetime.fromtimestamp(path.stat().st_mtime, timezone.utc).isoformat(
        timespec="seconds") + " (file time)"
    where = (f"{machine.get('cpu', 'unknown CPU')}, {machine.get('cores', '?')} cores, {machine.get('os', '')}; "
             f"backend `{figures.get('backend', machine.get('backend', '?'))}`"
             + (f", GPU {machine['gpu']}" if machine.get("gpu") else ""))
    return f"## `arlight bench {name}`\n\n{where}; {date}.\n\n{markdown_table(module.table(figures))}\n"


def results_page(folder: Path, benches: dict[str, ModuleType] = BENCHES) -> str:
    """The page for every ``NAME.json`` of ``benches`` found in ``folder``; ValueError if none is."""
    found = [(name, module, folder / f"{name}.json") for name, module in benches.items()
             if (folder / f"{name}.json").is_file()]
    if not found:
        raise ValueError(f"{folder}: holds no benchmark JSON ({', '.join(f'{n}.json' for n in benches)})")
    return HEADER + "".join("\n" + section(*entry) for entry in found)
