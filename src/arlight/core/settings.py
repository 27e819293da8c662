"""Documented settings fields: a dataclass field that carries its one-line help, so that a
default and its meaning live in one place and command-line options can be derived from them
(:mod:`arlight.cli.settings_options`)."""

from __future__ import annotations

import dataclasses
from typing import Any


def setting(default: Any = dataclasses.MISSING, help: str = "", *, flag: str | None = None,
            minimum: float | None = None, maximum: float | None = None,
            default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with ``default`` (or ``default_factory``) and its one-line ``help``.

    Args:
        default: the field's default value.
        help: what the field means, with its unit, in one line.
        flag: the command-line spelling where it is not ``--field-name``, e.g.
            ``"--recover-lights/--keep-clipped-lights"`` for a boolean pair.
        minimum: the smallest value a command line may give (None: no bound).
        maximum: the largest (None: no bound).
        default_factory: as :func:`dataclasses.field`'s, for mutable defaults.
    """
    metadata = {"help": help, "flag": flag, "minimum": minimum, "maximum": maximum}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)

