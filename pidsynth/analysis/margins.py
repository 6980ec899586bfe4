"""Gain, phase and delay margins and sensitivity peaks of a SISO loop.

The loop gain ``L`` is given as a :class:`LoopResponse`: a callable giving
``L(j*omega)`` (continuous) or ``L(exp(j*omega*dt))`` (discrete), so dead
time stays exact (``exp(-j*omega*L)`` is evaluated, never approximated).

Measurement
-----------
``L`` is evaluated on a dense logarithmic grid that is refined wherever the
phase or the magnitude changes quickly between neighbours (delays,
resonances). Crossings are then located by root bracketing between the grid
points and peaks by bracketing minimisation around the best grid points, both
in ``log(omega)`` and for every crossing and peak at once (Chandrupatla's
methods, ``scipy.optimize.elementwise``: one evaluation of ``L`` per
iteration), so results are accurate to roughly 1e-9 relative, far below the
grid spacing.

* Gain crossovers: roots of ``log|L| = 0``.
* Phase crossovers: roots of ``Im L / |L| = 0`` where ``Re L < 0``. The
  unwrapped phase is never used, so a delay's unbounded phase lag causes no
  wrapping mistakes. ``omega = 0`` counts when ``L(0)`` is finite and
  negative, and, for a discrete loop, the Nyquist frequency ``pi/dt`` counts
  when ``L(-1) < 0``.

Conventions (those of python-control's ``stability_margins``)
--------------------------------------------------------------
* Every gain margin is ``1/|L|`` at a phase crossover; the reported ``gm`` is
  the one closest to 1 on a log scale (smallest ``|log gm|``), so a
  conditionally stable loop may report ``gm < 1`` (a gain *reduction*
  margin). ``gm = inf`` without phase crossovers.
* Every phase margin is ``(angle(L) mod 360) - 180`` degrees, in
  ``[-180, 180)``, at a gain crossover; the reported ``pm`` is the one of
  smallest magnitude. ``pm = inf`` without gain crossovers.
* The delay margin (as MATLAB's ``allmargin``) is the smallest extra dead time
  that puts a gain crossover on -1: ``min_i (pm_i mod 360)·pi/180 / wc_i``
  seconds (for a single crossover with positive PM, ``pm/wcp``). For a
  discrete loop it is also given in seconds (MATLAB gives sample periods).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import PlantError
from pidsynth.plant.lti import DiscretePlant, Plant, siso_channel

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "LoopResponse",
    "LoopsEvaluation",
    "Margins",
    "SensitivityPeaks",
    "loop_response",
    "sensitivity_peaks",
    "separately",
    "stability_margins",
    "stability_margins_of",
    "zoh_response",
]

# Below this loop gain a phase crossover means a gain margin above 80 dB;
# the grid is not refined there (a delay makes the phase spin forever).
_NEGLIGIBLE_GAIN = 1e-4
_MAX_PHASE_STEP = math.pi / 8
_MAX_LOG_GAIN_STEP = 0.25


@dataclass(frozen=True)
class LoopResponse:
    """A SISO loop gain evaluated on demand.

    Attributes
    ----------
    evaluate
        ``evaluate(omega) -> complex array`` of the same shape: ``L(j omega)``
        for a continuous loop, ``L(exp(j omega dt))`` for a discrete one.
    dt
        None for a continuous loop, else the sample time in seconds (the
        analysis stops at the Nyquist frequency ``pi/dt``).
    omega_range
        The frequency band (rad/s, both > 0) where the loop's dynamics lie;
        the analysis grid spans it.
    """

    evaluate: Callable[[np.ndarray], np.ndarray]
    dt: float | None
    omega_range: tuple[float, float]

    def __post_init__(self) -> None:
        lo, hi = (float(v) for v in self.omega_range)
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ValueError(f"omega_range must be (low, high) with 0 < low < high < inf, found {self.omega_range!r}")
        if self.dt is not None:
            if not (math.isfinite(self.dt) and self.dt > 0):
                raise ValueError(f"dt must be None (continuous) or a positive sample time, found {self.dt!r}")
            hi = min(hi, math.pi / self.dt)
            lo = min(lo, hi / 10.0)
        object.__setattr__(self, "omega_range", (lo, hi))

    def __call__(self, omega: ArrayLike) -> np.ndarray:
        w = np.asarray(omega, dtype=float)
        return np.asarray(self.evaluate(w), dtype=complex).reshape(w.shape)


@dataclass(frozen=True)
class SensitivityPeaks:
    """Peaks of ``|S| = 1/|1+L|`` and ``|T| = |L/(1+L)|`` with their frequencies (rad/s)."""

    ms: float
    w_ms: float
    mt: float
    w_mt: float


@dataclass(frozen=True)
class Margins:
    """Stability margins of a SISO loop (see the module notes for the conventions).

    Attributes
    ----------
    gm, gm_db
        Gain margin (absolute and in dB); inf without a phase crossover.
    pm
        Phase margin in degrees; inf without a gain crossover.
    wcg
        Phase-crossover frequency of ``gm`` (rad/s), nan without one.
    wcp
        Gain-crossover frequency of ``pm`` (rad/s), nan without one.
    ms, w_ms, mt, w_mt
        Sensitivity peaks and where they occur.
    delay_margin
        Smallest extra dead time (s) that destabilises; inf without gain crossover.
    all_gain_crossovers, all_phase_margins
        Every gain-crossover frequency and the phase margin there.
    all_phase_crossovers, all_gain_margins
        Every phase-crossover frequency and the gain margin there.
    """

    gm: float
    gm_db: float
    pm: float
    wcg: float
    wcp: float
    ms: float
    w_ms: float
    mt: float
    w_mt: float
    delay_margin: float
    all_gain_crossovers: tuple[float, ...]
    all_phase_margins: tuple[float, ...]
    all_phase_crossovers: tuple[float, ...]
    all_gain_margins: tuple[float, ...]

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly mapping."""
        return {
            "gm": self.gm,
            "gm_db": self.gm_db,
            "pm": self.pm,
            "wcg": self.wcg,
            "wcp": self.wcp,
            "ms": self.ms,
            "w_ms": self.w_ms,
            "mt": self.mt,
            "w_mt": self.w_mt,
            "delay_margin": self.delay_margin,
            "all_gain_crossovers": list(self.all_gain_crossovers),
            "all_phase_margins": list(self.all_phase_margins),
            "all_phase_crossovers": list(self.all_phase_crossovers),
            "all_gain_margins": list(self.all_gain_margins),
        }


