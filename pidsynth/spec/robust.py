"""The ``robust`` section of a spec: parameter spread, models, Monte Carlo check.

Example::

    robust:
      variations:                      # plant parameters by name
        mass: 20 %                     # relative: ±20 % around the nominal value
        stiffness_x: {range: [900 N/m, 1100 N/m]}   # absolute range, with units
      models: {corners: true, random: 4, seed: 0}   # or a list of parameter sets
      objective: worst                 # or mean
      monte_carlo: {count: 100, seed: 1}

Parameter names are those of the plant kind: ``K``, ``T``, ``L`` for
``fopdt``; for ``transfer_matrix`` the element gains, time constants and dead
times, all elements together (``gain``, ``time_constant``, ``delay``) or one
element by its output and input names (``gain[XD,R]``, ``delay[XB,R]``),
relative spreads only; for ``model`` its parameters by name (``A1: 10 %``,
``a1: {range: [0.064 cm^2, 0.078 cm^2]}``, the values read with the model's
unit grammar, see :mod:`pidsynth.plant.equations`); for ``xytheta_stage`` every field of
:class:`~pidsynth.plant.xytheta.XYThetaParameters` (``mass``,
``stiffness_x``, ``force_constant_theta``, ...), the lags ``amplifier``,
``sensor``, ``computation_delay`` (all three channels together) and the
groups ``stiffness``, ``damping``, ``force_constant`` (the x, y and θ values
together, relative spread only). A variation moves all its members by the same
factor, or sets them to the same value.

Optimization models are the nominal plant first, then either the ``2^k``
corners of the ``k`` ranges (``corners: true``) plus ``random`` points drawn
uniformly with ``seed``, or the given list: each entry maps names to a value
with units or a signed percentage of the nominal (``mass: "+20 %"``), with an
optional ``name``. The Monte Carlo models are drawn uniformly from the ranges
with their own seed, from a random stream separate from the ``random``
models', so they are never optimization models. Every model is built by
:func:`~pidsynth.spec.plant.build_plant` from a copy of the spec with the
parameters changed: the same code path as the nominal plant. A ``model`` is
trimmed again at every parameter set and linearized there; its operating
point stays as written: the inputs it gives stay fixed (the states move), the
outputs it gives stay fixed (the inputs it solves for move).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field
from pydantic_core import PydanticCustomError

from pidsynth.errors import ExpressionError, ModelError, SpecError, did_you_mean
from pidsynth.plant.equations import Unit, parse_value
from pidsynth.plant.xytheta import XYThetaParameters
from pidsynth.problem import ModelSet, RobustObjective
from pidsynth.spec.elements import varied_elements
from pidsynth.spec.fields import Boolean, Section, choice, integer, issue, to_quantity
from pidsynth.spec.model import parameter_values, with_parameter_values
from pidsynth.spec.plant import build_plant
from pidsynth.spec.reader import describe, spec_error

if TYPE_CHECKING:
    from pidsynth.plant.lti import Plant
    from pidsynth.spec.schema import Spec

MAX_MODELS = 64  # optimization models, nominal included: each one is a full closed loop in the NLP

_STAGE_LAGS = {"amplifier": "time", "sensor": "time", "computation_delay": "time"}
_STAGE_GROUPS = {
    "stiffness": ("stiffness_x", "stiffness_y", "stiffness_theta"),
    "damping": ("damping_x", "damping_y", "damping_theta"),
    "force_constant": ("force_constant_x", "force_constant_y", "force_constant_theta"),
}
_FOPDT = {"K": "ratio", "T": "time", "L": "time"}
#: what a transfer-matrix variation scales: the element's gain, every time constant, the dead time
_ELEMENT_FACTORS = ("gain", "time_constant", "delay")


# ------------------------------------------------------------------------------ schema
def _variation(value: Any) -> dict[str, Any]:
    if isinstance(value, str):
        return {"relative": _relative(value, ())}
    if isinstance(value, dict):
        keys = set(value)
        if keys == {"relative"}:
            return {"relative": _relative(value["relative"], ("relative",))}
        if keys == {"range"}:
            pair = value["range"]
            if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                raise issue(("range",), f"expected a range [low, high], found {describe(pair)}")
            return {"range": tuple(pair)}
        extra = sorted(str(k) for k in keys - {"relative", "range"})
        hint = did_you_mean(extra[0], ["relative", "range"]) if extra else ""
        raise issue(
            (extra[0],) if extra else (),
            f"expected exactly one of the keys 'relative' or 'range', found {sorted(map(str, keys))}{hint}",
            at_key=bool(extra),
        )
    raise issue(
        (), f"expected a relative spread such as '20 %' or {{range: [low, high]}} with units, found {describe(value)}"
    )


def _relative(value: Any, path: tuple) -> float:
    if not isinstance(value, str) or "%" not in value:
        raise issue(path, f"expected a relative spread written as a percentage, e.g. '20 %', found {describe(value)}")
    try:
        number = to_quantity(value, "ratio")
    except ValueError as exc:
        raise issue(path, str(exc)) from None
    if not 0 < number < 1:
        raise issue(path, f"expected a relative spread between 0 % and 100 % (exclusive), found {value!r}")
    return number


def _variations(value: Any) -> dict[str, dict[str, Any]]:
    if not isinstance(value, dict) or not value:
        raise issue((), f"expected a mapping of parameter names to spreads, found {describe(value)}")
    out = {}
    for key, raw in value.items():
        try:
            out[str(key)] = _variation(raw)
        except Exception as exc:
            # re-anchor the error below this parameter's key
            ctx = getattr(exc, "context", None) or {}
            if "subpath" in ctx:
                raise issue((key, *ctx["subpath"]), ctx["message"], at_key=ctx.get("at_key", False)) from None
            raise
    return out


class ModelsSpec(Section):
    """Sampled optimization models: ``corners`` (all 2^k corners of the ranges, default true),
    ``random`` points drawn uniformly (default 0) with ``seed`` (default 0); the nominal is always included."""

    corners: Boolean = True
    random: Annotated[int, integer(ge=0)] = 0
    seed: Annotated[int, integer(ge=0)] = 0


def _models(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        if not value:
            raise issue((), "expected at least one parameter set in the list of models")
        for index, entry in enumerate(value):
            if not isinstance(entry, dict) or not entry:
                raise issue((index,), f"expected a mapping of parameter names to values, found {describe(entry)}")
        return tuple(dict(entry) for entry in value)
    return value


class MonteCarloSpec(Section):
    """Verification on ``count`` models (default 100) drawn uniformly from the ranges with ``seed`` (default 1)."""

    count: Annotated[int, integer(ge=1, le=10000)] = 100
    seed: Annotated[int, integer(ge=0)] = 1


class RobustSpec(Section):
    """Robust (multi-model) synthesis, see :mod:`pidsynth.spec.robust`.

    Attributes
    ----------
    variations
        Parameter name -> relative spread (``20 %``) or ``{range: [low, high]}``.
    models
        ``{corners, random, seed}`` or a list of parameter sets.
    objective
        ``worst`` (default): minimize the largest model objective; ``mean``: their mean.
    monte_carlo
        Optional ``{count, seed}``: verification on models not used in the optimization.
    """

    variations: Annotated[dict[str, dict[str, Any]], BeforeValidator(_variations)] = Field(default_factory=dict)
    models: Annotated[ModelsSpec | tuple[dict[str, Any], ...], BeforeValidator(_models)] = ModelsSpec()
    objective: Annotated[Literal["worst", "mean"], choice()] = "worst"
    monte_carlo: MonteCarloSpec | None = None


# ------------------------------------------------------------------------------ resolution
@dataclass(frozen=True)
class Variation:
    """One resolved parameter spread.

    Attributes
    ----------
    name
        As written in the spec.
    members
        The plant parameters it moves (several for a group).
    relative
        True: ``low``, ``high`` are factors of the nominal values; False: SI values.
    low, high
        The range.
    unit
        Unit of absolute values in labels: SI, or a model parameter's unit as written.
    unit_factor
        SI value of one ``unit`` (labels show ``value / unit_factor``).
    """

    name: str
    members: tuple[str, ...]
    relative: bool
    low: float
    high: float
    unit: str = ""
    unit_factor: float = 1.0

    def label(self, value: float) -> str:
        """``mass+20%``, ``stiffness_x=900N/m`` or ``A1=25cm^2``."""
        if self.relative:
            return f"{self.name}{(value - 1) * 100:+.3g}%"
        return f"{self.name}={value / self.unit_factor:.4g}{self.unit}"


@dataclass(frozen=True)
class _Parameter:
    members: tuple[str, ...]
    dimension: str | None  # None: relative spread only
    unit: str
    nominal: tuple[float, ...]
    why_relative: str = "groups parameters of different units"
    model_unit: Unit | None = None  # a model parameter: values read with the model's unit grammar


def _model_catalog(spec: Spec) -> dict[str, _Parameter]:
    """Every parameter of a ``model`` plant, its nominal value in SI and the unit it is written in."""
    section = spec.plant.model
    if section is None:
        return {}
    try:
        values = parameter_values(section)
    except ModelError as exc:
        # the model would refuse it too, later; here the variations cannot be checked without it
        raise issue(("plant", "model", *exc.part), exc.message) from None
    return {name: _Parameter((name,), None, unit.text, (si,), model_unit=unit) for name, (si, unit) in values.items()}


def _matrix_catalog(spec: Spec) -> dict[str, _Parameter]:
    """Relative spreads on the non-zero elements of a transfer matrix, together or one by one."""
    section = spec.plant.transfer_matrix
    if section is None:
        return {}
    rows = section.elements
    outputs = spec.plant.outputs or tuple(str(i) for i in range(len(rows)))
    inputs = spec.plant.inputs or tuple(str(j) for j in range(len(rows[0])))
    nonzero = [(i, j) for i, row in enumerate(rows) for j, e in enumerate(row) if not (isinstance(e, float) and e == 0)]
    why = "is a factor on the transfer-matrix elements"
    out: dict[str, _Parameter] = {}
    for factor in _ELEMENT_FACTORS:
        members = tuple(f"{factor}[{i},{j}]" for i, j in nonzero)
        out[factor] = _Parameter(members, None, "", (1.0,) * len(members), why)
        for i, j in nonzero:
            out[f"{factor}[{outputs[i]},{inputs[j]}]"] = _Parameter((f"{factor}[{i},{j}]",), None, "", (1.0,), why)
    return out


def _catalog(spec: Spec) -> dict[str, _Parameter]:
    """The parameters a spread may name, for the spec's plant kind."""
    f = spec.plant.fopdt
    if f is not None:
        return {
            name: _Parameter((name,), dim, "s" if dim == "time" else "", (float(getattr(f, name)),))
            for name, dim in _FOPDT.items()
        }
    stage = spec.plant.xytheta_stage
    if stage is not None:
        params = XYThetaParameters().replace(**stage.parameters) if stage.parameters else XYThetaParameters()
        values = params.as_dict()
        units = XYThetaParameters.units()
        out = {
            name: _Parameter((name,), dim, units[name], (values[name],))
            for name, dim in XYThetaParameters.dimensions().items()
        }
        for group, members in _STAGE_GROUPS.items():
            out[group] = _Parameter(members, None, "", tuple(values[m] for m in members))
        for lag, dim in _STAGE_LAGS.items():
            out[lag] = _Parameter((lag,), dim, "s", tuple(getattr(stage.lags, lag)))
        return out
    if spec.plant.transfer_matrix is not None:
        return _matrix_catalog(spec)
    if spec.plant.model is not None:
        return _model_catalog(spec)
    raise issue(
        ("robust",),
        f"robust variations need a plant of kind 'fopdt', 'transfer_matrix' or 'xytheta_stage' (named "
        f"parameters) or a 'model' (its parameters), found {spec.plant.kind!r}; write the models as one of those kinds",
        at_key=True,
    )


