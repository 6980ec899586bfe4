"""Loading a spec: YAML text or file to a validated :class:`~pidsynth.spec.Spec`.

Validation errors from the schema are translated into one
:class:`~pidsynth.errors.SpecError`, the one that comes first in the file,
located at the offending value (or at the enclosing key for a missing one).
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path
from typing import Any

from pydantic import ValidationError
from pydantic_core import ErrorDetails

from pidsynth.errors import SpecError
from pidsynth.spec.reader import (
    FieldPath,
    YamlDocument,
    describe,
    has_child,
    read_yaml,
    read_yaml_file,
)
from pidsynth.spec.schema import Spec


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file.

    Parameters
    ----------
    path
        The YAML file (UTF-8).

    Returns
    -------
    Spec
        The validated spec; :meth:`Spec.position` locates any field in the file.

    Raises
    ------
    SpecError
        For an unreadable file, a YAML error or a schema violation, with
        ``FILE:LINE:COL: field.path: message`` as :meth:`SpecError.one_line`.
    """
    return _validate(read_yaml_file(path))


def parse_spec(text: str, *, source: str = "<string>") -> Spec:
    """Validate a spec given as YAML text; ``source`` names it in messages (see :func:`load_spec`)."""
    return _validate(read_yaml(text, source=source))


def _validate(document: YamlDocument) -> Spec:
    try:
        spec = Spec.model_validate(document.data)
    except ValidationError as exc:
        raise first_error(exc, document) from None
    spec._document = document
    return spec


def first_error(exc: ValidationError, document: YamlDocument) -> SpecError:
    """The error that comes first in the file, as a positioned SpecError."""
    located = []
    for error in exc.errors(include_url=False):
        path, message, at_key = _explain(error, document.data)
        where = document.nearest_position(path, at_key=at_key)
        located.append((where, path, message, at_key))
    where, path, message, at_key = min(located, key=lambda item: item[0])
    return document.error(path, message, at_key=at_key)


def _explain(error: ErrorDetails, data: Any) -> tuple[FieldPath, str, bool]:
    kind = error["type"]
    ctx = error.get("ctx") or {}
    path = _data_path(data, error["loc"], missing=kind == "missing")
    if kind == "spec":
        return path + tuple(ctx.get("subpath", ())), str(ctx["message"]), bool(ctx.get("at_key"))
    if kind == "value_error":
        return path, str(ctx.get("error", error["msg"])), False
    if kind == "missing":
        return path, f"required key {path[-1]!r} is missing" if path else "a required key is missing", False
    if kind in ("tuple_type", "list_type"):
        return path, f"expected a list, found {describe(error.get('input'))}", False
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return path, f"expected a mapping, found {describe(error.get('input'))}", False
    if kind == "too_long" or kind == "too_short":
        return path, f"{error['msg'][0].lower()}{error['msg'][1:]}, found {describe(error.get('input'))}", False
    message = error["msg"]
    return path, f"{message[0].lower()}{message[1:]}; found {describe(error.get('input'))}", False


def _data_path(data: Any, loc: tuple[Any, ...], *, missing: bool) -> FieldPath:
    """The part of a pydantic location that names keys and items of the data."""
    path: list[str | int] = []
    node = data
    for i, element in enumerate(loc):
        if has_child(node, element):
            path.append(element)
            node = node[element]
        elif missing and i == len(loc) - 1:
            path.append(element)
        # else: a validator tag inside the location, not part of the data
    return tuple(path)


def packaged_specs() -> tuple[str, ...]:
    """Names of the specs shipped with pidsynth (``"xytheta-stage"``, ...)."""
    folder = files("pidsynth") / "data"
    return tuple(sorted(entry.name[:-5] for entry in folder.iterdir() if entry.name.endswith(".yaml")))


def packaged_spec_path(name: str = "xytheta-stage") -> Path:
    """The file of a spec shipped with pidsynth (the default X–Y–θ stage by default).

    Raises
    ------
    SpecError
        If there is no packaged spec of that name.
    """
    resource = files("pidsynth") / "data" / f"{name}.yaml"
    if not resource.is_file():
        available = ", ".join(packaged_specs()) or "none"
        raise SpecError(f"no packaged spec named {name!r}; available: {available}")
    return Path(str(resource))
