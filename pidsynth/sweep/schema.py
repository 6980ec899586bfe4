"""The sweep file: a base spec (or a folder of specs), swept fields and a mode.

Example::

    schema: 1
    base: delay_process.pidsynth.yaml      # relative to this file
    sweep:
      requirements.ms.limit: [1.3, 1.6, 2.0]                   # a list of values
      plant.fopdt.L: {range: [0.1 s, 0.3 s], samples: 3}      # evenly spaced, ends included
    mode: grid                                                 # grid | zip | {random: {samples: 20, seed: 1}}
    warm_start: false                                          # true: serial runs start from the previous point
    report:
      pareto: [[objective, ms], [settling_time, peak_control]]

Field paths
-----------
A swept key is a path into the base spec as :meth:`pidsynth.spec.Spec.to_data`
writes it: mapping keys joined by dots, list items by ``[i]`` (0-based) or,
for lists of mappings, by an item's ``name`` or -- when no item has that
name -- by its ``type`` if exactly one item has it. So ``requirements.ms.limit``
is the limit of the one ``ms`` requirement, ``requirements[2].limit`` the
third requirement's, ``controller.loops.x.structure`` the structure of the loop
named ``x``. Every key above the last must exist in the base spec (written or
defaulted); the last may be new (``horizon`` in a spec without one).

Values
------
A list gives the values as written in a spec (units and conventions as there:
``45`` for a phase margin is degrees, ``"10 ms"`` a time). A range
``{range: [low, high], samples: n}`` gives n evenly spaced values including
both ends (``scale: log`` for geometric spacing); the ends may carry a unit
(both the same dimension; ``dB`` ends are interpolated in dB). In ``random``
mode a range is sampled uniformly (no ``samples`` key) and a list uniformly
among its values, ``samples`` points from a seeded generator.

``grid`` runs the cartesian product (the first key varies slowest), ``zip``
the i-th value of every key together (all lists of one length). With
``specs: folder/`` every ``*.yaml`` file of the folder is a base, each with
every swept point.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    BeforeValidator,
    Field,
    PrivateAttr,
    ValidationError,
    model_validator,
)

from pidsynth.errors import SpecError, did_you_mean
from pidsynth.spec import Spec, load_spec, parse_spec
from pidsynth.spec.fields import (
    SI_UNITS,
    Boolean,
    Section,
    any_quantity,
    issue,
    text,
    to_number,
)
from pidsynth.spec.loader import first_error
from pidsynth.spec.reader import (
    FieldPath,
    YamlDocument,
    describe,
    format_path,
    parse_path,
    read_yaml_file,
)

__all__ = ["Axis", "Sweep", "SweepFile", "load_sweep", "locate_field", "set_field", "spec_text"]


# ------------------------------------------------------------------------------ axes
@dataclass(frozen=True)
class Axis:
    """One swept field.

    Attributes
    ----------
    path
        The path as written in the sweep file (``"requirements.ms.limit"``).
    values
        Explicit values (a list in the file), or None for a range.
    low, high
        A range's ends in SI (in dB for ``dB`` ends); None for a list.
    samples
        Number of values of a range (None in random mode).
    scale
        ``linear`` or ``log`` spacing of a range.
    unit
        The unit a range value is written back with (``"s"``, ``"dB"``), or ``""`` for a bare number.
    """

    path: str
    values: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None
    samples: int | None = None
    scale: str = "linear"
    unit: str = ""

    @property
    def is_range(self) -> bool:
        return self.values is None

    def ends(self) -> tuple[float, float]:
        """A range's ``(low, high)``; ValueError for a list of values."""
        if self.low is None or self.high is None:
            raise ValueError(f"axis {self.path!r} is a list of values, not a range")
        return self.low, self.high

    def written(self, number: float) -> float | str:
        """A range value as it goes into the spec: the bare number or ``"<number> <unit>"``."""
        return f"{number!r} {self.unit}" if self.unit else number

    def grid_values(self) -> tuple[Any, ...]:
        """The values of a list, or a range's evenly spaced samples, as written into the spec."""
        if self.values is not None:
            return self.values
        low, high = self.ends()
        n = self.samples or 1
        if n == 1:
            return (self.written(low),)
        if self.scale == "log":
            ratio = high / low
            numbers = [low * ratio ** (k / (n - 1)) for k in range(n)]
        else:
            numbers = [low + (high - low) * k / (n - 1) for k in range(n)]
        numbers[-1] = high  # exact end point
        return tuple(self.written(v) for v in numbers)