def _unknown(spec: Spec, name: object, catalog: dict[str, _Parameter]) -> str:
    """The message for a name that is no parameter of the plant, with a did-you-mean or the list."""
    if not catalog:
        return f"unknown parameter {name!r}: the {spec.plant.kind} plant has no parameters to vary"
    hint = did_you_mean(str(name), list(catalog)) or f"; the parameters are {', '.join(catalog)}"
    return f"unknown parameter {name!r} of a {spec.plant.kind} plant{hint}"


def _model_absolute(raw: Any, unit: Unit, name: str, path: tuple) -> float:
    """A model parameter's value in SI, read like the model reads it: with a unit of the parameter's dimension."""
    if isinstance(raw, bool) or not isinstance(raw, (int, float, str)):
        raise issue(path, f"expected a value such as '28 cm^2', found {describe(raw)}")
    try:
        si, written = parse_value(raw)
    except ExpressionError as exc:
        raise issue(path, f"{exc.message} in {raw!r}") from None
    if unit.text and not written.text:
        # a bare number would be dimensionless in the model: 25 for an area in cm^2 is ambiguous, not a default
        raise issue(
            path, f"{name!r} is in {unit.text}: give the value with a unit, e.g. '{si:g} {unit.text}', found {raw!r}"
        )
    if written.dimension != unit.dimension:
        raise issue(
            path,
            f"the unit {written.text!r} ({written.dimension}) does not match the parameter {name!r}, "
            f"{unit.text or 'a number'} ({unit.dimension})",
        )
    return si


