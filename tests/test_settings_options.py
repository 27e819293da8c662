"""Command-line options derived from documented settings fields: the defaults, help and flag
spellings come from the dataclass, and the command receives the parsed values."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import typer
from typer.testing import CliRunner

from arlight.cli.settings_options import settings_options
from arlight.core.settings import setting
from arlight.nei.augment.augmenter import AugmentSettings


@dataclass(frozen=True)
class Toy:
    samples: int = setting(16, "Rays per pixel.", minimum=1)
    method: str = setting("dit", "How to query.")
    recover: bool = setting(True, "Recover the lights.", flag="--recover/--keep")


def toy_app(seen: dict) -> typer.Typer:
    app = typer.Typer()

    @app.command()
    @settings_options(Toy, ("samples", "method", "recover"))
    def run(name: str = typer.Argument(...), overrides: dict | None = None) -> None:
        seen.update(name=name, settings=Toy(**overrides))

    return app


def test_defaults_come_from_the_dataclass():
    seen = {}
    result = CliRunner().invoke(toy_app(seen), ["x"])
    assert result.exit_code == 0, result.output
    assert seen == {"name": "x", "settings": Toy()}


def test_options_override_and_flags_keep_their_spelling():
    seen = {}
    result = CliRunner().invoke(toy_app(seen), ["x", "--samples", "4", "--method", "vct", "--keep"])
    assert result.exit_code == 0, result.output
    assert seen["settings"] == Toy(samples=4, method="vct", recover=False)
    assert CliRunner().invoke(toy_app({}), ["x", "--samples", "0"]).exit_code != 0  # below the minimum


def test_help_lists_each_fields_help():
    output = CliRunner().invoke(toy_app({}), ["--help"], env={"COLUMNS": "200"}).output
    assert "Rays per pixel." in output and "--recover" in output and "--keep" in output
    help_texts = {f.name: f.metadata["help"] for f in dataclasses.fields(AugmentSettings)}
    assert all(help_texts.values()) and help_texts["light_samples"].startswith("Shadow rays per pixel")