_AXIS_KEYS = ("range", "samples", "scale")


def _range_end(value: Any, index: int) -> tuple[float, str | None]:
    if isinstance(value, str) and value.strip().endswith("dB"):
        try:
            return to_number(value.strip()[:-2].strip()), "dB"
        except ValueError as exc:
            raise issue(("range", index), str(exc)) from None
    try:
        return any_quantity(value)
    except ValueError as exc:
        raise issue(("range", index), str(exc)) from None


def _axis(path: str, value: Any) -> Axis:
    if isinstance(value, (list, tuple)):
        if not value:
            raise issue((), "expected at least one value, found an empty list")
        for index, item in enumerate(value):
            if isinstance(item, (list, dict)):
                raise issue((index,), f"expected a value (number, string, boolean), found {describe(item)}")
        return Axis(path, values=tuple(value))
    if not isinstance(value, dict):
        raise issue((), f"expected a list of values or {{range: [low, high], samples: n}}, found {describe(value)}")
    for key in value:
        if key not in _AXIS_KEYS:
            hint = did_you_mean(str(key), _AXIS_KEYS) or f"; expected one of {', '.join(_AXIS_KEYS)}"
            raise issue((key,), f"unknown key {key!r}{hint}", at_key=True)
    if "range" not in value:
        raise issue((), "required key 'range' is missing (write {range: [low, high], samples: n})")
    ends = value["range"]
    if not isinstance(ends, (list, tuple)) or len(ends) != 2:
        raise issue(("range",), f"expected [low, high], found {describe(ends)}")
    (low, dim_low), (high, dim_high) = _range_end(ends[0], 0), _range_end(ends[1], 1)
    if dim_low != dim_high:
        raise issue(
            ("range", 1),
            f"both ends need the same kind of unit: {ends[0]!r} is "
            f"{dim_low or 'a bare number'}, {ends[1]!r} is {dim_high or 'a bare number'}",
        )
    if not (math.isfinite(low) and math.isfinite(high)) or not low <= high:
        raise issue(("range",), f"expected finite ends with low <= high, found [{ends[0]}, {ends[1]}]")
    samples = value.get("samples")
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int) or samples < 1):
        raise issue(("samples",), f"expected a whole number of samples >= 1, found {describe(samples)}")
    scale = value.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise issue(("scale",), f"expected 'linear' or 'log', found {describe(scale)}")
    if scale == "log" and not low > 0:
        raise issue(("range", 0), f"a log range needs positive ends, found {ends[0]!r}")
    if dim_low == "dB":
        unit = "dB"
    elif dim_low in (None, "ratio"):
        unit = ""
    else:
        unit = SI_UNITS[dim_low]
    return Axis(path, low=low, high=high, samples=samples, scale=scale, unit=unit)


def _axes(value: Any) -> dict[str, Axis]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise issue(
            (),
            f"expected a mapping of field paths to values, e.g. "
            f"'requirements.ms.limit: [1.2, 1.4]', found {describe(value)}",
        )
    result = {}
    for key, axis in value.items():
        try:
            parse_path(str(key))
        except ValueError as exc:
            raise issue((key,), str(exc), at_key=True) from None
        try:
            result[str(key)] = _axis(str(key), axis)
        except Exception as exc:  # a PydanticCustomError from issue(): re-anchor under the key
            ctx = getattr(exc, "context", None)
            if ctx is None:
                raise
            raise issue((key, *ctx.get("subpath", ())), ctx["message"], at_key=bool(ctx.get("at_key"))) from None
    return result


# ------------------------------------------------------------------------------ the file
@dataclass(frozen=True)
class RandomSampling:
    """``mode: {random: {samples: n, seed: s}}``: n points from the generator seeded with s (default 0)."""

    samples: int
    seed: int = 0


