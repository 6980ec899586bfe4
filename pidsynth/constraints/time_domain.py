"""Time-domain requirements, measured on the scenarios' step responses."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from pidsynth.analysis.step import step_info
from pidsynth.constraints.base import (
    BACKOFF,
    Evaluation,
    Instance,
    Measurement,
    Requirement,
    Response,
)
from pidsynth.problem import Problem, Scenario

__all__ = ["Coupling", "Overshoot", "PeakControl", "RiseTime", "SettlingTime", "SteadyStateError", "input_scales"]


def _ref(problem: Problem, inst: Instance) -> tuple[Scenario, int, float]:
    sc = next(s for s in problem.scenarios if s.name == inst.scenario)
    loop = problem.loops[inst.loop_index()]
    return sc, loop.output, sc.size


def _normalized(resp: Response, output: int, size: float) -> np.ndarray:
    return resp.y[output] / size


#: The relaxed rows of a time limit ``T`` hold ``s_k v_k - ONSET_MARGIN (1 - s_k) <= 0``: with the onset
#: ``s_k`` at 0 (a sample before ``T``) a row is strictly inside its limit, never degenerate at zero.
#: (A margin and an onset of a few samples smooth the corner where a sample leaves the limit's reach; with
#: 1e-3 and one sample IPOPT did not converge on the stage's compromise in 300 iterations, with 0.02 and
#: five it takes about 200, to the same compromise from either of its best starts.)
ONSET_MARGIN = 0.02
#: ... and ``s_k`` rises from 0 to 1 over this many samples before ``T``
ONSET_SAMPLES = 5.0


def _onset(sym: Any, k0: int, limit: Any) -> Any:
    """The weight of each sample from ``k0`` on in a time-limit row: 0 before the onset, 1 from ``limit`` on.

    A C1 smooth step (``3 u^2 - 2 u^3`` over :data:`ONSET_SAMPLES` samples), so the rows are
    smooth in a limit that is a decision variable; at the spec's limit every
    sample from ``k0 = ceil(limit / step)`` on has weight 1 (the hard rows).
    """
    import casadi as ca

    t = ca.DM(np.arange(k0, sym.samples) * sym.step)
    u = ca.fmin(ca.fmax((t - limit) / (ONSET_SAMPLES * sym.step) + 1.0, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


def _from_onset(weight: Any, rows: Any) -> Any:
    """Rows ``v <= 0`` that apply with ``weight`` in [0, 1] (see :data:`ONSET_MARGIN`)."""
    return weight * rows - ONSET_MARGIN * (1.0 - weight)


class _TimeLimit:
    """The relaxation scale and bound shared by the requirements whose limit is a time."""

    def relaxation_floor(self, problem: Problem) -> float:
        """One simulation step."""
        return problem.step

    def relaxation_bound(self, problem: Problem) -> float:
        """The last sample of the horizon: the relaxed limit still asks for the property within it."""
        return (problem.samples - 1) * problem.step


# ---------------------------------------------------------------------- time domain
@dataclass(frozen=True)
class Overshoot(Requirement):
    """Peak above the reference, as a fraction of the step (displayed in %)."""

    kind: ClassVar[str] = "overshoot"
    unit: ClassVar[str] = "%"
    display_scale: ClassVar[float] = 100.0
    relaxable: ClassVar[bool] = True

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Peak of the normalized step response above 1, and when it occurs."""
        sc, out, size = _ref(ev.problem, inst)
        yn = _normalized(ev.responses[sc.name], out, size)
        k = int(np.argmax(yn))
        return Measurement(max(0.0, float(yn[k] - 1.0)), f"peak at t = {ev.responses[sc.name].t[k]:.4g} s")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """Every sample of the normalized step stays below ``1 + limit`` (backed off)."""
        sc, out, size = _ref(sym.problem, inst)
        return sym.y[sc.name][out, :].T / size - (1.0 + self.limit * (1 - BACKOFF))

    def relaxed_constraints(self, sym: Any, inst: Instance, limit: Any) -> Any:
        """The rows of :meth:`constraints` below ``1 + limit`` (backed off)."""
        sc, out, size = _ref(sym.problem, inst)
        return sym.y[sc.name][out, :].T / size - (1.0 + limit * (1 - BACKOFF))

    def relaxation_floor(self, problem: Problem) -> float:
        """One % point: a move of a limit of 0 % still has a unit."""
        return 0.01

    def relaxation_bound(self, problem: Problem) -> float:
        """100 % overshoot (or twice the limit, if larger)."""
        return max(1.0, 2.0 * self.limit)


