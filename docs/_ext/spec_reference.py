"""Sphinx extension: the spec reference, generated from the pydantic schema.

Directives
----------
``.. spec-reference::``
    Imports the root model (option ``:root:``, default
    ``pidsynth.spec.schema:Spec``), walks every pydantic v2 model reachable
    from its ``model_fields`` (through ``Optional``, unions, tuples, mappings
    and ``Annotated``) and emits one section per model: the class docstring's
    summary, the YAML paths where the model appears, and a table of its keys
    (key as written in YAML, type, default, required, description).

    A field's description is its ``Field(description=...)`` or, failing that,
    its entry in the class docstring's numpydoc ``Attributes`` section. A field
    with neither is still listed (with a dash); the build does not fail. Set
    ``spec_reference_strict = True`` in ``conf.py`` to turn such fields into
    warnings (with ``-W``, errors).

``.. spec-stage-parameters::``
    The X–Y–θ stage's physical parameters (``plant.xytheta_stage.parameters``),
    read from the field metadata of the ``pidsynth.XYThetaParameters``
    dataclass (not a pydantic model).

Both directives generate reStructuredText and parse it, so use them in a
``.rst`` page (or inside MyST's ``{eval-rst}``).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import re
import types
import typing
from typing import TYPE_CHECKING, Any, ClassVar

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

if TYPE_CHECKING:
    from pidsynth.spec.fields import FieldRule

logger = logging.getLogger(__name__)

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|mod|data|obj|exc):`(~?)([^`<]+?)(?:\s*<([^>]+)>)?`")


# ------------------------------------------------------------------------------ introspection
def _is_model(obj: Any) -> bool:
    from pydantic import BaseModel

    return isinstance(obj, type) and issubclass(obj, BaseModel)


def _load(path: str) -> Any:
    module_name, _, attribute = path.partition(":")
    module = importlib.import_module(module_name)
    return getattr(module, attribute) if attribute else module


def _unwrap(annotation: Any) -> tuple[Any, list[Any]]:
    """The annotation without ``Annotated``, and its metadata (validators)."""
    metadata: list[Any] = []
    while typing.get_origin(annotation) is typing.Annotated:
        metadata.extend(annotation.__metadata__)
        annotation = typing.get_args(annotation)[0]
    return annotation, metadata


def _models_in(annotation: Any) -> list[type]:
    """Every pydantic model mentioned anywhere in ``annotation``, in order."""
    annotation, _ = _unwrap(annotation)
    if _is_model(annotation):
        return [annotation]
    found: list[type] = []
    for argument in typing.get_args(annotation):
        for model in _models_in(argument):
            if model not in found:
                found.append(model)
    return found


def _yaml_key(name: str, info: Any) -> str:
    return info.alias or name


def walk(root: type) -> tuple[list[type], dict[type, list[str]]]:
    """Models reachable from ``root`` (depth first, in field order) and the YAML paths of each."""
    order: list[type] = []
    paths: dict[type, list[str]] = {}

    def visit(model: type, path: str) -> None:
        first = model not in paths
        if first:
            paths[model] = []
            order.append(model)
        if path not in paths[model]:
            paths[model].append(path)
        if not first:
            return
        for name, info in model.model_fields.items():
            key = _yaml_key(name, info)
            child_path = f"{path}.{key}" if path else key
            if _is_sequence_of_models(info.annotation):
                child_path += "[]"
            for child in _models_in(info.annotation):
                visit(child, child_path)

    visit(root, "")
    return order, paths


def _is_sequence_of_models(annotation: Any) -> bool:
    annotation, _ = _unwrap(annotation)
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return any(_is_sequence_of_models(a) for a in typing.get_args(annotation) if a is not type(None))
    if origin is list:
        return bool(_models_in(typing.get_args(annotation)[0]))
    if origin is tuple:
        args = typing.get_args(annotation)
        return len(args) == 2 and args[1] is Ellipsis and bool(_models_in(args[0]))
    return False


# ------------------------------------------------------------------------------ rendering types
def _bounds(rule: FieldRule) -> str:
    suffix = f" {rule.unit}" if rule.unit else ""
    parts = []
    for value, symbol in ((rule.gt, ">"), (rule.ge, "≥"), (rule.lt, "<"), (rule.le, "≤")):
        if value is not None:
            parts.append(f"{symbol} {_number(value)}{suffix}")
    return ", ".join(parts)


def _from_rule(metadata: list[Any]) -> str | None:
    """A readable type from a field's :class:`pidsynth.spec.fields.FieldRule`, if it has one."""
    from pidsynth.spec.fields import FieldRule

    rule = next((item for item in metadata if isinstance(item, FieldRule)), None)
    return None if rule is None else _describe(rule)


