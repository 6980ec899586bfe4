"""The ``pidsynth`` command tree as a click command, for sphinx-click.

Used as ``.. click:: cli_reference:command``. Only ``pidsynth.cli.app`` (the
typer application) is relied on, so the reference follows the command line
wherever its modules live.

Why a mirror: ``typer.main.get_command(app)`` returns typer's own command
objects. Recent typer releases (0.2x) ship a trimmed copy of click
(``typer._click``), so those objects are not instances of :mod:`click`'s
classes and sphinx-click refuses them. This module copies the tree -- names,
help texts, arguments and options with their defaults, flags and metavars --
into plain click objects. Nothing is executed: the mirrored commands have no
callbacks. With an older typer whose commands already are click commands,
they are used as they are.
"""

from __future__ import annotations

import enum
import pathlib
import typing
from typing import Any

import click
import typer

from pidsynth.cli import app

__all__ = ["command", "mirror"]


class _Argument(click.Argument):
    """A click argument with a help text (sphinx-click shows ``help`` when present)."""

    def __init__(self, *args: Any, help: str | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.help = help


def _click_type(annotation: Any) -> click.ParamType | None:
    """The click parameter type for a typer annotation (None: click's default, a string)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        arguments = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _click_type(arguments[0]) if len(arguments) == 1 else None
    if origin in (list, tuple, set):
        arguments = typing.get_args(annotation)
        return _click_type(arguments[0]) if arguments else None
    if origin is typing.Literal:
        return click.Choice([str(a) for a in typing.get_args(annotation)])
    if isinstance(annotation, type):
        if issubclass(annotation, bool):
            return click.BOOL
        if issubclass(annotation, enum.Enum):
            return click.Choice([str(member.value) for member in annotation])
        if issubclass(annotation, int):
            return click.INT
        if issubclass(annotation, float):
            return click.FLOAT
        if issubclass(annotation, pathlib.PurePath):
            return click.Path(path_type=pathlib.Path)
    return None


def _annotation(param: Any) -> Any:
    descriptor = getattr(param, "type_descriptor", None)
    return getattr(descriptor, "annotation", None)


def _plain_default(value: Any) -> Any:
    """Defaults as the command line writes them (a path as its text, an enum as its value)."""
    if isinstance(value, pathlib.PurePath):
        return str(value)
    if isinstance(value, enum.Enum):
        return value.value
    return value


def _parameter(param: Any) -> click.Parameter:
    """A click option or argument with the same declarations, help and default."""
    kind = _click_type(_annotation(param))
    common: dict[str, Any] = {
        "required": bool(getattr(param, "required", False)),
        "default": _plain_default(getattr(param, "default", None)),
        "metavar": getattr(param, "metavar", None),
        "nargs": getattr(param, "nargs", 1),
        "envvar": getattr(param, "envvar", None),
        "expose_value": getattr(param, "expose_value", True),
        "is_eager": getattr(param, "is_eager", False),
    }
    if kind is not None:
        common["type"] = kind
    declarations = [param.name, *param.opts] if param.name else list(param.opts)
    if isinstance(param, click.Argument) or type(param).__name__.endswith("Argument"):
        return _Argument([param.name], help=getattr(param, "help", None), **common)
    if getattr(param, "secondary_opts", None):
        declarations = [param.name, "/".join([*param.opts]) + "/" + "/".join(param.secondary_opts)]
    flag = bool(getattr(param, "is_flag", False))
    show_default = getattr(param, "show_default", False)
    if flag:
        common.pop("type", None)
        common.pop("nargs", None)
        common.pop("metavar", None)
        if not getattr(param, "secondary_opts", None):
            show_default = False  # an on/off flag is off unless given, as typer's own help says nothing
    return click.Option(
        declarations,
        help=getattr(param, "help", None),
        show_default=show_default,
        multiple=bool(getattr(param, "multiple", False)),
        is_flag=flag if flag else None,
        count=bool(getattr(param, "count", False)),
        hidden=bool(getattr(param, "hidden", False)),
        **common,
    )


class _HelpNames:
    """Keeps the application's help option names (``-h``, ``--help``) in every mirrored command.

    sphinx-click builds its contexts directly, without the commands' context
    settings, so the names are answered by the command itself.
    """

    help_names: tuple[str, ...] = ("--help",)

    def get_help_option_names(self, ctx: click.Context) -> list[str]:
        return list(self.help_names)


class _Command(_HelpNames, click.Command):
    """A mirrored command."""


class _Group(_HelpNames, click.Group):
    """A mirrored group."""


def mirror(source: Any, name: str | None = None, help_names: list[str] | None = None) -> click.Command:
    """A click command (or group, recursively) with ``source``'s names, help texts and parameters."""
    if isinstance(source, click.Command):
        return source
    settings = dict(getattr(source, "context_settings", None) or {})
    help_names = settings.get("help_option_names") or help_names or ["--help"]
    options: dict[str, Any] = {
        "name": name or source.name,
        "help": source.help,
        "epilog": getattr(source, "epilog", None),
        "short_help": getattr(source, "short_help", None),
        "options_metavar": getattr(source, "options_metavar", "[OPTIONS]"),
        "add_help_option": getattr(source, "add_help_option", True),
        "hidden": bool(getattr(source, "hidden", False)),
        "deprecated": bool(getattr(source, "deprecated", False)),
        "context_settings": settings,
        "params": [_parameter(p) for p in getattr(source, "params", ())],
    }
    subcommands = getattr(source, "commands", None)
    result: _Command | _Group
    if subcommands is None:
        result = _Command(**options)
    else:
        result = _Group(**options)
        for sub_name, sub in subcommands.items():
            result.add_command(mirror(sub, sub_name, help_names), sub_name)
    result.help_names = tuple(help_names)
    return result


#: The root click group of ``pidsynth`` with every registered command.
command = mirror(typer.main.get_command(app))