def _absolute(raw: Any, parameter: _Parameter, name: str, path: tuple) -> float:
    if parameter.model_unit is not None:
        return _model_absolute(raw, parameter.model_unit, name, path)
    if parameter.dimension is None:
        members = (
            ""
            if parameter.why_relative.startswith("is ")
            else f", or vary its members one by one ({', '.join(parameter.members)})"
        )
        raise issue(path, f"{name!r} {parameter.why_relative}; give it a relative spread such as '10 %'{members}")
    try:
        value = to_quantity(raw, parameter.dimension)
    except ValueError as exc:
        raise issue(path, str(exc)) from None
    nominal = parameter.nominal[0]
    if name == "K":
        if value == 0 or (value > 0) != (nominal > 0):
            raise issue(path, f"expected a gain K of the nominal's sign ({nominal:g}), non-zero, found {raw!r}")
    elif value < 0 or (value == 0 and parameter.dimension != "time" and not name.startswith("lever_")):
        raise issue(path, f"expected a positive {name.replace('_', ' ')}, found {raw!r}")
    return value


def resolve_variations(spec: Spec) -> tuple[Variation, ...]:
    """The spreads of ``spec.robust`` checked against the plant kind (errors at the offending key)."""
    robust = spec.robust
    if robust is None:
        return ()
    catalog = _catalog(spec)
    out = []
    for name, raw in robust.variations.items():
        path = ("robust", "variations", name)
        if name not in catalog:
            raise issue(path, _unknown(spec, name, catalog), at_key=True)
        parameter = catalog[name]
        if "relative" in raw:
            _check_moves(parameter, name, path)
            r = raw["relative"]
            out.append(Variation(name, parameter.members, True, 1.0 - r, 1.0 + r))
            continue
        low, high = (_absolute(v, parameter, name, (*path, "range", i)) for i, v in enumerate(raw["range"]))
        factor = parameter.model_unit.factor if parameter.model_unit is not None else 1.0
        if not low < high:
            raise issue(
                (*path, "range"),
                f"expected a range [low, high] with low < high, found [{low / factor:g}, {high / factor:g}] "
                f"{parameter.unit}".rstrip(),
            )
        out.append(Variation(name, parameter.members, False, low, high, parameter.unit, factor))
    return tuple(out)


