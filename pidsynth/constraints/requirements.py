"""Requirements: one definition shared by the NLP, the verifier, reports and tests.

Each requirement class holds its limit and knows

* :meth:`Requirement.instances` — the (loop, scenario) pairs it applies to;
* :meth:`Requirement.measure` — the numeric value from an :class:`Evaluation`
  (dense, fine-step data for verification; the NLP's own samples for the
  solver's claim);
* :meth:`Requirement.violation` — how far the measured value is beyond the
  limit (> 0 violated, <= 0 met with that margin), in the requirement's unit;
* :meth:`Requirement.constraints` — the smooth, pointwise symbolic form for the
  NLP (every entry must be <= 0; no max() inside the NLP).

Time-domain forms are sampled at the controller's samples; frequency-domain
forms are disk conditions ``|1 + L_i(jw_k)| >= r`` on a grid, which imply
the margin (GM >= 1/(1-r), PM >= 2 asin(r/2), Ms <= 1/r). The verifier then
measures the actual values.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from pidsynth.synthesis.problem import Problem, Scenario, ScenarioKind

#: Time-domain limits are tightened by this fraction in the NLP: it sees the
#: samples only, the verifier also the intersample response (and the report
#: shows both), so a constraint active at the samples still holds in between.
BACKOFF = 0.02
#: Frequency-domain disks are widened by this fraction: the NLP sees its grid,
#: the verifier a dense grid with refinement between its points.
BACKOFF_FREQUENCY = 1e-3
#: Phase-margin rows hold the phase condition in full where CROSSOVER_BAND[0] <= |L| <= CROSSOVER_BAND[1],
#: around the gain crossover (the condition is exact at |L| = 1). The band reaches below 1 so that the
#: grid point just past the crossover is in it however far |L| falls between two grid points (up to
#: 10 %); further below 1 the condition would be stricter than the phase margin itself.
CROSSOVER_BAND = (0.9, 1.3)
#: ... and fade out over these widths below and above it (no restriction beyond |L| <= 0.7 or >= 1.8).
CROSSOVER_FADE = (0.2, 0.5)


# ---------------------------------------------------------------------- evaluation data
@dataclass(frozen=True)
class Response:
    """One scenario's closed-loop response.

    ``y`` has shape (outputs, N) in output units, ``u`` (inputs, N) the
    controller outputs (actuator commands), ``target`` the reference per output.
    """

    scenario: Scenario
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    target: np.ndarray


@dataclass(frozen=True)
class Evaluation:
    """Everything a requirement may measure, for one set of gains.

    Attributes
    ----------
    responses
        Scenario name -> :class:`Response`.
    omega
        Frequency grid (rad/s) of ``sensitivity``.
    sensitivity
        ``S_ii`` of each loop with the other loops closed, shape (loops, len(omega)).
    loop_gain
        Optional callable ``(loop, omega) -> L_i(j omega)`` for exact margin
        refinement; ``None`` means measure on the grid only.
    poles
        Closed-loop poles of the full MIMO loop (z-plane if ``dt`` else s-plane).
    dt
        Sample time of the poles (None: continuous).
    mimo
        Optional callable ``omega -> (G_l, C)``: the paired plant ``G_l[i, j] = G[out_i, in_j]``
        (loops x loops x len(omega)) and the controllers ``C_i`` (loops x len(omega)) as the loop
        sees them (sampled: exact ZOH), for MIMO requirements; ``None`` when not available.
    """

    problem: Problem
    responses: dict[str, Response]
    omega: np.ndarray
    sensitivity: np.ndarray
    loop_gain: Callable[[int, np.ndarray], np.ndarray] | None = None
    poles: np.ndarray | None = None
    dt: float | None = None
    mimo: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    cache: dict = field(default_factory=dict, repr=False, compare=False)


@dataclass(frozen=True)
class Measurement:
    """A measured value with a short explanation (which output, which time)."""

    value: float
    detail: str = ""


@dataclass(frozen=True)
class Instance:
    """Where a requirement applies: a loop (or None for all) and a scenario (or None)."""

    loop: int | None
    scenario: str | None


# ---------------------------------------------------------------------- base class
@dataclass(frozen=True)
class Requirement(ABC):
    """A limit on one property of the closed loop.

    Parameters
    ----------
    limit
        In the requirement's SI unit (fractions for percentages, rad for angles).
    loops
        Loop indices it applies to (None: all loops).
    scenarios
        Scenario names it applies to (None: the natural ones).
    hard
        Hard constraint (True) or weighted soft term.
    weight
        Weight of the soft term.
    """

    limit: float
    loops: tuple[int, ...] | None = None
    scenarios: tuple[str, ...] | None = None
    hard: bool = True
    weight: float = 1.0

    kind: ClassVar[str] = ""
    unit: ClassVar[str] = ""
    display_scale: ClassVar[float] = 1.0  # SI -> display unit
    upper: ClassVar[bool] = True  # measured <= limit (True) or measured >= limit
    needs_mimo: ClassVar[bool] = False  # measured from Evaluation.mimo (the NLP's claim has none)

    def __post_init__(self) -> None:
        if not isinstance(self.limit, (int, float)) or math.isnan(self.limit):
            raise ValueError(f"{self.kind}: the limit must be a number, found {self.limit!r}")

    # -- where it applies
    def loop_indices(self, problem: Problem) -> tuple[int, ...]:
        return self.loops if self.loops is not None else tuple(range(len(problem.loops)))

    def _scenario_ok(self, sc: Scenario) -> bool:
        return self.scenarios is None or sc.name in self.scenarios

    def instances(self, problem: Problem) -> list[Instance]:
        """Reference scenarios of each loop (time-domain default)."""
        out = []
        for i in self.loop_indices(problem):
            for sc in problem.scenarios:
                if sc.kind is ScenarioKind.REFERENCE and sc.loop == i and self._scenario_ok(sc):
                    out.append(Instance(i, sc.name))
        return out

    # -- numbers
    @abstractmethod
    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """The measured value (SI) at an instance."""

    def violation(self, measured: float) -> float:
        """> 0: violated by that much; <= 0: met with that margin (SI units)."""
        if math.isnan(measured):
            return math.inf
        return measured - self.limit if self.upper else self.limit - measured

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """Symbolic entries that must all be <= 0 (CasADi SX column); None if verified only."""
        return None

    # -- display
    def to_display(self, value: float | None) -> float | None:
        if value is None:
            return None
        return value * self.display_scale

    @property
    def label(self) -> str:
        return self.kind

    def describe_limit(self) -> str:
        op = "<=" if self.upper else ">="
        return f"{op} {self.to_display(self.limit):.4g} {self.unit}".strip()


def _ref(problem: Problem, inst: Instance) -> tuple[Scenario, int, float]:
    sc = next(s for s in problem.scenarios if s.name == inst.scenario)
    loop = problem.loops[inst.loop]
    return sc, loop.output, sc.size


def _normalized(resp: Response, output: int, size: float) -> np.ndarray:
    return resp.y[output] / size


# ---------------------------------------------------------------------- time domain
@dataclass(frozen=True)
class Overshoot(Requirement):
    """Peak above the reference, as a fraction of the step (displayed in %)."""

    kind: ClassVar[str] = "overshoot"
    unit: ClassVar[str] = "%"
    display_scale: ClassVar[float] = 100.0

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        sc, out, size = _ref(ev.problem, inst)
        yn = _normalized(ev.responses[sc.name], out, size)
        k = int(np.argmax(yn))
        return Measurement(max(0.0, float(yn[k] - 1.0)), f"peak at t = {ev.responses[sc.name].t[k]:.4g} s")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        sc, out, size = _ref(sym.problem, inst)
        return sym.y[sc.name][out, :].T / size - (1.0 + self.limit * (1 - BACKOFF))


@dataclass(frozen=True)
class RiseTime(Requirement):
    """Time from ``levels[0]`` to ``levels[1]`` of the step (s).

    The NLP form is sufficient, not exact: the output stays above the upper
    level from the limit on.
    """

    levels: tuple[float, float] = (0.1, 0.9)
    kind: ClassVar[str] = "rise_time"
    unit: ClassVar[str] = "s"

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        from pidsynth.constraints.step import step_info

        sc, out, size = _ref(ev.problem, inst)
        resp = ev.responses[sc.name]
        info = step_info(resp.t, _normalized(resp, out, 1.0) / size, final_value=1.0, rise_levels=self.levels)
        value = float(info.rise_time) if info.rise_time is not None else math.inf
        return Measurement(value if math.isfinite(value) else math.inf, "")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        sc, out, size = _ref(sym.problem, inst)
        k0 = int(math.ceil(self.limit / sym.step - 1e-9))
        if k0 >= sym.samples:
            return None
        return self.levels[1] - sym.y[sc.name][out, k0:].T / size


@dataclass(frozen=True)
class SettlingTime(Requirement):
    """Time after which the output stays within ``band`` of the reference (s)."""

    band: float = 0.02
    kind: ClassVar[str] = "settling_time"
    unit: ClassVar[str] = "s"

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        from pidsynth.constraints.step import step_info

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
        import casadi as ca

        sc, out, size = _ref(sym.problem, inst)
        k0 = int(math.ceil(self.limit / sym.step - 1e-9))
        if k0 >= sym.samples:
            return None
        yn = sym.y[sc.name][out, k0:].T / size
        band = self.band * (1 - BACKOFF)
        return ca.vertcat(yn - 1.0 - band, 1.0 - band - yn)

    def describe_limit(self) -> str:
        return f"<= {self.limit:.4g} s ({self.band * 100:g} % band)"


@dataclass(frozen=True)
class SteadyStateError(Requirement):
    """Error at the end of the horizon relative to the loop's step size (displayed in %)."""

    kind: ClassVar[str] = "steady_state_error"
    unit: ClassVar[str] = "%"
    display_scale: ClassVar[float] = 100.0

    def instances(self, problem: Problem) -> list[Instance]:
        out = []
        for i in self.loop_indices(problem):
            for sc in problem.scenarios:
                natural = sc.kind is ScenarioKind.LOAD or sc.loop == i
                if self._scenario_ok(sc) and (natural or self.scenarios is not None):
                    out.append(Instance(i, sc.name))
        return out

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        resp = ev.responses[inst.scenario]
        out = ev.problem.loops[inst.loop].output
        scale = ev.problem.reference_size(inst.loop)
        return Measurement(abs(float(resp.y[out, -1] - resp.target[out])) / scale, f"at t = {resp.t[-1]:.4g} s")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        import casadi as ca

        out = sym.problem.loops[inst.loop].output
        scale = sym.problem.reference_size(inst.loop)
        err = (sym.y[inst.scenario][out, -1] - sym.target[inst.scenario][out]) / scale
        return ca.vertcat(err - self.limit, -err - self.limit)


