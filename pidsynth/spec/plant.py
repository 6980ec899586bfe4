"""The ``plant`` section of a spec and the plant it describes.

Exactly one model kind is given -- ``expression``, ``transfer_function``,
``transfer_matrix``, ``fopdt``, ``state_space``, ``xytheta_stage`` or ``model``
(nonlinear equations, linearized at an operating point) -- plus
optional disturbance inputs, signal names, unit labels and a Padé order. :func:`build_plant` turns the section into a
:class:`~pidsynth.plant.lti.Plant`; what the plant classes refuse becomes a
:class:`~pidsynth.errors.SpecError` at the offending field (an expression
error points at the character inside the string).
"""

from __future__ import annotations

import math
from dataclasses import replace
from functools import partial
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
from pydantic import BeforeValidator, Field, field_validator, model_validator

from pidsynth.errors import PlantError, did_you_mean
from pidsynth.plant.fopdt import FOPDT
from pidsynth.plant.lti import Plant
from pidsynth.plant.xytheta import (
    CoilWinding,
    XYThetaLags,
    XYThetaParameters,
    xytheta_plant,
)
from pidsynth.spec.elements import (
    DisturbanceSpec,
    TransferFunctionSpec,
    TransferMatrixSpec,
    disturbance_plant,
    expression_plant,
    transfer_matrix_plant,
)
from pidsynth.spec.fields import (
    Section,
    any_quantity,
    article,
    integer,
    issue,
    list_of,
    matrix,
    name_validator,
    number,
    quantity,
    text,
    to_quantity,
)
from pidsynth.spec.model import ModelSpec, model_plant
from pidsynth.spec.reader import FieldPath, describe, spec_error

if TYPE_CHECKING:
    from pidsynth.spec.schema import Spec

PLANT_KINDS = ("expression", "transfer_function", "transfer_matrix", "fopdt", "state_space", "xytheta_stage", "model")

_Names = Annotated[tuple[str, ...], BeforeValidator(partial(list_of, name_validator, what="names", unique=True))]
_Units = Annotated[
    tuple[str, ...], BeforeValidator(partial(list_of, partial(name_validator, what="a unit label"), what="unit labels"))
]
_Matrix = Annotated[tuple[tuple[float, ...], ...], BeforeValidator(partial(matrix, name="the matrix"))]


def _times(value: Any) -> tuple[float, ...]:
    item = partial(_nonnegative_time)
    return list_of(item, value, what="times", scalar_ok=True)


def _three_times(value: Any) -> tuple[float, ...]:
    times = _times(value)
    if len(times) not in (1, 3):
        raise issue((), f"expected one time or three (x, y, theta), found {len(times)}")
    return times


def _nonnegative_time(value: Any) -> float:
    number = to_quantity(value, "time")
    if number < 0:
        raise ValueError(f"expected a time >= 0 s, found {value!r}")
    return number


class FopdtSpec(Section):
    """First order plus dead time ``K exp(-L s)/(T s + 1)``.

    Attributes
    ----------
    K
        Static gain (output unit per input unit, non-zero).
    T
        Time constant, s (> 0).
    L
        Dead time, s (>= 0, default 0).
    """

    K: Annotated[float, number()] = Field(description="the static gain")
    T: Annotated[float, quantity("time", gt=0.0)] = Field(description="the time constant in s")
    L: Annotated[float, quantity("time", ge=0.0)] = 0.0

    @field_validator("K")
    @classmethod
    def _nonzero(cls, value: float) -> float:
        if value == 0:
            raise ValueError("expected a non-zero gain K, found 0 (the plant would not respond)")
        return value