def _describe(rule: FieldRule) -> str | None:
    """``time (number in s or string with a unit), > 0 s`` and friends; None where the annotation says it."""
    if rule.kind == "quantity":
        unit = rule.unit
        text = rule.dimension.replace("_", " ") + (
            f" (number in {unit} or string with a unit)" if unit else " (number or string with a unit)"
        )
    elif rule.kind in ("number", "integer"):
        text = rule.kind
    elif rule.kind == "boolean":
        return "boolean"
    elif rule.kind == "text":
        return "string"
    elif rule.kind == "reference":
        return "name or 0-based index"
    else:  # a choice: its Literal annotation lists the words
        return None
    bounds = _bounds(rule)
    return text + (f", {bounds}" if bounds else "")


def _number(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return f"{value:g}"
    return str(value)


def render_type(annotation: Any, models: set[type], metadata: list[Any] | None = None) -> str:
    """reST text for a field's type, with links to the other models' sections.

    ``metadata``: validators pydantic moved out of a top-level ``Annotated``
    (``FieldInfo.metadata``).
    """
    annotation, inner = _unwrap(annotation)
    metadata = [*(metadata or ()), *inner]
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        arguments = [a for a in typing.get_args(annotation) if a is not type(None)]
        nullable = len(arguments) < len(typing.get_args(annotation))
        text = " or ".join(render_type(a, models) for a in arguments)
        validated = _from_rule(metadata)
        if validated and not any(_models_in(a) for a in arguments):
            text = validated
        return text + (" or null" if nullable else "")
    validated = _from_rule(metadata)
    if validated:
        return validated
    if _is_model(annotation):
        return f":ref:`{annotation.__name__} <{_label(annotation)}>`" if annotation in models else annotation.__name__
    if origin is typing.Literal:
        return "one of " + ", ".join(f"``{a}``" for a in typing.get_args(annotation))
    if origin in (tuple, list):
        arguments = typing.get_args(annotation)
        if origin is list or (len(arguments) == 2 and arguments[1] is Ellipsis):
            return "list of " + render_type(arguments[0], models)
        return "[" + ", ".join(render_type(a, models) for a in arguments) + "]"
    if origin is dict:
        key, value = typing.get_args(annotation)
        return f"mapping of {render_type(key, models)} to {render_type(value, models)}"
    return {float: "number", int: "integer", str: "string", bool: "boolean", Any: "any"}.get(
        annotation, getattr(annotation, "__name__", str(annotation))
    )


def render_default(info: Any) -> str:
    from pydantic_core import PydanticUndefined

    if info.is_required():
        return ""
    if info.default_factory is not None:
        try:
            value = info.default_factory()
        except TypeError:
            return "(computed)"
    else:
        value = info.default
    if value is PydanticUndefined:
        return ""
    return _yaml(value)


def _yaml(value: Any) -> str:
    from pydantic import BaseModel

    if isinstance(value, BaseModel):
        try:
            if value == type(value)():
                return "its defaults"
        except Exception:
            logger.debug("spec-reference: %s has no defaults of its own", type(value).__name__)
        data = {k: v for k, v in value.model_dump(by_alias=True).items() if v is not None}
        return "``" + _flow(data) + "``"
    if value is None:
        return "null"
    return "``" + _flow(value) + "``"


def _flow(value: Any) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    if isinstance(value, str):
        return value
    if value is None:
        return "null"
    return _number(value)


# ------------------------------------------------------------------------------ docstrings
def _label(model: type) -> str:
    return f"spec-{model.__name__.lower()}"


def _fix_roles(text: str, models: dict[str, type]) -> str:
    """Roles naming a schema model link to its section; other roles become literals."""

    def replace(match: re.Match[str]) -> str:
        tilde, shown, explicit = match.group(1), match.group(2).strip(), match.group(3)
        target = (explicit or shown).strip()
        short = target.rsplit(".", 1)[-1]
        if short in models:
            return f":ref:`{short} <{_label(models[short])}>`"
        return f"``{shown.rsplit('.', 1)[-1] if tilde else shown}``"

    return _ROLE.sub(replace, text)


def _docstring(model: type) -> tuple[str, dict[str, str]]:
    """The class docstring's prose and its ``Attributes`` descriptions by field name."""
    from numpydoc.docscrape import NumpyDocString

    raw = model.__dict__.get("__doc__") or ""
    if not raw.strip():
        return "", {}
    import inspect

    parsed = NumpyDocString(inspect.cleandoc(raw))
    prose = "\n".join(parsed["Summary"]).strip()
    extended = "\n".join(parsed["Extended Summary"]).strip()
    if extended:
        prose += "\n\n" + extended
    attributes: dict[str, str] = {}
    for item in parsed["Attributes"]:
        description = " ".join(line.strip() for line in item.desc).strip()
        for name in item.name.split(","):
            attributes[name.strip()] = description
    return prose, attributes


def _cell(text: str) -> list[str]:
    """Lines of a list-table cell (``* - text`` continuation)."""
    lines = text.splitlines() or [""]
    return [lines[0], *("  " + line if line else "" for line in lines[1:])]


# ------------------------------------------------------------------------------ directives
class SpecReference(SphinxDirective):
    """One section per spec model reachable from the root model, each with a table of its keys."""

    has_content = False
    option_spec: ClassVar[dict[str, Any]] = {"root": directives.unchanged, "heading": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        root = _load(self.options.get("root", "pidsynth.spec.schema:Spec"))
        heading = self.options.get("heading", "-")[:1] or "-"
        order, paths = walk(root)
        known = {model.__name__: model for model in order}
        linkable = set(order)
        strict = bool(self.config.spec_reference_strict)
        lines: list[str] = []
        undocumented: list[str] = []
        for model in order:
            prose, attributes = _docstring(model)
            title = model.__name__
            lines += [f".. _{_label(model)}:", "", title, heading * len(title), ""]
            where = ", ".join(f"``{p}``" for p in paths[model] if p) or "the top level of the spec file"
            lines += [f"*Where:* {where}", ""]
            if prose:
                lines += [*_fix_roles(prose, known).splitlines(), ""]
            lines += [
                ".. list-table::",
                "   :header-rows: 1",
                "   :widths: 15 30 15 8 32",
                "   :class: spec-fields",
                "",
                "   * - Key",
                "     - Type",
                "     - Default",
                "     - Required",
                "     - Description",
            ]
            for name, info in model.model_fields.items():
                key = _yaml_key(name, info)
                description = info.description or attributes.get(name) or attributes.get(key) or ""
                if not description:
                    undocumented.append(f"{model.__name__}.{key}")
                description = (
                    _fix_roles(description, known) if description else ("— (see the text above)" if prose else "—")
                )
                cells = [
                    f"``{key}``",
                    render_type(info.annotation, linkable, list(info.metadata)),
                    render_default(info),
                    "yes" if info.is_required() else "no",
                    description,
                ]
                for index, cell in enumerate(cells):
                    first, *rest = _cell(cell or " ")
                    lines.append(("   * - " if index == 0 else "     - ") + first)
                    lines += ["       " + line if line else "" for line in rest]
            lines.append("")
        if undocumented:
            message = (
                f"spec-reference: {len(undocumented)} field(s) without a description "
                f"(listed anyway): {', '.join(undocumented)}"
            )
            if strict:
                logger.warning(message, location=self.get_location())
            else:
                logger.info(message)
        return self.parse_text_to_nodes("\n".join(lines), allow_section_headings=True)


class StageParameters(SphinxDirective):
    """The X–Y–θ stage's parameters from the ``XYThetaParameters`` dataclass metadata."""

    has_content = False
    option_spec: ClassVar[dict[str, Any]] = {"dataclass": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        cls = _load(self.options.get("dataclass", "pidsynth:XYThetaParameters"))
        defaults = cls()
        lines = [
            ".. list-table::",
            "   :header-rows: 1",
            "   :widths: 25 10 15 20 30",
            "",
            "   * - Key",
            "     - Symbol",
            "     - Unit",
            "     - Default",
            "     - Meaning",
        ]
        for item in dataclasses.fields(cls):
            if "unit" not in item.metadata:
                continue
            value = item.default
            shown = "from the coil" if value is None else _number(value)
            if value is None:
                shown += f" ({_number(getattr(defaults, item.name))})"
            lines += [
                f"   * - ``{item.name}``",
                f"     - {item.metadata.get('symbol', '')}",
                f"     - {item.metadata['unit']}",
                f"     - {shown}",
                f"     - {item.metadata.get('description', '')}",
            ]
        lines.append("")
        return self.parse_text_to_nodes("\n".join(lines))


def setup(app: Any) -> dict[str, Any]:
    app.add_config_value("spec_reference_strict", False, "env", [bool])
    app.add_directive("spec-reference", SpecReference)
    app.add_directive("spec-stage-parameters", StageParameters)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