@dataclass(frozen=True)
class PeakControl(Requirement):
    """Peak |u| of a loop's actuator over the scenarios (plant-input units, e.g. A)."""

    kind: ClassVar[str] = "peak_control"
    unit: ClassVar[str] = ""

    def instances(self, problem: Problem) -> list[Instance]:
        return [Instance(i, sc.name) for i in self.loop_indices(problem) for sc in problem.scenarios if self._scenario_ok(sc)]

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        resp = ev.responses[inst.scenario]
        inp = ev.problem.loops[inst.loop].input
        k = int(np.argmax(np.abs(resp.u[inp])))
        return Measurement(float(abs(resp.u[inp, k])), f"input {ev.problem.plant.input_names[inp]} at t = {resp.t[k]:.4g} s")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        import casadi as ca

        inp = sym.problem.loops[inst.loop].input
        un = sym.u[inst.scenario][inp, :].T / (self.limit * (1 - BACKOFF))
        return ca.vertcat(un - 1.0, -un - 1.0)

    def describe_limit(self) -> str:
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
        resp = ev.responses[inst.scenario]
        best, detail = 0.0, "no other loop"
        for out, scale in self._others(ev.problem, inst.loop):
            value = float(np.max(np.abs(resp.y[out]))) / scale
            if value >= best:
                best, detail = value, f"on {ev.problem.plant.output_names[out]}"
        return Measurement(best, detail)

    def constraints(self, sym: Any, inst: Instance) -> Any:
        import casadi as ca

        blocks = []
        for out, scale in self._others(sym.problem, inst.loop):
            yn = sym.y[inst.scenario][out, :].T / scale
            c = self.limit * (1 - BACKOFF)
            blocks += [yn - c, -yn - c]
        return ca.vertcat(*blocks) if blocks else None


