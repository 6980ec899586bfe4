"""The synthesis problem: plant, loops, scenarios, requirements, objective.

A :class:`Problem` is the fully resolved, numeric statement that the NLP, the
verifier and the baselines all work on. It is built from a spec by
:func:`pidsynth.pipeline.problem_from_spec` or directly in Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from pidsynth.controller.discretize import Method
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.plant.lti import Plant

GAIN_NAMES = ("kp", "ki", "kd")
#: range of an optimized derivative filter ratio N unless the spec gives one
DEFAULT_FILTER_RATIO_RANGE = (2.0, 50.0)


@dataclass(frozen=True)
class LoopConfig:
    """One decentralized PID loop ``input <- C(s) (r - output)``.

    Parameters
    ----------
    name
        Label, e.g. ``"x"``.
    output, input
        Plant output and input indices paired by this loop.
    structure
        P, PI, PD or PID.
    filter_ratio
        Derivative filter ``tf = kd / (kp * N)`` with N = ``filter_ratio``.
        Ignored when ``filter_time_constant`` is given.
    filter_time_constant
        A fixed derivative filter time constant in seconds.
    filter_optimized
        The optimizer chooses N (variable ``"n"``), starting at ``filter_ratio``.
    filter_ratio_range
        ``(low, high)`` for an optimized N.
    b, c
        Setpoint weights (2-DOF) on P and D.
    bounds
        Optional ``{gain: (low, high)}`` in absolute units (same sign as the gain).
    fixed
        Optional ``{gain: value}`` that the optimizer must not change.
    """

    name: str
    output: int
    input: int
    structure: Structure = Structure.PID
    filter_ratio: float | None = 10.0
    filter_time_constant: float | None = None
    filter_optimized: bool = False
    filter_ratio_range: tuple[float, float] = DEFAULT_FILTER_RATIO_RANGE
    b: float = 1.0
    c: float = 1.0
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    fixed: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "structure", Structure(self.structure))
        if self.filter_ratio is not None and not self.filter_ratio > 0:
            raise ValueError(f"loop {self.name}: the derivative filter ratio N must be > 0, found {self.filter_ratio}")
        if self.filter_time_constant is not None and not self.filter_time_constant > 0:
            raise ValueError(f"loop {self.name}: the derivative filter time constant must be > 0 s")
        if self.filter_optimized:
            low, high = self.filter_ratio_range
            if self.filter_time_constant is not None or self.filter_ratio is None:
                raise ValueError(
                    f"loop {self.name}: an optimized derivative filter needs a start ratio N, not a fixed time constant"
                )
            if not (0 < low < high and math.isfinite(high)):
                raise ValueError(
                    f"loop {self.name}: the filter ratio range must be 0 < low < high < inf, found [{low}, {high}]"
                )
            if not low <= self.filter_ratio <= high:
                raise ValueError(
                    f"loop {self.name}: the start filter ratio {self.filter_ratio} is outside its range [{low}, {high}]"
                )
        for key in (*self.bounds, *self.fixed):
            if key not in GAIN_NAMES:
                raise ValueError(f"loop {self.name}: unknown gain {key!r}; expected one of {GAIN_NAMES}")

    @property
    def free_gains(self) -> tuple[str, ...]:
        """The gains the optimizer changes, in the order kp, ki, kd."""
        names = ["kp"]
        if self.structure.has_integral:
            names.append("ki")
        if self.structure.has_derivative:
            names.append("kd")
            if self.filter_optimized:
                names.append("n")
        return tuple(n for n in names if n not in self.fixed)

    @property
    def active_gains(self) -> tuple[str, ...]:
        names = ["kp"]
        if self.structure.has_integral:
            names.append("ki")
        if self.structure.has_derivative:
            names.append("kd")
        return tuple(names)

    def derivative_filter(self, kp: float, kd: float, n: float | None = None) -> float:
        """The filter time constant tf for given kp, kd (numeric or symbolic) and, if optimized, N."""
        if not self.structure.has_derivative:
            return 0.0
        if self.filter_time_constant is not None:
            return self.filter_time_constant
        return kd / (kp * (n if n is not None and self.filter_optimized else (self.filter_ratio or 10.0)))

    def filter_ratio_of(self, gains: PIDGains) -> float:
        """N = kd / (kp tf) of a gain set, within the optimized range (the start ratio where undefined)."""
        ratio = gains.filter_ratio
        if ratio is None:
            return self.filter_ratio or 10.0
        return min(max(ratio, self.filter_ratio_range[0]), self.filter_ratio_range[1])

    def gains(self, kp: float, ki: float = 0.0, kd: float = 0.0, n: float | None = None) -> PIDGains:
        """Numeric :class:`PIDGains` for this loop's structure and filter (``n``: an optimized N)."""
        values = {
            "kp": kp,
            "ki": ki if self.structure.has_integral else 0.0,
            "kd": kd if self.structure.has_derivative else 0.0,
        }
        values.update(self.fixed)
        tf = self.derivative_filter(values["kp"], values["kd"], n) if values["kd"] else 0.0
        return PIDGains(kp=values["kp"], ki=values["ki"], kd=values["kd"], tf=abs(tf), b=self.b, c=self.c)

    def conform(self, gains: PIDGains) -> PIDGains:
        """Gains from any source (a rule) cut to this loop's structure and filter."""
        return self.gains(gains.kp, gains.ki, gains.kd, self.filter_ratio_of(gains) if self.filter_optimized else None)

    def within_bounds(self, gains: PIDGains) -> PIDGains | None:
        """:meth:`conform`, with each free gain clipped into its search bounds (a start the NLP can use).

        Parameters
        ----------
        gains
            A gain set from any source (a rule, stored gains, a detuning step).

        Returns
        -------
        PIDGains or None
            The clipped gains, with an optimized filter's N kept. None when a
            bound admits no value of the loop's sign (the sign of ``kp``; the
            NLP's log-scaled gains keep it): such a start cannot be put
            inside the bounds.
        """
        values = {"kp": gains.kp, "ki": gains.ki, "kd": gains.kd}
        sign = -1.0 if gains.kp < 0 else 1.0
        for name, low, high in self._search_bounds():
            if (high if sign > 0 else -low) <= 0:
                return None  # the bound lies on the other side of zero, or ends there
            value = min(max(values[name], low), high)
            if value * sign <= 0 and name == "kp":
                return None
            values[name] = value
        n = self.filter_ratio_of(gains) if self.filter_optimized else None
        return self.gains(values["kp"], values["ki"], values["kd"], n)

    def outside_bounds(self, gains: PIDGains) -> tuple[str, ...]:
        """The free gains of a gain set outside this loop's search bounds (a fixed gain is replaced, not clipped)."""
        return tuple(name for name, low, high in self._search_bounds() if not low <= getattr(gains, name) <= high)

    def _search_bounds(self) -> list[tuple[str, float, float]]:
        """``(gain, low, high)`` of each bounded gain the optimizer changes (the structure has it, not fixed)."""
        return [
            (name, min(b), max(b))
            for name, b in self.bounds.items()
            if name in self.active_gains and name not in self.fixed
        ]


