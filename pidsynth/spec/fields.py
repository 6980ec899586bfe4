"""Field types of the spec schema, with messages that say what was expected.

Every leaf of the spec is validated by a :class:`FieldRule` in its
``Annotated`` type (``Annotated[float, quantity("time", gt=0.0)]``, made by
:func:`number`, :func:`quantity`, :func:`integer`, :func:`text`,
:func:`choice`, :func:`reference`, or :data:`Boolean`) instead of pydantic's
generic coercion, so that

* quantities go through :func:`pidsynth.units.parse_quantity` (a bare number
  is SI, ``"20 ms"`` is converted);
* booleans are never taken for numbers, NaN is refused, names are strings;
* each message reads "expected ..., found ..." and may point *inside* the
  value (a matrix element) through :func:`issue`.

:class:`Section` is the base of every schema model: frozen, unknown keys
refused with a did-you-mean, required keys reported with their meaning.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, GetCoreSchemaHandler, model_validator
from pydantic_core import CoreSchema, PydanticCustomError

from pidsynth.errors import did_you_mean
from pidsynth.spec.reader import describe
from pidsynth.units import parse_quantity

# Dimensions tried, in order, when a value may carry any unit (step sizes, current limits).
_DIMENSIONS = (
    "ratio",
    "time",
    "frequency",
    "length",
    "angle",
    "mass",
    "inertia",
    "stiffness",
    "torsional_stiffness",
    "damping",
    "torsional_damping",
    "force_constant",
    "current",
    "force",
)


def issue(subpath: tuple[str | int, ...], message: str, *, at_key: bool = False) -> PydanticCustomError:
    """An error at ``subpath`` below the value being validated.

    Raise it from any validator: the loader appends ``subpath`` to the
    validator's location, so the message points at, e.g., one matrix element
    or the second of two conflicting keys (``at_key``: at the key, not its value).
    """
    return PydanticCustomError("spec", "{message}", {"message": message, "subpath": tuple(subpath), "at_key": at_key})


def _one_of(options: Sequence[str]) -> str:
    quoted = [repr(o) for o in options]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " or " + quoted[-1]


# ------------------------------------------------------------------------------ base model
class Section(BaseModel):
    """Base of the spec models: frozen, no unknown keys, clear messages."""

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True, validate_default=False)

    @classmethod
    def keys(cls) -> list[str]:
        """The keys accepted in this section, as written in YAML."""
        return [info.alias or name for name, info in cls.model_fields.items()]

    @classmethod
    def complete(cls, data: dict[str, Any]) -> dict[str, Any]:
        """Fill defaults that depend on other keys (override in sections that need it)."""
        return data

    @model_validator(mode="before")
    @classmethod
    def _check_keys(cls, data: Any) -> Any:
        if isinstance(data, BaseModel):
            return data
        keys = cls.keys()
        if not isinstance(data, dict):
            raise issue((), f"expected a mapping with keys {', '.join(keys)}; found {describe(data)}")
        for key in data:
            if key not in keys:
                hint = did_you_mean(str(key), keys) or f"; expected one of {', '.join(keys)}"
                raise issue((key,), f"unknown key {key!r}{hint}", at_key=True)
        for name, info in cls.model_fields.items():
            key = info.alias or name
            if info.is_required() and key not in data:
                meaning = f" ({info.description})" if info.description else ""
                raise issue((key,), f"required key {key!r} is missing{meaning}")
        return cls.complete(dict(data))


# ------------------------------------------------------------------------------ converters
def _bounds_text(gt: float | None, ge: float | None, lt: float | None, le: float | None, unit: str) -> str:
    parts = []
    suffix = f" {unit}" if unit else ""
    if gt is not None:
        parts.append(f"> {gt:g}{suffix}")
    if ge is not None:
        parts.append(f">= {ge:g}{suffix}")
    if lt is not None:
        parts.append(f"< {lt:g}{suffix}")
    if le is not None:
        parts.append(f"<= {le:g}{suffix}")
    return " and ".join(parts)


def _check_bounds(
    value: float,
    raw: Any,
    what: str,
    unit: str,
    gt: float | None,
    ge: float | None,
    lt: float | None,
    le: float | None,
) -> float:
    ok = (
        (gt is None or value > gt)
        and (ge is None or value >= ge)
        and (lt is None or value < lt)
        and (le is None or value <= le)
    )
    if not ok:
        raise ValueError(f"expected {what} {_bounds_text(gt, ge, lt, le, unit)}, found {_show(raw)}")
    return value


def _show(raw: Any) -> str:
    return repr(raw) if isinstance(raw, str) else str(raw)


def to_number(value: Any, *, allow_inf: bool = False) -> float:
    """A plain number: int/float or a numeric string; never a boolean or NaN."""
    if isinstance(value, bool) or value is None or isinstance(value, (list, dict, tuple)):
        raise ValueError(f"expected a number, found {describe(value)}")
    if isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            raise ValueError(f"expected a number, found {describe(value)}") from None
    elif isinstance(value, (int, float)):
        try:
            number = float(value)
        except OverflowError:
            raise ValueError("expected a finite number, found an integer too large for double precision") from None
    else:
        raise ValueError(f"expected a number, found {describe(value)}")
    if math.isnan(number) or (math.isinf(number) and not allow_inf):
        raise ValueError(f"expected a finite number, found {_show(value)}")
    return number


def _number_validator(value: object, rule: FieldRule) -> float:
    number = to_number(value, allow_inf=rule.allow_inf)
    return _check_bounds(number, value, "a number", "", rule.gt, rule.ge, rule.lt, rule.le)


def to_quantity(value: Any, dimension: str) -> float:
    """SI value of a quantity (see :func:`pidsynth.units.parse_quantity`), with spec wording."""
    if value is None:
        raise ValueError(
            f"expected a {dimension} (a number in SI units or a string like {_unit_example(dimension)!r}), found null"
        )
    if isinstance(value, (list, dict, tuple)):
        raise ValueError(f"expected a {dimension} such as {_unit_example(dimension)!r}, found {describe(value)}")
    if isinstance(value, float) and math.isnan(value):
        raise ValueError(f"expected a finite {dimension}, found NaN")
    if isinstance(value, bool):
        raise ValueError(f"expected {article(dimension)} {dimension}, found {describe(value)}")
    return parse_quantity(value, dimension)


def article(word: str) -> str:
    """``"a"`` or ``"an"`` for ``word``."""
    return "an" if word[:1].lower() in "aeiou" else "a"


def _unit_example(dimension: str) -> str:
    return {
        "time": "20 ms",
        "frequency": "50 Hz",
        "length": "10 um",
        "angle": "45 deg",
        "ratio": "5 %",
        "current": "2 A",
        "mass": "0.4 kg",
    }.get(dimension, "1")


#: The SI unit symbol of each dimension, as :func:`pidsynth.units.parse_quantity` spells it.
SI_UNITS = {
    "time": "s",
    "frequency": "rad/s",
    "length": "m",
    "angle": "rad",
    "mass": "kg",
    "inertia": "kg*m^2",
    "stiffness": "N/m",
    "torsional_stiffness": "N*m/rad",
    "damping": "N*s/m",
    "torsional_damping": "N*m*s/rad",
    "force_constant": "N/A",
    "current": "A",
    "force": "N",
}


def _quantity_validator(value: object, rule: FieldRule) -> float:
    number = to_quantity(value, rule.dimension)
    what = f"{article(rule.dimension)} {rule.dimension}"
    return _check_bounds(number, value, what, rule.unit, rule.gt, rule.ge, rule.lt, rule.le)


def any_quantity(value: Any) -> tuple[float, str | None]:
    """A number or a quantity of any known dimension: ``(SI value, dimension or None)``.

    A bare number has no dimension (it is in the unit of the signal it applies to).
    """
    if isinstance(value, str):
        stripped = value.strip()
        try:
            return to_number(stripped), None
        except ValueError:
            pass
        errors = []
        for dimension in _DIMENSIONS:
            try:
                return parse_quantity(stripped, dimension), dimension
            except ValueError as exc:
                errors.append(str(exc))
        if errors and errors[0].startswith("unknown unit"):
            unit = stripped.split(maxsplit=1)[-1] if " " in stripped else stripped
            raise ValueError(
                f"unknown unit {unit!r} in {value!r}; expected a number with a unit such as '10 um', '2 A' or '5 %'"
            )
        raise ValueError(errors[0] if errors else f"expected a number with a unit, found {value!r}")
    return to_number(value), None


def _integer_validator(value: object, rule: FieldRule) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or (isinstance(value, float) and not value.is_integer())
    ):
        raise ValueError(f"expected an integer, found {describe(value)}")
    number = int(value)
    _check_bounds(number, value, "an integer", "", None, rule.ge, None, rule.le)
    return number


def _boolean_validator(value: object) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"expected true or false, found {describe(value)}")
    return value


def name_validator(value: object, *, nullable: bool = False, what: str = "a name") -> str | None:
    """A non-empty string, stripped (``what``: the wording of the message); any input is checked."""
    if value is None and nullable:
        return None
    if not isinstance(value, str) or not value.strip():
        hint = (
            "; quote it to use a number as a name"
            if isinstance(value, (int, float)) and not isinstance(value, bool)
            else ""
        )
        raise ValueError(f"expected {what} (a non-empty string), found {describe(value)}{hint}")
    return value.strip()


def choice_validator(value: object, *, options: tuple[str, ...], nullable: bool = False) -> str | None:
    """One of the lowercase ``options``, case-insensitive; any input is checked."""
    if value is None and nullable:
        return None
    if not isinstance(value, str):
        raise ValueError(f"expected one of {_one_of(options)}, found {describe(value)}")
    key = value.strip().lower()
    if key not in options:
        raise ValueError(f"expected one of {_one_of(options)}, found {value!r}{did_you_mean(key, options)}")
    return key


def reference_validator(value: object, *, what: str, nullable: bool = False) -> str | int | None:
    """A signal name (stripped) or a 0-based index (``what``: "an output", ...); any input is checked."""
    if value is None and nullable:
        return None
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise ValueError(f"expected {what} name or 0-based index, found {describe(value)}")
    if isinstance(value, int) and value < 0:
        raise ValueError(f"expected {what} name or 0-based index >= 0, found {value}")
    if isinstance(value, str) and not value.strip():
        raise ValueError(f"expected {what} name or 0-based index, found an empty string")
    return value.strip() if isinstance(value, str) else value


# ------------------------------------------------------------------------------ field rules
#: What a field rule reads from the file (None for null in a nullable field).
LeafValue = float | int | str | bool | None
#: The kinds of :class:`FieldRule`.
FieldKind = Literal["number", "quantity", "integer", "boolean", "text", "choice", "reference"]


@dataclass(frozen=True)
class FieldRule:
    """How one spec leaf is read: the pydantic metadata of an ``Annotated`` field.

    Written through the factories below, e.g.
    ``delay: Annotated[float, quantity("time", ge=0.0)] = 0.0``: pydantic
    runs the rule's converter (unit conversion, bounds, messages that say what
    was expected) before it checks the annotated type, and the documentation
    (``docs/_ext/spec_reference.py``) reads the rule to describe the field.

    The annotation says the rest: a field annotated ``X | None`` accepts null,
    and a :func:`choice` field takes its words from its ``Literal``.

    Attributes
    ----------
    kind
        Which converter reads the value.
    dimension
        For a quantity: the dimension :func:`pidsynth.units.parse_quantity`
        converts (``"time"``, ``"frequency"``, ...); ``""`` otherwise.
    gt, ge, lt, le
        Bounds (a quantity's in SI); None where unbounded.
    allow_inf
        For a number: accept ``.inf`` and ``-.inf``.
    what
        For text and references: what the value is, as messages say it
        (``"a plant expression"``, ``"an output"``).
    """

    kind: FieldKind
    dimension: str = ""
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    allow_inf: bool = False
    what: str = ""

    def __post_init__(self) -> None:
        if self.kind == "quantity" and not self.dimension:
            raise ValueError("a quantity field needs its dimension, e.g. quantity('time')")
        if self.kind in ("text", "reference") and not self.what:
            raise ValueError(f"a {self.kind} field needs 'what' (the wording of its messages)")

    @property
    def unit(self) -> str:
        """The SI unit symbol of a quantity (``""`` for a ratio and for the other kinds)."""
        return SI_UNITS.get(self.dimension, "")

    def convert(self, value: object, *, nullable: bool = False, options: tuple[str, ...] = ()) -> LeafValue:
        """The value read from the file (``options``: a choice's words); raises ValueError with the message.

        Any input is accepted and checked: this is the first look at the file's data.
        """
        if value is None and nullable:
            return None
        if self.kind == "number":
            return _number_validator(value, self)
        if self.kind == "quantity":
            return _quantity_validator(value, self)
        if self.kind == "integer":
            return _integer_validator(value, self)
        if self.kind == "boolean":
            return _boolean_validator(value)
        if self.kind == "text":
            return name_validator(value, what=self.what)
        if self.kind == "choice":
            return choice_validator(value, options=options)
        return reference_validator(value, what=self.what)

    def __get_pydantic_core_schema__(self, source_type: Any, handler: GetCoreSchemaHandler) -> CoreSchema:
        """Pydantic's hook: :meth:`convert` as a before-validator of the annotated type."""
        arguments = typing.get_args(source_type)
        nullable = typing.get_origin(source_type) in (typing.Union, types.UnionType) and type(None) in arguments
        options = _literal_words(source_type) if self.kind == "choice" else ()

        def check(value: object) -> LeafValue:
            return self.convert(value, nullable=nullable, options=options)

        return BeforeValidator(check).__get_pydantic_core_schema__(source_type, handler)


def _literal_words(annotation: Any) -> tuple[str, ...]:
    """The words of a choice field's ``Literal[...]`` (or ``Literal[...] | None``) annotation."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        annotation = next((a for a in typing.get_args(annotation) if a is not type(None)), None)
    words = typing.get_args(annotation) if typing.get_origin(annotation) is Literal else ()
    if not words or not all(isinstance(word, str) and word == word.lower() for word in words):
        raise TypeError(f"a choice() field needs a Literal of lowercase words as its type, found {annotation!r}")
    return words


def number(
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    allow_inf: bool = False,
) -> FieldRule:
    """A plain number (optionally bounded): ``Annotated[float, number(ge=0.0)]``."""
    return FieldRule("number", gt=gt, ge=ge, lt=lt, le=le, allow_inf=allow_inf)


def quantity(
    dimension: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> FieldRule:
    """A quantity stored in SI, bounds in SI too: ``Annotated[float, quantity("time", gt=0.0)]``."""
    return FieldRule("quantity", dimension=dimension, gt=gt, ge=ge, lt=lt, le=le)


def integer(*, ge: int | None = None, le: int | None = None) -> FieldRule:
    """An integer (integral floats such as ``300.0`` accepted): ``Annotated[int, integer(ge=0)]``."""
    return FieldRule("integer", ge=ge, le=le)


def text(*, what: str = "a name") -> FieldRule:
    """A non-empty string, stripped: ``Annotated[str | None, text(what="a plant expression")]``."""
    return FieldRule("text", what=what)


def choice() -> FieldRule:
    """One of the lowercase words of the field's ``Literal`` (case-insensitive in the file).

    ``structure: Annotated[Literal["p", "pi", "pd", "pid"], choice()] = "pid"``.
    """
    return FieldRule("choice")


def reference(what: str) -> FieldRule:
    """A signal given by name or 0-based index (``what``: "an output", "an input", "a loop").

    ``output: Annotated[str | int, reference("an output")]``.
    """
    return FieldRule("reference", what=what)


Boolean = Annotated[bool, FieldRule("boolean")]


def list_of(
    item: Callable[[Any], Any],
    value: Any,
    *,
    what: str,
    min_length: int = 0,
    unique: bool = False,
    scalar_ok: bool = False,
) -> tuple[Any, ...]:
    """Validate a list item by item, pointing at the offending item.

    ``scalar_ok`` accepts a single item for a one-element list (``export: json``).
    """
    if not isinstance(value, (list, tuple)):
        if not scalar_ok:
            raise issue((), f"expected a list of {what}, found {describe(value)}")
        try:
            return (item(value),)
        except ValueError as exc:
            raise issue((), str(exc)) from None
    if len(value) < min_length:
        raise issue((), f"expected at least {min_length} {what}, found {len(value)}")
    result: list[Any] = []
    for index, element in enumerate(value):
        try:
            converted = item(element)
        except ValueError as exc:
            raise issue((index,), str(exc)) from None
        if unique and converted in result:
            raise issue((index,), f"{converted!r} is listed twice; each entry may appear once")
        result.append(converted)
    return tuple(result)


def matrix(value: Any, *, name: str) -> tuple[tuple[float, ...], ...]:
    """A rectangular matrix given as a list of rows (a number means 1x1)."""
    if not isinstance(value, (list, tuple)):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return ((to_number(value),),)
        raise issue((), f"expected {name} as a list of rows (e.g. [[1, 0], [0, 1]]), found {describe(value)}")
    if value and not any(isinstance(row, (list, tuple)) for row in value):
        raise issue((), f"expected {name} as a list of rows, found a flat list; write [[...], [...]]")
    rows: list[tuple[float, ...]] = []
    for i, row in enumerate(value):
        if not isinstance(row, (list, tuple)):
            raise issue((i,), f"expected row {i} of {name} to be a list of numbers, found {describe(row)}")
        converted = []
        for j, element in enumerate(row):
            try:
                converted.append(to_number(element))
            except ValueError as exc:
                raise issue((i, j), f"{name}[{i}][{j}]: {exc}") from None
        if rows and len(converted) != len(rows[0]):
            raise issue(
                (i,), f"every row of {name} needs {len(rows[0])} entries like row 0, row {i} has {len(converted)}"
            )
        rows.append(tuple(converted))
    return tuple(rows)
