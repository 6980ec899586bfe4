"""Plant elements written in a spec: expressions, ``{num, den, delay}``, transfer matrices, disturbances.

A process plant is usually given as a matrix of transfer functions, each with
its own dead time (the Wood–Berry column), in the time unit of the process
(minutes). :class:`TransferMatrixSpec` reads such a matrix; every element is a
plant expression (``"12.8*exp(-s)/(16.7*s+1)"``, through the project's safe
parser), a ``{num, den, delay}`` mapping, or a number (``0`` for no coupling).
:class:`DisturbanceSpec` adds a measured or unmeasured disturbance as a column
of the same kind: an extra plant input after the manipulated ones, never
paired with a loop, stepped by a ``disturbance_step`` scenario.

``time_unit`` scales ``s`` and the delays of the elements: with
``time_unit: min`` the expression ``1/(16.7*s+1)`` has a time constant of
16.7 min, stored as 1002 s (the plant is in SI inside, like everything else).
"""

from __future__ import annotations

import math
from functools import partial
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import BeforeValidator, Field, ValidationError, field_validator, model_validator

from pidsynth.errors import ExpressionError, PlantError, SpecError
from pidsynth.plant.expression import parse_plant
from pidsynth.plant.lti import Plant
from pidsynth.spec.fields import Section, any_quantity, issue, list_of, quantity, text, to_number
from pidsynth.spec.reader import FieldPath, describe, format_path, spec_error

if TYPE_CHECKING:
    from pidsynth.spec.schema import Spec

__all__ = [
    "DisturbanceSpec",
    "TransferFunctionSpec",
    "TransferMatrixSpec",
    "disturbance_plant",
    "element_plant",
    "expression_plant",
    "transfer_matrix_plant",
    "varied_elements",
]

#: what an element of a transfer matrix is once read: an expression, a number or a {num, den, delay}
Element = str | float | dict[str, Any]


class TransferFunctionSpec(Section):
    """``num(s)/den(s) * exp(-delay*s)``, coefficients highest power of s first.

    Attributes
    ----------
    num, den
        Numerator and denominator coefficients (a single number is a constant).
    delay
        Dead time, s (default 0).
    """

    num: Annotated[
        tuple[float, ...],
        BeforeValidator(partial(list_of, to_number, what="coefficients", min_length=1, scalar_ok=True)),
    ] = Field(description="numerator coefficients, highest power first")
    den: Annotated[
        tuple[float, ...],
        BeforeValidator(partial(list_of, to_number, what="coefficients", min_length=1, scalar_ok=True)),
    ] = Field(description="denominator coefficients, highest power first")
    delay: Annotated[float, quantity("time", ge=0.0)] = 0.0

    @model_validator(mode="after")
    def _proper(self) -> TransferFunctionSpec:
        den = list(self.den)
        while den and den[0] == 0:
            den.pop(0)
        num = list(self.num)
        while num and num[0] == 0:
            num.pop(0)
        if not den:
            raise issue(("den",), "expected a denominator with a non-zero coefficient, found all zeros")
        if not num:
            raise issue(
                ("num",),
                "the transfer function is identically zero (every numerator coefficient "
                "is 0): the plant would not respond; check the gain",
            )
        if len(num) > len(den):
            raise issue(
                ("num",),
                f"the transfer function is improper (numerator degree {len(num) - 1} > "
                f"denominator degree {len(den) - 1}); a physical plant needs a proper model",
            )
        return self


def _element(value: Any) -> Element:
    """One element as written: kept for :func:`element_plant` (checked there, at its position)."""
    if isinstance(value, bool):
        raise ValueError(f"expected a transfer function (expression, number or {{num, den, delay}}), found {value}")
    if isinstance(value, str):
        if not value.strip():
            raise ValueError("expected a plant expression such as '2*exp(-s)/(10*s+1)', found an empty string")
        return value.strip()
    if isinstance(value, (int, float)):
        return to_number(value)
    if isinstance(value, dict):
        return dict(value)
    raise ValueError(
        f"expected a transfer function: an expression such as '2*exp(-s)/(10*s+1)', a number, "
        f"or {{num: [...], den: [...], delay: ...}}, found {describe(value)}"
    )


def _row(value: Any) -> tuple[Element, ...]:
    if not isinstance(value, (list, tuple)) or not value:
        raise ValueError(f"expected a row of elements (a non-empty list), found {describe(value)}")
    out = []
    for j, element in enumerate(value):
        try:
            out.append(_element(element))
        except ValueError as exc:
            raise issue((j,), str(exc)) from None
    return tuple(out)


def _rows(value: Any) -> tuple[tuple[Element, ...], ...]:
    if not isinstance(value, (list, tuple)) or not value:
        raise issue((), f"expected the elements as a list of rows (one row per output), found {describe(value)}")
    rows = []
    for i, row in enumerate(value):
        try:
            rows.append(_row(row))
        except ValueError as exc:
            raise issue((i,), str(exc)) from None
    for i, row in enumerate(rows):
        if len(row) != len(rows[0]):
            raise issue(
                (i,), f"row {i} has {len(row)} elements, row 0 has {len(rows[0])}; every row needs one per input"
            )
    return tuple(rows)