def _whole(value: Any, key: str, low: int) -> int:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or (isinstance(value, float) and not value.is_integer())
        or value < low
    ):
        raise issue(("random", key), f"expected a whole number >= {low}, found {describe(value)}")
    return int(value)


def _mode(value: Any) -> Any:
    choices = "'grid', 'zip' or {random: {samples: n, seed: s}}"
    if isinstance(value, str):
        key = value.strip().lower()
        if key == "random":
            raise issue((), "random mode needs its samples: write mode: {random: {samples: 20, seed: 1}}")
        if key not in ("grid", "zip"):
            raise issue((), f"expected {choices}, found {value!r}{did_you_mean(key, ('grid', 'zip', 'random'))}")
        return key
    if not isinstance(value, dict):
        raise issue((), f"expected {choices}, found {describe(value)}")
    for key in value:
        if key != "random":
            raise issue(
                (key,), f"unknown key {key!r}{did_you_mean(str(key), ['random'])}; expected {choices}", at_key=True
            )
    inner = value.get("random")
    if not isinstance(inner, dict):
        raise issue(("random",), f"expected {{samples: n, seed: s}}, found {describe(inner)}")
    for key in inner:
        if key not in ("samples", "seed"):
            raise issue(
                ("random", key),
                f"unknown key {key!r}{did_you_mean(str(key), ['samples', 'seed'])}; expected samples, seed",
                at_key=True,
            )
    if "samples" not in inner:
        raise issue(("random",), "required key 'samples' is missing (the number of random points)")
    return RandomSampling(_whole(inner["samples"], "samples", 1), _whole(inner.get("seed", 0), "seed", 0))


def _pairs(value: Any) -> tuple[tuple[str, str], ...]:
    if not isinstance(value, (list, tuple)):
        raise issue((), f"expected a list of [x, y] pairs, e.g. [[objective, ms]], found {describe(value)}")
    pairs = []
    for index, pair in enumerate(value):
        if (
            not isinstance(pair, (list, tuple))
            or len(pair) != 2
            or not all(isinstance(v, str) and v.strip() for v in pair)
        ):
            raise issue(
                (index,),
                f"expected a pair [x, y] of metric names (objective or a requirement name), found {describe(pair)}",
            )
        pairs.append((pair[0].strip(), pair[1].strip()))
    return tuple(pairs)


class ReportOptions(Section):
    """The sweep report: ``pareto`` pairs ``[x, y]`` of metrics (``objective`` or a requirement's name).

    By default: the objective against the measured value of each swept requirement
    (of every requirement when none is swept).
    """

    pareto: Annotated[tuple[tuple[str, str], ...], BeforeValidator(_pairs)] = ()


class SweepFile(Section):
    """The validated contents of a sweep file (see the module documentation)."""

    schema_version: Annotated[int, BeforeValidator(lambda v: _schema(v))] = Field(1, alias="schema")
    name: Annotated[str | None, text()] = None
    base: Annotated[str | None, text(what="a spec file path")] = None
    specs: Annotated[str | None, text(what="a folder of spec files")] = None
    sweep: Annotated[Any, BeforeValidator(_axes)] = Field(default_factory=dict)  # dict[str, Axis]
    mode: Annotated[Any, BeforeValidator(_mode)] = "grid"  # "grid", "zip" or RandomSampling
    warm_start: Boolean = False
    report: ReportOptions = ReportOptions()

    _document: YamlDocument | None = PrivateAttr(None)

    @model_validator(mode="after")
    def _consistent(self) -> SweepFile:
        if (self.base is None) == (self.specs is None):
            key = "specs" if self.base is not None else "base"
            raise issue(
                (key,),
                "give either 'base' (one spec file) or 'specs' (a folder of specs), not both"
                if self.base is not None
                else "required key 'base' is missing (the spec file to sweep; or 'specs' for a folder of specs)",
                at_key=self.base is not None,
            )
        if self.base is not None and not self.sweep:
            raise issue(
                ("sweep",),
                "required key 'sweep' is missing: which fields to sweep, e.g. 'requirements.ms.limit: [1.2, 1.4]'",
            )
        random = isinstance(self.mode, RandomSampling)
        for key, axis in self.sweep.items():
            if axis.is_range and random and axis.samples is not None:
                raise issue(
                    ("sweep", key, "samples"),
                    "in random mode a range is sampled uniformly; the number "
                    "of points is mode.random.samples -- remove 'samples'",
                    at_key=True,
                )
            if axis.is_range and not random and axis.samples is None:
                raise issue(("sweep", key), "required key 'samples' is missing (how many values of the range)")
        if self.mode == "zip" and self.sweep:
            lengths = {key: len(axis.grid_values()) for key, axis in self.sweep.items()}
            first = next(iter(lengths))
            for key, length in lengths.items():
                if length != lengths[first]:
                    raise issue(
                        ("sweep", key),
                        f"zip mode pairs the i-th values: {key} has {length} values but "
                        f"{first} has {lengths[first]}; give every key the same number "
                        f"or use mode grid",
                        at_key=True,
                    )
        return self