# ---------------------------------------------------------------------- building loops
def zoh_response(plant: Plant, dt: float) -> Callable[[np.ndarray], np.ndarray]:
    """The exact ZOH sampled plant's frequency response as a function of omega.

    Equal to ``plant.discretize(dt).frequency_response`` (shape ``(p, m, N)``),
    but the whole-sample parts of the delays are applied as the phase factors
    ``exp(-j omega dt d)`` instead of shift-register states, so long delays
    cost nothing. Only the fractional part of each input delay is discretized
    (modified z-transform).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise PlantError(f"the sample time must be positive and finite, found {dt!r}")
    if plant.input_map is not None:
        # delay channels: each channel's response, summed per input
        per_channel, M = zoh_response(plant.channel_form(), dt), plant.channel_matrix()
        return lambda omega: np.einsum("pkw,km->pmw", per_channel(omega), M)
    in_delay = np.asarray(plant.input_delay, dtype=float)
    out_delay = np.asarray(plant.output_delay, dtype=float)
    if plant.noutputs == 1:
        # one output: its dead time is exact on every input instead (as in Plant.discretize)
        in_delay, out_delay = in_delay + out_delay[0], np.zeros(1)
    out_samples = out_delay / dt
    if np.any(np.abs(out_samples - np.round(out_samples)) > 1e-6 * np.maximum(1.0, out_samples)):
        raise PlantError(
            f"output delays {out_delay.tolist()} s are not whole multiples of the sample time {dt} s; "
            "for a MIMO plant put the dead time on the inputs, or choose a sample time that divides them"
        )
    d_out = np.round(out_samples)
    d_in = np.floor(in_delay / dt + 1e-9)
    frac = in_delay - d_in * dt
    frac[frac < 1e-9 * dt] = 0.0
    core = replace(plant, input_delay=tuple(frac), output_delay=(0.0,) * plant.noutputs).discretize(dt)

    def evaluate(omega: np.ndarray) -> np.ndarray:
        w = np.atleast_1d(np.asarray(omega, dtype=float)).ravel()
        shift = np.exp(-1j * dt * w[None, None, :] * (d_in[None, :, None] + d_out[:, None, None]))
        return core.frequency_response(w) * shift

    return evaluate


def _characteristic_frequencies_continuous(plant: Plant) -> list[float]:
    freqs = [abs(p) for p in plant.poles()]
    if plant.tf_data is not None and plant.tf_data[0].size > 1:
        freqs += [abs(z) for z in np.roots(plant.tf_data[0])]
    delay = plant.total_delay(0, 0)
    if delay > 0:
        freqs.append(1.0 / delay)
    return freqs


def _characteristic_frequencies_discrete(plant: DiscretePlant) -> list[float]:
    freqs = []
    for z in plant.poles():
        if abs(z) > 0:
            freqs.append(abs(np.log(complex(z))) / plant.dt)
    return freqs


def _controller_frequencies(gains: PIDGains | None) -> list[float]:
    if gains is None:
        return []
    freqs = []
    if gains.ki and gains.kp:
        freqs.append(abs(gains.ki / gains.kp))
    if gains.kd and gains.kp:
        freqs.append(abs(gains.kp / gains.kd))
    if gains.tf > 0:
        freqs.append(1.0 / gains.tf)
    return freqs


def _range_from(freqs: list[float]) -> tuple[float, float]:
    good = [f for f in freqs if np.isfinite(f) and f > 1e-12]
    if not good:
        return (1e-3, 1e3)
    return (10.0 ** (math.floor(math.log10(min(good))) - 2), 10.0 ** (math.ceil(math.log10(max(good))) + 2))


def loop_response(
    plant: Plant | DiscretePlant,
    gains: PIDGains | None = None,
    *,
    dt: float | None = None,
    method: str = "tustin",
    output: int = 0,
    input: int = 0,
) -> LoopResponse:
    """The loop gain ``C·P`` of one channel of a plant.

    Parameters
    ----------
    plant
        A continuous :class:`~pidsynth.plant.lti.Plant` (delays exact) or a
        :class:`~pidsynth.plant.lti.DiscretePlant`.
    gains
        The controller; None for the plant alone (unity controller).
    dt
        For a continuous plant: None analyses the continuous loop; a sample
        time analyses the sampled-data loop, i.e. the exact ZOH plant
        ``plant.discretize(dt)`` times the controller recurrence
        ``discretize_pid(gains, dt, method)``. For a discrete plant it must be
        None or the plant's own sample time.
    method
        Controller discretization method (see
        :func:`~pidsynth.controller.discretize.discretize_pid`).
    output, input
        The channel ``output <- input`` the loop is closed around (all other
        loops open; see :mod:`pidsynth.analysis.closedloop` for the loop
        gain with the others closed).
    """
    if not (0 <= output < plant.noutputs and 0 <= input < plant.ninputs):
        raise PlantError(
            f"channel (output {output}, input {input}) does not exist; the plant has "
            f"{plant.noutputs} outputs and {plant.ninputs} inputs (indices start at 0)"
        )
    ctrl_freqs = _controller_frequencies(gains)
    sampled: Plant | DiscretePlant
    if isinstance(plant, DiscretePlant):
        if dt is not None and not math.isclose(dt, plant.dt, rel_tol=1e-12):
            raise PlantError(
                f"the plant is discrete with sample time {plant.dt} s, but dt = {dt} s was asked; "
                "discretize the continuous plant at the wanted sample time instead"
            )
        sampled = siso_channel(plant, output, input)
        sample_time = plant.dt
        freqs = _characteristic_frequencies_discrete(sampled)
    else:
        channel = plant if plant.is_siso else plant.subsystem(output, input)
        freqs = _characteristic_frequencies_continuous(channel)
        if dt is None:

            def evaluate_continuous(w: np.ndarray) -> np.ndarray:
                flat = np.atleast_1d(w).ravel()
                value = channel.frequency_response(flat)[0, 0]
                if gains is not None:
                    value = value * gains.frequency_response(flat)
                return value.reshape(np.shape(w))

            return LoopResponse(evaluate_continuous, None, _range_from(freqs + ctrl_freqs))
        sampled = channel
        sample_time = float(dt)
    rec = discretize_pid(gains, sample_time, method) if gains is not None else None
    plant_response = (
        sampled.frequency_response if isinstance(sampled, DiscretePlant) else zoh_response(sampled, sample_time)
    )

    def evaluate_discrete(w: np.ndarray) -> np.ndarray:
        flat = np.atleast_1d(w).ravel()
        value = plant_response(flat)[0, 0]
        if rec is not None:
            value = value * rec.frequency_response(flat)
        return value.reshape(np.shape(w))

    return LoopResponse(evaluate_discrete, sample_time, _range_from(freqs + ctrl_freqs))


# ---------------------------------------------------------------------- grid
def _grid(
    loop: LoopResponse, points: int, max_points: int, known: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """A log grid over the loop's range, refined where L changes quickly.

    ``known`` is a grid and L on it that the caller has evaluated already; it
    is the starting grid when it spans the range with at least ``points``
    points.
    """
    lo, hi = _extended_range(loop)
    if (
        known is not None
        and known[0].size >= points
        and math.isclose(known[0][0], lo, rel_tol=1e-9)
        and math.isclose(known[0][-1], hi, rel_tol=1e-6)
    ):
        w, values = np.array(known[0], dtype=float), np.array(known[1], dtype=complex)
    else:
        w = np.logspace(math.log10(lo), math.log10(hi), max(points, 16))
        if loop.dt is not None:
            w[-1] = math.pi / loop.dt
        values = loop(w)
    for _ in range(40):
        if w.size >= max_points:
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = values[1:] / values[:-1]
            big = np.maximum(np.abs(values[1:]), np.abs(values[:-1]))
            coarse = (np.abs(np.angle(ratio)) > _MAX_PHASE_STEP) | (np.abs(np.log(np.abs(ratio))) > _MAX_LOG_GAIN_STEP)
        coarse &= np.isfinite(ratio) & (big > _NEGLIGIBLE_GAIN)
        idx = np.flatnonzero(coarse)
        if idx.size == 0:
            break
        idx = idx[: max(1, max_points - w.size)]
        mids = np.sqrt(w[idx] * w[idx + 1])
        new_values = loop(mids)
        w = np.insert(w, idx + 1, mids)
        values = np.insert(values, idx + 1, new_values)
    return w, values


def _extended_range(loop: LoopResponse) -> tuple[float, float]:
    """Widen the hinted band by decades while a gain crossover may still lie beyond it."""
    lo, hi = loop.omega_range
    decades = 12
    # every candidate decade at once: one evaluation of L below the band and one above it
    below = _values_at(loop, lo / 10.0 ** np.arange(decades + 1))
    m = np.abs(below)
    for k in range(decades):
        if np.isfinite(m[k + 1]) and m[k] < 1.0 and m[k + 1] > 1.01 * m[k]:
            lo = lo / 10.0
        else:
            break
    if loop.dt is None:
        m = np.abs(_values_at(loop, hi * 10.0 ** np.arange(decades + 1)))
        for k in range(decades):
            if np.isfinite(m[k + 1]) and m[k] > 1.0 and m[k + 1] < m[k] / 1.01:
                hi = hi * 10.0
            else:
                break
    return lo, hi


def _elementwise() -> ModuleType:
    """``scipy.optimize.elementwise``, loaded on first use.

    scipy's lazy submodules do not include it, and importing it at module
    level would load all of ``scipy.optimize`` (about 0.3 s) with every
    command, ``pidsynth --help`` included.
    """
    import scipy.optimize.elementwise

    return scipy.optimize.elementwise


def _roots(f: Callable[..., np.ndarray], a: np.ndarray, b: np.ndarray, *args: np.ndarray) -> np.ndarray:
    """Roots of the elementwise ``f(omega, *args)`` bracketed by ``[a_i, b_i]``, all at once, in ``log omega``.

    nan where the bracket's sign change was rounding noise (e.g. a loop whose
    phase sits on -180) or the search failed.
    """
    out = np.full(a.shape, np.nan)
    if a.size == 0:
        return out
    with np.errstate(all="ignore"):
        fa, fb = f(a, *args), f(b, *args)
    ok = np.isfinite(fa) & np.isfinite(fb) & (fa * fb <= 0)
    if not np.any(ok):
        return out

    def g(x: np.ndarray, *rest: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            return f(np.exp(x), *rest)

    # Chandrupatla's bracketing method on every bracket at once: one evaluation of L per iteration
    res = _elementwise().find_root(
        g,
        (np.log(a[ok]), np.log(b[ok])),
        args=tuple(arg[ok] for arg in args),
        tolerances={"xatol": 1e-14, "xrtol": 1e-14},
    )
    out[ok] = np.where(res.success, np.exp(res.x), np.nan)
    return out


def _dedupe(values: list[float]) -> list[float]:
    out: list[float] = []
    for v in sorted(values):
        if not out or abs(v - out[-1]) > 1e-9 * max(abs(v), 1e-300):
            out.append(v)
    return out


def _values_at(loop: LoopResponse, x: np.ndarray) -> np.ndarray:
    """L at the frequencies ``x``; nan where it is singular (an integrator at omega = 0)."""
    with np.errstate(all="ignore"):
        try:
            return loop(x)
        except (np.linalg.LinAlgError, ZeroDivisionError):
            # one singular point must not lose the others
            return np.array([_value_at(loop, float(v)) for v in np.ravel(x)], dtype=complex).reshape(np.shape(x))


def _value_at(loop: LoopResponse, x: float) -> complex:
    """L at one frequency; nan where it is singular (an integrator at omega = 0)."""
    with np.errstate(all="ignore"):
        try:
            return complex(loop(x))
        except (np.linalg.LinAlgError, ZeroDivisionError):
            return complex(math.nan, math.nan)


def _static_value(loop: LoopResponse, w: np.ndarray, values: np.ndarray) -> complex:
    """L(0) when the loop has a finite static gain, else nan.

    The grid starts well below the slowest dynamics, so a finite static gain
    agrees with the first grid value; an integrator evaluated at exactly
    omega = 0 can give a huge finite number of arbitrary sign instead, which
    this comparison rejects.
    """
    v0 = _value_at(loop, 0.0)
    if np.isfinite(v0) and np.isfinite(values[0]) and abs(values[0] - v0) <= 0.05 * abs(v0):
        return v0
    return complex(math.nan, math.nan)


#: ``evaluate(omega, loop) -> L_loop(omega)``, elementwise over two arrays of the same shape
LoopsEvaluation = Callable[[np.ndarray, np.ndarray], np.ndarray]


def separately(loops: Sequence[LoopResponse]) -> LoopsEvaluation:
    """The :data:`LoopsEvaluation` of independent loops: each one's own ``L`` at its points."""

    def evaluate(omega: np.ndarray, loop: np.ndarray) -> np.ndarray:
        out = np.empty(np.shape(omega), dtype=complex)
        for i in np.unique(loop):
            mask = loop == i
            out[mask] = loops[int(i)](omega[mask])
        return out

    return evaluate