class StateSpaceSpec(Section):
    """``x' = A x + B u(t - input_delay)``, ``y(t + output_delay) = C x + D u``.

    Attributes
    ----------
    A, B, C, D
        Matrices as lists of rows (n×n, n×m, p×n, p×m); D defaults to zeros.
    input_delay, output_delay
        Dead time per input / output in s: a list or one value for all (default 0).
    """

    A: _Matrix = Field(description="the n x n state matrix")
    B: _Matrix = Field(description="the n x m input matrix")
    C: _Matrix = Field(description="the p x n output matrix")
    D: _Matrix | None = None
    input_delay: Annotated[tuple[float, ...], BeforeValidator(_times)] = ()
    output_delay: Annotated[tuple[float, ...], BeforeValidator(_times)] = ()

    @model_validator(mode="after")
    def _shapes(self) -> StateSpaceSpec:
        n = len(self.A)
        if n == 0:
            raise issue(
                ("A",),
                "expected at least one state, found an empty A; a static gain is "
                "transfer_function: {num: [K], den: [1]}",
            )
        if any(len(row) != n for row in self.A):
            raise issue(("A",), f"expected a square A, found {n} rows of {len(self.A[0])} entries")
        m = len(self.B[0]) if self.B else 0
        p = len(self.C)
        if len(self.B) != n:
            raise issue(("B",), f"expected B with {n} rows (one per state, like A), found {len(self.B)}")
        if self.C and len(self.C[0]) != n:
            raise issue(("C",), f"expected C with {n} columns (one per state, like A), found {len(self.C[0])}")
        if self.D is not None and (len(self.D) != p or (len(self.D[0]) if self.D else 0) != m):
            raise issue(
                ("D",),
                f"expected D of shape {p}x{m} (outputs x inputs), "
                f"found {len(self.D)}x{len(self.D[0]) if self.D else 0}",
            )
        if m == 0 or p == 0:
            raise issue(
                ("B",) if m == 0 else ("C",), "expected at least one input (a column of B) and one output (a row of C)"
            )
        no_path = not any(any(row) for row in self.B) or not any(any(row) for row in self.C)
        if no_path and (self.D is None or not any(any(row) for row in self.D)):
            raise issue(
                ("B",) if not any(any(row) for row in self.B) else ("C",),
                "the plant is identically zero (B or C is all zeros and D is zero): it would not "
                "respond; check the matrices",
            )
        for key, count, what in (("input_delay", m, "inputs"), ("output_delay", p, "outputs")):
            given = getattr(self, key)
            if len(given) not in (0, 1, count):
                raise issue((key,), f"expected one delay or {count} (one per {what[:-1]}), found {len(given)}")
        return self


class XYThetaLagsSpec(Section):
    """Extra dynamics around the X–Y–θ stage (0 means none).

    Each is one time for all three channels or a list of three (x, y, θ).

    Attributes
    ----------
    amplifier
        Current-amplifier time constant, s (first-order lag on each input).
    sensor
        Sensor time constant, s (first-order lag on each output).
    computation_delay
        Dead time between sampling and actuation, s.
    """

    amplifier: Annotated[tuple[float, ...], BeforeValidator(_three_times)] = (0.0,)
    sensor: Annotated[tuple[float, ...], BeforeValidator(_three_times)] = (0.0,)
    computation_delay: Annotated[tuple[float, ...], BeforeValidator(_three_times)] = (0.0,)


_COIL_KEYS = {"turns": "ratio", "wire_length": "length", "flux_density": "ratio"}


def _parameters(value: Any) -> dict[str, Any]:
    """Stage parameter overrides in SI; ``coil_*`` entries become windings."""
    if not isinstance(value, dict):
        raise issue((), f"expected a mapping of parameter names to values, found {describe(value)}")
    dimensions = XYThetaParameters.dimensions()
    coils = ("coil_x", "coil_y", "coil_theta")
    known = (*dimensions, *coils)
    result: dict[str, Any] = {}
    for key, raw in value.items():
        if key in coils:
            result[key] = _coil(raw, key, CoilWinding)
            continue
        if key not in dimensions:
            hint = did_you_mean(str(key), known) or f"; the parameters are {', '.join(known)}"
            raise issue((key,), f"unknown stage parameter {key!r}{hint}", at_key=True)
        try:
            number = to_quantity(raw, dimensions[key])
        except ValueError as exc:
            raise issue((key,), str(exc)) from None
        if number < 0 or (number == 0 and not key.startswith("lever_")):
            raise issue((key,), f"expected a positive {key.replace('_', ' ')}, found {raw!r}")
        result[key] = number
    return result


def _coil(value: Any, key: str, winding: type) -> Any:
    if not isinstance(value, dict):
        raise issue((key,), f"expected a mapping with turns, wire_length and flux_density (T), found {describe(value)}")
    numbers = {}
    for name, dimension in _COIL_KEYS.items():
        if name not in value:
            raise issue((key,), f"required key {name!r} is missing from {key}")
        try:
            numbers[name] = to_quantity(value[name], dimension)
        except ValueError as exc:
            raise issue((key, name), str(exc)) from None
        if numbers[name] <= 0:
            raise issue((key, name), f"expected a positive {name.replace('_', ' ')}, found {value[name]!r}")
    for name in value:
        if name not in _COIL_KEYS:
            raise issue((key, name), f"unknown key {name!r}{did_you_mean(str(name), list(_COIL_KEYS))}", at_key=True)
    return winding(**numbers)