class ScenarioKind(StrEnum):
    REFERENCE = "reference_step"
    LOAD = "load_step"
    DISTURBANCE = "disturbance_step"


@dataclass(frozen=True)
class Scenario:
    """A step experiment on the closed loop.

    ``reference_step``: loop ``loop``'s setpoint steps by ``size`` (output units).
    ``load_step``: plant input ``input`` gets an additive step of ``size`` (input units).
    ``disturbance_step``: the disturbance input ``input`` (one no loop drives) steps by ``size``;
    the loop responds to it as to a load step.
    """

    name: str
    kind: ScenarioKind
    size: float
    loop: int | None = None
    input: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", ScenarioKind(self.kind))
        if not (math.isfinite(self.size) and self.size != 0):
            raise ValueError(f"scenario {self.name}: the step size must be finite and non-zero, found {self.size}")
        if self.kind is ScenarioKind.REFERENCE and self.loop is None:
            raise ValueError(f"scenario {self.name}: a reference step needs a loop")
        if self.disturbs_input and self.input is None:
            raise ValueError(f"scenario {self.name}: a {self.kind.value} needs a plant input")

    @property
    def disturbs_input(self) -> bool:
        """True for the scenarios that step a plant input (load and disturbance steps)."""
        return self.kind in (ScenarioKind.LOAD, ScenarioKind.DISTURBANCE)

    def loop_index(self) -> int:
        """The loop whose setpoint steps (every ``reference_step`` has one); ValueError when there is none."""
        if self.loop is None:
            raise ValueError(f"scenario {self.name}: a {self.kind.value} scenario steps no loop's setpoint")
        return self.loop

    def input_index(self) -> int:
        """The plant input that gets the step (every ``load_step`` has one); ValueError when there is none."""
        if self.input is None:
            raise ValueError(f"scenario {self.name}: a {self.kind.value} scenario disturbs no plant input")
        return self.input