def _crossovers(
    loops: Sequence[LoopResponse], grids: Sequence[tuple[np.ndarray, np.ndarray]], evaluate: LoopsEvaluation
) -> list[tuple[list[float], list[float]]]:
    """Each loop's gain crossovers (``log|L| = 0``) and phase crossovers (``Im L/|L| = 0`` with ``Re L < 0``).

    Every loop's brackets on its grid are polished in one search.
    """
    found: list[tuple[list[float], list[float]]] = []
    lo, hi, kind, which = [], [], [], []
    for i, (w, values) in enumerate(grids):
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.log(np.abs(values))
            g = values.imag / np.abs(values)
        wc = [float(w[k]) for k in np.flatnonzero(f == 0.0)]
        ok = np.isfinite(f[:-1]) & np.isfinite(f[1:])
        k_gain = np.flatnonzero(ok & (f[:-1] * f[1:] < 0))
        finite = np.isfinite(g)
        w180 = [float(w[k]) for k in np.flatnonzero(finite & (g == 0.0) & (values.real < 0))]
        bracket = finite[:-1] & finite[1:] & (g[:-1] * g[1:] < 0) & (values.real[:-1] < 0) & (values.real[1:] < 0)
        k_phase = np.flatnonzero(bracket)
        k = np.concatenate([k_gain, k_phase])
        lo.append(w[k])
        hi.append(w[k + 1])
        kind.append(np.concatenate([np.zeros(k_gain.size, int), np.ones(k_phase.size, int)]))
        which.append(np.full(k.size, i))
        found.append((wc, w180))

    def crossing(x: np.ndarray, kind: np.ndarray, which: np.ndarray) -> np.ndarray:
        v = evaluate(x, which)
        return np.where(kind == 0, np.log(np.abs(v)), v.imag / np.abs(v))

    kinds, loops_of = np.concatenate(kind), np.concatenate(which)
    roots = _roots(crossing, np.concatenate(lo), np.concatenate(hi), kinds, loops_of)
    good = np.isfinite(roots)
    phase = good & (kinds == 1)
    keep = np.zeros(roots.size, dtype=bool)
    if np.any(phase):
        v = evaluate(roots[phase], loops_of[phase])
        # a pole on the imaginary axis also flips the sign of Im L, through infinity
        keep[phase] = (v.real < 0) & (np.abs(v.imag) <= 1e-6 * np.abs(v))
    out = []
    for i, (loop, (w, values), (wc, w180)) in enumerate(zip(loops, grids, found)):
        mine = loops_of == i
        wc += [float(r) for r in roots[mine & good & (kinds == 0)]]
        w180 += [float(r) for r in roots[mine & keep]]
        # L is real at omega = 0 (if finite) and, for a discrete loop, at the Nyquist frequency
        ends = [(0.0, _static_value(loop, w, values))]
        if loop.dt is not None:
            ends.append((math.pi / loop.dt, _value_at(loop, math.pi / loop.dt)))
        for x, v0 in ends:
            if np.isfinite(v0) and v0.real < 0 and abs(v0.imag) <= 1e-9 * abs(v0):
                w180.append(x)
        out.append((_dedupe(wc), _dedupe(w180)))
    return out