class XYThetaStageSpec(Section):
    """The built-in X–Y–θ flexure stage model (see :mod:`pidsynth.plant.xytheta`).

    Attributes
    ----------
    parameters
        Overrides of the documented default parameters, by field name of
        ``XYThetaParameters``; values are numbers in SI or strings with units.
    allocation
        Optional 3×3 matrix from the coil currents (u_x, u_y, u_θ) to the
        generalized forces (f_x, f_y, τ); default from the physical model.
    lags
        Amplifier and sensor lags and the computation delay.
    """

    parameters: Annotated[dict[str, Any], BeforeValidator(_parameters)] = Field(default_factory=dict)
    allocation: _Matrix | None = None
    lags: XYThetaLagsSpec = XYThetaLagsSpec()

    @field_validator("allocation")
    @classmethod
    def _three_by_three(cls, value: tuple[tuple[float, ...], ...] | None) -> tuple[tuple[float, ...], ...] | None:
        if value is not None and (len(value) != 3 or len(value[0]) != 3):
            raise issue(
                (),
                f"expected a 3x3 allocation matrix (three rows of three numbers), "
                f"found {len(value)}x{len(value[0]) if value else 0}",
            )
        return value


class PlantSpec(Section):
    """The plant: exactly one model kind, plus optional signal names and units.

    Attributes
    ----------
    expression
        A plant expression such as ``"2*exp(-0.2*s)/(s+1)"`` or ``"fopdt:K=2,T=1,L=0.2"``.
    transfer_function, transfer_matrix, fopdt, state_space, xytheta_stage
        The other model kinds (see their classes).
    model
        A nonlinear model written as equations, linearized at its operating point (see :class:`ModelSpec`).
    disturbances
        Disturbance inputs, each a column of transfer functions to the
        outputs; they follow the manipulated inputs and no loop uses them.
    inputs, outputs
        Signal names, one per plant input / output (default from the model).
    input_units, output_units
        Unit labels. For the X–Y–θ stage (SI: A in, m and rad out) a label of
        the same dimension, e.g. ``um``, rescales the signal to that unit; for
        the other kinds they describe the model's own units.
    pade_order
        Replace every dead time by a Padé approximation of this order (only on request).
    """

    expression: Annotated[str | None, text(what="a plant expression")] = None
    transfer_function: TransferFunctionSpec | None = None
    transfer_matrix: TransferMatrixSpec | None = None
    fopdt: FopdtSpec | None = None
    state_space: StateSpaceSpec | None = None
    xytheta_stage: XYThetaStageSpec | None = None
    model: ModelSpec | None = None
    inputs: _Names | None = None
    outputs: _Names | None = None
    input_units: _Units | None = None
    output_units: _Units | None = None
    pade_order: Annotated[int | None, integer(ge=1, le=10)] = None
    disturbances: tuple[DisturbanceSpec, ...] = ()

    @model_validator(mode="after")
    def _one_kind(self) -> PlantSpec:
        given = [kind for kind in PLANT_KINDS if getattr(self, kind) is not None]
        if not given:
            raise issue((), f"expected exactly one plant kind ({', '.join(PLANT_KINDS)}), found none", at_key=True)
        if len(given) > 1:
            raise issue(
                (given[1],), f"found two plant kinds, {given[0]!r} and {given[1]!r}; give exactly one", at_key=True
            )
        return self

    @property
    def kind(self) -> str:
        """Which model kind the plant uses."""
        return next(kind for kind in PLANT_KINDS if getattr(self, kind) is not None)


# ------------------------------------------------------------------------------ the plant
def build_plant(spec: Spec) -> Plant:
    """The plant of ``spec`` with its names, units and Padé order applied.

    Raises
    ------
    SpecError
        At the plant field that is wrong: an expression error points at the
        character inside the string, a model the plant classes refuse at its
        section, names or units of the wrong count at their list.
    """
    section = spec.plant
    kind = section.kind
    try:
        if section.expression is not None:
            plant = expression_plant(spec, section.expression, ("plant", "expression"))
        elif section.transfer_function is not None:
            tf = section.transfer_function
            plant = Plant.from_tf(list(tf.num), list(tf.den), tf.delay)
        elif section.transfer_matrix is not None:
            plant = transfer_matrix_plant(spec, section.transfer_matrix, ("plant", "transfer_matrix"))
        elif section.fopdt is not None:
            plant = FOPDT(section.fopdt.K, section.fopdt.T, section.fopdt.L).plant()
        elif section.state_space is not None:
            plant = _state_space_plant(section.state_space)
        elif section.xytheta_stage is not None:
            plant = _xytheta_plant(spec, section.xytheta_stage)
        elif section.model is not None:
            plant = model_plant(spec, section.model, ("plant", "model"))
        else:  # not from a validated PlantSpec, which has exactly one kind
            raise spec_error(spec, "plant", f"expected exactly one plant kind ({', '.join(PLANT_KINDS)}), found none")
    except PlantError as exc:
        raise spec_error(spec, ("plant", kind), str(exc)) from exc
    plant = _apply_labels(spec, plant)
    default_unit = section.transfer_matrix.time_unit if section.transfer_matrix is not None else "s"
    plant = disturbance_plant(spec, plant, section.disturbances, default_unit)
    if section.pade_order is not None:
        plant = plant.pade(section.pade_order)
    return plant