class ObjectiveKind(StrEnum):
    IAE = "iae"
    ITAE = "itae"
    ISE = "ise"
    ITSE = "itse"
    EFFORT = "effort"
    MAX_INTEGRAL_GAIN = "max_integral_gain"


@dataclass(frozen=True)
class Objective:
    """What the optimizer minimizes.

    Errors are normalized per output by that loop's reference step size, so
    axes in different units (µm and mrad) weigh alike. ``weights`` maps scenario
    names to weights (missing: 1). ``effort_weight`` adds the normalized control
    effort ``sum (u/u_scale)^2 dt``.
    """

    kind: ObjectiveKind = ObjectiveKind.IAE
    weights: dict[str, float] = field(default_factory=dict)
    effort_weight: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", ObjectiveKind(self.kind))


COMPILE_MODES = ("auto", "never", "always")  # SolverOptions.compile


@dataclass(frozen=True)
class SolverOptions:
    """IPOPT and start-point settings."""

    max_iterations: int = 300
    time_limit: float = 60.0
    tolerance: float = 1e-8
    frequency_points: int = 120
    multistart: int = 0
    seed: int = 0
    start_rules: tuple[str, ...] | None = None  # None: every applicable rule
    print_level: int = 0
    hessian: str = "limited-memory"
    #: "nlp" (CasADi/IPOPT) or "convex" (convex-concave design of a single PI/PID loop)
    method: str = "nlp"
    #: the NLP's simulation: "auto" (C-compiled for two loops or more when a compiler is found),
    #: "never" (CasADi's unrolled graph), "always" (compiled, or SolverError)
    compile: str = "auto"

    def __post_init__(self) -> None:
        if self.method not in ("nlp", "convex"):
            raise ValueError(f"the solver method must be 'nlp' or 'convex', found {self.method!r}")
        if self.compile not in COMPILE_MODES:
            raise ValueError(f"the solver compile mode must be 'auto', 'never' or 'always', found {self.compile!r}")


@dataclass(frozen=True)
class VerificationOptions:
    """Settings of the independent verifier."""

    frequency_points: int = 4000
    oversample: int = 8
    tolerance: float = 1e-3


@dataclass(frozen=True)
class ScenarioSignals:
    """Step sizes of one scenario: ``r`` per loop, ``d`` per plant input, ``target`` per output."""

    r: np.ndarray
    d: np.ndarray
    target: np.ndarray


class RobustObjective(StrEnum):
    """How the objectives of several plant models combine."""

    WORST = "worst"
    MEAN = "mean"