def _peak_candidates(magnitude: np.ndarray, candidates: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The grid points whose neighbourhoods may hold the peak, and the grid with nan made -inf."""
    # nan (undefined) never wins; +inf (L = -1 on the grid) always does
    finite = np.where(np.isnan(magnitude), -np.inf, magnitude)
    interior = np.flatnonzero((finite[1:-1] >= finite[:-2]) & (finite[1:-1] >= finite[2:])) + 1
    picks = set(interior[np.argsort(finite[interior])[::-1][:candidates]].tolist())
    picks.add(int(np.argmax(finite)))
    return np.array(sorted(picks), dtype=int), finite


def _peaks(
    grids: Sequence[np.ndarray], magnitudes: Sequence[tuple[np.ndarray, np.ndarray]], evaluate: LoopsEvaluation
) -> list[list[tuple[float, float]]]:
    """Each loop's peaks of ``|S|`` and ``|T|``: the best grid points of every loop polished at once.

    Each candidate is a local grid maximum; the bracketing minimisation of
    ``-|S|`` or ``-|T|`` between its neighbours, in ``log omega``, replaces it
    when it finds a higher value.
    """
    best = [[(-math.inf, math.nan), (-math.inf, math.nan)] for _ in grids]
    left, centre, right, kind, which = [], [], [], [], []
    for i, (w, mags) in enumerate(zip(grids, magnitudes)):
        x = np.log(w)
        for k_s, magnitude in enumerate(mags):
            ks, finite = _peak_candidates(magnitude)
            for k in ks:
                best[i][k_s] = max(best[i][k_s], (float(finite[k]), float(w[k])))
                if 0 < k < w.size - 1 and np.isfinite(finite[k]) and np.isfinite(finite[k - 1] + finite[k + 1]):
                    left.append(x[k - 1])
                    centre.append(x[k])
                    right.append(x[k + 1])
                    kind.append(k_s)
                    which.append(i)
    if centre:
        kinds, loops_of = np.array(kind), np.array(which)

        def negative_peak(x: np.ndarray, kind: np.ndarray, which: np.ndarray) -> np.ndarray:
            with np.errstate(all="ignore"):
                v = evaluate(np.exp(x), which)
                return -np.where(kind == 0, 1.0, np.abs(v)) / np.abs(1.0 + v)

        # Chandrupatla's bracketing minimisation on every candidate at once; a flat bracket
        # (not strictly lower inside) is left at its grid value
        with np.errstate(all="ignore"):
            res = _elementwise().find_minimum(
                negative_peak,
                (np.array(left), np.array(centre), np.array(right)),
                args=(kinds, loops_of),
                tolerances={"xatol": 1e-12},
            )
        for i, k_s, ok, value, at in zip(loops_of, kinds, res.success, -res.f_x, res.x):
            if ok and np.isfinite(value):
                best[i][k_s] = max(best[i][k_s], (float(value), float(math.exp(at))))
    return best


def _sensitivities(
    loops: Sequence[LoopResponse], grids: Sequence[tuple[np.ndarray, np.ndarray]], evaluate: LoopsEvaluation
) -> list[SensitivityPeaks]:
    magnitudes = []
    for _w, values in grids:
        with np.errstate(divide="ignore", invalid="ignore"):
            s_mag = 1.0 / np.abs(1.0 + values)
            t_mag = np.abs(values) / np.abs(1.0 + values)
        # an integrator makes |T| -> 1 and |S| -> 0 as omega -> 0: nan-free limits
        infinite = ~np.isfinite(values)
        s_mag[infinite] = 0.0
        t_mag[infinite] = 1.0
        magnitudes.append((s_mag, t_mag))
    out = []
    for loop, (w, values), ((ms, w_ms), (mt, w_mt)) in zip(
        loops, grids, _peaks([w for w, _ in grids], magnitudes, evaluate)
    ):
        v0 = _static_value(loop, w, values)
        if not np.isfinite(v0) and abs(values[0]) > 1.0 and mt < 1.0:
            # an integrating loop: |T| -> 1 as omega -> 0
            mt, w_mt = 1.0, 0.0
        if np.isfinite(v0) and v0 != -1:
            if 1.0 / abs(1.0 + v0) > ms:
                ms, w_ms = 1.0 / abs(1.0 + v0), 0.0
            if abs(v0) / abs(1.0 + v0) > mt:
                mt, w_mt = abs(v0) / abs(1.0 + v0), 0.0
        out.append(SensitivityPeaks(ms, w_ms, mt, w_mt))
    return out


def sensitivity_peaks(loop: LoopResponse, *, points: int = 2000, max_points: int = 100_000) -> SensitivityPeaks:
    """Peaks of the sensitivity ``|S| = 1/|1+L|`` and complementary sensitivity ``|T|``.

    An infinite peak (``L = -1`` on the axis) is returned as inf. For an
    unstable closed loop the peaks are finite numbers without meaning; check
    stability separately (:mod:`pidsynth.analysis.closedloop`).
    """
    return _sensitivities([loop], [_grid(loop, points, max_points)], separately([loop]))[0]


def stability_margins(
    loop: LoopResponse,
    *,
    points: int = 2000,
    refine: bool = True,
    max_points: int = 100_000,
    known: tuple[np.ndarray, np.ndarray] | None = None,
) -> Margins:
    """Gain, phase and delay margins and sensitivity peaks of a loop.

    Parameters
    ----------
    loop
        The loop gain, e.g. from :func:`loop_response`.
    points
        Size of the initial logarithmic grid over ``loop.omega_range``.
    refine
        Refine the grid where L changes quickly and polish crossings and
        peaks (recommended). Without it only the initial grid is used:
        crossings are interpolated linearly in ``log omega`` and peaks are
        grid maxima.
    max_points
        Upper bound on the refined grid's size.
    known
        ``(omega, L(omega))`` already evaluated by the caller over the whole
        range (e.g. the verifier's frequency grid): the refinement starts from
        it instead of evaluating a grid of its own.

    Examples
    --------
    ``L(s) = exp(-0.1 s)/s`` crosses over at 1 rad/s with a phase margin of
    ``90 - 0.1·180/pi`` = 84.27 degrees, and its gain margin is ``5*pi`` = 15.71:

    >>> loop = loop_response(Plant.from_tf([1], [1, 0], delay=0.1))
    >>> m = stability_margins(loop)
    >>> round(m.pm, 2), round(m.wcp, 6), round(m.gm, 4)
    (84.27, 1.0, 15.708)
    """
    if refine:
        return stability_margins_of([loop], points=points, max_points=max_points, known=[known])[0]
    w, values = _grid(loop, points, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        wc = _linear_crossings(w, np.log(np.abs(values)))
        g = np.where(values.real < 0, values.imag / np.abs(values), np.nan)
        w180 = _linear_crossings(w, g)
        s_mag = 1.0 / np.abs(1.0 + values)
        t_mag = np.abs(values) / np.abs(1.0 + values)
    ks, kt = int(np.nanargmax(s_mag)), int(np.nanargmax(t_mag))
    peaks = SensitivityPeaks(float(s_mag[ks]), float(w[ks]), float(t_mag[kt]), float(w[kt]))
    wc_values = loop(np.asarray(wc, dtype=float)) if wc else np.zeros(0, complex)
    w180_values = loop(np.asarray(w180, dtype=float)) if w180 else np.zeros(0, complex)
    return _margins(wc, wc_values, w180, w180_values, peaks)


def stability_margins_of(
    loops: Sequence[LoopResponse],
    *,
    points: int = 2000,
    max_points: int = 100_000,
    known: Sequence[tuple[np.ndarray, np.ndarray] | None] | None = None,
    evaluate: LoopsEvaluation | None = None,
) -> list[Margins]:
    """:func:`stability_margins` (refined) of several loops, their crossings and peaks polished together.

    Parameters
    ----------
    loops
        The loop gains.
    points, max_points
        As in :func:`stability_margins`.
    known
        Per loop, ``(omega, L(omega))`` already evaluated, or None.
    evaluate
        ``evaluate(omega, loop) -> L_loop(omega)`` over arrays of points of
        several loops at once (default: each loop's own ``L`` at its points).
        Loops of one MIMO plant (each with the others closed) come from one
        evaluation of every loop's gain, so the polishing searches of all
        loops share their evaluations.
    """
    evaluate = evaluate or separately(loops)
    known = known if known is not None else [None] * len(loops)
    grids = [_grid(loop, points, max_points, k) for loop, k in zip(loops, known)]
    crossings = _crossovers(loops, grids, evaluate)
    peaks = _sensitivities(loops, grids, evaluate)
    # L at every crossing of every loop in one evaluation
    at = [np.asarray([*wc, *w180], dtype=float) for wc, w180 in crossings]
    which = np.concatenate([np.full(x.size, i) for i, x in enumerate(at)]) if at else np.zeros(0, int)
    values = evaluate(np.concatenate(at), which) if which.size else np.zeros(0, complex)
    out, offset = [], 0
    for (wc, w180), pk, x in zip(crossings, peaks, at):
        v = values[offset : offset + x.size]
        offset += x.size
        out.append(_margins(wc, v[: len(wc)], w180, v[len(wc) :], pk))
    return out


def _margins(
    wc: list[float], wc_values: np.ndarray, w180: list[float], w180_values: np.ndarray, peaks: SensitivityPeaks
) -> Margins:
    """The margins from the crossings, L at them, and the sensitivity peaks."""
    pms = np.remainder(np.angle(wc_values, deg=True), 360.0) - 180.0
    with np.errstate(divide="ignore"):
        gms = 1.0 / np.abs(w180_values)

    if gms.size and not np.all(np.isinf(gms)):
        with np.errstate(divide="ignore"):
            i = int(np.argmin(np.abs(np.log(gms))))
        gm, wcg = float(gms[i]), float(w180[i])
    else:
        gm, wcg = math.inf, math.nan
    if pms.size:
        j = int(np.argmin(np.abs(pms)))
        pm, wcp = float(pms[j]), float(wc[j])
    else:
        pm, wcp = math.inf, math.nan
    delay_margin = math.inf
    for wi, pmi in zip(wc, pms):
        if wi > 0:
            delay_margin = min(delay_margin, math.radians(float(np.remainder(pmi, 360.0))) / wi)
    with np.errstate(divide="ignore"):
        gm_db = 20.0 * math.log10(gm) if gm > 0 else -math.inf
    return Margins(
        gm=gm,
        gm_db=gm_db,
        pm=pm,
        wcg=wcg,
        wcp=wcp,
        ms=peaks.ms,
        w_ms=peaks.w_ms,
        mt=peaks.mt,
        w_mt=peaks.w_mt,
        delay_margin=delay_margin,
        all_gain_crossovers=tuple(float(v) for v in wc),
        all_phase_margins=tuple(float(v) for v in pms),
        all_phase_crossovers=tuple(float(v) for v in w180),
        all_gain_margins=tuple(float(v) for v in gms),
    )


def _linear_crossings(w: np.ndarray, f: np.ndarray) -> list[float]:
    """Zero crossings of f between grid points, linear in log omega."""
    out = []
    x = np.log(w)
    ok = np.isfinite(f[:-1]) & np.isfinite(f[1:]) & (f[:-1] * f[1:] < 0)
    for k in np.flatnonzero(ok):
        out.append(float(np.exp(x[k] - f[k] * (x[k + 1] - x[k]) / (f[k + 1] - f[k]))))
    return out
