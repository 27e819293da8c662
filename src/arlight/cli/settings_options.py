"""Command-line options derived from a settings dataclass's documented fields
(:func:`arlight.core.settings.setting`): the option's default, type and help come from the field,
so a default lives in one place."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import typing
from collections.abc import Callable

import typer


def settings_options(cls: type, names: tuple[str, ...], keyword: str = "overrides") -> Callable:
    """Decorate a Typer command so that it also takes ``--NAME`` options for the fields ``names``
    of dataclass ``cls``; the command receives them as one dict, its ``keyword`` argument
    (field name -> value), ready for ``cls(**overrides, ...)``.

    Args:
        cls: a dataclass whose fields were made with :func:`~arlight.core.settings.setting`.
        names: the fields to expose, in the order the help lists them.
        keyword: the command's parameter that receives the dict.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)

    def decorate(command: Callable) -> Callable:
        signature = inspect.signature(command, eval_str=True)
        extra = []
        for name in names:
            field = fields[name]
            flag = field.metadata.get("flag") or "--" + name.replace("_", "-")
            default = field.default if field.default is not dataclasses.MISSING else field.default_factory()
            option = typer.Option(default, flag, help=field.metadata.get("help", ""),
                                  min=field.metadata.get("minimum"), max=field.metadata.get("maximum"))
            extra.append(inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=option,
                                           annotation=_cli_type(hints[name])))
        kept = [p for p in signature.parameters.values() if p.name != keyword]

        @functools.wraps(command)
        def wrapper(*args, **kwargs):
            overrides = {name: kwargs.pop(name) for name in names}
            return command(*args, **kwargs, **{keyword: overrides})

        wrapper.__signature__ = signature.replace(parameters=[
            p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in kept] + extra)
        wrapper.__annotations__ = {p.name: p.annotation for p in wrapper.__signature__.parameters.values()}
        del wrapper.__wrapped__  # Typer reads __signature__, not the undecorated command
        return wrapper

    return decorate


def _cli_type(hint):
    """The type Typer parses a field as: ``Literal`` choices as ``str`` (checked by the command)."""
    return str if typing.get_origin(hint) is typing.Literal else hint