def _column(value: Any) -> tuple[Element, ...]:
    try:
        return _row(value)
    except ValueError as exc:
        raise issue((), str(exc).replace("row of elements", "column of elements (one per output)")) from None


def _time_unit(value: Any) -> float:
    if not isinstance(value, str):
        raise ValueError(f"expected a time unit such as 's', 'min' or 'h', found {describe(value)}")
    try:
        factor, dimension = any_quantity(f"1 {value.strip()}")
    except ValueError:
        factor, dimension = math.nan, None
    if dimension != "time":
        raise ValueError(f"expected a time unit such as 's', 'min' or 'h', found {value!r}")
    return factor


class TransferMatrixSpec(Section):
    """A matrix of transfer functions with a dead time in every element.

    Attributes
    ----------
    elements
        One row per output, one element per input: a plant expression
        (``"12.8*exp(-s)/(16.7*s+1)"``), a number (``0``: no coupling), or
        ``{num: [...], den: [...], delay: ...}`` (a bare delay in :attr:`time_unit`, or a time with
        its unit such as ``7 min``).
    time_unit
        The unit of time of ``s`` and of the delays in the elements (default
        ``s``; ``min`` for most process models).
    """

    elements: Annotated[tuple[tuple[Element, ...], ...], BeforeValidator(_rows)] = Field(
        description="one row per output, one transfer function per input"
    )
    time_unit: Annotated[str, text(what="a time unit")] = "s"

    @field_validator("time_unit")
    @classmethod
    def _known_unit(cls, value: str) -> str:
        _time_unit(value)
        return value

    @property
    def time_scale(self) -> float:
        """Seconds per unit of :attr:`time_unit`."""
        return _time_unit(self.time_unit)


class DisturbanceSpec(Section):
    """A disturbance input: its transfer function to every output.

    Attributes
    ----------
    name
        The disturbance's name (the plant input it becomes).
    unit
        Its unit label (e.g. ``lb/min``); a bare ``size`` of a ``disturbance_step`` is in it.
    column
        One transfer function per plant output, written like the elements of
        a transfer matrix (``0`` where it does not act).
    time_unit
        As in the transfer matrix (default: the transfer matrix's, else ``s``).
    """

    name: Annotated[str, text(what="a disturbance name")]
    unit: Annotated[str | None, text(what="a unit label")] = None
    column: Annotated[tuple[Element, ...], BeforeValidator(_column)] = Field(
        description="one transfer function per plant output"
    )
    time_unit: Annotated[str | None, text(what="a time unit")] = None

    @field_validator("time_unit")
    @classmethod
    def _known_unit(cls, value: str | None) -> str | None:
        if value is not None:
            _time_unit(value)
        return value


# ------------------------------------------------------------------------------ plants
def expression_plant(spec: Spec, text: str, path: FieldPath) -> Plant:
    """The plant of an expression written at ``path`` (an error points at the character in the file)."""
    try:
        return parse_plant(text)
    except ExpressionError as exc:
        where = spec.document.column_in_string(path, exc.position) if spec.document is not None else None
        message = f"{exc.message} (character {exc.position + 1} of {text!r})"
        if where is None:
            raise spec_error(spec, path, message) from exc
        raise SpecError(
            message, file=spec.source, line=where.line, column=where.column, field=format_path(path)
        ) from exc


def _scaled(plant: Plant, seconds: float) -> Plant:
    """A plant written with ``s`` in a time unit of ``seconds``, in SI: ``G(s * seconds)``, delays in s."""
    if seconds == 1.0:
        return plant
    return Plant(
        plant.A / seconds,
        plant.B / seconds,
        plant.C,
        plant.D,
        input_delay=tuple(d * seconds for d in plant.input_delay),
        output_delay=tuple(d * seconds for d in plant.output_delay),
        input_map=plant.input_map,
    )


def element_plant(spec: Spec, element: Element, path: FieldPath, seconds: float) -> Plant | None:
    """One transfer-matrix element as a SISO plant in SI (None for a zero element).

    Raises
    ------
    SpecError
        At the element: a bad expression (at its character), a bad
        ``{num, den, delay}``, or a model with more than one input or output.
    """
    path = tuple(path)
    if isinstance(element, float):
        return None if element == 0 else Plant.from_tf([element], [1.0])
    if isinstance(element, str):
        plant = expression_plant(spec, element, path)
    else:
        tf = _transfer_function(spec, element, path)
        if not isinstance(element.get("delay", 0.0), str):
            # a bare number is in the section's time unit, like s; "7 min" is a time of its own
            return _scaled(Plant.from_tf(list(tf.num), list(tf.den), tf.delay), seconds)
        return Plant.from_tf(
            list(_stretched(np.asarray(tf.num), seconds)),
            list(_stretched(np.asarray(tf.den), seconds)),
            tf.delay,
        )
    if not plant.is_siso:
        raise spec_error(spec, path, f"expected a SISO element, found a {plant.noutputs}x{plant.ninputs} model")
    return _scaled(plant, seconds)