@dataclass(frozen=True)
class ModelSet:
    """Plant models besides the nominal one, for robust (multi-model) synthesis.

    Parameters
    ----------
    models
        Optimization models other than the nominal ``Problem.plant``: every
        hard requirement must hold on each of them too.
    labels
        One label per model, e.g. ``"mass+20%,stiffness-10%"``.
    objective
        ``worst``: minimize the largest model objective (epigraph form);
        ``mean``: minimize the mean over all models (nominal included).
    monte_carlo, monte_carlo_labels
        Models sampled from the parameter ranges and not used in the
        optimization, for the verifier's Monte Carlo check.
    monte_carlo_seed
        The seed the Monte Carlo models were drawn with (reported).
    nominal_label
        The label of ``Problem.plant``.
    """

    models: tuple[Plant, ...] = ()
    labels: tuple[str, ...] = ()
    objective: RobustObjective = RobustObjective.WORST
    monte_carlo: tuple[Plant, ...] = ()
    monte_carlo_labels: tuple[str, ...] = ()
    monte_carlo_seed: int | None = None
    nominal_label: str = "nominal"

    def __post_init__(self) -> None:
        object.__setattr__(self, "objective", RobustObjective(self.objective))
        if len(self.labels) != len(self.models):
            raise ValueError(f"expected one label per robust model ({len(self.models)}), found {len(self.labels)}")
        if len(self.monte_carlo_labels) != len(self.monte_carlo):
            raise ValueError(
                f"expected one label per Monte Carlo model ({len(self.monte_carlo)}), "
                f"found {len(self.monte_carlo_labels)}"
            )