def _check_moves(parameter: _Parameter, name: str, path: tuple) -> None:
    """A relative spread of a model parameter that is 0 would give every model the nominal value."""
    if parameter.model_unit is not None and parameter.nominal[0] == 0:
        raise issue(
            path, f"{name!r} is 0 in the model, which a relative spread does not move; give a range [low, high]"
        )


@dataclass(frozen=True)
class ModelSample:
    """One sampled model: a label and the parameter values (member name -> SI value or factor).

    ``kind`` (``corner``, ``random``, ``listed`` or ``Monte Carlo``) and ``path``
    (the spec field it comes from) place an error in building it.
    """

    label: str
    changes: tuple[tuple[Variation, float], ...]
    kind: str = "listed"
    path: tuple[str | int, ...] = ("robust",)


def _explicit(spec: Spec, models: tuple[dict[str, Any], ...], catalog: dict[str, _Parameter]) -> list[ModelSample]:
    out = []
    for index, entry in enumerate(models):
        label = None
        changes = []
        for key, raw in entry.items():
            path = ("robust", "models", index, key)
            if key == "name":
                if not isinstance(raw, str) or not raw.strip():
                    raise issue(path, f"expected a model name (a non-empty string), found {describe(raw)}")
                label = raw.strip()
                continue
            if key not in catalog:
                raise issue(path, _unknown(spec, key, catalog), at_key=True)
            parameter = catalog[key]
            if isinstance(raw, str) and "%" in raw:
                _check_moves(parameter, str(key), path)
                try:
                    offset = to_quantity(raw, "ratio")
                except ValueError as exc:
                    raise issue(path, str(exc)) from None
                if not offset > -1:
                    raise issue(path, f"expected a change above -100 %, found {raw!r}")
                changes.append((Variation(key, parameter.members, True, 1 + offset, 1 + offset), 1 + offset))
            else:
                value = _absolute(raw, parameter, key, path)
                factor = parameter.model_unit.factor if parameter.model_unit is not None else 1.0
                changes.append((Variation(key, parameter.members, False, value, value, parameter.unit, factor), value))
        text = ",".join(v.label(x) for v, x in changes) or "nominal"
        out.append(ModelSample(label or text, tuple(changes), "listed", ("robust", "models", index)))
    return out