def _transfer_function(spec: Spec, element: dict[str, Any], path: tuple) -> TransferFunctionSpec:
    try:
        return TransferFunctionSpec.model_validate(element)
    except ValidationError as exc:
        first = exc.errors()[0]
        context = first.get("ctx") or {}
        where = (*path, *(k for k in first["loc"] if isinstance(k, (str, int))), *context.get("subpath", ()))
        message = str(context.get("message", context.get("error", first["msg"])))
        raise spec_error(spec, where, message) from None


def transfer_matrix_plant(spec: Spec, section: TransferMatrixSpec, path: FieldPath) -> Plant:
    """The plant of a ``transfer_matrix`` section (delay channels where the dead times require them)."""
    seconds = section.time_scale
    base = tuple(path)
    rows = [
        [element_plant(spec, element, (*base, "elements", i, j), seconds) for j, element in enumerate(row)]
        for i, row in enumerate(section.elements)
    ]
    try:
        return Plant.from_transfer_matrix(rows)
    except PlantError as exc:
        raise spec_error(spec, (*base, "elements"), str(exc)) from exc


def disturbance_plant(spec: Spec, plant: Plant, disturbances: tuple[DisturbanceSpec, ...], default_unit: str) -> Plant:
    """``plant`` with one more input per disturbance, after the manipulated ones (names and units set)."""
    if not disturbances:
        return plant
    columns = []
    for k, d in enumerate(disturbances):
        path = ("plant", "disturbances", k)
        if len(d.column) != plant.noutputs:
            raise spec_error(
                spec,
                (*path, "column"),
                f"expected {plant.noutputs} transfer functions (one per plant output), found {len(d.column)}",
            )
        seconds = _time_unit(d.time_unit or default_unit)
        columns.append(
            [element_plant(spec, element, (*path, "column", i), seconds) for i, element in enumerate(d.column)]
        )
        if all(element is None for element in columns[-1]):
            raise spec_error(spec, (*path, "column"), "the disturbance reaches no output (every element is 0)")
    names = [d.name for d in disturbances]
    clash = sorted(set(names) & set(plant.input_names))
    if clash or len(set(names)) != len(names):
        raise spec_error(spec, ("plant", "disturbances"), f"disturbance names must be new and unique, found {names}")
    rows = [[column[i] for column in columns] for i in range(plant.noutputs)]
    try:
        extra = Plant.from_transfer_matrix(rows)
        combined = plant.with_inputs(extra)
    except PlantError as exc:
        raise spec_error(spec, ("plant", "disturbances"), str(exc)) from exc
    units = (*plant.input_units, *(d.unit or "" for d in disturbances))
    return Plant(
        combined.A,
        combined.B,
        combined.C,
        combined.D,
        input_delay=combined.input_delay,
        output_delay=combined.output_delay,
        input_map=combined.input_map,
        input_names=(*plant.input_names, *names),
        output_names=plant.output_names,
        input_units=units,
        output_units=plant.output_units,
        name=plant.name,
        delay_model=plant.delay_model,
    )


def _stretched(coefficients: np.ndarray, factor: float) -> np.ndarray:
    """The coefficients of ``p(factor * s)`` (highest power first)."""
    powers = np.arange(coefficients.size - 1, -1, -1)
    return coefficients * factor**powers


def varied_elements(
    spec: Spec, section: TransferMatrixSpec, factors: dict[tuple[int, int], tuple[float, float, float]]
) -> tuple[tuple[Element, ...], ...]:
    """The elements with (gain, time-constant, delay) factors applied, for robust models.

    ``factors`` maps ``(output, input)`` to the factors of that element: its gain
    multiplied by the first, every time constant (poles and zeros, ``G(s) ->
    G(f s)``) by the second, its dead time by the third. A varied element is
    written back as ``{num, den, delay}`` in the section's time unit; zero
    elements stay zero.

    Raises
    ------
    SpecError
        At an element that is not one rational function times one dead time.
    """
    rows = [list(row) for row in section.elements]
    seconds = section.time_scale
    for (i, j), (gain, stretch, lag) in factors.items():
        element = rows[i][j]
        path = ("plant", "transfer_matrix", "elements", i, j)
        plant = element_plant(spec, element, path, seconds)
        if plant is None:
            continue
        try:
            num, den = plant.tf()
        except PlantError as exc:
            raise spec_error(
                spec, path, f"robust variations need an element of the form num(s)/den(s)*exp(-L*s): {exc}"
            ) from exc
        delay = float(plant.input_delay[0] + plant.output_delay[0]) if plant.has_delay else 0.0
        # G'(s) = gain G(stretch s) e^{-lag L s} in SI, written back with s in the section's unit
        rows[i][j] = {
            "num": [float(c) for c in gain * _stretched(np.asarray(num, dtype=float), stretch / seconds)],
            "den": [float(c) for c in _stretched(np.asarray(den, dtype=float), stretch / seconds)],
            "delay": f"{delay * lag!r} s",
        }
    return tuple(tuple(row) for row in rows)
