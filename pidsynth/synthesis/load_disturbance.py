"""The robustness-constrained load-disturbance design: minimum IAE subject to Ms (and Mt).

The standard problem of process control (Åström, Panagopoulos and Hägglund,
"Design of PI controllers based on non-convex optimization", *Automatica* 34
(1998) 585–601; Åström and Hägglund, *Advanced PID Control*, ISA 2006, ch. 6–7):
for a unit step load disturbance at the plant input with the setpoint at zero,

    minimize   IAE = ∫ |e(t)| dt
    subject to Ms = max |1/(1 + C G)| ≤ M_s   (and Mt = max |C G/(1 + C G)| ≤ M_t),
               a stable closed loop,

over PI or PID gains (PID with a fixed derivative filter time constant or a
fixed ratio N). All times are in seconds, frequencies in rad/s.

:func:`load_disturbance_problem` states the problem as an ordinary
:class:`~pidsynth.problem.Problem` (so the spec route, the NLP and
the verifier all see it); :func:`tune_load_disturbance` solves it "globally in
practice" for a SISO loop: a direct search over two or three log-gains from
the classical rules and a log grid of starts, with the load response computed
in the frequency domain (exact dead time ``e^{-jωL}``, inverse FFT) and the
Ms/Mt constraints on a frequency grid that is refined where the dense check
finds a peak between grid points. The design returned is the best one that
the independent verifier (:func:`pidsynth.synthesis.synthesize.verify_gains`)
confirms; its IAE, Ms and Mt are the verifier's numbers.

Why not the general NLP: it unrolls the sampled closed loop with the dead time
as a shift register over the whole horizon, and its stability condition
squares that closed-loop matrix symbolically some twenty times; for a plant with
a dead time of many integration steps, setting up IPOPT on that expression
takes minutes (the same NLP without the stability rows is set up in seconds
and finds the same PI), which a batch of about a hundred plants cannot afford.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import scipy

from pidsynth.constraints.base import Requirement
from pidsynth.constraints.frequency_domain import (
    ComplementarySensitivityPeak,
    SensitivityPeak,
    Stability,
)
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError, PlantError, SolverError
from pidsynth.plant.lti import Plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    ObjectiveKind,
    Problem,
    Scenario,
    ScenarioKind,
    SolverOptions,
)
from pidsynth.synthesis.classical.ultimate import ultimate_point
from pidsynth.synthesis.result import (
    Baseline,
    SolverReport,
    SynthesisResult,
    SynthesisStatus,
)
from pidsynth.synthesis.starts import StartPoint, classical_starts
from pidsynth.verification.robust import verify_gains
from pidsynth.verification.simulate import (
    design_recurrences,
    plant_response,
    verification_grid,
)

__all__ = [
    "LoadDisturbanceDesign",
    "LoadResponse",
    "amigo_integrating",
    "default_horizon",
    "integrating_model",
    "load_disturbance_problem",
    "load_response",
    "tune_load_disturbance",
]

LOAD_SCENARIO = "load"
_FFT_POINTS = 2**14
_MS_GRID_POINTS = 400
_DENSE_POINTS = 6000
_BACKOFF = 2e-4  # design Ms to the limit * (1 - backoff) so the verifier's dense grid confirms it
_GRID_SPAN = 100.0  # the start grid spans this factor either side of the AMIGO gains (islands far from the rules)
_SETTLED = 2e-3  # settled: the last half of the window stays below this fraction of the peak
_PENALTY = 1e3  # objective values from here up mark gains whose load response did not settle


# ---------------------------------------------------------------------- problem
def default_horizon(plant: Plant) -> float:
    """A simulated time (s) long enough for the load response of a robust PI(D) to settle.

    Twenty-five ultimate periods ``2π/ω180`` of the plant (the closed loop of an
    Ms ≈ 1.4 design crosses over below ω180); for a plant without a phase
    crossover, twenty-five times the sum of its time constants and dead time.
    An integrating plant gets at least a hundred times its apparent dead time
    (dead time plus the other lags): the integral time of a robust PI there is
    about 13 apparent dead times (AMIGO), and the load response lasts several.
    """
    poles = plant.poles()
    lags = sum(1.0 / abs(p) for p in poles if abs(p) > 1e-12)
    apparent = lags + plant.total_delay()
    floor = 100.0 * apparent if np.any(np.abs(poles) <= 1e-12) else 0.0
    try:
        return max(25.0 * ultimate_point(plant).tu, floor)
    except (NotApplicableError, PlantError, ValueError):
        if not apparent > 0:
            raise PlantError("the plant has neither dynamics nor dead time: give the horizon (s) explicitly") from None
        return max(25.0 * apparent, floor)


def load_disturbance_problem(
    plant: Plant,
    *,
    structure: str | Structure = "pi",
    ms: float = 1.4,
    mt: float | None = None,
    filter_time_constant: float | None = None,
    filter_ratio: float | None = None,
    dt: float | None = None,
    horizon: float | None = None,
    name: str = "load-disturbance",
) -> Problem:
    """The problem "minimize the IAE of a unit load step at the plant input, Ms ≤ ms (Mt ≤ mt), stable".

    Parameters
    ----------
    plant
        A SISO plant (exact dead time).
    structure
        ``"pi"`` or ``"pid"`` (integral action is needed: the load error must return to zero).
    ms, mt
        Limits on the sensitivity and complementary-sensitivity peaks (``mt=None``: no Mt limit).
    filter_time_constant
        PID only: a fixed derivative filter time constant ``tf`` in seconds.
    filter_ratio
        PID only: a fixed ratio N with ``tf = kd / (kp N)``; default N = 10 when neither is given.
    dt
        Controller sample time in seconds; ``None`` for a continuous-time design.
    horizon
        Simulated time in seconds; default :func:`default_horizon`.
    name
        The problem's label.

    Returns
    -------
    Problem
        One loop, one scenario ``"load"`` (unit step at input 0, r = 0), objective IAE,
        requirements ``ms`` (``mt``) and stability.
    """
    if not plant.is_siso:
        raise PlantError(
            f"the load-disturbance design is for SISO plants; this one has {plant.noutputs} outputs and "
            f"{plant.ninputs} inputs (use plant.subsystem(output, input))"
        )
    try:
        structure = Structure(structure)
    except ValueError as exc:
        raise ValueError(f"structure must be 'pi' or 'pid', found {structure!r}") from exc
    if structure not in (Structure.PI, Structure.PID):
        raise ValueError(
            f"structure must be 'pi' or 'pid' (integral action removes the load error), found {structure.value!r}"
        )
    if not (isinstance(ms, (int, float)) and ms > 1):
        raise ValueError(f"ms must be a number > 1 (e.g. 1.4), found {ms!r}")
    if mt is not None and not (isinstance(mt, (int, float)) and mt >= 1):
        raise ValueError(f"mt must be a number >= 1 (e.g. 1.3) or None, found {mt!r}")
    if structure is Structure.PI and (filter_time_constant is not None or filter_ratio is not None):
        raise ValueError(
            "a derivative filter (filter_time_constant, filter_ratio) is only meaningful for structure 'pid'"
        )
    if filter_time_constant is not None and filter_ratio is not None:
        raise ValueError("give either filter_time_constant (s) or filter_ratio (N), not both")
    if structure is Structure.PID and filter_time_constant is None and filter_ratio is None:
        filter_ratio = 10.0
    requirements: list[Requirement] = [SensitivityPeak(float(ms))]
    if mt is not None:
        requirements.append(ComplementarySensitivityPeak(float(mt)))
    requirements.append(Stability(0.0))
    loop = LoopConfig("loop", 0, 0, structure, filter_ratio=filter_ratio, filter_time_constant=filter_time_constant)
    return Problem(
        plant=plant,
        loops=(loop,),
        scenarios=(Scenario(LOAD_SCENARIO, ScenarioKind.LOAD, 1.0, input=0),),
        requirements=tuple(requirements),
        objective=Objective(ObjectiveKind.IAE),
        horizon=float(horizon) if horizon is not None else default_horizon(plant),
        dt=dt,
        solver=SolverOptions(
            start_rules=(
                "amigo",
                "simc",
                "imc",
                "chr-load-0",
                "chr-load-20",
                "zn-step",
                "zn-ultimate",
                "cohen-coon",
                "tyreus-luyben",
            )
        ),
        name=name,
    )


# ---------------------------------------------------------------------- fast evaluation
@dataclass(frozen=True)
class LoadResponse:
    """The load response of one gain set, computed in the frequency domain.

    Attributes
    ----------
    t, y
        Time (s) and output for a unit load step at the plant input (r = 0), over twice the horizon.
    iae, ie
        ``∫|y| dt`` and ``∫ y dt`` (s · output units).
    ms, mt
        Peaks of |S| and |T| on the evaluation grid.
    settled
        The second half of the window stays below a small fraction of the peak: the response
        decayed within the horizon (and, the inverse transform being causal, the loop is stable).
    """

    t: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    iae: float
    ie: float
    ms: float
    mt: float
    settled: bool


class _Evaluator:
    """Frequency responses precomputed once per plant; each gain set costs two FFT-sized products."""

    def __init__(self, problem: Problem, ms_grid: np.ndarray) -> None:
        self.problem = problem
        self.loop = problem.loops[0]
        self.dt = problem.dt
        plant_fr = plant_response(problem)
        if problem.dt is None:
            self.n = _FFT_POINTS
            self.h = 2.0 * problem.horizon / self.n
        else:
            self.n = 2 ** math.ceil(math.log2(max(2.0 * problem.horizon / problem.dt, 256)))
            self.h = problem.dt
        k = np.arange(self.n // 2 + 1)
        w = 2 * math.pi * k / (self.n * self.h)
        w[0] = w[1] * 1e-6  # the DC value as a limit (integral action: Y(0) = 1/ki)
        self.w_fft = w
        self._plant_fr = plant_fr
        self.g_fft = plant_fr(w)[0, 0]
        self.step_fft: np.ndarray
        if problem.dt is None:
            self.step_fft = 1.0 / (1j * w)
        else:
            self.step_fft = 1.0 / (1.0 - np.exp(-1j * w * problem.dt))
        self.set_grid(ms_grid)

    def set_grid(self, grid: np.ndarray) -> None:
        self.w_grid = np.asarray(grid, dtype=float)
        self.g_grid = self._plant_fr(self.w_grid)[0, 0]

    def controller(self, gains: PIDGains, w: np.ndarray) -> np.ndarray:
        if self.dt is None:
            return gains.frequency_response(w)

        rec = design_recurrences(self.problem, [gains])[0]
        zinv = np.exp(-1j * w * self.dt)
        num = sum(c * zinv**j for j, c in enumerate(rec.by))
        den = sum(c * zinv**j for j, c in enumerate(rec.a))
        return np.asarray(num / den)

    def response(self, gains: PIDGains) -> LoadResponse:
        c = self.controller(gains, self.w_fft)
        with np.errstate(all="ignore"):
            big_y = self.g_fft * self.step_fft / (1.0 + self.g_fft * c)
            y = np.fft.irfft(big_y, n=self.n) / (self.h if self.dt is None else 1.0)
        peak = float(np.max(np.abs(y))) if np.all(np.isfinite(y)) else math.inf
        half = self.n // 2
        settled = bool(math.isfinite(peak) and peak > 0 and np.max(np.abs(y[half:])) <= _SETTLED * peak)
        s, t = self.sensitivities(gains)
        return LoadResponse(
            np.arange(self.n) * self.h,
            y,
            float(np.sum(np.abs(y)) * self.h),
            float(np.sum(y) * self.h),
            float(np.max(np.abs(s))),
            float(np.max(np.abs(t))),
            settled,
        )

    def sensitivities(self, gains: PIDGains, w: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        if w is None:
            w, g = self.w_grid, self.g_grid
        else:
            g = self._plant_fr(w)[0, 0]
        loop_gain = g * self.controller(gains, w)
        with np.errstate(all="ignore"):
            s = 1.0 / (1.0 + loop_gain)
        return s, 1.0 - s


def load_response(problem: Problem, gains: PIDGains) -> LoadResponse:
    """The load response of ``gains`` on a :func:`load_disturbance_problem` (frequency-domain, exact delay)."""
    return _Evaluator(problem, _ms_grid(problem, 400)).response(gains)


def _ms_grid(problem: Problem, points: int) -> np.ndarray:
    return verification_grid(problem, points)


def integrating_model(plant: Plant) -> tuple[float, float]:
    """``(Kv, L)`` of the ramp asymptote ``Kv (t - L)`` of an integrating plant's step response.

    With ``G(s) = H(s)/s`` and H rational times ``e^{-s L0}``: ``Kv = H(0)`` and
    ``L = L0 - H'(0)/H(0)`` (dead time plus the lags' time constants minus the zeros').
    """
    num, den = plant.tf()
    num = np.atleast_1d(np.asarray(num, dtype=float)).ravel()
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)).ravel(), "b")  # divide by s
    den = den[:-1] if den.size and den[-1] == 0 else den
    h0 = num[-1] / den[-1]
    dnum = num[-2] if num.size > 1 else 0.0
    dden = den[-2] if den.size > 1 else 0.0
    slope = (dnum * den[-1] - num[-1] * dden) / den[-1] ** 2  # H'(0)
    return float(h0), float(plant.total_delay() - slope / h0)


def amigo_integrating(
    plant: Plant, structure: str | Structure, *, filter_ratio: float = 10.0
) -> tuple[PIDGains, float, float]:
    """The AMIGO controller of an integrating plant, with the ``(Kv, L)`` of :func:`integrating_model`.

    PI ``kp = 0.35/(Kv L)``, ``Ti = 13.4 L``; PID ``kp = 0.45/(Kv L)``, ``Ti = 8 L``, ``Td = 0.5 L``
    (Åström and Hägglund 2004, J. Process Control 14, 635–650: the limits of the FOPDT AMIGO
    formulas for ``T → ∞`` with ``K/T = Kv``); derivative filter ``Td/N``.
    """
    kv, lag = integrating_model(plant)
    if Structure(structure) is Structure.PI:
        return PIDGains.from_ideal(0.35 / (kv * lag), 13.4 * lag), kv, lag
    return PIDGains.from_ideal(0.45 / (kv * lag), 8.0 * lag, 0.5 * lag, filter_ratio=filter_ratio), kv, lag


# ---------------------------------------------------------------------- the design
@dataclass(frozen=True)
class LoadDisturbanceDesign:
    """The verified minimum-IAE design.

    Attributes
    ----------
    gains
        The controller (parallel form, derivative filter ``tf`` in seconds).
    iae
        The verified IAE of the unit load step (s · output units).
    ms, mt
        The verified sensitivity peaks (dense grid).
    met
        Every requirement verified met (Ms, Mt, stability).
    start
        The start the winning local search began from (a rule id or ``grid-k``).
    starts_tried
        Every start a local search ran from.
    solve_time_s
        Wall time of the whole design, verification included.
    result
        The :class:`~pidsynth.synthesis.synthesize.SynthesisResult` (problem, verdict, AMIGO baseline).
    """

    gains: PIDGains
    iae: float
    ms: float
    mt: float
    met: bool
    start: str
    starts_tried: tuple[str, ...]
    solve_time_s: float
    result: SynthesisResult = field(repr=False)


@dataclass(frozen=True)
class _Local:
    start: str
    x: np.ndarray
    value: float
    iterations: int


class _Search:
    """Log-gain parametrization and the local search of one problem."""

    def __init__(self, problem: Problem, evaluator: _Evaluator, sign: float) -> None:
        self.problem = problem
        self.ev = evaluator
        self.loop = problem.loops[0]
        if self.loop.filter_optimized:
            raise ValueError(
                f"loop {self.loop.name} optimizes its derivative filter; the load-disturbance design "
                "holds the filter fixed (give a ratio or time constant without 'optimize')"
            )
        self.names = self.loop.free_gains
        self.sign = sign
        ms_req, mt_req = _limits(problem)
        self.ms_lim = ms_req * (1 - _BACKOFF)
        self.mt_lim = None if mt_req is None else mt_req * (1 - _BACKOFF)
        self.scale = 1.0

    def gains(self, x: np.ndarray) -> PIDGains:
        values = {n: self.sign * math.exp(min(float(v), 700.0)) for n, v in zip(self.names, x)}
        return self.loop.gains(**values)

    def x_of(self, gains: PIDGains) -> np.ndarray | None:
        values = [getattr(gains, n) * self.sign for n in self.names]
        if not all(v > 0 and math.isfinite(v) for v in values):
            return None
        return np.log(values)

    def objective(self, x: np.ndarray) -> float:
        r = self.ev.response(self.gains(x))
        if not (math.isfinite(r.iae) and r.settled):
            # outside the stable, settled set: a large value growing with the distance from it
            return _PENALTY + (min(r.iae, 1e6) / self.scale if math.isfinite(r.iae) else 1e6)
        return r.iae / self.scale

    def constraints(self, x: np.ndarray) -> np.ndarray:
        s, t = self.ev.sensitivities(self.gains(x))
        with np.errstate(all="ignore"):
            rows = [1.0 - np.abs(s) / self.ms_lim]  # |S| <= Ms  <=>  1 - |S| / Ms >= 0 (O(1) rows)
            if self.mt_lim is not None:
                rows.append(1.0 - np.abs(t) / self.mt_lim)
        out = np.concatenate(rows)
        return np.where(np.isfinite(out), out, -1e3)

    def feasible(self, x: np.ndarray) -> bool:
        return bool(np.min(self.constraints(x)) >= -1e-9)

    def local(self, name: str, x0: np.ndarray) -> _Local:
        res = scipy.optimize.minimize(
            self.objective,
            x0,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": self.constraints}],
            bounds=[(v - 7.0, v + 7.0) for v in x0],
            options={"maxiter": 200, "ftol": 1e-10},
        )
        x = np.asarray(res.x, dtype=float)
        value = self.objective(x) if self.feasible(x) else math.inf
        if value >= _PENALTY:  # not settled within the horizon (or unstable): no candidate
            value = math.inf
        return _Local(name, x, value, int(res.nit))


def _limits(problem: Problem) -> tuple[float, float | None]:
    ms = next((r.limit for r in problem.requirements if isinstance(r, SensitivityPeak)), math.inf)
    mt = next((r.limit for r in problem.requirements if isinstance(r, ComplementarySensitivityPeak)), None)
    return ms, mt


def _plant_sign(problem: Problem) -> float:
    w = np.array([1e-6 / problem.horizon])
    g = problem.plant.frequency_response(w)[0, 0, 0]
    if not np.isfinite(g):
        g = problem.plant.frequency_response(w * 10)[0, 0, 0]
    # integrating plants: G ≈ k/(jω), the sign of k is the sign of -Im G
    value = g.real if abs(g.real) >= abs(g.imag) else -g.imag
    return 1.0 if value >= 0 else -1.0


def _grid_starts(search: _Search, centre: np.ndarray, grid: int) -> list[tuple[str, np.ndarray]]:
    """The feasible, settled points of a log grid around ``centre`` that are local minima on the grid."""
    if grid <= 1:
        return []
    offsets = np.linspace(-math.log(_GRID_SPAN), math.log(_GRID_SPAN), grid)
    axes = [offsets] * centre.size
    if centre.size == 3:
        axes[2] = np.linspace(-math.log(_GRID_SPAN), math.log(_GRID_SPAN), max(3, grid // 2))
    mesh = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    values = np.full(mesh.shape[:-1], math.inf)
    for idx in np.ndindex(values.shape):
        x = centre + mesh[idx]
        if search.feasible(x):
            value = search.objective(x)
            if value < _PENALTY:
                values[idx] = value
    minima = []
    shape: tuple[int, ...] = values.shape
    steps: list[tuple[int, ...]] = [
        tuple(d - 1 for d in delta) for delta in np.ndindex(*(3,) * len(shape)) if any(d != 1 for d in delta)
    ]
    for idx in np.ndindex(shape):
        v = values[idx]
        if not math.isfinite(v):
            continue
        neighbours = (values[tuple(min(max(i + d, 0), n - 1) for i, d, n in zip(idx, step, shape))] for step in steps)
        if all(v <= u for u in neighbours):
            minima.append((v, idx))
    minima.sort()
    return [(f"grid-{k + 1}", centre + mesh[idx]) for k, (_, idx) in enumerate(minima[:3])]


def _violations(ev: _Evaluator, search: _Search, gains: PIDGains, dense: np.ndarray) -> list[float]:
    """Frequencies where |S| (|T|) exceeds its design limit: on the dense grid and at its refined local peaks.

    With dead time, |S| ripples with period ``2π/L`` in ω; the dense log grid can straddle a
    narrow peak, so each local maximum near the limit is resampled finely between its neighbours.
    """
    out: list[float] = []
    s, t = ev.sensitivities(gains, dense)
    curves = [(np.abs(s), search.ms_lim, 0)]
    if search.mt_lim is not None:
        curves.append((np.abs(t), search.mt_lim, 1))
    for mag, limit, which in curves:
        out.extend(dense[mag > limit * (1 + 0.5 * _BACKOFF)])
        inner = np.flatnonzero((mag[1:-1] >= mag[:-2]) & (mag[1:-1] >= mag[2:]) & (mag[1:-1] > 0.98 * limit)) + 1
        for k in inner[np.argsort(mag[inner])[::-1][:20]]:
            fine = np.linspace(dense[k - 1], dense[k + 1], 41)
            s_f, t_f = ev.sensitivities(gains, fine)
            m_f = np.abs(s_f) if which == 0 else np.abs(t_f)
            j = int(np.argmax(m_f))
            if m_f[j] > limit * (1 + 0.5 * _BACKOFF):
                out.append(float(fine[j]))
    return out


def tune_load_disturbance(
    plant: Plant | Problem,
    *,
    structure: str | Structure = "pi",
    ms: float = 1.4,
    mt: float | None = None,
    filter_time_constant: float | None = None,
    filter_ratio: float | None = None,
    dt: float | None = None,
    horizon: float | None = None,
    grid: int = 9,
    baselines: tuple[str, ...] = ("amigo",),
    progress: Callable[[str], None] | None = None,
) -> LoadDisturbanceDesign:
    """Minimum-IAE load-disturbance PI/PID under Ms (Mt), global in practice, verified.

    Parameters
    ----------
    plant
        A SISO plant, or a ready :func:`load_disturbance_problem` (the other problem arguments are then ignored).
    structure, ms, mt, filter_time_constant, filter_ratio, dt, horizon
        As in :func:`load_disturbance_problem`.
    grid
        Points per gain axis of the log grid of starts (a factor 100 either side of the AMIGO
        gains; ``grid // 2`` on the derivative axis); 0 or 1: the rules only. The three best
        grid points that are local minima on the grid start local searches too.
    baselines
        Rules verified beside the optimum (into ``result.baselines``).
    progress
        Optional callable receiving one-line progress messages.

    Returns
    -------
    LoadDisturbanceDesign
        The best verified design; ``met`` is False when no local optimum could be verified
        (the best compromise is returned, with the verifier's numbers).

    Raises
    ------
    SolverError
        When no start gives a stable closed loop.
    """
    say = progress or (lambda _msg: None)
    t0 = time.perf_counter()
    problem = (
        plant
        if isinstance(plant, Problem)
        else load_disturbance_problem(
            plant,
            structure=structure,
            ms=ms,
            mt=mt,
            filter_time_constant=filter_time_constant,
            filter_ratio=filter_ratio,
            dt=dt,
            horizon=horizon,
        )
    )
    if len(problem.loops) != 1 or not problem.loops[0].structure.has_integral:
        raise ValueError("tune_load_disturbance needs a one-loop problem with integral action (PI or PID)")
    starts = classical_starts(problem)
    loop = problem.loops[0]
    if not any(st.name == "amigo" for st in starts) and np.any(np.abs(problem.plant.poles()) <= 1e-12):
        # the FOPDT rules do not apply to an integrating plant; AMIGO's integrating form does

        gains, _, _ = amigo_integrating(problem.plant, loop.structure, filter_ratio=loop.filter_ratio or 10.0)
        starts = [StartPoint("amigo", (loop.conform(gains),), ("AMIGO for integrating processes",)), *starts]
    sign = _plant_sign(problem)
    tried: list[str] = []
    iterations = 0
    for _attempt in range(4):
        grid_w = _ms_grid(problem, _MS_GRID_POINTS)
        ev = _Evaluator(problem, grid_w)
        search = _Search(problem, ev, sign)
        candidates = [(st.name, search.x_of(st.gains[0])) for st in starts]
        named = [(n, x) for n, x in candidates if x is not None]
        if not named:
            raise SolverError(
                "no classical rule gives gains of the plant's sign to start from; check the plant's sign and units"
            )
        ref = search.objective(named[0][1]) * search.scale
        search.scale = ref if math.isfinite(ref) and 0 < ref < _PENALTY else 1.0
        centre = dict(named).get("amigo", named[0][1])
        named += _grid_starts(search, centre, grid)
        locals_ = []
        for name, x0 in named:
            loc = search.local(name, x0)
            tried.append(name)
            iterations += loc.iterations
            locals_.append(loc)
        # grid refinement: where the dense check finds |S| above the limit between grid points
        for _round in range(3):
            best = sorted((loc for loc in locals_ if math.isfinite(loc.value)), key=lambda loc: loc.value)
            if not best:
                break
            dense = _ms_grid(problem, _DENSE_POINTS)
            extra = []
            for loc in best[:3]:
                extra.extend(_violations(ev, search, search.gains(loc.x), dense))
            if not extra:
                break
            ev.set_grid(np.unique(np.concatenate([ev.w_grid, np.asarray(extra)])))
            locals_ = [search.local(loc.start, loc.x) for loc in best[:3]]
            iterations += sum(loc.iterations for loc in locals_)
        ranked = sorted((loc for loc in locals_ if math.isfinite(loc.value)), key=lambda loc: loc.value)
        if ranked and ev.response(search.gains(ranked[0].x)).settled:
            break
        if _attempt == 3:
            if not ranked:
                raise SolverError(
                    "no local search from the rules or the grid reached a stable design meeting Ms "
                    f"whose load response settles within {problem.horizon:.4g} s; try a larger ms "
                    f"than {_limits(problem)[0]:g} or a longer horizon"
                )
            break
        problem = replace(problem, horizon=2 * problem.horizon)
        say(f"load response not settled within the horizon: horizon doubled to {problem.horizon:.4g} s")
    say(f"{len(tried)} local searches, best IAE {ranked[0].value * search.scale:.6g} from {ranked[0].start}")
    chosen = None
    for loc in ranked[:4]:
        gains = search.gains(loc.x)
        verdict, evaluation = verify_gains(problem, [gains])
        say(f"verified {loc.start}: {'met' if verdict.met else 'not met'}, IAE {verdict.objective:.6g}")
        if chosen is None or (verdict.met and not chosen[1].met):
            chosen = (loc, verdict, evaluation, gains)
        if verdict.met:
            break
    if chosen is None:  # (not reached: ranked is not empty here, and its first entry is chosen)
        raise SolverError("no local search result to verify")
    loc, verdict, evaluation, gains = chosen
    base = []
    for st in starts:
        if st.name in baselines:
            b_verdict, _ = verify_gains(problem, list(st.gains))
            base.append(Baseline(st.name, st.gains, b_verdict, st.notes, st.source))
    elapsed = time.perf_counter() - t0
    status = SynthesisStatus.from_verdict(verdict)
    report = SolverReport(
        status="direct search (SLSQP from rules and a log grid)",
        iterations=iterations,
        solve_time_s=elapsed,
        build_time_s=0.0,
        start_point=loc.start,
        starts_tried=tuple(tried),
        history=(),
    )
    result = SynthesisResult(problem, status, (gains,), verdict, report, tuple(base), (), evaluation)
    measured = {r.name: r.measured for r in verdict.requirements}
    mt_value = measured.get("mt")
    if mt_value is None:
        mt_value = float(np.max(np.abs(1.0 - evaluation.sensitivity[0])))
    return LoadDisturbanceDesign(
        gains=gains,
        iae=verdict.objective,
        ms=measured["ms"],
        mt=float(mt_value),
        met=verdict.met,
        start=loc.start,
        starts_tried=tuple(tried),
        solve_time_s=elapsed,
        result=result,
    )