@dataclass(frozen=True)
class Problem:
    """A resolved synthesis problem.

    Parameters
    ----------
    plant
        The continuous plant (exact delays).
    dt
        Controller sample time in seconds; ``None`` for a continuous-time design
        (then the NLP integrates on a fine step ``continuous_step``).
    loops, scenarios, requirements, objective
        See the respective classes.
    horizon
        Simulated time per scenario in seconds.
    method, prewarp
        Controller discretization.
    robust
        Further plant models (robust synthesis); ``None`` for a single model.
    start_gains
        A given design to start from, one :class:`PIDGains` per loop (a spec's stored ``gains``, or a
        neighbouring point of a sweep); solved first, besides the best-ranked classical start.
    disturbance_inputs
        Plant inputs that are disturbances (a spec's ``plant.disturbances``): no loop drives them,
        and the interaction measures leave them out (:meth:`manipulated_plant`).
    """

    plant: Plant
    loops: tuple[LoopConfig, ...]
    scenarios: tuple[Scenario, ...]
    requirements: tuple  # tuple[Requirement, ...]
    objective: Objective
    horizon: float
    dt: float | None = None
    method: Method = Method.TUSTIN
    prewarp: float | None = None
    solver: SolverOptions = SolverOptions()
    verification: VerificationOptions = VerificationOptions()
    name: str = "problem"
    #: physical description of the plant for reports: (name, value, unit) rows, and the actuator
    #: allocation matrix (rows: generalized forces, columns: inputs) when the model has one
    plant_parameters: tuple[tuple[str, float, str], ...] = ()
    allocation: tuple[tuple[float, ...], ...] | None = None
    #: where a nonlinear model was linearized, (name, value, unit) per state, input and output: the plant's
    #: signals are deviations from it; empty for a plant given as numbers
    operating_point: tuple[tuple[str, float, str], ...] = ()
    robust: ModelSet | None = None
    start_gains: tuple[PIDGains, ...] | None = None
    disturbance_inputs: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", Method(self.method))
        if self.start_gains is not None and len(self.start_gains) != len(self.loops):
            raise ValueError(
                f"expected start gains for each of the {len(self.loops)} loops, found {len(self.start_gains)}"
            )
        if self.robust is not None:
            shape = (self.plant.noutputs, self.plant.ninputs)
            for label, model in zip(
                self.robust.labels + self.robust.monte_carlo_labels, self.robust.models + self.robust.monte_carlo
            ):
                if (model.noutputs, model.ninputs) != shape:
                    raise ValueError(
                        f"robust model {label} has {model.noutputs} outputs and {model.ninputs} inputs; "
                        f"every model needs the nominal plant's {shape[0]} and {shape[1]}"
                    )
        if any(lp.input in self.disturbance_inputs for lp in self.loops):
            raise ValueError("a loop drives a disturbance input; loops drive manipulated inputs only")
        if not self.loops:
            raise ValueError("a problem needs at least one loop")
        if not self.scenarios:
            raise ValueError("a problem needs at least one scenario")
        if not (self.horizon > 0 and math.isfinite(self.horizon)):
            raise ValueError(f"the horizon must be a positive time, found {self.horizon}")
        if self.dt is not None and not self.dt > 0:
            raise ValueError(f"the sample time must be > 0 s, found {self.dt}")
        outputs = [lp.output for lp in self.loops]
        inputs = [lp.input for lp in self.loops]
        if len(set(outputs)) != len(outputs) or len(set(inputs)) != len(inputs):
            raise ValueError("each plant output and input may be paired with at most one loop")
        for lp in self.loops:
            if not (0 <= lp.output < self.plant.noutputs and 0 <= lp.input < self.plant.ninputs):
                raise ValueError(
                    f"loop {lp.name} pairs output {lp.output} and input {lp.input}, outside the plant's "
                    f"{self.plant.noutputs} outputs and {self.plant.ninputs} inputs"
                )

    @property
    def models(self) -> tuple[Plant, ...]:
        """Every optimization model: the nominal plant first, then the robust models."""
        return (self.plant, *(self.robust.models if self.robust is not None else ()))

    @property
    def model_labels(self) -> tuple[str, ...]:
        """Labels of :attr:`models` (``("nominal",)`` for a single-model problem)."""
        if self.robust is None:
            return ("nominal",)
        return (self.robust.nominal_label, *self.robust.labels)

    def for_model(self, plant: Plant) -> Problem:
        """The same problem on another plant model, as a single-model problem."""
        return replace(self, plant=plant, robust=None)

    @property
    def pairing(self) -> tuple[tuple[int, int], ...]:
        return tuple((lp.output, lp.input) for lp in self.loops)

    @property
    def manipulated_inputs(self) -> tuple[int, ...]:
        """The plant inputs that are not disturbances, in order."""
        return tuple(j for j in range(self.plant.ninputs) if j not in self.disturbance_inputs)

    def manipulated_plant(self) -> Plant:
        """The plant without its disturbance inputs (what the interaction measures assess)."""
        return self.plant.select_inputs(self.manipulated_inputs) if self.disturbance_inputs else self.plant

    @property
    def manipulated_pairing(self) -> tuple[tuple[int, int], ...]:
        """:attr:`pairing` with input indices into :meth:`manipulated_plant`."""
        kept = self.manipulated_inputs
        return tuple((lp.output, kept.index(lp.input)) for lp in self.loops)

    @property
    def step(self) -> float:
        """The simulation step: the sample time, or the fine step of a continuous design."""
        return self.dt if self.dt is not None else continuous_step(self)

    @property
    def samples(self) -> int:
        return math.ceil(self.horizon / self.step) + 1

    def reference_size(self, loop: int) -> float:
        """The reference step size of a loop (first reference scenario on it; 1 if none)."""
        for sc in self.scenarios:
            if sc.kind is ScenarioKind.REFERENCE and sc.loop == loop:
                return abs(sc.size)
        return 1.0

    def scenario_signals(self, scenario: Scenario) -> ScenarioSignals:
        """The step sizes a scenario applies: references per loop, disturbances per input, targets per output."""
        r = np.zeros(len(self.loops))
        d = np.zeros(self.plant.ninputs)
        target = np.zeros(self.plant.noutputs)
        if scenario.kind is ScenarioKind.REFERENCE:
            loop = scenario.loop_index()
            r[loop] = scenario.size
            target[self.loops[loop].output] = scenario.size
        else:
            d[scenario.input_index()] = scenario.size
        return ScenarioSignals(r, d, target)

    def loop_of_output(self, output: int) -> int | None:
        for i, lp in enumerate(self.loops):
            if lp.output == output:
                return i
        return None


def continuous_step(problem: Problem) -> float:
    """Fine integration step for continuous-time designs: horizon / 2000."""
    return problem.horizon / 2000.0
