"""Reading spec YAML safely, keeping where every value came from.

The text is *composed* (parsed into nodes) by ruamel.yaml's round-trip parser,
which records the line and column of every node, and the nodes are then
turned into plain Python data here: ``dict``, ``list``, ``str``, ``int``,
``float``, ``bool`` and ``None``. No Python object is ever constructed from a
tag, so a spec cannot execute code; explicit tags other than the YAML core
ones are rejected.

Alongside the data, :class:`YamlDocument` keeps two maps from *paths* to
:class:`Position`: where each value starts and where the key that holds it
starts. A path is a tuple of mapping keys and sequence indices, e.g.
``("controller", "loops", 1, "output")``; it prints as
``controller.loops[1].output``.

Every problem (syntax error, tab indentation, duplicate key, empty document,
non-mapping top level, unreadable file) becomes a
:class:`~pidsynth.errors.SpecError` with 1-based line and column.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import ruamel.yaml
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.events import CollectionEndEvent, CollectionStartEvent
from ruamel.yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from pidsynth.errors import SpecError

if TYPE_CHECKING:
    from pidsynth.spec.schema import Spec

PathElement = str | int
FieldPath = tuple[PathElement, ...]

_CORE = "tag:yaml.org,2002:"
_MAX_NODES = 100_000  # guards against alias bombs ("billion laughs")
_MAX_DEPTH = 64  # nesting of lists and mappings; a spec needs about six levels
_MAX_CHARACTERS = 5_000_000  # a spec is a few kilobytes; this bounds parsing time


class Position(NamedTuple):
    """A place in a spec file, 1-based."""

    line: int
    column: int


@dataclass(frozen=True)
class YamlDocument:
    """Plain data read from YAML, with the position of every value and key.

    Attributes
    ----------
    data
        The document as plain Python data.
    source
        The file name used in messages (``"<string>"`` for text).
    text
        The YAML text itself (to point inside string values).
    values
        Path -> where the value at that path starts. The root is ``()``.
    keys
        Path -> where the mapping key holding that value starts (mapping entries only).
    """

    data: Any
    source: str
    text: str
    values: dict[FieldPath, Position] = field(default_factory=dict)
    keys: dict[FieldPath, Position] = field(default_factory=dict)

    def position(self, path: Iterable[PathElement]) -> Position | None:
        """Where the value at ``path`` starts, or None if the path is not in the file."""
        return self.values.get(tuple(path))

    def nearest_position(self, path: Iterable[PathElement], *, at_key: bool = False) -> Position:
        """The best place to report a problem at ``path``.

        The value's own position when it is in the file (its key's with
        ``at_key``); for a path that is not in the file (a missing key), the
        key of the deepest ancestor that is; the start of the document at worst.
        """
        path = tuple(path)
        if path in self.values:
            if at_key and path in self.keys:
                return self.keys[path]
            return self.values[path]
        for depth in range(len(path) - 1, -1, -1):
            prefix = path[:depth]
            if prefix in self.keys:
                return self.keys[prefix]
            if prefix in self.values:
                return self.values[prefix]
        return Position(1, 1)

    def error(self, path: Iterable[PathElement], message: str, *, at_key: bool = False) -> SpecError:
        """A :class:`SpecError` located at ``path`` (see :meth:`nearest_position`)."""
        path = tuple(path)
        where = self.nearest_position(path, at_key=at_key)
        return SpecError(
            message,
            file=self.source,
            line=where.line,
            column=where.column,
            field=format_path(path) or None,
        )

    def column_in_string(self, path: Iterable[PathElement], index: int) -> Position | None:
        """The position of character ``index`` of the single-line string at ``path``.

        Accounts for an opening quote; returns None when the string's text
        cannot be matched character by character (escapes, folded lines).
        """
        where = self.position(path)
        value = _get(self.data, tuple(path))
        if where is None or not isinstance(value, str):
            return None
        lines = self.text.splitlines()
        if where.line > len(lines):
            return None
        raw = lines[where.line - 1][where.column - 1 :]
        offset = 1 if raw[:1] in ("'", '"') else 0
        if raw[offset : offset + len(value)] != value:
            return None
        return Position(where.line, where.column + offset + index)


def spec_error(spec: Spec, field_path: str | Iterable[PathElement], message: str, *, at_key: bool = False) -> SpecError:
    """A :class:`SpecError` pointing at a field of a loaded spec (for checks after loading).

    ``spec`` is a :class:`~pidsynth.spec.Spec`. The position is the field's
    value, or the nearest enclosing key written in the file when the field
    itself took its default (``at_key``: the field's key rather than its value).

    Examples
    --------
    >>> from pidsynth.spec import parse_spec
    >>> spec = parse_spec("plant: {expression: '1/(s+1)'}\\ncontroller: {loops: [{output: z}]}\\n",
    ...                   source="spec.yaml")
    >>> print(spec_error(spec, "controller.loops[0].output", "no output named 'z'").one_line())
    spec.yaml:2:29: controller.loops[0].output: no output named 'z'
    """
    path = parse_path(field_path)
    document = spec.document
    if document is None:
        return SpecError(message, file=spec.source, field=format_path(path) or None)
    return document.error(path, message, at_key=at_key)


def format_path(path: Iterable[PathElement]) -> str:
    """``("controller", "loops", 1, "output")`` -> ``"controller.loops[1].output"``."""
    text = ""
    for element in path:
        if isinstance(element, int):
            text += f"[{element}]"
        else:
            text += ("." if text else "") + str(element)
    return text


_PATH_TOKEN = re.compile(r"\[(\d+)\]|\.?([^.\[\]]+)")


def parse_path(path: str | Iterable[PathElement]) -> FieldPath:
    """The inverse of :func:`format_path`; tuples and lists pass through.

    ``"controller.loops[1].output"`` and ``"controller.loops.1.output"`` both
    give ``("controller", "loops", 1, "output")``.
    """
    if not isinstance(path, str):
        return tuple(path)
    result: list[PathElement] = []
    position = 0
    while position < len(path):
        match = _PATH_TOKEN.match(path, position)
        if match is None or match.end() == position:
            raise ValueError(f"malformed field path {path!r} at character {position + 1}")
        index, name = match.groups()
        if index is not None:
            result.append(int(index))
        elif name.isdigit():
            result.append(int(name))
        else:
            result.append(name)
        position = match.end()
    return tuple(result)


def has_child(node: Any, element: str | int) -> bool:
    """Whether ``node[element]`` exists in plain YAML data (a key of a mapping, an index of a list)."""
    if isinstance(node, dict):
        return element in node
    return isinstance(node, list) and isinstance(element, int) and 0 <= element < len(node)


def _get(data: Any, path: FieldPath) -> Any:
    for element in path:
        if has_child(data, element):
            data = data[element]
        else:
            return None
    return data


# ------------------------------------------------------------------------------ reading
def read_yaml_file(path: str | Path) -> YamlDocument:
    """Read a spec file (UTF-8) into a :class:`YamlDocument`.

    Raises
    ------
    SpecError
        If the file cannot be read or is not a valid YAML mapping.
    """
    file = Path(path)
    source = str(path)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise SpecError(f"no such file; expected a YAML spec at {source!r}", file=source) from exc
    except IsADirectoryError as exc:
        raise SpecError("is a directory; expected a YAML spec file", file=source) from exc
    except UnicodeDecodeError as exc:
        raise SpecError(
            f"the file is not UTF-8 text (byte {exc.start + 1}); save the spec as UTF-8", file=source
        ) from exc
    except OSError as exc:
        raise SpecError(f"cannot read the file: {exc.strerror or exc}", file=source) from exc
    return read_yaml(text, source=source)


def read_yaml(text: str, *, source: str = "<string>") -> YamlDocument:
    """Parse YAML text into a :class:`YamlDocument` whose data is a mapping.

    Raises
    ------
    SpecError
        On a YAML syntax error, a tab used for indentation, a duplicate key,
        an unsupported tag or alias, an empty document or a top level that is
        not a mapping.
    """
    if len(text) > _MAX_CHARACTERS:
        raise SpecError(
            f"the spec has {len(text)} characters, more than {_MAX_CHARACTERS}; is this the right file?",
            file=source,
            line=1,
            column=1,
        )
    yaml = ruamel.yaml.YAML(typ="rt")
    try:
        # the event stream is flat: check the nesting before the (recursive) composer sees it
        _check_depth(yaml.parse(text), source)
        root = yaml.compose(text)
    except MarkedYAMLError as exc:
        raise _syntax_error(exc, source) from exc
    except YAMLError as exc:
        raise SpecError(f"YAML error: {_first_text_line(exc)}", file=source, line=1, column=1) from exc
    except RecursionError as exc:  # the depth check bounds nesting; this is the last resort
        raise SpecError("the YAML nests too deeply to read", file=source, line=1, column=1) from exc
    if root is None:
        raise SpecError(
            "the spec is empty; expected a mapping with at least a 'plant' section",
            file=source,
            line=1,
            column=1,
        )
    builder = _Builder(source)
    data = builder.convert(root, ())
    document = YamlDocument(data, source, text, builder.values, builder.keys)
    if not isinstance(data, dict):
        raise document.error(
            (),
            f"the spec must be a mapping of sections (plant, controller, requirements, ...), found {describe(data)}",
        )
    return document


def _check_depth(events: Iterable[Any], source: str) -> None:
    depth = 0
    for event in events:
        if isinstance(event, CollectionStartEvent):
            depth += 1
            if depth > _MAX_DEPTH:
                mark = event.start_mark
                raise SpecError(
                    f"lists and mappings nest more than {_MAX_DEPTH} levels deep; a spec needs only a few",
                    file=source,
                    line=mark.line + 1,
                    column=mark.column + 1,
                )
        elif isinstance(event, CollectionEndEvent):
            depth -= 1


def _first_text_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _syntax_error(exc: MarkedYAMLError, source: str) -> SpecError:
    mark = exc.problem_mark or exc.context_mark
    line = mark.line + 1 if mark is not None else 1
    column = mark.column + 1 if mark is not None else 1
    problem = (exc.problem or "").strip()
    if "\\t" in problem or "\t" in problem:
        message = "YAML syntax error: found a tab character; indent with spaces, YAML does not allow tabs"
    else:
        if problem.startswith("but "):
            problem = problem[4:]
        message = f"YAML syntax error: {problem}"
        context = (exc.context or "").strip()
        if context.startswith("while"):
            where = f" from line {exc.context_mark.line + 1}" if exc.context_mark is not None else ""
            message += f" ({context}{where})"
        elif context:
            message += f"; {context}"
    return SpecError(message, file=source, line=line, column=column)


class _Builder:
    """Turns composed nodes into plain data, recording positions."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.values: dict[FieldPath, Position] = {}
        self.keys: dict[FieldPath, Position] = {}
        self._count = 0
        self._active: set[int] = set()

    def fail(self, node: Node, message: str, path: FieldPath = ()) -> SpecError:
        mark = node.start_mark
        return SpecError(
            message,
            file=self.source,
            line=mark.line + 1,
            column=mark.column + 1,
            field=format_path(path) or None,
        )

    def convert(self, node: Node, path: FieldPath, key_node: Node | None = None) -> Any:
        self._count += 1
        if self._count > _MAX_NODES:
            raise self.fail(node, f"the document expands to more than {_MAX_NODES} values (alias loop?)")
        if key_node is not None:
            self.keys[path] = _position(key_node)
        if isinstance(node, ScalarNode) and node.value == "" and node.tag == _CORE + "null" and key_node is not None:
            # An empty value starts where the next token does; the key is the useful place.
            self.values[path] = _position(key_node)
        else:
            self.values[path] = _position(node)
        if id(node) in self._active:
            raise self.fail(node, "a YAML alias refers to a value that contains it; recursive data is not allowed")
        tag = str(node.tag)
        if isinstance(node, ScalarNode):
            return self._scalar(node, tag)
        self._active.add(id(node))
        try:
            if isinstance(node, SequenceNode):
                if tag != _CORE + "seq":
                    raise self.fail(node, f"unsupported YAML tag {_short(tag)!r} on a sequence; remove the tag")
                return [self.convert(item, path + (index,)) for index, item in enumerate(node.value)]
            if isinstance(node, MappingNode):
                if tag != _CORE + "map":
                    raise self.fail(node, f"unsupported YAML tag {_short(tag)!r} on a mapping; remove the tag")
                return self._mapping(node, path)
        finally:
            self._active.discard(id(node))
        raise self.fail(node, f"unsupported YAML node {type(node).__name__}")

    def _mapping(self, node: MappingNode, path: FieldPath) -> dict[str, Any]:
        result: dict[str, Any] = {}
        first_line: dict[str, int] = {}
        for key_node, value_node in node.value:
            if not isinstance(key_node, ScalarNode):
                raise self.fail(key_node, "a mapping key must be a plain name, found a list or mapping as key")
            if str(key_node.tag) == _CORE + "merge" or key_node.value == "<<":
                raise self.fail(key_node, "YAML merge keys ('<<') are not supported; write the keys out")
            key = self._scalar(key_node, str(key_node.tag))
            if isinstance(key, bool) or key is None or isinstance(key, float):
                raise self.fail(key_node, f"a mapping key must be a name, found {describe(key)}")
            key = str(key)
            if key in result:
                raise self.fail(
                    key_node,
                    f"duplicate key {key!r} (first given on line {first_line[key]}); each key may appear only once",
                    path + (key,),
                )
            first_line[key] = key_node.start_mark.line + 1
            result[key] = self.convert(value_node, path + (key,), key_node)
        return result

    def _scalar(self, node: ScalarNode, tag: str) -> Any:
        value: str = node.value
        if not tag.startswith(_CORE):
            raise self.fail(node, f"unsupported YAML tag {tag!r}; specs use plain values only")
        kind = tag[len(_CORE) :]
        if kind in ("str", "timestamp"):
            # YAML 1.1 timestamps have no meaning in a spec: keep the text.
            return value
        if kind == "null":
            return None
        if kind == "bool":
            return value.lower() in ("true", "yes", "on", "y")
        if kind == "int":
            return _yaml_int(value, node, self)
        if kind == "float":
            return _yaml_float(value, node, self)
        raise self.fail(node, f"unsupported YAML tag '!!{kind}'; specs use plain values only")


def _yaml_int(text: str, node: ScalarNode, builder: _Builder) -> int:
    cleaned = text.replace("_", "")
    sign = -1 if cleaned.startswith("-") else 1
    body = cleaned.lstrip("+-")
    try:
        if body[:2].lower() in ("0x", "0o", "0b"):
            return sign * int(body, 0)
        return sign * int(body, 10)
    except ValueError as exc:
        too_long = f" ({len(body)} digits)" if len(body) > 300 else ""
        raise builder.fail(node, f"cannot read {_clip(text)!r} as an integer{too_long}") from exc


def _yaml_float(text: str, node: ScalarNode, builder: _Builder) -> float:
    lowered = text.lower().replace("_", "")
    if lowered in (".inf", "+.inf"):
        return math.inf
    if lowered == "-.inf":
        return -math.inf
    if lowered == ".nan":
        return math.nan
    try:
        return float(lowered)
    except ValueError as exc:
        raise builder.fail(node, f"cannot read {_clip(text)!r} as a number") from exc


def _clip(text: str, width: int = 40) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def _position(node: Node) -> Position:
    return Position(node.start_mark.line + 1, node.start_mark.column + 1)


def _short(tag: str) -> str:
    return "!!" + tag[len(_CORE) :] if tag.startswith(_CORE) else tag


def describe(value: Any) -> str:
    """A short phrase naming a value for error messages: ``"the string 'abc'"``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {shown!r}"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    if isinstance(value, dict):
        keys = ", ".join(str(k) for k in list(value)[:4])
        return f"a mapping (keys: {keys}{', ...' if len(value) > 4 else ''})" if value else "an empty mapping"
    return f"a {type(value).__name__}"