# ---------------------------------------------------------------------- frequency domain
@dataclass(frozen=True)
class _FrequencyRequirement(Requirement):
    def instances(self, problem: Problem) -> list[Instance]:
        return [Instance(i, None) for i in self.loop_indices(problem)]

    def _margins(self, ev: Evaluation, loop: int) -> Any:
        from pidsynth.constraints.margins import LoopResponse, stability_margins

        if ev.loop_gain is None:
            return None
        if ("margins", loop) in ev.cache:
            return ev.cache[("margins", loop)]
        w = ev.omega
        lo, hi = float(w[0]), float(w[-1])
        response = LoopResponse(evaluate=lambda omega: ev.loop_gain(loop, omega), dt=ev.dt, omega_range=(lo, hi))
        margins = stability_margins(response, points=max(2000, w.size))
        ev.cache[("margins", loop)] = margins
        return margins

    def radius(self) -> float:
        """Disk radius r around -1 that the Nyquist curve must avoid."""
        raise TypeError

    #: the field of :class:`~pidsynth.constraints.margins.StabilityMargins` with the frequency where the value is measured
    measured_at: ClassVar[str] = ""

    def measured_frequency(self, ev: Evaluation, loop: int) -> float | None:
        """The frequency (rad/s) where the verified value of ``loop`` is measured, or None.

        A phase margin is measured at the gain crossover and a gain margin at the
        phase crossover, neither of them in general near the sensitivity peak.
        """
        margins = self._margins(ev, loop) if self.measured_at else None
        w = getattr(margins, self.measured_at, None) if margins is not None else None
        return float(w) if w is not None and math.isfinite(w) and w > 0 else None

    def constraints(self, sym: Any, inst: Instance) -> Any:
        r = self.radius() * (1 + BACKOFF_FREQUENCY)
        return (sym.s_re[inst.loop] ** 2 + sym.s_im[inst.loop] ** 2) * r**2 - 1.0

    def claimed_from_grid(self, ev: Evaluation, loop: int) -> float:
        """The value implied by the disk condition on the grid (the solver's claim)."""
        s = ev.sensitivity[loop]
        mask = self.crossover_mask(s)
        if not np.any(mask):
            return self.from_radius(math.inf)
        rmin = float(np.min(1.0 / np.abs(s[mask])))
        return self.from_radius(rmin)

    def crossover_mask(self, s: np.ndarray) -> np.ndarray:
        """Grid points where this margin's disk applies (all, unless a margin says otherwise)."""
        return np.ones(s.shape, dtype=bool)

    def from_radius(self, r: float) -> float:
        raise TypeError


