"""Verification on the nonlinear equations: every scenario with the deployed controller in the loop.

A design for a plant of kind ``model`` is synthesized and verified on the
linearization at the operating point. Here the same gains are checked once
more on the model's own equations ``dx/dt = f(x, u)``, ``y = h(x, u)``
(:class:`~pidsynth.plant.model.NonlinearModel`), with the controller as it
runs on the target:

* the recurrence of each loop (:func:`~pidsynth.verification.simulate.design_recurrences`)
  stepped by :func:`~pidsynth.controller.runtime.step_controller`, the one
  definition of the exported step (velocity form, output limits, rate limit,
  anti-windup), once per sample;
* its output held between samples (zero-order hold) and delayed by the
  model's input delays, the measurement delayed by its output delays;
* the recurrence works in deviation variables, as the design does: the
  plant receives ``u = u0 + du`` (plus a load step, which is a disturbance
  and not limited), the controller reads ``y - y0``, a reference step of
  ``size`` asks for ``y0 + size``; the model's input ``limits`` are the
  actuator range, so the recurrence's output ``du`` is limited to
  ``[low - u0, high - u0]`` (an input without limits is not limited);
* an input that no loop drives stays at ``u0``.

Integration
-----------
Between samples the equations are integrated by the classical fourth-order
Runge-Kutta method with fixed steps, in one CasADi function per sample
interval. The interval is split where anything changes or is recorded: the
verifier's fine grid (``oversample`` points per sample, where the responses
are measured, as for the linear verification), the instants an input changes
after its delay and the instants a delayed measurement is taken, so no
breakpoint falls inside a step. Each piece gets ``2^r`` steps, ``r`` chosen
at the start of each sample interval so that the step times the spectral
radius of ``df/dx`` there is at most :data:`ACCURACY` (RK4's local relative
error is then about ``ACCURACY^5 / 120 < 1e-7``); a model that needs more
than ``2^MAX_REFINEMENT`` steps per piece is too stiff for this integrator
and the scenario is reported as failed. A non-finite state (an equation left
its domain, e.g. a square root of a negative level) or a diverging one ends
the scenario there: its time-domain rows are not met.

An output that depends on the input (``dh/du != 0``) is measured with the
input held before the sample, which breaks the algebraic loop the way a
real sampler does.

The linear range
----------------
A scenario *left the linear range* when a controller output reached an
actuator limit (or its rate limit), a state left its plausible range
(``states.<name>.limits``), or the linear prediction (the linear verifier's
response) deviates from the nonlinear response by more than
:data:`LINEAR_RANGE`: the largest ``|y_nonlinear - y_linear|`` over time, per
output relative to the larger of that output's reference step and the peak of
its linear response, and over the outputs. Then the linear verdict does not
carry over to the process, and the nonlinear rows decide.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pidsynth.constraints.base import Evaluation, Instance, Requirement, Response
from pidsynth.controller.gains import PIDGains
from pidsynth.controller.runtime import AntiWindup, ControllerState, ExportLoop, step_controller
from pidsynth.errors import NotApplicableError
from pidsynth.plant.model import NonlinearModel, OperatingPoint
from pidsynth.problem import Problem, ScenarioKind
from pidsynth.verification.simulate import design_recurrences, simulate_scenarios
from pidsynth.verification.verdict import Verdict

__all__ = [
    "ACCURACY",
    "LINEAR_RANGE",
    "MAX_REFINEMENT",
    "NonlinearReport",
    "NonlinearRow",
    "NonlinearScenario",
    "NonlinearSimulation",
    "runtime_loops",
    "simulate_nonlinear",
    "verify_nonlinear",
]

#: a scenario left the linear range when the linear prediction deviates by more than this (relative)
LINEAR_RANGE = 0.10
#: largest RK4 step times the spectral radius of df/dx
ACCURACY = 0.1
#: at most 2^MAX_REFINEMENT RK4 steps per piece of a sample interval
MAX_REFINEMENT = 12
#: a state beyond this many times (1 + its operating-point magnitude) has diverged
_DIVERGED = 1e9
#: offsets within a sample interval closer than this fraction of it are one breakpoint
_MERGE = 1e-9
#: the reason a row has no nonlinear value
LINEAR_ONLY = "linear only: measured in the frequency domain or on the poles of the linearization"


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class NonlinearSimulation:
    """One scenario simulated on the nonlinear equations.

    Attributes
    ----------
    response
        The closed-loop response in deviation variables on the verifier's
        fine grid: ``y - y0`` as measured (output delays included) and the
        controllers' outputs ``du`` (limited), as the linear verifier records them.
    limited
        One line per input whose command reached a limit, e.g.
        ``"v1 at its upper limit 10 V (du = 7) from t = 2 s"``.
    out_of_range
        One line per state that left its plausible range.
    failure
        Why the simulation stopped before the horizon (None: it did not).
    refinement
        The largest refinement level used (``2^r`` RK4 steps per piece).
    time_s
        Wall-clock time of the simulation.
    """

    response: Response = field(repr=False)
    limited: tuple[str, ...]
    out_of_range: tuple[str, ...]
    failure: str | None
    refinement: int
    time_s: float


@dataclass(frozen=True)
class NonlinearScenario:
    """What one scenario did on the nonlinear equations, for the reports.

    Attributes
    ----------
    name
        The scenario.
    left_linear_range
        Whether the step left the linear range (see the module docstring).
    deviation
        The largest relative deviation of the linear prediction from the nonlinear response.
    limited, out_of_range, failure
        As in :class:`NonlinearSimulation`.
    note
        One sentence for the report: why the step left the linear range (empty when it did not).
    time_s
        Wall-clock time of its simulation.
    """

    name: str
    left_linear_range: bool
    deviation: float
    limited: tuple[str, ...]
    out_of_range: tuple[str, ...]
    failure: str | None
    note: str
    time_s: float


@dataclass(frozen=True)
class NonlinearRow:
    """One row of the linear verdict measured again on the nonlinear responses.

    Attributes
    ----------
    requirement
        The requirement (the same object as the linear row's).
    name, loop, scenario, hard
        As in the linear row.
    linear
        The value measured on the linearization (SI).
    measured
        The value measured on the nonlinear responses (SI); None where the
        requirement is not measured on time responses.
    met
        The nonlinear verdict of the row; None where not applicable.
    margin
        Signed distance to the limit (SI, > 0 met); None where not applicable.
    detail
        Where the value was found, or why there is none.
    """

    requirement: Requirement = field(repr=False)
    name: str
    loop: str | None
    scenario: str | None
    hard: bool
    linear: float
    measured: float | None
    met: bool | None
    margin: float | None
    detail: str = ""

    @property
    def applicable(self) -> bool:
        """Whether the row is measured on the nonlinear responses."""
        return self.met is not None


@dataclass(frozen=True)
class NonlinearReport:
    """The design verified on the nonlinear equations.

    Attributes
    ----------
    rows
        One per row of the linear verdict, in its order (frequency-domain rows: not applicable).
    scenarios
        One per scenario: whether it left the linear range, and why.
    evaluation
        The nonlinear responses as an :class:`~pidsynth.constraints.base.Evaluation`
        (responses only: no frequency data).
    model
        The nonlinear model simulated.
    operating_point
        The equilibrium the deviations are taken from.
    loops
        The deployed loops as simulated (recurrences with the actuator limits in deviation variables).
    threshold
        :data:`LINEAR_RANGE`, the deviation above which a scenario left the linear range.
    time_s
        Wall-clock time of every simulation together.
    """

    rows: tuple[NonlinearRow, ...]
    scenarios: tuple[NonlinearScenario, ...]
    evaluation: Evaluation = field(repr=False)
    model: NonlinearModel = field(repr=False)
    operating_point: OperatingPoint = field(repr=False)
    loops: tuple[ExportLoop, ...] = field(repr=False)
    threshold: float = LINEAR_RANGE
    time_s: float = 0.0

    @property
    def met(self) -> bool:
        """Every hard requirement measured on the nonlinear responses is met."""
        return all(r.met for r in self.rows if r.hard and r.met is not None)

    @property
    def left_linear_range(self) -> tuple[str, ...]:
        """The scenarios whose step left the linear range."""
        return tuple(s.name for s in self.scenarios if s.left_linear_range)

    def failed(self) -> list[NonlinearRow]:
        """The rows not met on the nonlinear responses."""
        return [r for r in self.rows if r.met is False]

    def scenario(self, name: str) -> NonlinearScenario:
        """The scenario called ``name``; a KeyError when there is none."""
        for s in self.scenarios:
            if s.name == name:
                return s
        raise KeyError(f"no scenario named {name!r} in the nonlinear report")


# ---------------------------------------------------------------------- the deployed loops
def _identifier(name: str) -> str:
    """A loop name as an ExportLoop takes it (letters, digits and ``_``); the name is only a label here."""
    cleaned = "".join(ch if ch.isascii() and (ch.isalnum() or ch == "_") else "_" for ch in name)
    return cleaned or "loop"


def _control_step(problem: Problem) -> tuple[float, int]:
    """The controller's sample time and the fine points per sample, as the linear verifier uses them."""
    if problem.dt is not None:
        return problem.dt, problem.verification.oversample
    # a continuous design runs its Tustin recurrence on the verifier's fine grid
    return problem.step / problem.verification.oversample, 1


def runtime_loops(
    problem: Problem,
    model: NonlinearModel,
    point: OperatingPoint,
    gains: Sequence[PIDGains],
    *,
    rate_limit: float = math.inf,
    anti_windup: AntiWindup | str = AntiWindup.CLAMPING,
    tracking_time: float | None = None,
) -> tuple[ExportLoop, ...]:
    """The loops as deployed on the process: each recurrence with its actuator's range in deviation variables.

    Parameters
    ----------
    problem
        The problem the gains were designed for (its plant is the model's linearization).
    model, point
        The nonlinear model and the operating point of the linearization.
    gains
        One set of gains per loop.
    rate_limit, anti_windup, tracking_time
        The implementation features of the export (see
        :class:`~pidsynth.controller.runtime.ExportLoop`); the defaults are the
        export's (no rate limit, clamping).

    Returns
    -------
    tuple of ExportLoop
        One per loop, limited to ``[low - u0, high - u0]`` of its input's ``limits``.
    """
    _check_match(problem, model)
    ctrl_dt, _ = _control_step(problem)
    recs = design_recurrences(problem, list(gains), ctrl_dt)
    loops = []
    for lp, rec in zip(problem.loops, recs):
        low, high = model.input_limits[lp.input]
        u0 = point.inputs[lp.input]
        loops.append(
            ExportLoop(
                name=_identifier(lp.name),
                br=rec.br,
                by=rec.by,
                a=rec.a,
                dt=rec.dt,
                method=rec.method,
                u_min=low - u0,
                u_max=high - u0,
                rate_limit=rate_limit,
                anti_windup=AntiWindup(anti_windup),
                tracking_time=tracking_time,
                input_name=model.input_names[lp.input],
                output_name=model.output_names[lp.output],
                input_unit=model.input_units[lp.input].text,
                output_unit=model.output_units[lp.output].text,
            )
        )
    return tuple(loops)


def _check_match(problem: Problem, model: NonlinearModel) -> None:
    plant = problem.plant
    if plant.input_names != model.input_names or plant.output_names != model.output_names:
        raise NotApplicableError(
            f"the problem's plant (inputs {', '.join(plant.input_names)}; outputs {', '.join(plant.output_names)}) "
            f"is not the linearization of this model (inputs {', '.join(model.input_names)}; outputs "
            f"{', '.join(model.output_names)})"
        )


# ---------------------------------------------------------------------- the integrator
def _breakpoints(period: float, fine: int, input_delay: Sequence[float], output_delay: Sequence[float]) -> np.ndarray:
    """Offsets in ``[0, period)`` where a sample interval is split: fine grid, input changes, delayed readings."""
    h = period / fine
    raw = [j * h for j in range(fine)]
    raw += [tau % period for tau in input_delay]
    raw += [(j * h - tau) % period for tau in output_delay for j in range(fine)]
    tol = _MERGE * period
    out: list[float] = []
    for value in sorted(raw):
        if period - value <= tol:
            continue  # the end of one interval is the start of the next
        if not out or value - out[-1] > tol:
            out.append(value)
    return np.array(out)


def _point_index(offsets: np.ndarray, period: float, t: float) -> int:
    """The breakpoint index ``a * len(offsets) + s`` of time ``t`` (``a`` whole intervals, offset ``s``)."""
    a = math.floor(t / period + _MERGE)
    rest = t - a * period
    s = int(np.argmin(np.abs(offsets - rest)))
    if period - rest <= _MERGE * period:
        a, s = a + 1, 0
    return a * offsets.size + s


class _Interval:
    """RK4 over one sample interval with the input held on each piece, at any refinement level."""

    def __init__(self, model: NonlinearModel, offsets: np.ndarray, period: float) -> None:
        import casadi as ca

        self.model = model
        self.lengths = np.diff(np.append(offsets, period))
        self.parameters = np.asarray(model.parameter_values, dtype=float).reshape(-1, 1)
        self._functions: dict[int, Any] = {}
        # df/dx alone, at the model's parameters: asked once per sample interval, it should cost little
        x, u = ca.SX.sym("x", model.nstates), ca.SX.sym("u", model.ninputs)
        self._jacobian = ca.Function("df_dx", [x, u], [ca.jacobian(model.f(x, u, self._p()), x)])

    def _p(self) -> Any:
        import casadi as ca

        return ca.DM(self.parameters) if self.parameters.size else ca.DM(0, 1)

    def level(self, x: np.ndarray, u: np.ndarray) -> int | None:
        """The refinement level for the interval starting at ``(x, u)``; None when ``df/dx`` is not finite."""
        a = np.asarray(self._jacobian(x, u), dtype=float)
        if not np.all(np.isfinite(a)):
            return None
        radius = float(np.max(np.abs(np.linalg.eigvals(a)), initial=0.0)) if a.size else 0.0
        need = float(np.max(self.lengths)) * radius / ACCURACY
        return 0 if need <= 1.0 else math.ceil(math.log2(need))

    def __call__(self, level: int, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The state at the end of the interval and the outputs at the end of each piece (outputs x pieces)."""
        function = self._functions.get(level)
        if function is None:
            function = self._functions[level] = self._build(level)
        x_end, y = function(x, u)
        return np.asarray(x_end, dtype=float).ravel(), np.asarray(y, dtype=float)

    def _build(self, level: int) -> Any:
        import casadi as ca

        m, p = self.model, self._p()
        xs, us, hs = ca.SX.sym("x", m.nstates), ca.SX.sym("u", m.ninputs), ca.SX.sym("h")

        def rate(state: Any) -> Any:
            return m.f(state, us, p)

        k1 = rate(xs)
        k2 = rate(xs + hs / 2 * k1)
        k3 = rate(xs + hs / 2 * k2)
        k4 = rate(xs + hs * k3)
        rk4 = ca.Function("rk4", [xs, us, hs], [xs + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
        steps = 2**level
        # the repeated step as one node: the graph stays small however many steps a piece takes
        repeat = rk4.mapaccum("pieces", steps) if steps > 1 else rk4
        x = ca.MX.sym("x", m.nstates)
        u = ca.MX.sym("u", m.ninputs, self.lengths.size)
        state, outputs = x, []
        for s, length in enumerate(self.lengths):
            trajectory = repeat(state, u[:, s], float(length) / steps)
            state = trajectory[:, -1]
            outputs.append(m.h(state, u[:, s], p))
        function = ca.Function(f"interval_{level}", [x, u], [state, ca.horzcat(*outputs)])
        # a few steps run faster as one flat expression graph; many stay a loop (compact, quick to build)
        return function.expand() if steps <= 8 else function


def simulate_nonlinear(
    problem: Problem, model: NonlinearModel, point: OperatingPoint, loops: Sequence[ExportLoop]
) -> dict[str, NonlinearSimulation]:
    """Every scenario of ``problem`` on the nonlinear equations with ``loops`` in the loop.

    Parameters
    ----------
    problem
        The problem (scenarios, horizon, sample time, the verifier's oversampling).
    model, point
        The nonlinear model and the operating point the deviations are taken from.
    loops
        One runtime loop per problem loop (:func:`runtime_loops`), in the problem's order.

    Returns
    -------
    dict
        Scenario name -> :class:`NonlinearSimulation`, on the linear verifier's fine time grid.

    Raises
    ------
    NotApplicableError
        When the problem's plant is not the model's linearization, or the loops
        do not match the problem's loops or sample time.
    """
    _check_match(problem, model)
    period, fine = _control_step(problem)
    if len(loops) != len(problem.loops) or any(abs(lp.dt - period) > 1e-12 * period for lp in loops):
        raise NotApplicableError(
            f"expected {len(problem.loops)} runtime loops at the sample time {period:g} s, "
            f"found {len(loops)}; build them with runtime_loops"
        )
    m, p = model.ninputs, model.noutputs
    input_delay = model.input_delay or (0.0,) * m
    output_delay = model.output_delay or (0.0,) * p
    offsets = _breakpoints(period, fine, input_delay, output_delay)
    interval = _Interval(model, offsets, period)
    n_ctrl = math.ceil(problem.horizon / period) + 1
    geometry = _Geometry.of(offsets, period, fine, input_delay, output_delay)
    return {
        sc.name: _simulate(problem, model, point, loops, sc.name, interval, geometry, (period, n_ctrl, fine))
        for sc in problem.scenarios
    }


@dataclass(frozen=True)
class _Geometry:
    """Index arithmetic of the breakpoints, the same in every sample interval."""

    pieces: int
    shift: np.ndarray  # (pieces, inputs): which sample's command each input holds on each piece, relative to k
    lag: np.ndarray  # (outputs,): breakpoints between a sample and the reading it takes
    fine_points: np.ndarray  # (fine, outputs): breakpoint of each fine point's reading, in interval 0

    @classmethod
    def of(
        cls,
        offsets: np.ndarray,
        period: float,
        fine: int,
        input_delay: Sequence[float],
        output_delay: Sequence[float],
    ) -> _Geometry:
        shift = np.array([[math.floor((o - tau) / period + _MERGE) for tau in input_delay] for o in offsets], dtype=int)
        lag = np.array([-_point_index(offsets, period, -tau) for tau in output_delay], dtype=int)
        h = period / fine
        fine_points = np.array(
            [[_point_index(offsets, period, j * h - tau) for tau in output_delay] for j in range(fine)], dtype=int
        )
        return cls(offsets.size, shift.reshape(offsets.size, len(input_delay)), lag, fine_points)


def _simulate(
    problem: Problem,
    model: NonlinearModel,
    point: OperatingPoint,
    loops: Sequence[ExportLoop],
    name: str,
    interval: _Interval,
    geometry: _Geometry,
    grid: tuple[float, int, int],
) -> NonlinearSimulation:
    """One scenario; ``grid`` is the sample time, the number of samples and the fine points per sample."""
    started = time.perf_counter()
    period, n_ctrl, fine = grid
    sc = next(s for s in problem.scenarios if s.name == name)
    signals = problem.scenario_signals(sc)
    m, pieces = model.ninputs, geometry.pieces
    x = np.array(point.states, dtype=float)
    u0, y0 = np.array(point.inputs, dtype=float), np.array(point.outputs, dtype=float)
    bound = _DIVERGED * (1.0 + np.abs(x))
    # readings at every breakpoint: the start (equilibrium), then each interval's pieces as it is integrated
    readings = np.full((n_ctrl * pieces + 1, model.noutputs), np.nan)
    readings[0] = model.output(x, u0)
    commands = np.full((n_ctrl, m), np.nan)
    states = [ControllerState.zero(lp) for lp in loops]
    limited: dict[tuple[int, str], str] = {}
    out_of_range: dict[int, str] = {}
    failure, refinement = None, 0
    columns = np.arange(m)
    for k in range(n_ctrl):
        commands[k] = 0.0
        for i, (cfg, lp) in enumerate(zip(problem.loops, loops)):
            g = k * pieces - int(geometry.lag[cfg.output])
            measured = readings[g, cfg.output] - y0[cfg.output] if g >= 0 else 0.0
            previous = states[i].u
            step = step_controller(lp, states[i], float(signals.r[i]), float(measured))
            states[i] = step.state
            commands[k, cfg.input] = step.u
            _note_limit(limited, model, cfg.input, lp, step.u, previous, u0[cfg.input], k * period)
        if k == n_ctrl - 1:
            break
        held = k + geometry.shift
        started_yet = held >= 0
        values = commands[np.clip(held, 0, None), columns] + signals.d
        u = (u0 + np.where(started_yet, values, 0.0)).T
        level = interval.level(x, u[:, 0])
        if level is None or level > MAX_REFINEMENT:
            failure = _stiff(model, x, level, k * period)
            break
        refinement = max(refinement, level)
        x_new, y = interval(level, x, u)
        if not (np.all(np.isfinite(x_new)) and np.all(np.isfinite(y))):
            failure = (
                f"the equations are not finite after t = {k * period:.4g} s (a state left their domain, "
                f"e.g. a square root of a negative value): the closed loop left the model"
            )
            break
        if np.any(np.abs(x_new) > bound):
            failure = (
                f"the states diverge (beyond {_DIVERGED:.0e} times the operating point) at t = {(k + 1) * period:.4g} s"
            )
            break
        readings[k * pieces + 1 : (k + 1) * pieces + 1] = y.T
        x = x_new
        _note_range(out_of_range, model, x, (k + 1) * period)
    n_fine = (n_ctrl - 1) * fine + 1
    index = np.arange(n_fine)
    kk, jj = index // fine, index % fine
    y_log = np.empty((model.noutputs, n_fine))
    for out in range(model.noutputs):
        g = kk * pieces + geometry.fine_points[jj, out]
        # before the start the plant rests at the equilibrium: a deviation of zero
        y_log[out] = np.where(g >= 0, readings[np.clip(g, 0, None), out] - y0[out], 0.0)
    response = Response(sc, index * (period / fine), y_log, commands[kk].T.copy(), signals.target)
    return NonlinearSimulation(
        response,
        tuple(limited.values()),
        tuple(out_of_range.values()),
        failure,
        refinement,
        time.perf_counter() - started,
    )


def _stiff(model: NonlinearModel, x: np.ndarray, level: int | None, t: float) -> str:
    where = ", ".join(f"{n} = {v:.4g}" for n, v in zip(model.state_names, x))
    if level is None:
        return f"df/dx is not finite at t = {t:.4g} s ({where}): the closed loop left the equations' domain"
    return (
        f"the equations are too stiff for the fixed-step integrator at t = {t:.4g} s ({where}): more than "
        f"2^{MAX_REFINEMENT} RK4 steps per piece of a sample interval"
    )


def _note_limit(
    limited: dict[tuple[int, str], str],
    model: NonlinearModel,
    j: int,
    loop: ExportLoop,
    du: float,
    previous: float,
    u0: float,
    t: float,
) -> None:
    """Record the first time the command of input ``j`` reaches a limit or its rate limit."""
    unit = model.input_units[j].text
    label = f" {unit}" if unit else ""
    name = model.input_names[j]
    if math.isfinite(loop.u_max) and du >= loop.u_max and (j, "upper") not in limited:
        limited[(j, "upper")] = (
            f"{name} at its upper limit {u0 + loop.u_max:g}{label} (du = {du:.4g}) from t = {t:.4g} s"
        )
    if math.isfinite(loop.u_min) and du <= loop.u_min and (j, "lower") not in limited:
        limited[(j, "lower")] = (
            f"{name} at its lower limit {u0 + loop.u_min:g}{label} (du = {du:.4g}) from t = {t:.4g} s"
        )
    rate = loop.rate_limit * loop.dt
    if math.isfinite(rate) and abs(du - previous) >= rate * (1 - 1e-12) and (j, "rate") not in limited:
        limited[(j, "rate")] = f"{name} at its rate limit {loop.rate_limit:g}{label}/s from t = {t:.4g} s"


def _note_range(out_of_range: dict[int, str], model: NonlinearModel, x: np.ndarray, t: float) -> None:
    for i, (value, (low, high)) in enumerate(zip(x, model.state_limits)):
        if i not in out_of_range and not low <= value <= high:
            unit = model.state_units[i].text
            label = f" {unit}" if unit else ""
            where = f"[{low:g}, {high:g}]{label}"
            out_of_range[i] = f"{model.state_names[i]} = {value:.4g}{label} left its range {where} at t = {t:.4g} s"


# ---------------------------------------------------------------------- the verdict
def _deviation(problem: Problem, nonlinear: Response, linear: Response) -> float:
    """The largest ``|y_nonlinear - y_linear|``, per output relative to its step or linear peak, over the outputs."""
    worst = 0.0
    for out in range(problem.plant.noutputs):
        steps = [
            abs(sc.size)
            for sc in problem.scenarios
            if sc.kind is ScenarioKind.REFERENCE and problem.loops[sc.loop_index()].output == out
        ]
        peak = float(np.max(np.abs(linear.y[out]), initial=0.0))
        scale = max([peak, *steps])
        if scale == 0.0 or not math.isfinite(scale):
            continue
        gap = np.abs(nonlinear.y[out] - linear.y[out])
        worst = max(worst, float(np.max(gap, initial=0.0)) / scale if np.all(np.isfinite(gap)) else math.inf)
    return worst


def _scenario(name: str, sim: NonlinearSimulation, deviation: float, threshold: float) -> NonlinearScenario:
    reasons = []
    if sim.failure is not None:
        reasons.append(sim.failure)
    reasons += list(sim.limited)
    reasons += list(sim.out_of_range)
    if deviation > threshold and sim.failure is None:
        reasons.append(
            f"the linear prediction deviates by up to {100 * deviation:.3g} % of the step "
            f"(threshold {100 * threshold:.3g} %)"
        )
    note = ("the step left the linear range: " + "; ".join(reasons)) if reasons else ""
    return NonlinearScenario(
        name, bool(reasons), deviation, sim.limited, sim.out_of_range, sim.failure, note, sim.time_s
    )


def _measure(row: NonlinearRow, problem: Problem, evaluation: Evaluation, sim: NonlinearSimulation) -> NonlinearRow:
    """``row`` measured on the nonlinear responses (not met, without a value, when the simulation failed)."""
    if sim.failure is not None:
        return replace(row, measured=math.nan, met=False, margin=-math.inf, detail=sim.failure)
    names = [lp.name for lp in problem.loops]
    inst = Instance(names.index(row.loop) if row.loop is not None else None, row.scenario)
    req = row.requirement
    with np.errstate(all="ignore"):
        found = req.measure(evaluation, inst)
    violation = req.violation(found.value)
    # the linear verifier's tolerance, so that a row at its limit reads alike on both models
    tolerance = problem.verification.tolerance * 1e-3 * max(1.0, abs(req.limit))
    return replace(row, measured=found.value, met=bool(violation <= tolerance), margin=-violation, detail=found.detail)


def verify_nonlinear(
    problem: Problem,
    model: NonlinearModel,
    point: OperatingPoint,
    gains: Sequence[PIDGains],
    verdict: Verdict,
    linear: Evaluation | None = None,
    *,
    threshold: float = LINEAR_RANGE,
    rate_limit: float = math.inf,
    anti_windup: AntiWindup | str = AntiWindup.CLAMPING,
    tracking_time: float | None = None,
) -> NonlinearReport:
    """Every row of ``verdict`` measured again on the nonlinear closed loop (time-domain rows only).

    Parameters
    ----------
    problem
        The problem the gains were designed for (its plant is the linearization of ``model`` at ``point``).
    model, point
        The nonlinear model and its operating point.
    gains
        The design.
    verdict
        Its linear verdict: the rows to measure again, in their order.
    linear
        The linear evaluation of the design, for the linear prediction (None: simulated here).
    threshold
        The relative deviation above which a scenario left the linear range.
    rate_limit, anti_windup, tracking_time
        The deployed loops' implementation features (see :func:`runtime_loops`).

    Returns
    -------
    NonlinearReport
        The rows, the scenarios, the responses and the simulation time.
    """
    started = time.perf_counter()
    loops = runtime_loops(
        problem, model, point, gains, rate_limit=rate_limit, anti_windup=anti_windup, tracking_time=tracking_time
    )
    sims = simulate_nonlinear(problem, model, point, loops)
    if linear is not None:
        predicted = linear.responses
    else:
        predicted = simulate_scenarios(problem, list(gains), oversample=problem.verification.oversample)
    evaluation = Evaluation(
        problem=problem,
        responses={name: sim.response for name, sim in sims.items()},
        omega=np.empty(0),
        sensitivity=np.empty((len(problem.loops), 0)),
    )
    scenarios = tuple(
        _scenario(name, sim, _deviation(problem, sim.response, predicted[name]), threshold)
        for name, sim in sims.items()
    )
    rows = []
    for r in verdict.requirements:
        row = NonlinearRow(r.requirement, r.name, r.loop, r.scenario, r.hard, r.measured, None, None, None, LINEAR_ONLY)
        if r.scenario is not None and r.scenario in sims:
            row = _measure(row, problem, evaluation, sims[r.scenario])
        rows.append(row)
    elapsed = time.perf_counter() - started
    return NonlinearReport(tuple(rows), scenarios, evaluation, model, point, loops, threshold, elapsed)