def _schema(value: Any) -> int:
    if value != 1 or isinstance(value, bool):
        raise ValueError(f"expected schema 1 (the only sweep format so far), found {describe(value)}")
    return 1


# ------------------------------------------------------------------------------ loaded sweep
@dataclass(frozen=True)
class Sweep:
    """A sweep file with its base specs loaded and every path checked.

    Attributes
    ----------
    source
        The sweep file's name (for messages).
    name
        A label (default: the file's stem).
    bases
        ``(label, Spec)`` for each base spec (one for ``base``, each file of ``specs``).
    axes
        The swept fields, in file order.
    fields
        For each base, the concrete path (integer indices) of each axis.
    mode
        ``grid``, ``zip`` or ``random``.
    samples, seed
        Random mode only.
    pareto
        Metric pairs of the report (empty: the default).
    warm_start
        Serial runs also start each point from the gains of the previous finished point of the same base.
    """

    source: str
    name: str
    bases: tuple[tuple[str, Spec], ...]
    axes: tuple[Axis, ...]
    fields: tuple[tuple[FieldPath, ...], ...]
    mode: str
    samples: int | None = None
    seed: int | None = None
    pareto: tuple[tuple[str, str], ...] = ()
    warm_start: bool = False


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file, loading its base spec(s).

    Raises
    ------
    SpecError
        ``FILE:LINE:COL: field: message`` for a malformed sweep file, a base
        spec that does not load, or a swept path that names no field of the base.
    """
    document = read_yaml_file(path)
    try:
        model = SweepFile.model_validate(document.data)
    except ValidationError as exc:
        raise first_error(exc, document) from None
    folder = Path(path).parent
    bases: list[tuple[str, Spec]] = []
    if model.base is not None:
        bases.append((model.base, load_spec(folder / model.base)))
    elif model.specs is not None:
        directory = folder / model.specs
        if not directory.is_dir():
            raise document.error(
                ("specs",), f"expected a folder of spec files, found no folder {model.specs!r} next to the sweep file"
            )
        files = sorted(p for p in directory.iterdir() if p.suffix in (".yaml", ".yml") and p.is_file())
        if not files:
            raise document.error(("specs",), f"the folder {model.specs!r} holds no .yaml spec file")
        bases.extend((f"{model.specs.rstrip('/')}/{p.name}", load_spec(p)) for p in files)
    else:  # a validated SweepFile has one of them
        raise document.error(("base",), "required key 'base' is missing (the spec file to sweep; or 'specs')")
    fields = []
    for label, spec in bases:
        data = spec.to_data()
        located = []
        for axis in model.sweep.values():
            try:
                located.append(locate_field(data, axis.path))
            except ValueError as exc:
                raise document.error(("sweep", axis.path), f"{exc} (in {label})", at_key=True) from None
        fields.append(tuple(located))
    _check_keys_exist(document, model, bases, fields)
    random = model.mode if isinstance(model.mode, RandomSampling) else None
    return Sweep(
        source=document.source,
        name=model.name or Path(document.source).stem.removesuffix(".sweep"),
        bases=tuple(bases),
        axes=tuple(model.sweep.values()),
        fields=tuple(fields),
        mode="random" if random else str(model.mode),
        samples=random.samples if random else None,
        seed=random.seed if random else None,
        pareto=model.report.pareto,
        warm_start=bool(model.warm_start),
    )


def _check_keys_exist(
    document: YamlDocument, model: SweepFile, bases: list[tuple[str, Spec]], fields: list[tuple[FieldPath, ...]]
) -> None:
    """A new last key must be one the spec accepts: a dry run with each axis' first value."""
    for (label, spec), located in zip(bases, fields):
        for axis, field_path in zip(model.sweep.values(), located):
            data = spec.to_data()
            first = axis.grid_values()[0] if not axis.is_range or axis.samples else axis.written(axis.low)
            set_field(data, field_path, first)
            try:
                parse_spec(spec_text(data), source=label)
            except SpecError as exc:
                if exc.message.startswith("unknown key") and exc.field == format_path(field_path):
                    raise document.error(("sweep", axis.path), f"{exc.message} (in {label})", at_key=True) from None