@dataclass(frozen=True)
class GainMargin(_FrequencyRequirement):
    """Gain margin of each loop with the other loops closed (absolute; displayed in dB)."""

    kind: ClassVar[str] = "gain_margin"
    unit: ClassVar[str] = "dB"
    measured_at: ClassVar[str] = "wcg"
    upper: ClassVar[bool] = False

    def to_display(self, value: float | None) -> float | None:
        if value is None:
            return None
        return 20 * math.log10(value) if value > 0 and math.isfinite(value) else (math.inf if value == math.inf else -math.inf)

    def radius(self) -> float:
        return 1.0 - 1.0 / self.limit

    def crossover_mask(self, s: np.ndarray) -> np.ndarray:
        """Near the phase crossover inside the unit circle, where the NLP applies the GM disk."""
        with np.errstate(divide="ignore", invalid="ignore"):
            L = 1.0 / s - 1.0
        return (np.abs(L) < 1.0) & (L.real < 0) & (np.abs(L.imag) < np.abs(L.real))

    def from_radius(self, r: float) -> float:
        return math.inf if r >= 1 else 1.0 / (1.0 - r)

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        m = self._margins(ev, inst.loop)
        if m is None:
            return Measurement(self.claimed_from_grid(ev, inst.loop), "lower bound from the disk condition")
        return Measurement(float(m.gm), f"at {m.wcg:.4g} rad/s" if m.wcg and math.isfinite(m.wcg) else "no phase crossover")

