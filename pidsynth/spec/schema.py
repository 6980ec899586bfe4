"""The spec schema: every section below ``plant`` and the whole :class:`Spec`.

Each section is a frozen pydantic model that refuses unknown keys (with a
did-you-mean) and validates its leaves through :mod:`pidsynth.spec.fields`;
checks that involve several keys of one section live in the section's model
and point at the key that is wrong. Defaults are documented per class.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from functools import partial
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    BeforeValidator,
    Field,
    PrivateAttr,
    field_validator,
    model_validator,
)

from pidsynth.problem import DEFAULT_FILTER_RATIO_RANGE
from pidsynth.spec.fields import (
    SI_UNITS,
    Boolean,
    Section,
    any_quantity,
    choice,
    choice_validator,
    integer,
    issue,
    list_of,
    name_validator,
    number,
    quantity,
    reference,
    reference_validator,
    text,
    to_number,
    to_quantity,
)
from pidsynth.spec.plant import PlantSpec
from pidsynth.spec.reader import Position, YamlDocument, describe, parse_path
from pidsynth.spec.robust import RobustSpec, sample_models

TimeDomainRequirement = Literal[
    "overshoot",
    "rise_time",
    "settling_time",
    "steady_state_error",
    "peak_control",
    "coupling",
]
FrequencyDomainRequirement = Literal[
    "gain_margin", "phase_margin", "ms", "mt", "mimo_ms", "disk_margin", "biggest_log_modulus"
]
#: The ``type`` of a requirement.
RequirementType = Literal[TimeDomainRequirement, FrequencyDomainRequirement, "stability"]
TIME_DOMAIN_REQUIREMENTS: tuple[TimeDomainRequirement, ...] = get_args(TimeDomainRequirement)
FREQUENCY_DOMAIN_REQUIREMENTS: tuple[FrequencyDomainRequirement, ...] = get_args(FrequencyDomainRequirement)
#: requirements on the full MIMO loop (see pidsynth.constraints.mimo)
MIMO_REQUIREMENTS = ("mimo_ms", "disk_margin")
REQUIREMENT_TYPES: tuple[RequirementType, ...] = get_args(RequirementType)
GAINS = ("kp", "ki", "kd")
EXPORT_FORMATS = ("c", "st", "python", "json")


# ------------------------------------------------------------------------------ controller
class DerivativeFilterSpec(Section):
    """The derivative filter ``kd s / (tf s + 1)``: give ``ratio`` or ``time_constant``.

    Attributes
    ----------
    ratio
        N in ``tf = kd / (kp N)`` (the filter pole N times above the derivative zero); default 10.
    time_constant
        A fixed tf in s.
    optimize
        Let the optimizer choose N (one more variable per loop), starting at ``ratio``.
    ratio_range
        ``[low, high]`` for an optimized N; default [2, 50].
    """

    ratio: Annotated[float | None, number(gt=0.0)] = None
    time_constant: Annotated[float | None, quantity("time", gt=0.0)] = None
    optimize: Boolean = False
    ratio_range: Annotated[tuple[float, float] | None, BeforeValidator(lambda v: None if v is None else _pair(v))] = (
        None
    )

    @classmethod
    def complete(cls, data: dict[str, Any]) -> dict[str, Any]:
        """Reject contradictory fields (ratio with time constant, ...) before validation."""
        if "ratio" in data and "time_constant" in data:
            raise issue(("time_constant",), "give either 'ratio' or 'time_constant', not both", at_key=True)
        if data.get("optimize") is True and "time_constant" in data:
            raise issue(
                ("optimize",),
                "an optimized filter is set by its ratio N; give 'ratio' (the start) instead of 'time_constant'",
                at_key=True,
            )
        if data.get("ratio_range") is not None and data.get("optimize") is not True:
            raise issue(("ratio_range",), "'ratio_range' bounds an optimized filter; add 'optimize: true'", at_key=True)
        if "time_constant" not in data and "ratio" not in data:
            data["ratio"] = 10.0
        return data


class SetpointWeightsSpec(Section):
    """2-DOF setpoint weights: ``b`` on the proportional, ``c`` on the derivative term (default 1)."""

    b: Annotated[float, number(ge=0.0)] = 1.0
    c: Annotated[float, number(ge=0.0)] = 1.0


def _pair(value: Any) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise issue((), f"expected [low, high], found {describe(value)}")
    low = -math.inf if value[0] is None else _bound_number(value[0], 0)
    high = math.inf if value[1] is None else _bound_number(value[1], 1)
    if not low <= high:
        raise issue((), f"expected low <= high, found [{value[0]}, {value[1]}]")
    return (low, high)


def _bound_number(value: Any, index: int) -> float:
    try:
        return to_number(value, allow_inf=True)
    except ValueError as exc:
        raise issue((index,), str(exc)) from None


_Pair = Annotated[tuple[float, float] | None, BeforeValidator(lambda v: None if v is None else _pair(v))]


class GainBoundsSpec(Section):
    """Search bounds ``[low, high]`` on each gain (null or ``.inf`` for unbounded).

    Every start (classical rule, stored gains, random) is clipped into the
    bounds before it is checked for stability; bounds that leave no stable
    start are a solver failure (exit 3) that names the loop.
    """

    kp: _Pair = None
    ki: _Pair = None
    kd: _Pair = None


class FixedGainsSpec(Section):
    """Gains held at a value during the optimization."""

    kp: Annotated[float | None, number()] = None
    ki: Annotated[float | None, number()] = None
    kd: Annotated[float | None, number()] = None


class StoredGainsSpec(Section):
    """Gains of a finished design (for checking or analysis), parallel form.

    Attributes
    ----------
    kp, ki, kd
        ``C(s) = kp + ki/s + kd s/(tf s + 1)``.
    tf
        Derivative filter time constant, s; default from the loop's ``derivative_filter``.
    """

    kp: Annotated[float, number()] = Field(description="the proportional gain")
    ki: Annotated[float, number()] = 0.0
    kd: Annotated[float, number()] = 0.0
    tf: Annotated[float | None, quantity("time", ge=0.0)] = None


class LoopSpec(Section):
    """One PID loop: ``input <- C(s) (reference - output)``.

    Attributes
    ----------
    name
        Label (default: the output's name).
    output
        The measured plant output, by name or 0-based index.
    input
        The actuated plant input, by name or index (default: the input with the output's index).
    structure
        ``p``, ``pi``, ``pd`` or ``pid`` (default ``pid``).
    derivative_filter, setpoint_weights
        See :class:`DerivativeFilterSpec`, :class:`SetpointWeightsSpec`.
    bounds, fixed
        Optional search bounds and fixed gains (only for gains the structure has).
    gains
        Optional stored gains (the ``check`` and analysis modes use them).
    """

    name: Annotated[str | None, text()] = None
    output: Annotated[str | int, reference("an output")] = Field(description="the plant output this loop measures")
    input: Annotated[str | int | None, reference("an input")] = None
    structure: Annotated[Literal["p", "pi", "pd", "pid"], choice()] = "pid"
    derivative_filter: DerivativeFilterSpec = DerivativeFilterSpec(ratio=10.0)
    setpoint_weights: SetpointWeightsSpec = SetpointWeightsSpec()
    bounds: GainBoundsSpec | None = None
    fixed: FixedGainsSpec | None = None
    gains: StoredGainsSpec | None = None

    @model_validator(mode="after")
    def _gains_match_structure(self) -> LoopSpec:
        present = {"kp": True, "ki": "i" in self.structure, "kd": "d" in self.structure}
        for section in ("bounds", "fixed", "gains"):
            values = getattr(self, section)
            if values is None:
                continue
            for gain in GAINS:
                value = getattr(values, gain)
                if value not in (None, 0.0) and not present[gain]:
                    raise issue(
                        (section, gain),
                        f"a {self.structure!r} loop has no {gain}; remove it or use structure 'pid'",
                        at_key=True,
                    )
        if self.bounds is not None and self.fixed is not None:
            for gain in GAINS:
                bound, value = getattr(self.bounds, gain), getattr(self.fixed, gain)
                if bound is not None and value is not None and not bound[0] <= value <= bound[1]:
                    raise issue(
                        ("fixed", gain),
                        f"the fixed {gain} = {value:g} lies outside its bounds [{bound[0]:g}, {bound[1]:g}]",
                    )
        return self


def _loops(value: Any) -> Any:
    if not isinstance(value, (list, tuple)):
        raise issue((), f"expected a list of loops (each with at least 'output'), found {describe(value)}")
    if not value:
        raise issue((), "expected at least one loop; remove 'loops' for one loop per output")
    return value


class ControllerSpec(Section):
    """The controllers: discretization and loops.

    Attributes
    ----------
    method
        Discretization of the controller: ``tustin`` (default), ``backward``,
        ``forward``, ``zoh`` or ``matched``.
    prewarp
        Tustin pre-warp frequency, rad/s or e.g. ``"50 Hz"`` (default none).
    loops
        The loops; default one PID loop per output, output i paired with input i.
    """

    method: Annotated[Literal["tustin", "backward", "forward", "zoh", "matched"], choice()] = "tustin"
    prewarp: Annotated[float | None, quantity("frequency", gt=0.0)] = None
    loops: Annotated[tuple[LoopSpec, ...], BeforeValidator(_loops)] | None = None

    @model_validator(mode="after")
    def _unique_names(self) -> ControllerSpec:
        seen: dict[str, int] = {}
        for index, loop in enumerate(self.loops or ()):
            if loop.name is not None:
                if loop.name in seen:
                    raise issue(
                        ("loops", index, "name"),
                        f"duplicate loop name {loop.name!r} (also loop {seen[loop.name]}); names must be unique",
                    )
                seen[loop.name] = index
        return self


# ------------------------------------------------------------------------------ scenarios
class ScenarioSpec(Section):
    """A step experiment on the closed loop.

    Attributes
    ----------
    name
        Label (default ``step-<loop>``, ``load-<input>`` or ``disturbance-<name>``).
    type
        ``reference_step`` (default), ``load_step`` (an additive step on a
        plant input) or ``disturbance_step`` (a step of one of the plant's
        ``disturbances``).
    loop
        reference_step: the loop whose setpoint steps (name or index; may be
        omitted when there is one loop).
    input
        load_step: the plant input that receives the disturbance (name or index).
    disturbance
        disturbance_step: the disturbance that steps (name or index in
        ``plant.disturbances``).
    size
        Step size: a bare number is in the output's (reference) or the input's
        (load) own unit; a string with a unit is converted (``"10 um"``). Default 1.
    """

    name: Annotated[str | None, text()] = None
    type: Annotated[Literal["reference_step", "load_step", "disturbance_step"], choice()] = "reference_step"
    loop: Annotated[str | int | None, reference("a loop")] = None
    input: Annotated[str | int | None, reference("an input")] = None
    disturbance: Annotated[str | int | None, reference("a disturbance")] = None
    size: float = 1.0

    _size_dimension: str | None = PrivateAttr(None)

    @field_validator("size", mode="before")
    @classmethod
    def _size(cls, value: Any) -> float:
        number = any_quantity(value)[0]
        if number == 0:
            raise ValueError("expected a non-zero step size, found 0")
        return number

    @model_validator(mode="wrap")
    @classmethod
    def _remember_unit(cls, data: Any, handler: Any) -> Any:
        model = handler(data)
        if isinstance(data, dict):
            model._size_dimension = _written_dimension(data.get("size"))
        return model

    @property
    def size_dimension(self) -> str | None:
        """The dimension of the unit ``size`` was written with; None for a bare number.

        With a unit, :attr:`size` is SI and :func:`~pidsynth.spec.resolve`
        converts it to the signal's unit; a bare number already is in it.
        """
        return self._size_dimension

    @model_validator(mode="after")
    def _fields_of_type(self) -> ScenarioSpec:
        if self.type == "load_step" and self.loop is not None:
            raise issue(("loop",), "a load_step names the plant 'input' that is disturbed, not a loop", at_key=True)
        if self.type == "reference_step" and self.input is not None:
            raise issue(("input",), "a reference_step names the 'loop' whose setpoint steps, not an input", at_key=True)
        if self.type == "load_step" and self.input is None:
            raise issue(("input",), "required key 'input' is missing (the plant input that gets the load step)")
        if self.type == "disturbance_step":
            for key in ("loop", "input"):
                if getattr(self, key) is not None:
                    raise issue(
                        (key,), f"a disturbance_step names the 'disturbance' that steps, not {key!r}", at_key=True
                    )
            if self.disturbance is None:
                raise issue(("disturbance",), "required key 'disturbance' is missing (one of the plant's disturbances)")
        elif self.disturbance is not None:
            raise issue(
                ("disturbance",), f"'disturbance' belongs to a disturbance_step, not a {self.type}", at_key=True
            )
        return self


# ------------------------------------------------------------------------------ requirements
_RATIO_TYPES = ("overshoot", "steady_state_error", "coupling")


def _limit(kind: str | None, value: Any) -> float | None:
    """The limit of a requirement type in SI (phase margin: a bare number is degrees)."""
    if kind is None:
        return None
    if kind == "stability":
        raise ValueError("a stability requirement takes 'min_decay_rate' (1/s, >= 0), not 'limit'")
    if kind in _RATIO_TYPES:
        number = to_quantity(value, "ratio")
        if not isinstance(value, str) and number > 1:
            raise ValueError(
                f"expected a fraction (0.05) or a percentage ('5 %'), found {value}; a bare number "
                f"is a fraction, so {value} would mean {number * 100:g} %"
            )
        if number < 0:
            raise ValueError(f"expected a {kind.replace('_', ' ')} limit >= 0, found {value!r}")
        return number
    if kind in ("rise_time", "settling_time"):
        number = to_quantity(value, "time")
        if number <= 0:
            raise ValueError(f"expected a time > 0 s, found {value!r}")
        return number
    if kind in ("gain_margin", "disk_margin"):
        if isinstance(value, str) and value.strip().endswith("dB"):
            number = 10.0 ** (to_quantity(value, "decibel") / 20.0)
        else:
            number = to_quantity(value, "ratio")
        what = "gain margin" if kind == "gain_margin" else "disk gain margin"
        if number < 1:
            raise ValueError(f"expected a {what} >= 1 (>= 0 dB), found {value!r}; write e.g. 2 or '6 dB'")
        return number
    if kind == "phase_margin":
        number = (
            math.radians(to_number(value))
            if not isinstance(value, str) or _is_plain(value)
            else to_quantity(value, "angle")
        )
        if not 0 < number < math.pi:
            raise ValueError(f"expected a phase margin between 0 and 180 deg, found {value!r}")
        return number
    if kind == "biggest_log_modulus":
        try:
            number = to_quantity(value, "decibel")
        except ValueError as exc:
            raise ValueError(f"{exc}; write the biggest log modulus in dB, e.g. 4 or '4 dB'") from exc
        if not number > 0:
            raise ValueError(
                f"expected a biggest log modulus > 0 dB (a bare number is dB; Luyben's rule is 2N dB for N "
                f"loops, e.g. 4), found {value!r}"
            )
        return number
    if kind in ("ms", "mt", "mimo_ms"):
        number = to_number(value)
        if number < 1:
            what = {"ms": "|S|", "mt": "|T|", "mimo_ms": "singular value of S"}[kind]
            raise ValueError(f"expected a peak {what} >= 1 (a plain number, e.g. 1.4), found {value!r}")
        return number
    number = any_quantity(value)[0]
    if number <= 0:
        raise ValueError(f"expected a peak control limit > 0, found {value!r}")
    return number


def _written_dimension(raw: Any) -> str | None:
    """The dimension of a value written with a unit (None: bare number or a plain ratio)."""
    if not isinstance(raw, str):
        return None
    try:
        dimension = any_quantity(raw)[1]
    except ValueError:
        return None
    return None if dimension == "ratio" else dimension


def _is_plain(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _all_or_list(value: Any, *, what: str, item: Any) -> Any:
    if value is None or value == "all":
        return "all"
    if isinstance(value, str):
        return (item(value),)
    return list_of(item, value, what=what, min_length=1, unique=True)


class RequirementSpec(Section):
    """A requirement on the closed loop.

    Attributes
    ----------
    type
        ``overshoot``, ``rise_time``, ``settling_time``, ``steady_state_error``,
        ``gain_margin``, ``phase_margin``, ``ms``, ``mt``, ``peak_control``,
        ``coupling``, ``stability``, or on the full MIMO loop ``mimo_ms``
        (peak singular value of S), ``disk_margin`` (symmetric disk margin) and
        ``biggest_log_modulus`` (Luyben's L_cm).
    name
        Label in reports (default: the type).
    limit
        In SI: overshoot, steady_state_error and coupling as fractions
        (``"5 %"`` or 0.05; coupling is the other outputs' peak over the step);
        rise and settling times in s; gain_margin as an absolute ratio (``"6 dB"``
        accepted; :attr:`limit_db` gives dB); phase_margin in rad (a bare number
        is read as degrees); ms and mt plain numbers >= 1; peak_control in the
        plant input's unit; mimo_ms a plain number >= 1; disk_margin as a disk
        gain margin (2 + alpha)/(2 - alpha), absolute or in dB like gain_margin;
        biggest_log_modulus in dB (a bare number or ``"4 dB"``, > 0).
        Upper limits except the margins (lower limits).
    at
        mimo_ms and disk_margin only: where the loop is broken, ``output``
        (mimo_ms default) or ``input`` (disk_margin default: the actuators).
    simultaneous
        disk_margin only: true (default) for all channels perturbed at once,
        false for each loop with the others closed.
    min_decay_rate
        stability only: every closed-loop pole decays at least this fast (1/s, >= 0).
    loops
        ``all`` (default) or a list of loop names; peak_control uses ``inputs`` instead.
    inputs
        peak_control only: ``all`` or a list of plant input names/indices.
    scenarios
        Time-domain requirements only: scenario names it applies to (default: all relevant).
    band
        settling_time only: the settling band (default 2 %).
    levels
        rise_time only: the two levels (default [10 %, 90 %]).
    hard
        True (default): a constraint; False: a soft penalty with ``weight``.
    weight
        Weight of the soft penalty (>= 0, default 1).
    """

    type: Annotated[RequirementType, choice()] = Field(description=f"one of {', '.join(REQUIREMENT_TYPES)}")
    name: Annotated[str | None, text()] = None
    limit: float | None = None
    min_decay_rate: Annotated[float | None, quantity("frequency", ge=0.0)] = None
    loops: Literal["all"] | tuple[str, ...] = "all"
    inputs: Literal["all"] | tuple[str | int, ...] | None = None
    scenarios: tuple[str, ...] | None = None
    band: float | None = None
    levels: tuple[float, float] | None = None
    hard: Boolean = True
    weight: Annotated[float, number(ge=0.0)] = 1.0
    at: Annotated[Literal["input", "output"] | None, choice()] = None
    simultaneous: Boolean | None = None

    _limit_dimension: str | None = PrivateAttr(None)

    @model_validator(mode="wrap")
    @classmethod
    def _remember_unit(cls, data: Any, handler: Any) -> Any:
        model = handler(data)
        if isinstance(data, dict) and model.type == "peak_control":
            model._limit_dimension = _written_dimension(data.get("limit"))
        return model

    @property
    def limit_dimension(self) -> str | None:
        """peak_control: the dimension of the unit ``limit`` was written with (None: bare number).

        With a unit the limit is SI and :func:`~pidsynth.spec.resolve` converts
        it to the plant input's unit; a bare number already is in it.
        """
        return self._limit_dimension

    @classmethod
    def complete(cls, data: dict[str, Any]) -> dict[str, Any]:
        """Fill in the defaults that depend on the type (band, levels, inputs) before validation."""
        kind = str(data.get("type", "")).strip().lower()
        if kind == "settling_time":
            data.setdefault("band", "2 %")
        if kind == "rise_time":
            data.setdefault("levels", ["10 %", "90 %"])
        if kind == "peak_control" and "inputs" not in data:
            data["inputs"] = "all"
        return data

    @field_validator("limit", mode="before")
    @classmethod
    def _limit_by_type(cls, value: Any, info: Any) -> float | None:
        return _limit(info.data.get("type"), value)

    @field_validator("loops", mode="before")
    @classmethod
    def _loops(cls, value: Any) -> Any:
        return _all_or_list(value, what="loop names", item=name_validator)

    @field_validator("inputs", mode="before")
    @classmethod
    def _inputs(cls, value: Any, info: Any) -> Any:
        if value is not None and info.data.get("type") not in (None, "peak_control"):
            raise ValueError("'inputs' applies to peak_control only; other requirements use 'loops'")
        return (
            None
            if value is None
            else _all_or_list(value, what="inputs", item=partial(reference_validator, what="an input"))
        )

    @field_validator("scenarios", mode="before")
    @classmethod
    def _scenarios(cls, value: Any, info: Any) -> Any:
        if value is None:
            return None
        if info.data.get("type") not in (None, *TIME_DOMAIN_REQUIREMENTS):
            raise ValueError(
                f"'scenarios' applies to time-domain requirements only ({', '.join(TIME_DOMAIN_REQUIREMENTS)})"
            )
        return list_of(name_validator, value, what="scenario names", min_length=1, unique=True, scalar_ok=True)

    @field_validator("band", mode="before")
    @classmethod
    def _band(cls, value: Any, info: Any) -> float | None:
        if value is None:
            return None
        if info.data.get("type") not in (None, "settling_time"):
            raise ValueError("'band' applies to settling_time only")
        number = to_quantity(value, "ratio")
        if not 0 < number < 1:
            raise ValueError(f"expected a settling band between 0 and 100 %, e.g. '2 %', found {value!r}")
        return number

    @field_validator("levels", mode="before")
    @classmethod
    def _levels(cls, value: Any, info: Any) -> tuple[float, float] | None:
        if value is None:
            return None
        if info.data.get("type") not in (None, "rise_time"):
            raise ValueError("'levels' applies to rise_time only")
        pair = list_of(partial(to_quantity, dimension="ratio"), value, what="levels", min_length=2)
        if len(pair) != 2 or not 0 <= pair[0] < pair[1] <= 1:
            raise ValueError(f"expected two levels [low, high] with 0 <= low < high <= 100 %, found {value!r}")
        return pair

    @model_validator(mode="after")
    def _limit_present(self) -> RequirementSpec:
        if self.type == "stability":
            if self.min_decay_rate is None:
                raise issue(
                    ("min_decay_rate",),
                    "required key 'min_decay_rate' is missing: a stability "
                    "requirement needs the minimum decay rate in 1/s (0: just stable)",
                )
        else:
            if self.min_decay_rate is not None:
                raise issue(("min_decay_rate",), "'min_decay_rate' applies to stability only", at_key=True)
            if self.limit is None:
                raise issue(("limit",), f"required key 'limit' is missing (the {self.type} limit)")
        if self.at is not None and self.type not in MIMO_REQUIREMENTS:
            raise issue(("at",), f"'at' applies to {' and '.join(MIMO_REQUIREMENTS)} only", at_key=True)
        if self.simultaneous is not None and self.type != "disk_margin":
            raise issue(("simultaneous",), "'simultaneous' applies to disk_margin only", at_key=True)
        if self.type in ("mimo_ms", "biggest_log_modulus") and self.loops != "all":
            raise issue(("loops",), f"{self.type} measures the full loop: remove 'loops'", at_key=True)
        if self.type == "peak_control" and self.loops != "all":
            raise issue(("loops",), "peak_control limits plant inputs: use 'inputs', not 'loops'", at_key=True)
        return self

    @property
    def limit_db(self) -> float | None:
        """A gain-margin limit in dB (None for other types)."""
        return 20.0 * math.log10(self.limit) if self.type == "gain_margin" and self.limit else None

    @property
    def label(self) -> str:
        """The name, or the type when unnamed."""
        return self.name or self.type


# ------------------------------------------------------------------------------ the rest
def _objective_scenarios(value: Any) -> dict[str, float] | None:
    if value is None:
        return None
    if isinstance(value, dict):
        result = {}
        for key, weight in value.items():
            try:
                number = to_number(weight)
            except ValueError as exc:
                raise issue((key,), str(exc)) from None
            if number < 0:
                raise issue((key,), f"expected a weight >= 0, found {weight}")
            result[str(key)] = number
        return result
    names = list_of(name_validator, value, what="scenario names", min_length=1, unique=True)
    return dict.fromkeys(names, 1.0)


class ObjectiveSpec(Section):
    """What the optimizer minimizes.

    Attributes
    ----------
    type
        ``iae`` (default), ``itae``, ``ise``, ``itse`` (integrals of the error,
        each output normalized by its loop's step size), ``effort`` (control
        energy) or ``max_integral_gain`` (largest integral gains).
    scenarios
        Null for all scenarios with weight 1, a list of names, or a mapping ``name: weight``.
    loops
        Null: each scenario's own loop (a reference step's loop, or for a load
        step the loop driving the disturbed input) -- all loops if it has none;
        or a list of loop names used in every scenario.
    effort_weight
        Weight of the added normalized control effort (>= 0, default 0).
    """

    type: Annotated[Literal["iae", "itae", "ise", "itse", "effort", "max_integral_gain"], choice()] = "iae"
    scenarios: Annotated[dict[str, float] | None, BeforeValidator(_objective_scenarios)] = None
    loops: Annotated[
        tuple[str, ...] | None,
        BeforeValidator(
            lambda v: (
                None
                if v is None
                else list_of(name_validator, v, what="loop names", min_length=1, unique=True, scalar_ok=True)
            )
        ),
    ] = None
    effort_weight: Annotated[float, number(ge=0.0)] = 0.0


class StartSpec(Section):
    """Starting points of the optimizer.

    Attributes
    ----------
    rules
        ``all`` (default) or a list of classical rule ids (and ``pole-placement``).
    multistart
        Extra random starts (default 0): log-normal perturbations (sigma 0.5) of
        the best-ranked start, each detuned until its MIMO loop is stable (one
        that cannot be stabilized is dropped).
    seed
        Seed of the random starts.
    """

    rules: Literal["all"] | tuple[str, ...] = "all"
    multistart: Annotated[int, integer(ge=0)] = 0
    seed: Annotated[int, integer(ge=0)] = 0

    @field_validator("rules", mode="before")
    @classmethod
    def _rules(cls, value: Any) -> Any:
        return _all_or_list(value, what="rule ids", item=partial(name_validator, what="a rule id"))


class SolverSpec(Section):
    """Solver settings: ``method`` (``nlp``, the default: the CasADi/IPOPT NLP; ``convex``: the
    convex-concave design of one PI/PID loop under its ms/mt requirements), and IPOPT's
    ``max_iterations`` (300), ``time_limit`` (60 s), ``tolerance`` (1e-8), ``frequency_points``
    of the NLP's frequency constraints (120), and ``compile``: ``auto`` (the default: with two loops or more, or
    one loop sampled over more than 5000 samples,
    the NLP's simulation and its gain sensitivities run as C compiled at build time when a C
    compiler is found, about 1.5 s for the stage, once per problem and start in a process), ``never``
    (CasADi's unrolled graph, no compiler needed), ``always`` (compile, or fail when no compiler works)."""

    method: Annotated[Literal["nlp", "convex"], choice()] = "nlp"
    max_iterations: Annotated[int, integer(ge=1, le=100_000)] = 300
    time_limit: Annotated[float, quantity("time", gt=0.0)] = 60.0
    tolerance: Annotated[float, number(gt=0.0)] = 1e-8
    frequency_points: Annotated[int, integer(ge=8, le=5000)] = 120
    compile: Annotated[Literal["auto", "never", "always"], choice()] = "auto"


class VerificationSpec(Section):
    """Independent verification: ``frequency_points`` (4000), ``oversample`` (the plant is
    simulated at dt/oversample between samples, 8), ``tolerance`` of the claimed-vs-verified
    discrepancy that is reported (1e-3)."""

    frequency_points: Annotated[int, integer(ge=16, le=500_000)] = 4000
    oversample: Annotated[int, integer(ge=1, le=1000)] = 8
    tolerance: Annotated[float, number(gt=0.0)] = 1e-3


class OutputsSpec(Section):
    """What a run writes: ``export`` code formats (``c``, ``st``, ``python``, ``json``;
    default json) and the HTML ``report`` (default true).

    A continuous-time design (no ``sample_time``) has no recurrence: the
    default export is skipped, and an explicit one is a spec error.
    """

    export: Annotated[
        tuple[str, ...],
        BeforeValidator(
            partial(
                list_of, partial(choice_validator, options=EXPORT_FORMATS), what="formats", unique=True, scalar_ok=True
            )
        ),
    ] = ("json",)
    report: Boolean = True


class CheckSpec(Section):
    """What ``check`` mode re-verifies instead of the loops' stored ``gains``.

    Attributes
    ----------
    result
        A ``result.json`` written by ``pidsynth run``, relative to the spec file;
        its gains are verified against this spec's plant and requirements.
    """

    result: Annotated[str, text(what="a result.json path")] = Field(
        description="the result.json whose gains are checked"
    )


# ------------------------------------------------------------------------------ the spec
def _schema_version(value: Any) -> int:
    if value != 1 or isinstance(value, bool):
        raise ValueError(f"expected schema 1 (the only spec format so far), found {describe(value)}")
    return 1


def _not_a_list(value: Any, what: str) -> Any:
    raise issue((), f"expected a list of {what}, found {describe(value)}")


class Spec(Section):
    """A validated spec (frozen). Built by :func:`load_spec` or :func:`parse_spec`.

    Attributes
    ----------
    schema_version
        The ``schema`` key: the spec format version, 1 (optional).
    name
        A label for reports (optional).
    plant
        The plant (required), see :class:`PlantSpec`.
    sample_time
        Controller sample time in s; null or absent for a continuous-time design.
    controller
        Discretization and loops, see :class:`ControllerSpec`.
    scenarios
        Step experiments; default a reference step of 1 on each loop.
    horizon
        Simulated time per scenario in s; default chosen by the synthesis.
    requirements
        The requirements (default none), see :class:`RequirementSpec`.
    objective, start, solver, verification, outputs
        See the respective classes; all have defaults.
    check
        Optional: the stored design that ``check`` mode verifies, see :class:`CheckSpec`.
    robust
        Optional: parameter spread and models for robust (multi-model) synthesis,
        see :class:`~pidsynth.spec.robust.RobustSpec`.
    """

    schema_version: Annotated[int, BeforeValidator(_schema_version)] = Field(1, alias="schema")
    name: Annotated[str | None, text()] = None
    plant: PlantSpec = Field(description='the plant model, e.g. plant: {expression: "2*exp(-0.2*s)/(s+1)"}')
    sample_time: Annotated[float | None, quantity("time", gt=0.0)] = None
    controller: ControllerSpec = ControllerSpec()
    scenarios: (
        Annotated[
            tuple[ScenarioSpec, ...],
            BeforeValidator(lambda v: v if isinstance(v, (list, tuple)) else _not_a_list(v, "scenarios")),
        ]
        | None
    ) = None
    horizon: Annotated[float | None, quantity("time", gt=0.0)] = None
    requirements: Annotated[
        tuple[RequirementSpec, ...],
        BeforeValidator(
            lambda v: () if v is None else v if isinstance(v, (list, tuple)) else _not_a_list(v, "requirements")
        ),
    ] = ()
    objective: ObjectiveSpec = ObjectiveSpec()
    start: StartSpec = StartSpec()
    solver: SolverSpec = SolverSpec()
    verification: VerificationSpec = VerificationSpec()
    outputs: OutputsSpec = OutputsSpec()
    check: CheckSpec | None = None
    robust: RobustSpec | None = None

    _document: YamlDocument | None = PrivateAttr(None)

    @model_validator(mode="after")
    def _across_sections(self) -> Spec:
        seen: dict[str, int] = {}
        for index, scenario in enumerate(self.scenarios or ()):
            if scenario.name is not None:
                if scenario.name in seen:
                    raise issue(
                        ("scenarios", index, "name"),
                        f"duplicate scenario name {scenario.name!r} "
                        f"(also scenario {seen[scenario.name]}); names must be unique",
                    )
                seen[scenario.name] = index
        dt = self.sample_time
        if self.controller.prewarp is not None:
            if dt is None:
                raise issue(("controller", "prewarp"), "pre-warping needs a sample_time (discrete controller)")
            if not self.controller.prewarp < math.pi / dt:
                raise issue(
                    ("controller", "prewarp"),
                    f"expected a pre-warp frequency below the Nyquist frequency pi/dt = "
                    f"{math.pi / dt:.6g} rad/s, found {self.controller.prewarp:.6g} rad/s",
                )
            if self.controller.method != "tustin":
                raise issue(
                    ("controller", "prewarp"),
                    f"pre-warping applies to method 'tustin' only, not {self.controller.method!r}",
                )
        if self.robust is not None:
            sample_models(self)  # names and ranges against the plant kind; raises at the offending key
        if dt is None and self.outputs.export and "export" in self.outputs.model_fields_set:
            # (the default json export is skipped for such a design; an explicit request cannot be met)
            raise issue(
                ("outputs", "export"),
                "a continuous-time design (no sample_time) has no recurrence to "
                "export; give the spec a sample_time, or set export: []",
            )
        if dt is not None and self.horizon is not None and self.horizon < 2 * dt:
            raise issue(
                ("horizon",), f"expected a horizon of at least two samples ({2 * dt:g} s), found {self.horizon:g} s"
            )
        for index, loop in enumerate(self.controller.loops or ()):
            flt = loop.derivative_filter
            if not flt.optimize:
                continue
            at = ("controller", "loops", index, "derivative_filter")
            if "d" not in loop.structure:
                raise issue(
                    (*at, "optimize"),
                    f"a {loop.structure!r} loop has no derivative term to filter; "
                    "remove 'optimize' or use structure pd or pid",
                    at_key=True,
                )

            low, high = flt.ratio_range or DEFAULT_FILTER_RATIO_RANGE
            if not (0 < low < high < math.inf):
                raise issue((*at, "ratio_range"), f"expected 0 < low < high < .inf, found [{low:g}, {high:g}]")
            if not low <= (flt.ratio or 10.0) <= high:
                raise issue(
                    (*at, "ratio"),
                    f"expected the start ratio within ratio_range [{low:g}, {high:g}], found {flt.ratio:g}",
                )
        if dt is not None and self.controller.method == "forward":
            for index, loop in enumerate(self.controller.loops or ()):
                tf = loop.derivative_filter.time_constant
                if "d" in loop.structure and tf is not None and not dt < 2 * tf:
                    raise issue(
                        ("controller", "loops", index, "derivative_filter", "time_constant"),
                        f"forward Euler makes this filter unstable: it needs sample_time < 2*tf "
                        f"= {2 * tf:g} s; use method tustin or a larger time_constant",
                    )
        return self

    @property
    def source(self) -> str:
        """The file name used in messages (``"<string>"`` for text, ``"<spec>"`` if built in Python)."""
        return self._document.source if self._document is not None else "<spec>"

    @property
    def document(self) -> YamlDocument | None:
        """The YAML data and positions the spec was read from (None if built in Python)."""
        return self._document

    def position(self, field_path: str | Iterable[str | int]) -> Position | None:
        """Where the value at ``field_path`` (``"controller.loops[1].output"``) is in the file.

        None when the spec was not read from YAML or the field was not written (a default).
        """
        if self._document is None:
            return None
        return self._document.position(parse_path(field_path))

    def to_data(self) -> dict[str, Any]:
        """The spec as plain data (SI numbers) that :func:`parse_spec` reads back to an equal spec."""
        data = _plain(self.model_dump(by_alias=True, exclude_none=True))
        for requirement, req in zip(data.get("requirements", ()), self.requirements):
            if req.type == "phase_margin":
                # a bare phase margin reads as degrees; radians keep the value exact
                requirement["limit"] = f"{req.limit!r} rad"
            elif req.limit_dimension is not None:
                requirement["limit"] = f"{req.limit!r} {SI_UNITS[req.limit_dimension]}"
        for scenario, sc in zip(data.get("scenarios", ()), self.scenarios or ()):
            if sc.size_dimension is not None:
                scenario["size"] = f"{sc.size!r} {SI_UNITS[sc.size_dimension]}"
        return data


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and math.isinf(value):
        return None  # an open bound
    return value
