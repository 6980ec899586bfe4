"""The ``plant.model`` section: a nonlinear plant written as equations, trimmed and linearized.

::

    plant:
      model:
        parameters: {A1: 28 cm^2, a1: 0.071 cm^2, g: 981 cm/s^2, k1: 3.33 cm^3/(V*s), gamma1: 0.7}
        states:     {h1: {unit: cm, guess: 12.4}, ...}
        inputs:     {v1: {unit: V, limits: [0, 10]}, ...}
        outputs:    {y1: {expression: kc*h1, unit: V}, ...}
        equations:  {h1: "-a1/A1*sqrt(2*g*h1) + ... + gamma1*k1/A1*v1", ...}
        operating_point: {inputs: {v1: 3.0, v2: 3.0}}   # or outputs: {y1: 6.2, y2: 6.35}

:func:`model_plant` builds the :class:`~pidsynth.plant.model.NonlinearModel`
(the equations through the project's safe parser), finds the operating point
and returns the linearization, a :class:`~pidsynth.plant.lti.Plant` in
deviation variables; every feature of pidsynth then works on it.
:func:`build_model` and :func:`model_operating_point` keep the nonlinear
model and its equilibrium reachable (for a nonlinear verification, for the
report). A problem in the model becomes a :class:`~pidsynth.errors.SpecError`
at its field, inside a string at the offending character.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import partial
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import BeforeValidator, Field

from pidsynth.errors import ExpressionError, ModelError, SpecError
from pidsynth.plant.equations import Unit, parse_value
from pidsynth.plant.model import (
    InputDefinition,
    NonlinearModel,
    OperatingPoint,
    OutputDefinition,
    StateDefinition,
)
from pidsynth.spec.fields import Boolean, Section, issue, list_of, text, to_quantity
from pidsynth.spec.reader import FieldPath, describe, format_path, spec_error

if TYPE_CHECKING:
    from pidsynth.plant.lti import Plant
    from pidsynth.spec.schema import Spec

__all__ = [
    "ModelInputSpec",
    "ModelOutputSpec",
    "ModelSpec",
    "ModelStateSpec",
    "OperatingPointSpec",
    "build_model",
    "model_description",
    "model_operating_point",
    "model_plant",
    "parameter_values",
    "with_parameter_values",
]

#: a value as written: a number (in the signal's unit) or a string with its own unit, read by the model
RawValue = float | str


def _raw(value: Any, *, allow_inf: bool = False) -> RawValue:
    """A number or a non-empty string, kept as written (units are read with the model, at the character)."""
    if isinstance(value, bool) or value is None or not isinstance(value, (int, float, str)):
        raise ValueError(f"expected a number or a value with a unit such as '28 cm^2', found {describe(value)}")
    if isinstance(value, str):
        if not value.strip():
            raise ValueError("expected a number or a value with a unit such as '28 cm^2', found an empty string")
        return value
    number = float(value)
    if math.isnan(number) or (math.isinf(number) and not allow_inf):
        raise ValueError(f"expected a finite number, found {value!r}")
    return number


def _optional_raw(value: Any) -> RawValue | None:
    return None if value is None else _raw(value)


def _limits(value: Any) -> tuple[RawValue, RawValue] | None:
    if value is None:
        return None
    items = list_of(partial(_raw, allow_inf=True), value, what="limits")
    if len(items) != 2:
        raise issue((), f"expected limits as [low, high], found {len(items)} value{'s' if len(items) != 1 else ''}")
    return (items[0], items[1])


def _mapping(value: Any, item: Any, what: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise issue((), f"expected a mapping of {what}, found {describe(value)}")
    out = {}
    for key, raw in value.items():
        try:
            out[str(key)] = item(raw)
        except ValueError as exc:
            raise issue((key,), str(exc)) from None
    return out


def _equation(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        hint = "; quote it: a right-hand side is a string" if isinstance(value, (int, float)) else ""
        raise ValueError(f"expected a right-hand side such as '-h1/10 + v1', found {describe(value)}{hint}")
    return value


def _signals(value: Any) -> Any:
    """``h1:`` with nothing after it (null) is a signal with every default."""
    if isinstance(value, dict):
        return {key: ({} if item is None else item) for key, item in value.items()}
    return value


def _times(value: Any) -> tuple[float, ...]:
    def time(item: Any) -> float:
        number = to_quantity(item, "time")
        if number < 0:
            raise ValueError(f"expected a time >= 0 s, found {item!r}")
        return number

    return list_of(time, value, what="times", scalar_ok=True)


_Raw = Annotated[RawValue, BeforeValidator(_raw)]
_Limits = Annotated[tuple[RawValue, RawValue] | None, BeforeValidator(_limits)]
_Values = Annotated[dict[str, RawValue], BeforeValidator(partial(_mapping, item=_raw, what="names to values"))]


class ModelStateSpec(Section):
    """A state of a model.

    Attributes
    ----------
    unit
        Its unit (``cm``, ``m^3``, ``K``; none: dimensionless). The state is in it.
    guess
        Where the search for the operating point starts (in the unit, or a string with a unit).
    limits
        Optional plausible range ``[low, high]``: the search stays inside it and the equilibrium must be.
    """

    unit: Annotated[str | None, text(what="a unit")] = None
    guess: _Raw = 0.0
    limits: _Limits = None


class ModelInputSpec(Section):
    """An input of a model (a manipulated variable).

    Attributes
    ----------
    unit
        Its unit (``V``, ``m^3/s``; none: dimensionless).
    limits
        The actuator range ``[low, high]``; the operating point must lie inside it.
    guess
        Where the search starts when the operating point solves for this input
        (default: the middle of the limits, else 0).
    """

    unit: Annotated[str | None, text(what="a unit")] = None
    limits: _Limits = None
    guess: Annotated[RawValue | None, BeforeValidator(_optional_raw)] = None


class ModelOutputSpec(Section):
    """A measured output of a model.

    Attributes
    ----------
    expression
        Its value in states and inputs, e.g. ``kc*h1`` (same grammar as the equations).
    unit
        Its unit; default: the unit of the state or input it is, else SI.
    """

    expression: Annotated[str, text(what="an output expression")] = Field(
        description="the output in states and inputs, e.g. kc*h1"
    )
    unit: Annotated[str | None, text(what="a unit")] = None


class OperatingPointSpec(Section):
    """Where the model is linearized: an equilibrium with these inputs and/or outputs.

    One value per model input in total: give every input (the states follow),
    or outputs instead of some inputs (those inputs are solved for).

    Attributes
    ----------
    inputs
        Input name -> value (in the input's unit, or a string with a unit).
    outputs
        Output name -> value the equilibrium must have.
    """

    inputs: _Values = Field(default_factory=dict)
    outputs: _Values = Field(default_factory=dict)


class ModelSpec(Section):
    """A nonlinear plant as equations ``dx/dt = f(x, u, p)``, ``y = h(x, u, p)``, linearized at an operating point.

    The equations are parsed by pidsynth's own parser (numbers, names,
    ``+ - * / ^``, parentheses, ``sqrt exp log sin cos tanh abs min max`` and
    ``pi``), never evaluated as Python. The plant pidsynth designs for is the
    linearization at the operating point, in deviation variables (its input is
    ``u - u0``, its output ``y - y0``), in the declared units.

    Attributes
    ----------
    parameters
        Name -> value with its unit (``28 cm^2``, ``981 cm/s^2``); a bare number is dimensionless.
    states
        Name -> unit, guess and limits (see :class:`ModelStateSpec`).
    inputs
        Name -> unit, limits and guess (see :class:`ModelInputSpec`).
    outputs
        Name -> expression and unit (see :class:`ModelOutputSpec`).
    equations
        State name -> its time derivative, one per state (in the state's unit per second).
    operating_point
        The equilibrium to linearize at (see :class:`OperatingPointSpec`).
    input_delay, output_delay
        Dead time per input / output (transport, computation), s: a list or one value for all.
    check_units
        Check that every equation is dimensionally consistent (default true).
    """

    parameters: _Values = Field(default_factory=dict)
    states: Annotated[dict[str, ModelStateSpec], BeforeValidator(_signals)] = Field(
        description="the states: name -> {unit, guess, limits}"
    )
    inputs: Annotated[dict[str, ModelInputSpec], BeforeValidator(_signals)] = Field(
        description="the inputs: name -> {unit, limits, guess}"
    )
    outputs: dict[str, ModelOutputSpec] = Field(description="the outputs: name -> {expression, unit}")
    equations: Annotated[
        dict[str, str], BeforeValidator(partial(_mapping, item=_equation, what="state names to right-hand sides"))
    ] = Field(description="state name -> its time derivative")
    operating_point: OperatingPointSpec = Field(description="the equilibrium to linearize at: inputs or outputs")
    input_delay: Annotated[tuple[float, ...], BeforeValidator(_times)] = ()
    output_delay: Annotated[tuple[float, ...], BeforeValidator(_times)] = ()
    check_units: Boolean = True


# ------------------------------------------------------------------------------ building
def _located(spec: Spec, path: FieldPath, exc: ModelError) -> SpecError:
    """The model's error at its field, at the character inside a string when it has one."""
    full = (*path, *exc.part)
    if exc.position is not None and spec.document is not None:
        where = spec.document.column_in_string(full, exc.position)
        if where is not None:
            return SpecError(
                exc.message, file=spec.source, line=where.line, column=where.column, field=format_path(full)
            )
    message = exc.message if exc.position is None else f"{exc.message} (character {exc.position + 1})"
    return spec_error(spec, full, message, at_key=exc.at_key)


def _model(spec: Spec, section: ModelSpec, path: FieldPath) -> NonlinearModel:
    try:
        return NonlinearModel.from_equations(
            states=[StateDefinition(k, s.unit or "", s.guess, s.limits) for k, s in section.states.items()],
            inputs=[InputDefinition(k, i.unit or "", i.limits, i.guess) for k, i in section.inputs.items()],
            outputs=[OutputDefinition(k, o.expression, o.unit) for k, o in section.outputs.items()],
            equations=section.equations,
            parameters=section.parameters,
            input_delay=section.input_delay,
            output_delay=section.output_delay,
            check_units=section.check_units,
            name=spec.name or "model",
        )
    except ModelError as exc:
        raise _located(spec, path, exc) from exc


def _trim(spec: Spec, model: NonlinearModel, section: ModelSpec, path: FieldPath) -> OperatingPoint:
    try:
        return model.trim(inputs=section.operating_point.inputs, outputs=section.operating_point.outputs)
    except ModelError as exc:
        raise _located(spec, path, exc) from exc


def build_model(spec: Spec) -> NonlinearModel | None:
    """The nonlinear model of a spec whose plant is a ``model`` (None for the other kinds).

    Raises
    ------
    SpecError
        At the field of the model that is wrong.
    """
    section = spec.plant.model
    return None if section is None else _model(spec, section, ("plant", "model"))


def model_operating_point(spec: Spec) -> tuple[NonlinearModel, OperatingPoint] | None:
    """The nonlinear model of a spec and its operating point (None for the other plant kinds).

    Raises
    ------
    SpecError
        At the field that is wrong; ``plant.model.operating_point`` when no
        equilibrium is found, the Jacobian is singular there, or an input
        lies outside its limits.
    """
    section = spec.plant.model
    if section is None:
        return None
    model = _model(spec, section, ("plant", "model"))
    return model, _trim(spec, model, section, ("plant", "model"))


def model_plant(spec: Spec, section: ModelSpec, path: FieldPath) -> Plant:
    """The linearization of the ``model`` section at ``path`` at its operating point (deviation variables)."""
    model = _model(spec, section, path)
    return model.linearize(_trim(spec, model, section, path))


def parameter_values(section: ModelSpec) -> dict[str, tuple[float, Unit]]:
    """Each parameter's value in SI and the unit it is written in, read with the model's unit grammar.

    Raises
    ------
    ModelError
        At ``parameters.<name>`` (and the character) for a value that does not parse.
    """
    out = {}
    for key, raw in section.parameters.items():
        try:
            out[key] = parse_value(raw)
        except ExpressionError as exc:
            raise ModelError(exc.message, part=("parameters", key), position=exc.position) from None
    return out


def with_parameter_values(section: ModelSpec, values: Mapping[str, float]) -> ModelSpec:
    """A copy of ``section`` with some parameters set to new SI values, written in their own units.

    ``a1: 0.071 cm^2`` less 10 % (6.39e-6 m^2) is written ``a1: "0.0639 cm^2"``,
    the shortest number that reads back as the same SI value: the copy is read
    by the same code as the spec itself (robust models are built this way).
    Unknown names raise :class:`KeyError`.
    """
    units = parameter_values(section)
    parameters = dict(section.parameters)
    for key, si in values.items():
        unit = units[key][1]
        # a bare number is dimensionless: a parameter written with a unit keeps it
        parameters[key] = f"{_shortest(float(si), unit.factor)} {unit.text}" if unit.text else float(si)
    return section.model_copy(update={"parameters": parameters})


def _shortest(si: float, factor: float) -> str:
    """The shortest decimal ``t`` with ``float(t) * factor == si`` (what the model reads back), else the nearest."""
    number = si / factor
    for digits in range(1, 18):
        text = f"{number:.{digits}g}"
        if float(text) * factor == si:
            return text
    return repr(number)


def model_description(spec: Spec) -> tuple[tuple[tuple[str, float, str], ...], tuple[tuple[str, float, str], ...]]:
    """Rows (name, value, unit) for a report: the parameters as written, and the operating point.

    Both empty for the other plant kinds.
    """
    found = model_operating_point(spec)
    if found is None:
        return (), ()
    model, point = found
    # each value in the unit it was written in: 0.5 V/cm reads better than 50 kg*m/(s^3*A)
    parameters = tuple(
        (name, value / unit.factor, unit.text)
        for name, value, unit in zip(model.parameter_names, model.parameter_values, model.parameter_units)
    )
    operating_point: list[tuple[str, float, str]] = []
    for names, values, units in (
        (model.state_names, point.states, model.state_units),
        (model.input_names, point.inputs, model.input_units),
        (model.output_names, point.outputs, model.output_units),
    ):
        operating_point += [(name, value, unit.text) for name, value, unit in zip(names, values, units)]
    return parameters, tuple(operating_point)