@dataclass(frozen=True)
class PhaseMargin(_FrequencyRequirement):
    """Phase margin of each loop with the other loops closed (rad; displayed in deg)."""

    kind: ClassVar[str] = "phase_margin"
    unit: ClassVar[str] = "deg"
    measured_at: ClassVar[str] = "wcp"
    display_scale: ClassVar[float] = 180.0 / math.pi
    upper: ClassVar[bool] = False

    def radius(self) -> float:
        return 2.0 * math.sin(self.limit / 2.0)

    def crossover_mask(self, s: np.ndarray) -> np.ndarray:
        """Near the gain crossover (``CROSSOVER_BAND``), where the NLP holds the phase condition in full."""
        with np.errstate(divide="ignore", invalid="ignore"):
            mag = np.abs(1.0 / s - 1.0)
        return (mag > CROSSOVER_BAND[0]) & (mag < CROSSOVER_BAND[1])

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """Near the crossover, the phase of L stays ``limit`` away from -180 deg: ``-Re L <= cos(limit) |L|``.

        The condition is exact at ``|L| = 1`` and held in full on ``CROSSOVER_BAND``.
        Outside it the row is relaxed by ``(1 - cos(limit)) |L| f(|L|)``, where
        ``f`` grows as the squared distance from the band over ``CROSSOVER_FADE``;
        since ``-Re L - cos(limit) |L| <= (1 - cos(limit)) |L|`` always, the row
        restricts nothing once ``f >= 1``. Every grid point has its row, a
        continuously differentiable function of the gains: no row switches on
        or off as the crossover moves.
        """
        import casadi as ca

        a, b = sym.s_re[inst.loop], sym.s_im[inst.loop]
        d = a**2 + b**2
        l_re, l_im = a / d - 1.0, -b / d
        c = math.cos(min(self.limit * (1 + BACKOFF_FREQUENCY), math.pi))
        mag = ca.sqrt(l_re**2 + l_im**2 + 1e-30)  # (a finite gradient at L = 0; no change elsewhere)
        below = ca.fmax(0.0, CROSSOVER_BAND[0] - mag) / CROSSOVER_FADE[0]
        above = ca.fmax(0.0, mag - CROSSOVER_BAND[1]) / CROSSOVER_FADE[1]
        return -l_re - c * mag - (1.0 - c) * mag * (below**2 + above**2)

    def claimed_from_grid(self, ev: Evaluation, loop: int) -> float:
        """The smallest phase distance from -180 deg over the grid points near the crossover."""
        s = ev.sensitivity[loop]
        mask = self.crossover_mask(s)
        if not np.any(mask):
            return math.pi
        with np.errstate(divide="ignore", invalid="ignore"):
            L = 1.0 / s[mask] - 1.0
        return float(np.min(math.pi - np.abs(np.angle(L))))

    def from_radius(self, r: float) -> float:
        return math.pi if r >= 2 else 2.0 * math.asin(r / 2.0)

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        m = self._margins(ev, inst.loop)
        if m is None:
            return Measurement(self.claimed_from_grid(ev, inst.loop), "lower bound from the disk condition")
        pm = float(m.pm)
        return Measurement(math.radians(pm) if math.isfinite(pm) else math.inf,
                           f"at {m.wcp:.4g} rad/s" if m.wcp and math.isfinite(m.wcp) else "no gain crossover")


