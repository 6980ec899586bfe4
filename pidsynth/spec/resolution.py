"""Checking a spec's names against its plant.

:func:`resolve` builds the plant (:func:`~pidsynth.spec.plant.build_plant`)
and checks every name the spec uses against it -- loop outputs and inputs,
scenario loops and inputs, requirement loops, inputs and scenarios, objective
weights, start rules -- giving a :class:`ResolvedSpec` with integer indices
and step sizes in the plant's own units. Each mistake is a
:class:`~pidsynth.errors.SpecError` at the line of the offending name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pidsynth.controller.gains import PIDGains
from pidsynth.errors import did_you_mean
from pidsynth.plant.lti import Plant
from pidsynth.spec.fields import SI_UNITS, any_quantity, article
from pidsynth.spec.plant import build_plant
from pidsynth.spec.reader import FieldPath, format_path, has_child, spec_error
from pidsynth.spec.schema import LoopSpec, RequirementSpec, Spec
from pidsynth.synthesis.classical.rules import rule_ids
from pidsynth.synthesis.starts import MULTILOOP_RULES, POLE_PLACEMENT


@dataclass(frozen=True)
class ResolvedLoop:
    """A loop with plant indices.

    Attributes
    ----------
    name
        The loop's name (the output's name unless given).
    output, input
        0-based plant output and input indices.
    spec
        The loop's settings as written (defaults filled in).
    path
        Field path of the loop in the spec (``"controller.loops[0]"``), or
        ``"controller"`` for a default loop.
    """

    name: str
    output: int
    input: int
    spec: LoopSpec
    path: str

    @property
    def stored_gains(self) -> PIDGains | None:
        """The loop's stored ``gains`` with the derivative filter applied (None if absent).

        ``tf`` is the stored one, else the filter's ``time_constant``, else
        ``kd / (kp N)`` with the filter ratio N.
        """
        gains = self.spec.gains
        if gains is None:
            return None
        tf = gains.tf
        if tf is None:
            flt = self.spec.derivative_filter
            if flt.time_constant is not None:
                tf = flt.time_constant
            elif gains.kd and gains.kp:
                tf = abs(gains.kd / (gains.kp * (flt.ratio or 10.0)))
            else:
                tf = 0.0
        weights = self.spec.setpoint_weights
        return PIDGains(kp=gains.kp, ki=gains.ki, kd=gains.kd, tf=tf if gains.kd else 0.0, b=weights.b, c=weights.c)


@dataclass(frozen=True)
class ResolvedScenario:
    """A scenario with plant indices.

    Attributes
    ----------
    name
        Given or default (``step-<loop>``, ``load-<input>``, ``disturbance-<name>``).
    type
        ``reference_step``, ``load_step`` or ``disturbance_step``.
    size
        The step size in the plant's own unit of the stepped output (reference)
        or disturbed input (load).
    loop
        reference_step: index into :attr:`ResolvedSpec.loops`; else None.
    input
        load_step and disturbance_step: plant input index; else None.
    path
        Field path in the spec (``"scenarios[1]"``), or ``"scenarios"`` for a default.
    """

    name: str
    type: str
    size: float
    loop: int | None
    input: int | None
    path: str


@dataclass(frozen=True)
class ResolvedRequirement:
    """A requirement with loop, input and scenario names resolved.

    Attributes
    ----------
    spec
        The requirement as written.
    limit
        The limit (as :attr:`RequirementSpec.limit`; a peak_control limit
        written with a unit is converted to the plant input's unit); for
        stability the minimum decay rate.
    loops
        Indices into :attr:`ResolvedSpec.loops` it applies to (peak_control:
        the loops that drive its inputs).
    inputs
        peak_control: plant input indices; else None.
    scenarios
        Scenario names it is restricted to, or None for the natural ones.
    path
        Field path in the spec (``"requirements[2]"``).
    """

    spec: RequirementSpec
    limit: float
    loops: tuple[int, ...]
    inputs: tuple[int, ...] | None
    scenarios: tuple[str, ...] | None
    path: str


@dataclass(frozen=True)
class ResolvedSpec:
    """A spec checked against its plant.

    Attributes
    ----------
    spec
        The validated spec.
    plant
        The plant built by :func:`build_plant`.
    sample_time
        Controller sample time in s, None for a continuous design.
    loops, scenarios, requirements
        Resolved entries, in spec order (defaults filled in).
    objective_weights
        Scenario name -> weight of the objective (every scenario 1 by default).
    objective_loops
        Loop indices the objective measures in every scenario, or None for
        each scenario's own loop.
    start_rules
        Rule ids to start from, or None for every applicable rule.
    """

    spec: Spec
    plant: Plant
    sample_time: float | None
    loops: tuple[ResolvedLoop, ...]
    scenarios: tuple[ResolvedScenario, ...]
    requirements: tuple[ResolvedRequirement, ...]
    objective_weights: dict[str, float]
    objective_loops: tuple[int, ...] | None
    start_rules: tuple[str, ...] | None

    @property
    def disturbance_inputs(self) -> tuple[int, ...]:
        """The plant inputs that are the spec's disturbances (after the manipulated ones)."""
        count = len(self.spec.plant.disturbances)
        return tuple(range(self.plant.ninputs - count, self.plant.ninputs))

    @property
    def manipulated_plant(self) -> Plant:
        """The plant without its disturbance inputs."""
        kept = [j for j in range(self.plant.ninputs) if j not in self.disturbance_inputs]
        return self.plant.select_inputs(kept) if self.disturbance_inputs else self.plant


# ------------------------------------------------------------------------------ names
def resolve(spec: Spec) -> ResolvedSpec:
    """Build the plant and resolve every name in ``spec`` to plant and loop indices.

    Raises
    ------
    SpecError
        At the first name that does not exist (with a did-you-mean), a signal
        paired twice, a duplicate default name, a step size in the wrong unit.
    """
    plant = build_plant(spec)
    loops = _resolve_loops(spec, plant)
    scenarios = _resolve_scenarios(spec, plant, loops)
    requirements = tuple(_resolve_requirement(spec, plant, loops, scenarios, i) for i in range(len(spec.requirements)))
    weights, objective_loops = _resolve_objective(spec, loops, scenarios)
    return ResolvedSpec(
        spec=spec,
        plant=plant,
        sample_time=spec.sample_time,
        loops=loops,
        scenarios=scenarios,
        requirements=requirements,
        objective_weights=weights,
        objective_loops=objective_loops,
        start_rules=_resolve_rules(spec),
    )


def _lookup(spec: Spec, path: FieldPath, reference: str | int, names: tuple[str, ...], what: str) -> int:
    if isinstance(reference, int):
        if reference < len(names):
            return reference
        raise spec_error(
            spec,
            path,
            f"{what} index {reference} is out of range; there "
            f"{'is' if len(names) == 1 else 'are'} {len(names)} ({', '.join(names)})",
        )
    if reference in names:
        return names.index(reference)
    hint = did_you_mean(reference, names)
    raise spec_error(spec, path, f"no {what} named {reference!r}; the {what}s are {', '.join(names)}{hint}")


def _resolve_loops(spec: Spec, plant: Plant) -> tuple[ResolvedLoop, ...]:
    given = spec.controller.loops
    manipulated = plant.ninputs - len(spec.plant.disturbances)
    if given is None:
        if manipulated < plant.noutputs:
            raise spec_error(
                spec,
                "controller",
                f"the default loops pair output i with input i, but the plant has "
                f"{plant.noutputs} outputs and {manipulated} manipulated inputs; list "
                f"controller.loops",
            )
        return tuple(
            ResolvedLoop(name, i, i, LoopSpec(output=i), "controller") for i, name in enumerate(plant.output_names)
        )
    result: list[ResolvedLoop] = []
    for index, loop in enumerate(given):
        base = ("controller", "loops", index)
        output = _lookup(spec, base + ("output",), loop.output, plant.output_names, "output")
        if loop.input is None:
            if output >= plant.ninputs:
                raise spec_error(
                    spec,
                    base + ("output",),
                    f"no 'input' given and the plant has no input {output} "
                    f"to pair with output {output}; add input: ...",
                )
            inp = output
        else:
            inp = _lookup(spec, base + ("input",), loop.input, plant.input_names, "input")
        if inp >= manipulated:
            raise spec_error(
                spec,
                base + ("input" if loop.input is not None else "output",),
                f"input {plant.input_names[inp]!r} is a disturbance, which no controller drives; "
                f"pair the loop with one of {', '.join(plant.input_names[:manipulated])}",
            )
        name = loop.name or plant.output_names[output]
        for other in result:
            if other.name == name:
                raise spec_error(
                    spec,
                    base + ("name" if loop.name else "output",),
                    f"loop name {name!r} is used twice (also {other.path}); give each loop a unique name",
                )
            if other.output == output:
                raise spec_error(
                    spec,
                    base + ("output",),
                    f"output {plant.output_names[output]!r} is already "
                    f"measured by loop {other.name!r}; one loop per output",
                )
            if other.input == inp:
                raise spec_error(
                    spec,
                    base + ("input" if loop.input is not None else "output",),
                    f"input {plant.input_names[inp]!r} is already driven by loop {other.name!r}; one loop per input",
                )
        result.append(ResolvedLoop(name, output, inp, loop, format_path(base)))
    return tuple(result)


def _signal_size(spec: Spec, path: FieldPath, value: float, dimension: str | None, unit: str, what: str) -> float:
    """A value in the signal's own unit: one written with a unit (SI now) is converted."""
    if dimension is None or not unit:
        return value  # a bare number is in the signal's unit; an unlabelled signal is taken as SI
    try:
        factor, unit_dimension = any_quantity(f"1 {unit}")
    except ValueError:
        factor, unit_dimension = math.nan, None
    if unit_dimension is None:  # not a unit (or a label that reads as a bare number)
        raise spec_error(
            spec,
            path,
            f"{_written(spec, path, value, dimension)} has a unit but {what} is "
            f"labelled {unit!r}, which is not a known unit; write a bare number "
            f"in {unit}",
        )
    if unit_dimension != dimension:
        raise spec_error(
            spec,
            path,
            f"expected {article(unit_dimension)} {unit_dimension} for {what} (in {unit}), "
            f"found {_written(spec, path, value, dimension)} "
            f"({article(dimension)} {dimension})",
        )
    return value / factor


def _written(spec: Spec, path: FieldPath, value: float, dimension: str) -> str:
    raw = _raw(spec, path)
    return repr(raw) if isinstance(raw, str) else f"'{value!r} {SI_UNITS[dimension]}'"


def _raw(spec: Spec, path: FieldPath) -> Any:
    document = spec.document
    if document is None:
        return None
    node: Any = document.data
    for element in path:
        if has_child(node, element):
            node = node[element]
        else:
            return None
    return node


def _resolve_scenarios(spec: Spec, plant: Plant, loops: tuple[ResolvedLoop, ...]) -> tuple[ResolvedScenario, ...]:
    if spec.scenarios is None:
        return tuple(
            ResolvedScenario(f"step-{lp.name}", "reference_step", 1.0, i, None, "scenarios")
            for i, lp in enumerate(loops)
        )
    loop_names = tuple(lp.name for lp in loops)
    result: list[ResolvedScenario] = []
    for index, scenario in enumerate(spec.scenarios):
        base = ("scenarios", index)
        if scenario.type == "reference_step":
            if scenario.loop is None:
                if len(loops) != 1:
                    raise spec_error(
                        spec,
                        base + ("loop",),
                        f"required key 'loop' is missing: the spec has "
                        f"{len(loops)} loops ({', '.join(loop_names)}); name one",
                    )
                loop = 0
            else:
                loop = _lookup(spec, base + ("loop",), scenario.loop, loop_names, "loop")
            output = loops[loop].output
            size = _signal_size(
                spec,
                base + ("size",),
                scenario.size,
                scenario.size_dimension,
                plant.output_units[output],
                f"output {plant.output_names[output]!r}",
            )
            name = scenario.name or f"step-{loop_names[loop]}"
            entry = ResolvedScenario(name, scenario.type, size, loop, None, format_path(base))
        elif scenario.type == "disturbance_step":
            names = tuple(d.name for d in spec.plant.disturbances)
            if not names:
                raise spec_error(
                    spec,
                    base + ("disturbance",),
                    "the plant has no disturbances; describe them under plant.disturbances, or use a load_step",
                )
            if scenario.disturbance is None:  # a validated ScenarioSpec has one
                raise spec_error(spec, base + ("disturbance",), "required key 'disturbance' is missing")
            which = _lookup(spec, base + ("disturbance",), scenario.disturbance, names, "disturbance")
            inp = plant.ninputs - len(names) + which
            size = _signal_size(
                spec,
                base + ("size",),
                scenario.size,
                scenario.size_dimension,
                plant.input_units[inp],
                f"disturbance {names[which]!r}",
            )
            name = scenario.name or f"disturbance-{names[which]}"
            entry = ResolvedScenario(name, scenario.type, size, None, inp, format_path(base))
        else:
            if scenario.input is None:  # a validated ScenarioSpec has one
                raise spec_error(
                    spec, base + ("input",), "required key 'input' is missing (the plant input that gets the load step)"
                )
            inp = _lookup(spec, base + ("input",), scenario.input, plant.input_names, "input")
            size = _signal_size(
                spec,
                base + ("size",),
                scenario.size,
                scenario.size_dimension,
                plant.input_units[inp],
                f"input {plant.input_names[inp]!r}",
            )
            name = scenario.name or f"load-{plant.input_names[inp]}"
            entry = ResolvedScenario(name, scenario.type, size, None, inp, format_path(base))
        for other in result:
            if other.name == entry.name:
                raise spec_error(
                    spec,
                    base + (("name",) if scenario.name else ()),
                    f"scenario name {entry.name!r} is used twice (also {other.path}); give the scenarios unique names",
                )
        result.append(entry)
    return tuple(result)


def _resolve_requirement(
    spec: Spec,
    plant: Plant,
    loops: tuple[ResolvedLoop, ...],
    scenarios: tuple[ResolvedScenario, ...],
    index: int,
) -> ResolvedRequirement:
    requirement = spec.requirements[index]
    base = ("requirements", index)
    loop_names = tuple(lp.name for lp in loops)
    inputs: tuple[int, ...] | None = None
    limit = requirement.limit if requirement.type != "stability" else requirement.min_decay_rate
    if limit is None:  # a validated RequirementSpec has one
        key = "min_decay_rate" if requirement.type == "stability" else "limit"
        raise spec_error(spec, base + (key,), f"required key {key!r} is missing (the {requirement.type} limit)")
    if requirement.type == "peak_control":
        driven = {lp.input: i for i, lp in enumerate(loops)}
        if requirement.inputs is None or requirement.inputs == "all":  # null: the default, all
            inputs = tuple(sorted(driven))
        else:
            found = []
            for j, reference in enumerate(requirement.inputs):
                path = base + ("inputs", j) if isinstance(_raw(spec, base + ("inputs",)), list) else base + ("inputs",)
                inp = _lookup(spec, path, reference, plant.input_names, "input")
                if inp not in driven:
                    raise spec_error(spec, path, f"input {plant.input_names[inp]!r} is not driven by any loop")
                found.append(inp)
            inputs = tuple(found)
        loop_indices = tuple(driven[i] for i in inputs)
        units = {plant.input_units[i] for i in inputs}
        if len(units) > 1 and requirement.limit_dimension is not None:
            raise spec_error(
                spec,
                base + ("limit",),
                f"the inputs have different units ({', '.join(sorted(units))}); "
                f"give one peak_control requirement per unit",
            )
        limit = _signal_size(
            spec,
            base + ("limit",),
            limit,
            requirement.limit_dimension,
            next(iter(units)) if units else "",
            f"input {plant.input_names[inputs[0]]!r}" if inputs else "the inputs",
        )
    elif requirement.loops == "all":
        loop_indices = tuple(range(len(loops)))
    else:
        raw = _raw(spec, base + ("loops",))
        loop_indices = tuple(
            _lookup(spec, base + ("loops", j) if isinstance(raw, list) else base + ("loops",), name, loop_names, "loop")
            for j, name in enumerate(requirement.loops)
        )
    names = tuple(sc.name for sc in scenarios)
    if requirement.scenarios is not None:
        raw = _raw(spec, base + ("scenarios",))
        for j, name in enumerate(requirement.scenarios):
            _lookup(
                spec,
                base + ("scenarios", j) if isinstance(raw, list) else base + ("scenarios",),
                name,
                names,
                "scenario",
            )
    return ResolvedRequirement(requirement, limit, loop_indices, inputs, requirement.scenarios, format_path(base))


def _resolve_objective(
    spec: Spec,
    loops: tuple[ResolvedLoop, ...],
    scenarios: tuple[ResolvedScenario, ...],
) -> tuple[dict[str, float], tuple[int, ...] | None]:
    objective = spec.objective
    names = tuple(sc.name for sc in scenarios)
    if objective.scenarios is None:
        weights = dict.fromkeys(names, 1.0)
    else:
        raw = _raw(spec, ("objective", "scenarios"))
        for j, name in enumerate(objective.scenarios):
            path = ("objective", "scenarios", name) if isinstance(raw, dict) else ("objective", "scenarios", j)
            _lookup(spec, path, name, names, "scenario")
        weights = dict(objective.scenarios)
    objective_loops = None
    if objective.loops is not None:
        loop_names = tuple(lp.name for lp in loops)
        raw = _raw(spec, ("objective", "loops"))
        objective_loops = tuple(
            _lookup(
                spec,
                ("objective", "loops", j) if isinstance(raw, list) else ("objective", "loops"),
                name,
                loop_names,
                "loop",
            )
            for j, name in enumerate(objective.loops)
        )
    return weights, objective_loops


def _resolve_rules(spec: Spec) -> tuple[str, ...] | None:
    rules = spec.start.rules
    if rules == "all":
        return None

    known = (*rule_ids(), *MULTILOOP_RULES, POLE_PLACEMENT)
    raw = _raw(spec, ("start", "rules"))
    for j, rule in enumerate(rules):
        if rule not in known:
            path = ("start", "rules", j) if isinstance(raw, list) else ("start", "rules")
            hint = did_you_mean(rule, known) or f"; the rules are {', '.join(known)}"
            raise spec_error(spec, path, f"unknown rule {rule!r}{hint}")
    return tuple(rules)