def _uniform(
    variations: tuple[Variation, ...], rng: np.random.Generator, count: int, prefix: str, kind: str, path: tuple
) -> list[ModelSample]:
    out = []
    for k in range(count):
        draw = rng.uniform([v.low for v in variations], [v.high for v in variations])
        out.append(ModelSample(f"{prefix}-{k + 1}", tuple(zip(variations, (float(x) for x in draw))), kind, path))
    return out


def sample_models(spec: Spec) -> tuple[list[ModelSample], list[ModelSample]]:
    """The optimization models besides the nominal, and the Monte Carlo models, of ``spec.robust``.

    Raises the schema's ``issue`` errors (wrap with :func:`~pidsynth.spec.reader.spec_error` positions).
    """
    robust = spec.robust
    if robust is None:
        raise ValueError("expected a spec with a 'robust' section to sample models from")
    variations = resolve_variations(spec)
    models = robust.models
    if isinstance(models, ModelsSpec):
        if not variations:
            raise issue(
                ("robust", "variations"),
                "expected parameter variations to sample the models from "
                "(or give the models as a list of parameter sets)",
                at_key=True,
            )
        chosen = []
        if models.corners:
            for corner in itertools.product(*[(v.low, v.high) for v in variations]):
                changes = tuple(zip(variations, corner))
                label = ",".join(v.label(x) for v, x in changes)
                chosen.append(ModelSample(label, changes, "corner", ("robust", "variations")))
        # separate random streams: the Monte Carlo draws never repeat an optimization model
        rng = np.random.default_rng([models.seed, 0])
        chosen += _uniform(variations, rng, models.random, "random", "random", ("robust", "models", "random"))
    else:
        chosen = _explicit(spec, models, _catalog(spec))
    if not chosen:
        raise issue(
            ("robust", "models"),
            "expected at least one model besides the nominal: set corners: true or random: N",
            at_key=True,
        )
    if len(chosen) + 1 > MAX_MODELS:
        raise issue(
            ("robust", "models"),
            f"{len(chosen) + 1} optimization models (nominal included) are more than "
            f"{MAX_MODELS}; vary fewer parameters (2^k corners) or set corners: false "
            f"and a number of random models",
            at_key=True,
        )
    monte_carlo: list[ModelSample] = []
    if robust.monte_carlo is not None:
        if not variations:
            raise issue(
                ("robust", "monte_carlo"),
                "a Monte Carlo check samples the ranges of 'variations'; give variations",
                at_key=True,
            )
        rng = np.random.default_rng([robust.monte_carlo.seed, 1])
        monte_carlo = _uniform(
            variations, rng, robust.monte_carlo.count, "mc", "Monte Carlo", ("robust", "monte_carlo")
        )
    return _unique(chosen), monte_carlo


def _unique(samples: list[ModelSample]) -> list[ModelSample]:
    seen: dict[str, int] = {}
    out = []
    for s in samples:
        count = seen.get(s.label, 0)
        seen[s.label] = count + 1
        out.append(s if not count else replace(s, label=f"{s.label}#{count + 1}"))
    return out