@dataclass(frozen=True)
class RiseTime(_TimeLimit, Requirement):
    """Time from ``levels[0]`` to ``levels[1]`` of the step (s).

    The NLP form is sufficient, not exact: the output stays above the upper
    level from the limit on.
    """

    levels: tuple[float, float] = (0.1, 0.9)
    kind: ClassVar[str] = "rise_time"
    unit: ClassVar[str] = "s"
    relaxable: ClassVar[bool] = True

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Time from the lower to the upper level of the normalized step (inf if never reached)."""
        sc, out, size = _ref(ev.problem, inst)
        resp = ev.responses[sc.name]
        info = step_info(resp.t, _normalized(resp, out, 1.0) / size, final_value=1.0, rise_levels=self.levels)
        value = float(info.rise_time) if info.rise_time is not None else math.inf
        return Measurement(value if math.isfinite(value) else math.inf, "")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """From the limit on, every sample stays above the upper level (sufficient, not exact)."""
        sc, out, size = _ref(sym.problem, inst)
        k0 = math.ceil(self.limit / sym.step - 1e-9)
        if k0 >= sym.samples:
            return None
        return self.levels[1] - sym.y[sc.name][out, k0:].T / size

    def relaxed_constraints(self, sym: Any, inst: Instance, limit: Any) -> Any:
        """The rows of :meth:`constraints` from ``limit`` on (``limit`` at least the spec's), smoothly."""
        sc, out, size = _ref(sym.problem, inst)
        k0 = math.ceil(self.limit / sym.step - 1e-9)
        if k0 >= sym.samples:
            return None
        return _from_onset(_onset(sym, k0, limit), self.levels[1] - sym.y[sc.name][out, k0:].T / size)


@dataclass(frozen=True)
class SettlingTime(_TimeLimit, Requirement):
    """Time after which the output stays within ``band`` of the reference (s)."""

    band: float = 0.02
    kind: ClassVar[str] = "settling_time"
    unit: ClassVar[str] = "s"
    relaxable: ClassVar[bool] = True

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Last time the step leaves the band (inf if it is not settled before the horizon ends)."""
        sc, out, size = _ref(ev.problem, inst)
        resp = ev.responses[sc.name]
        info = step_info(resp.t, resp.y[out] / size, final_value=1.0, settling_band=self.band)
        value = info.settling_time
        if value is None or not math.isfinite(value):
            return Measurement(math.inf, "not settled within the horizon")
        # settled at the very end of the horizon means not settled at all
        if value >= resp.t[-1] - 1e-12:
            return Measurement(math.inf, "not settled within the horizon")
        return Measurement(float(value), f"band {self.band * 100:g} %")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """From the limit on, every sample of the normalized step stays inside the band (backed off)."""
        import casadi as ca

        sc, out, size = _ref(sym.problem, inst)
        k0 = math.ceil(self.limit / sym.step - 1e-9)
        if k0 >= sym.samples:
            return None
        yn = sym.y[sc.name][out, k0:].T / size
        band = self.band * (1 - BACKOFF)
        return ca.vertcat(yn - 1.0 - band, 1.0 - band - yn)

    def relaxed_constraints(self, sym: Any, inst: Instance, limit: Any) -> Any:
        """The rows of :meth:`constraints` from ``limit`` on (``limit`` at least the spec's), smoothly."""
        import casadi as ca

        sc, out, size = _ref(sym.problem, inst)
        k0 = math.ceil(self.limit / sym.step - 1e-9)
        if k0 >= sym.samples:
            return None
        yn = sym.y[sc.name][out, k0:].T / size
        band = self.band * (1 - BACKOFF)
        weight = _onset(sym, k0, limit)
        return ca.vertcat(_from_onset(weight, yn - 1.0 - band), _from_onset(weight, 1.0 - band - yn))

    def describe_limit(self) -> str:
        """The limit with its band, e.g. ``<= 0.05 s (2 % band)``."""
        return f"<= {self.limit:.4g} s ({self.band * 100:g} % band)"


@dataclass(frozen=True)
class SteadyStateError(Requirement):
    """Error at the end of the horizon relative to the loop's step size (displayed in %)."""

    kind: ClassVar[str] = "steady_state_error"
    unit: ClassVar[str] = "%"
    display_scale: ClassVar[float] = 100.0

    def instances(self, problem: Problem) -> list[Instance]:
        """The loop's own step scenarios and every load scenario (or the scenarios named)."""
        out = []
        for i in self.loop_indices(problem):
            for sc in problem.scenarios:
                natural = sc.disturbs_input or sc.loop == i
                if self._scenario_ok(sc) and (natural or self.scenarios is not None):
                    out.append(Instance(i, sc.name))
        return out

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Error at the last sample, relative to the loop's reference step size."""
        resp = ev.responses[inst.scenario_name()]
        loop = inst.loop_index()
        out = ev.problem.loops[loop].output
        scale = ev.problem.reference_size(loop)
        return Measurement(abs(float(resp.y[out, -1] - resp.target[out])) / scale, f"at t = {resp.t[-1]:.4g} s")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """The relative error at the last sample lies within ``±limit``."""
        import casadi as ca

        out = sym.problem.loops[inst.loop].output
        scale = sym.problem.reference_size(inst.loop)
        err = (sym.y[inst.scenario][out, -1] - sym.target[inst.scenario][out]) / scale
        return ca.vertcat(err - self.limit, -err - self.limit)


@dataclass(frozen=True)
class PeakControl(Requirement):
    """Peak ``|u|`` of a loop's actuator over the scenarios (plant-input units, e.g. A)."""

    kind: ClassVar[str] = "peak_control"
    unit: ClassVar[str] = ""

    def instances(self, problem: Problem) -> list[Instance]:
        """Every scenario the requirement applies to, for each of its loops."""
        return [
            Instance(i, sc.name)
            for i in self.loop_indices(problem)
            for sc in problem.scenarios
            if self._scenario_ok(sc)
        ]

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Largest actuator magnitude of the loop's input over the scenario."""
        resp = ev.responses[inst.scenario_name()]
        inp = ev.problem.loops[inst.loop_index()].input
        k = int(np.argmax(np.abs(resp.u[inp])))
        return Measurement(
            float(abs(resp.u[inp, k])), f"input {ev.problem.plant.input_names[inp]} at t = {resp.t[k]:.4g} s"
        )

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """Every sample of the loop's input lies within ``±limit`` (backed off)."""
        import casadi as ca

        inp = sym.problem.loops[inst.loop].input
        un = sym.u[inst.scenario][inp, :].T / (self.limit * (1 - BACKOFF))
        return ca.vertcat(un - 1.0, -un - 1.0)

    def describe_limit(self) -> str:
        """The limit in the actuator's units, e.g. ``<= 2``."""
        return f"<= {self.limit:.4g}"


@dataclass(frozen=True)
class Coupling(Requirement):
    """Peak excursion of the other loops' outputs when one loop steps.

    Each output j is normalized by its own loop's reference step size, so
    axes in different units compare as fractions of their own steps
    (displayed in %).
    """

    kind: ClassVar[str] = "coupling"
    unit: ClassVar[str] = "%"
    display_scale: ClassVar[float] = 100.0

    def _others(self, problem: Problem, loop: int) -> list[tuple[int, float]]:
        return [(lp.output, problem.reference_size(j)) for j, lp in enumerate(problem.loops) if j != loop]

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Largest excursion of any other loop's output, relative to that loop's step size."""
        resp = ev.responses[inst.scenario_name()]
        best, detail = 0.0, "no other loop"
        for out, scale in self._others(ev.problem, inst.loop_index()):
            value = float(np.max(np.abs(resp.y[out]))) / scale
            if value >= best:
                best, detail = value, f"on {ev.problem.plant.output_names[out]}"
        return Measurement(best, detail)

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """Every sample of every other loop's normalized output lies within ``±limit`` (backed off)."""
        import casadi as ca

        blocks = []
        for out, scale in self._others(sym.problem, inst.loop_index()):
            yn = sym.y[inst.scenario][out, :].T / scale
            c = self.limit * (1 - BACKOFF)
            blocks += [yn - c, -yn - c]
        return ca.vertcat(*blocks) if blocks else None


def input_scales(problem: Problem) -> np.ndarray:
    """Per plant input: the peak-control limit of its loop (1 where none is given).

    The one scale of actuator signals, shared by the effort objective (NLP and
    verifier) and the input-side MIMO sensitivity.
    """
    scale = np.ones(problem.plant.ninputs)
    for req in problem.requirements:
        if isinstance(req, PeakControl):
            for i in req.loop_indices(problem):
                scale[problem.loops[i].input] = req.limit
    return scale