# ------------------------------------------------------------------------------ paths
def locate_field(data: Any, path: str) -> FieldPath:
    """The concrete path (integer list indices) of a swept field path in spec data.

    Raises
    ------
    ValueError
        Naming the part of the path that does not exist and the valid choices there.
    """
    elements = parse_path(path)
    node = data
    concrete: list[str | int] = []
    for depth, element in enumerate(elements):
        here = format_path(concrete) or "the spec"
        last = depth == len(elements) - 1
        if isinstance(node, dict):
            if isinstance(element, int):
                raise ValueError(f"{here} is a mapping, not a list; use a key ({_keys(node)}), not [{element}]")
            if element not in node and not last:
                raise ValueError(
                    f"no key {element!r} under {here}{did_you_mean(element, list(node))}; "
                    f"the keys there are {_keys(node)}"
                )
            concrete.append(element)
            node = node.get(element)
        elif isinstance(node, list):
            index = element if isinstance(element, int) else _find_item(node, element, here)
            if not 0 <= index < len(node):
                raise ValueError(
                    f"{here} has {len(node)} item{'s' if len(node) != 1 else ''}; "
                    f"expected an index 0..{len(node) - 1}, found [{index}]"
                )
            concrete.append(index)
            node = node[index]
        else:
            raise ValueError(f"{here} is a value ({describe(node)}), it has no field {element!r}")
    return tuple(concrete)


def _keys(node: dict[str, Any]) -> str:
    return ", ".join(str(k) for k in node) or "none"


def _find_item(items: list[Any], word: str, here: str) -> int:
    """The index of the one item named ``word``, else of the one item of type ``word``."""
    for key in ("name", "type"):
        matches = [i for i, item in enumerate(items) if isinstance(item, dict) and item.get(key) == word]
        if len(matches) == 1:
            return matches[0]
        if len(matches) > 1:
            listed = ", ".join(f"{here}[{i}]" for i in matches)
            raise ValueError(
                f"{here}.{word} is ambiguous: {len(matches)} items have {key} {word!r} ({listed}); "
                f"give them names or use an index"
            )
    choices = []
    for i, item in enumerate(items):
        label = item.get("name") or item.get("type") if isinstance(item, dict) else None
        choices.append(f"[{i}]" + (f" ({label})" if label else ""))
    return _raise(f"no item of {here} is named or typed {word!r}; the items are {', '.join(choices) or 'none'}")


def _raise(message: str) -> int:
    raise ValueError(message)


def set_field(data: Any, path: FieldPath, value: Any) -> None:
    """Set ``value`` at a concrete path (from :func:`~pidsynth.sweep.schema.locate_field`) in place."""
    node = data
    for element in path[:-1]:
        node = node[element]
    node[path[-1]] = value


def spec_text(data: Any) -> str:
    """Spec data as JSON text (JSON is YAML, so :func:`~pidsynth.spec.parse_spec` reads it)."""
    return json.dumps(data, indent=1, allow_nan=False)