@dataclass(frozen=True)
class SensitivityPeak(_FrequencyRequirement):
    """Ms = max |S_ii(jw)| of each loop with the other loops closed."""

    kind: ClassVar[str] = "ms"
    unit: ClassVar[str] = ""
    measured_at: ClassVar[str] = "w_ms"

    def radius(self) -> float:
        return 1.0 / self.limit

    def from_radius(self, r: float) -> float:
        return 1.0 / r

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        m = self._margins(ev, inst.loop)
        if m is None:
            k = int(np.argmax(np.abs(ev.sensitivity[inst.loop])))
            return Measurement(float(np.abs(ev.sensitivity[inst.loop, k])), f"at {ev.omega[k]:.4g} rad/s (grid)")
        return Measurement(float(m.ms), f"at {m.w_ms:.4g} rad/s")

    def describe_limit(self) -> str:
        return f"<= {self.limit:.4g}"


@dataclass(frozen=True)
class ComplementarySensitivityPeak(_FrequencyRequirement):
    """Mt = max |T_ii(jw)| = max |1 - S_ii| of each loop with the other loops closed."""

    kind: ClassVar[str] = "mt"
    unit: ClassVar[str] = ""
    measured_at: ClassVar[str] = "w_mt"

    def constraints(self, sym: Any, inst: Instance) -> Any:
        return (1.0 - sym.s_re[inst.loop]) ** 2 + sym.s_im[inst.loop] ** 2 - (self.limit * (1 - BACKOFF_FREQUENCY)) ** 2

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        m = self._margins(ev, inst.loop)
        if m is None:
            t = np.abs(1.0 - ev.sensitivity[inst.loop])
            k = int(np.argmax(t))
            return Measurement(float(t[k]), f"at {ev.omega[k]:.4g} rad/s (grid)")
        return Measurement(float(m.mt), f"at {m.w_mt:.4g} rad/s")

    def describe_limit(self) -> str:
        return f"<= {self.limit:.4g}"