def model_spec(spec: Spec, sample: ModelSample) -> Spec:
    """A copy of ``spec`` whose plant parameters are those of ``sample``."""
    plant = spec.plant
    if plant.fopdt is not None:
        values = {name: float(getattr(plant.fopdt, name)) for name in _FOPDT}
        for variation, x in sample.changes:
            for member in variation.members:
                values[member] = values[member] * x if variation.relative else x
        new_plant = plant.model_copy(update={"fopdt": plant.fopdt.model_copy(update=values)})
    elif plant.xytheta_stage is not None:
        stage = plant.xytheta_stage
        catalog = _catalog(spec)
        parameters = dict(stage.parameters)
        lags: dict[str, tuple[float, ...]] = {}
        for variation, x in sample.changes:
            nominal = dict(zip(catalog[variation.name].members, catalog[variation.name].nominal))
            for member in variation.members:
                if member in _STAGE_LAGS:
                    base = tuple(getattr(stage.lags, member))
                    lags[member] = tuple(b * x for b in base) if variation.relative else (x,)
                else:
                    parameters[member] = nominal[member] * x if variation.relative else x
        new_stage = stage.model_copy(update={"parameters": parameters, "lags": stage.lags.model_copy(update=lags)})
        new_plant = plant.model_copy(update={"xytheta_stage": new_stage})
    elif plant.model is not None:
        catalog = _catalog(spec)
        values = {}
        for variation, x in sample.changes:
            for member in variation.members:
                values[member] = catalog[member].nominal[0] * x if variation.relative else x
        new_plant = plant.model_copy(update={"model": with_parameter_values(plant.model, values)})
    elif plant.transfer_matrix is not None:
        factors: dict[tuple[int, int], list[float]] = {}
        for variation, x in sample.changes:
            for member in variation.members:
                factor, _, where = member.partition("[")
                i, j = (int(k) for k in where.rstrip("]").split(","))
                factors.setdefault((i, j), [1.0, 1.0, 1.0])[_ELEMENT_FACTORS.index(factor)] *= x
        elements = varied_elements(spec, plant.transfer_matrix, {k: (v[0], v[1], v[2]) for k, v in factors.items()})
        new_plant = plant.model_copy(
            update={"transfer_matrix": plant.transfer_matrix.model_copy(update={"elements": elements})}
        )
    else:
        raise ValueError(
            f"expected an fopdt, transfer_matrix, xytheta_stage or model plant to vary, found {plant.kind!r}"
        )
    copy = spec.model_copy(update={"plant": new_plant})
    return copy


def build_model_set(spec: Spec) -> ModelSet | None:
    """The robust models of ``spec`` as a :class:`~pidsynth.problem.ModelSet` (None without ``robust``).

    Raises
    ------
    SpecError
        At the offending key of the ``robust`` section; for a sampled parameter
        set that is not a valid plant (a ``model`` without an equilibrium
        there, say) at the key it comes from (``robust.variations`` for a
        corner), naming the model and what is wrong with it.
    """

    robust = spec.robust
    if robust is None:
        return None
    try:
        chosen, monte_carlo = sample_models(spec)
    except PydanticCustomError as exc:
        ctx = exc.context or {}
        raise spec_error(
            spec, ctx.get("subpath", ("robust",)), ctx.get("message", str(exc)), at_key=ctx.get("at_key", False)
        ) from None

    def plants(samples: list[ModelSample]) -> tuple[Plant, ...]:
        out = []
        for s in samples:
            try:
                out.append(build_plant(model_spec(spec, s)))
            except SpecError as exc:
                where = f" (at {exc.field})" if exc.field else ""
                if exc.field == "plant.model.operating_point":
                    # the operating point is the spec's own, fine for the nominal: these values moved or removed it
                    where += "; these parameter values move the equilibrium: narrow the range, or widen the limits"
                raise spec_error(
                    spec, s.path, f"the {s.kind} model {s.label}: {exc.message}{where}", at_key=True
                ) from exc
        return tuple(out)

    return ModelSet(
        models=plants(chosen),
        labels=tuple(s.label for s in chosen),
        objective=RobustObjective(robust.objective),
        monte_carlo=plants(monte_carlo),
        monte_carlo_labels=tuple(s.label for s in monte_carlo),
        monte_carlo_seed=robust.monte_carlo.seed if robust.monte_carlo is not None else None,
    )