def _state_space_plant(ss: StateSpaceSpec) -> Plant:
    A = np.array(ss.A, dtype=float).reshape(len(ss.A), -1)
    B = np.array(ss.B, dtype=float).reshape(len(ss.B), -1)
    C = np.array(ss.C, dtype=float).reshape(len(ss.C), -1)
    D = np.zeros((C.shape[0], B.shape[1])) if ss.D is None else np.array(ss.D, dtype=float)
    return Plant(A, B, C, D, input_delay=ss.input_delay, output_delay=ss.output_delay)


def _xytheta_plant(spec: Spec, stage: XYThetaStageSpec) -> Plant:
    parameters = XYThetaParameters().replace(**stage.parameters) if stage.parameters else None
    lags = XYThetaLags(
        amplifier_time_constant=_one_or_three(stage.lags.amplifier),
        sensor_time_constant=_one_or_three(stage.lags.sensor),
        computation_delay=_one_or_three(stage.lags.computation_delay),
    )
    scale: tuple[float, float, float] = (1e6, 1e6, 1e3)
    units = spec.plant.output_units
    if units is not None:
        if len(units) != 3:
            raise spec_error(spec, "plant.output_units", f"expected 3 unit labels (x, y, theta), found {len(units)}")
        wanted = ("length", "length", "angle")
        factors = [_unit_factor(spec, ("plant", "output_units", i), unit, wanted[i]) for i, unit in enumerate(units)]
        scale = (1.0 / factors[0], 1.0 / factors[1], 1.0 / factors[2])
    plant = xytheta_plant(
        parameters, allocation=stage.allocation, lags=lags, output_scale=scale, name=spec.name or "xytheta-stage"
    )
    if spec.plant.input_units is not None:
        units_in = spec.plant.input_units
        if len(units_in) != 3:
            raise spec_error(
                spec, "plant.input_units", f"expected 3 unit labels (u_x, u_y, u_theta), found {len(units_in)}"
            )
        input_factors = np.array(
            [_unit_factor(spec, ("plant", "input_units", j), unit, "current") for j, unit in enumerate(units_in)]
        )
        plant = replace(
            plant, B=plant.B * input_factors[None, :], D=plant.D * input_factors[None, :], input_units=units_in
        )
    if units is not None:
        plant = replace(plant, output_units=units)
    return plant


def _one_or_three(value: tuple[float, ...]) -> float | tuple[float, float, float]:
    return value[0] if len(value) == 1 else (value[0], value[1], value[2])


def _unit_factor(spec: Spec, path: FieldPath, unit: str, dimension: str) -> float:
    """SI value of one ``unit`` of ``dimension`` (raises at ``path`` otherwise)."""
    try:
        factor, found = any_quantity(f"1 {unit}")
    except ValueError:
        found, factor = None, math.nan
    if found != dimension:
        raise spec_error(spec, path, f"expected {article(dimension)} {dimension} unit for this signal, found {unit!r}")
    return factor


def _apply_labels(spec: Spec, plant: Plant) -> Plant:
    section = spec.plant
    changes: dict[str, Any] = {}
    for key, count, what in (
        ("inputs", plant.ninputs, "input"),
        ("outputs", plant.noutputs, "output"),
        ("input_units", plant.ninputs, "input"),
        ("output_units", plant.noutputs, "output"),
    ):
        given = getattr(section, key)
        if given is None:
            continue
        if len(given) != count:
            raise spec_error(
                spec,
                ("plant", key),
                f"expected {count} entr{'y' if count == 1 else 'ies'} "
                f"(the plant has {count} {what}{'s' if count != 1 else ''}), "
                f"found {len(given)}",
            )
        attribute = {"inputs": "input_names", "outputs": "output_names"}.get(key, key)
        changes[attribute] = tuple(given)
    if spec.name:
        changes["name"] = spec.name
    return replace(plant, **changes) if changes else plant
