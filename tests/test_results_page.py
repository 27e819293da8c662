"""The results page is written from bench JSON files: the tables the benches print, as Markdown,
with each run's machine, backend and date."""

from __future__ import annotations

import json
import types

import pytest
from rich.table import Table

from arlight.eval.results_page import markdown_table, results_page


def stub_bench():
    def table(figures):
        t = Table(title="stub")
        t.add_column("figure")
        t.add_column("value")
        for key, value in figures["values"].items():
            t.add_row(f"[bold]{key}[/bold]", f"{value:.1%}")
        return t

    return types.SimpleNamespace(table=table)


def test_markdown_table_keeps_cells_and_drops_markup():
    t = Table()
    t.add_column("a")
    t.add_column("b | c")
    t.add_row("[red]x[/red]", "1")
    t.add_row("y", "")
    assert markdown_table(t) == "| a | b \\| c |\n|---|---|\n| x | 1 |\n| y |  |"


def test_page_has_each_run_with_its_machine_and_date(tmp_path):
    machine = {"cpu": "Test CPU", "cores": 2, "os": "Linux", "backend": "llvm_ad_rgb", "date": "2026-12-24T10:00:00+00:00"}
    (tmp_path / "one.json").write_text(json.dumps({"machine": machine, "backend": "llvm_ad_rgb",
                                                   "values": {"error": 0.269, "time": 0.5}}))
    page = results_page(tmp_path, {"one": stub_bench(), "two": stub_bench()})
    assert "## `arlight bench one`" in page
    assert "`arlight bench two`" not in page
    assert "Test CPU, 2 cores" in page and "`llvm_ad_rgb`" in page and "2026-12-24T10:00:00+00:00" in page
    assert "| error | 26.9% |" in page and "| time | 50.0% |" in page


def test_an_empty_folder_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="holds no benchmark JSON"):
        results_page(tmp_path, {"one": stub_bench()})