# ---------------------------------------------------------------------- stability
@dataclass(frozen=True)
class Stability(Requirement):
    """The full MIMO closed loop is stable with a minimum decay rate (1/s).

    Measured as ``-max Re(s)`` of the closed-loop poles (``-ln max|z| / dt``
    in discrete time). Checked by the verifier on the poles; the NLP's
    settling and frequency constraints keep the search inside the stable set.
    """

    limit: float = 0.0
    kind: ClassVar[str] = "stability"
    unit: ClassVar[str] = "1/s"
    upper: ClassVar[bool] = False

    def instances(self, problem: Problem) -> list[Instance]:
        return [Instance(None, None)]

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        if ev.poles is None or ev.poles.size == 0:
            return Measurement(math.inf, "no poles")
        if ev.dt is not None:
            rho = float(np.max(np.abs(ev.poles)))
            rate = -math.log(rho) / ev.dt if rho > 0 else math.inf
            return Measurement(rate, f"spectral radius {rho:.6f}")
        sigma = float(np.max(ev.poles.real))
        return Measurement(-sigma, f"slowest pole real part {sigma:.4g}")

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """``log(||(e^{s dt} A_cl)^N||_F^2 / n) <= 0`` with N = 2^K samples spanning >= 100 horizons.

        Smooth in the gains; it bounds the spectral radius by ``n^(1/2N)``
        (about 1.0001), so a slow divergence that the finite horizon of the
        scenarios cannot show is still excluded. ``A_cl`` is balanced at the
        start gains, so the norm measures decay rather than units; a stable
        mode must decay by the balancing's condition within the span (for the
        default 100 horizons, a decay rate of a few 1/horizon-hundreds).
        Evaluations that overflow (far unstable) make IPOPT shorten its step.
        """
        import casadi as ca

        if sym.a_cl is None:
            return None
        step = sym.step
        span = max(100 * sym.problem.horizon, (5.0 / self.limit) if self.limit > 0 else 0.0)
        k = max(1, int(math.ceil(math.log2(span / step))))
        m = sym.a_cl * math.exp(self.limit * step)
        for _ in range(k):
            m = ca.mtimes(m, m)
        n = sym.a_cl.shape[0]
        return ca.log(ca.sumsqr(m) / n + 1e-300)

    def violation(self, measured: float) -> float:
        if math.isnan(measured):
            return math.inf
        # strictly stable is required even for a zero decay rate
        if self.limit == 0.0:
            return -measured if measured > 0 else max(-measured, 1e-300)
        return self.limit - measured

    def describe_limit(self) -> str:
        return "stable" if self.limit == 0 else f"decay rate >= {self.limit:.4g} 1/s"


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


REQUIREMENT_TYPES: dict[str, type[Requirement]] = {
    cls.kind: cls
    for cls in (Overshoot, RiseTime, SettlingTime, SteadyStateError, PeakControl, Coupling,
                GainMargin, PhaseMargin, SensitivityPeak, ComplementarySensitivityPeak, Stability)
}


@dataclass(frozen=True)
class RequirementResult:
    """One requirement at one instance: limit, verified value, claim, verdict."""

    requirement: Requirement = field(repr=False)
    name: str
    loop: str | None
    scenario: str | None
    limit: float
    measured: float
    claimed: float | None
    met: bool
    margin: float
    detail: str = ""
    hard: bool = True


def evaluate_requirements(
    requirements: tuple[Requirement, ...] | list[Requirement],
    verified: Evaluation,
    claimed: Evaluation | None = None,
    *,
    tolerance: float = 1e-9,
) -> list[RequirementResult]:
    """Measure every requirement at every instance.

    ``tolerance`` is relative to the limit (numerical noise at an active constraint).
    """
    problem = verified.problem
    results = []
    for req in requirements:
        for inst in req.instances(problem):
            m = req.measure(verified, inst)
            claim = None
            if claimed is not None:
                if isinstance(req, _FrequencyRequirement) and claimed.loop_gain is None and not isinstance(req, (SensitivityPeak, ComplementarySensitivityPeak)):
                    claim = req.claimed_from_grid(claimed, inst.loop)
                elif isinstance(req, Stability) or (req.needs_mimo and claimed.mimo is None):
                    claim = None
                else:
                    claim = req.measure(claimed, inst).value
            v = req.violation(m.value)
            tol = tolerance * max(1.0, abs(req.limit))
            results.append(RequirementResult(
                requirement=req,
                name=req.kind,
                loop=problem.loops[inst.loop].name if inst.loop is not None else None,
                scenario=inst.scenario,
                limit=req.limit,
                measured=m.value,
                claimed=claim,
                met=bool(v <= tol),
                margin=-v,
                detail=m.detail,
                hard=req.hard,
            ))
    return results


# The MIMO requirements live in their own module; importing it registers them in REQUIREMENT_TYPES.
from pidsynth.constraints import mimo as _mimo  # noqa: E402,F401
