"""The ultimate point of a loop: ultimate gain Ku and period Tu.

Two ways to find it:

* :func:`ultimate_point` reads it off the exact frequency response (dead time
  included as ``exp(-j*omega*L)``): the phase-crossover frequency ``wu`` where
  ``G(j*wu)`` lies on the negative real axis, and ``Ku = 1/|G(j*wu)|``.
* :func:`relay_experiment` simulates the Åström–Hägglund relay experiment on
  the exact sampled-data plant and estimates the same point from the
  limit cycle, the way it is done on a real machine.

The classic Ziegler–Nichols ultimate-gain method assumes that small
proportional gains give a stable loop and that increasing the gain eventually
reaches the stability limit. Plants for which that is false are refused with
a :class:`~pidsynth.errors.NotApplicableError` that says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy

from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import DiscretePlant, Plant, siso_channel

__all__ = ["UltimatePoint", "RelayResult", "ultimate_point", "relay_experiment"]

# Poles closer to the origin (or to z = 1) than this, relative to the plant's
# frequency scale, are integrators.
_INTEGRATOR_TOL = 1e-9
_GRID_POINTS = 6000


@dataclass(frozen=True)
class UltimatePoint:
    """Where a proportional loop reaches the stability limit.

    Attributes
    ----------
    ku
        Ultimate gain: the smallest proportional gain (in magnitude) that puts
        the closed loop on the stability limit. Negative for a plant with a
        negative static gain (the controller must then be reverse acting).
    tu
        Ultimate period ``2*pi/wu`` in seconds.
    wu
        Phase-crossover frequency in rad/s.
    """

    ku: float
    tu: float
    wu: float

    def as_dict(self) -> dict[str, float]:
        return {"ku": self.ku, "tu": self.tu, "wu": self.wu}


@dataclass(frozen=True, eq=False)
class RelayResult:
    """Outcome of a simulated relay-feedback experiment.

    Attributes
    ----------
    ku
        Ultimate-gain estimate ``4*d/(pi*a)`` (signed like the plant gain).
    tu
        Period of the steady limit cycle in seconds.
    amplitude
        Relay amplitude ``d`` (plant-input units).
    oscillation_amplitude
        Half the peak-to-peak output swing ``a`` of the steady limit cycle.
    t, y, u
        The simulated time grid, plant output and relay output.
    hysteresis
        Relay hysteresis ``eps`` (output units).
    phase_deg
        Phase of the identified point of the Nyquist curve: -180 without
        hysteresis, ``-180 + asin(eps/a)`` with it (describing-function value).
    point
        ``G(j*w)`` at the oscillation frequency measured from the first
        harmonics of ``y`` and ``u`` over whole periods.
    dt
        Sample time of the simulation in seconds.
    """

    ku: float
    tu: float
    amplitude: float
    oscillation_amplitude: float
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    hysteresis: float
    phase_deg: float
    point: complex
    dt: float

    @property
    def wu(self) -> float:
        """Oscillation frequency ``2*pi/tu`` in rad/s."""
        return 2.0 * math.pi / self.tu


# ---------------------------------------------------------------------- helpers
def _response(plant: Plant | DiscretePlant, omega: np.ndarray | float) -> np.ndarray:
    return plant.frequency_response(np.atleast_1d(omega))[0, 0]


@dataclass(frozen=True)
class _Classification:
    integrators: int
    scale: float  # a typical frequency of the plant, rad/s


def _classify(plant: Plant | DiscretePlant) -> _Classification:
    """Count integrators and refuse plants the ultimate-gain method cannot handle."""
    poles = plant.poles()
    if isinstance(plant, DiscretePlant):
        nyquist = math.pi / plant.dt
        # Shift registers of the dead time give poles at z = 0; they are not dynamics.
        s_poles = np.log(poles[np.abs(poles) > 1e-12].astype(complex)) / plant.dt
        integ = np.abs(poles - 1.0) < 1e-7
        unstable = (np.abs(poles) > 1.0 + 1e-9) & ~integ
        marginal = (np.abs(np.abs(poles) - 1.0) <= 1e-9) & ~integ
        finite = np.abs(s_poles)
        scale = float(np.median(finite[finite > 0])) if np.any(finite > 0) else nyquist / 10
    else:
        mags = np.abs(poles)
        scale = float(np.median(mags[mags > 0])) if np.any(mags > 0) else 1.0
        integ = mags < _INTEGRATOR_TOL * max(scale, 1.0)
        unstable = (poles.real > 1e-12 * max(scale, 1.0)) & ~integ
        marginal = (np.abs(poles.real) <= 1e-12 * max(scale, 1.0)) & ~integ
    if np.any(unstable):
        raise NotApplicableError(
            "the plant is open-loop unstable (poles "
            f"{_fmt_poles(poles[unstable])}); the ultimate-gain method assumes a plant that "
            "small proportional gains keep stable. Stabilise it first (an inner loop) or use a "
            "model-based design such as 'rootlocus'"
        )
    if np.any(marginal):
        raise NotApplicableError(
            f"the plant has undamped poles {_fmt_poles(poles[marginal])} on the stability "
            "boundary; the ultimate-gain method needs a plant that small proportional gains "
            "keep stable. Add damping to the model or use a model-based design"
        )
    count = int(np.sum(integ))
    if count > 1:
        raise NotApplicableError(
            f"the plant has {count} integrators; proportional control cannot stabilise a "
            "multiple integrator, so there is no ultimate gain. Use a design with derivative "
            "action (e.g. 'rootlocus' on a model with a lead, or the optimizer)"
        )
    return _Classification(count, scale)


def _fmt_poles(poles: np.ndarray) -> str:
    return "[" + ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" if abs(p.imag) > 0 else f"{p.real:.4g}" for p in poles) + "]"


def _gain_sign(plant: Plant | DiscretePlant, info: _Classification) -> float:
    """+1 for a direct-acting plant, -1 for a reverse-acting one (static/low-frequency gain)."""
    w = 1e-6 * info.scale
    if isinstance(plant, DiscretePlant):
        w = min(w, 1e-6 * math.pi / plant.dt)
    g = complex(_response(plant, w)[0])
    if info.integrators:
        # G ~ r/(j w) at low frequency; r's sign decides the direction.
        r = (1j * w * g).real
        return 1.0 if r >= 0 else -1.0
    return 1.0 if g.real >= 0 else -1.0


def _frequency_grid(plant: Plant | DiscretePlant, info: _Classification) -> np.ndarray:
    if isinstance(plant, DiscretePlant):
        nyquist = math.pi / plant.dt
        low = min(1e-4 * info.scale, 1e-4 * nyquist)
        grid = np.geomspace(low, nyquist, _GRID_POINTS)
        grid[-1] = nyquist
        return grid
    poles = plant.poles()
    mags = np.abs(poles)
    mags = mags[mags > _INTEGRATOR_TOL * max(info.scale, 1.0)]
    lo = float(mags.min()) if mags.size else 1.0
    hi = float(mags.max()) if mags.size else 1.0
    delay = plant.total_delay(0, 0)
    if delay > 0:
        lo = min(lo, 1.0 / delay)
        # Beyond many multiples of pi/L the crossings only shrink for a proper plant.
        hi = max(hi, 200.0 * math.pi / delay)
    return np.geomspace(1e-3 * lo, 1e3 * hi, _GRID_POINTS)


def _negative_real_crossings(
    plant: Plant | DiscretePlant, sign: float, grid: np.ndarray
) -> list[tuple[float, complex]]:
    """Frequencies where ``sign*G(jw)`` crosses the negative real axis, the largest ``|G|`` first.

    Only the brackets whose grid estimate of ``|G|`` is within a few per cent of
    the largest one are refined: a dead time alone gives a crossing every
    ``2*pi/L`` rad/s and only the largest matters.
    """
    g = sign * _response(plant, grid)
    rel = g.imag / np.maximum(np.abs(g), 1e-300)
    left, right = rel[:-1], rel[1:]
    brackets = np.flatnonzero(((left * right < 0) | (left == 0.0)) & ((g[:-1].real < 0) | (g[1:].real < 0)))
    found: list[tuple[float, complex]] = []
    if brackets.size:
        estimate = np.maximum(np.abs(g[brackets]), np.abs(g[brackets + 1]))
        keep = brackets[estimate >= 0.95 * estimate.max()][:50]

        def imag_at(w: float) -> float:
            value = sign * complex(_response(plant, w)[0])
            return value.imag / max(abs(value), 1e-300)

        for k in keep:
            if rel[k] == 0.0:
                w = float(grid[k])
            else:
                w = scipy.optimize.brentq(
                    imag_at, grid[k], grid[k + 1], xtol=1e-14 * grid[k + 1], rtol=1e-14, maxiter=200
                )
            value = sign * complex(_response(plant, w)[0])
            if value.real < 0:
                found.append((float(w), value))
    if isinstance(plant, DiscretePlant):
        # At the Nyquist frequency G is real: a negative value is a crossing at z = -1.
        last = complex(g[-1])
        nyquist = float(grid[-1])
        if (
            last.real < 0
            and abs(last.imag) <= 1e-9 * abs(last)
            and all(abs(w - nyquist) > 1e-12 * nyquist for w, _ in found)
        ):
            found.append((nyquist, last))
    return found


# ---------------------------------------------------------------------- public API
def ultimate_point(plant: Plant | DiscretePlant, *, output: int = 0, input: int = 0) -> UltimatePoint:
    """The ultimate gain and period of one channel under proportional control.

    The smallest proportional gain that puts the loop on the stability limit
    is ``Ku = 1/|G(j*wu)|`` at the crossing of the negative real axis with the
    largest ``|G|`` (for ordinary low-pass plants: the lowest frequency where
    the phase is -180°). Crossings are bracketed on a dense logarithmic grid of
    the exact frequency response (dead time as ``exp(-j*w*L)``; for a
    :class:`DiscretePlant` on ``(0, pi/dt]``, including ``z = -1``) and refined
    with Brent's method.

    Parameters
    ----------
    plant
        A continuous :class:`Plant` (exact delays) or a :class:`DiscretePlant`.
    output, input
        The channel to close the loop on.

    Returns
    -------
    UltimatePoint
        ``ku`` is negative for a plant with negative static gain.

    Raises
    ------
    NotApplicableError
        When the phase never reaches -180° (e.g. a mass–spring–damper axis:
        the ultimate gain is infinite), for open-loop unstable plants, plants
        with undamped poles or with more than one integrator. A single
        integrator (the textbook chapter's example 5.3.2) is supported.
    """
    siso = siso_channel(plant, output, input)
    info = _classify(siso)
    sign = _gain_sign(siso, info)
    grid = _frequency_grid(siso, info)
    crossings = _negative_real_crossings(siso, sign, grid)
    if not crossings:
        raise NotApplicableError(
            "the phase of the loop never reaches -180°, so proportional control never reaches "
            "the stability limit: the ultimate gain is infinite and the ultimate-gain "
            "(Ziegler–Nichols, Tyreus–Luyben) rules have nothing to work with. This is the case "
            "of a pure mass–spring–damper axis. Add the lags the real loop has (amplifier or "
            "sensor lag, the computation delay, the sample-and-hold of a digital controller) "
            "or use a rule that needs a model instead (e.g. 'rootlocus', 'zn-frequency')"
        )
    # Largest |G| gives the smallest gain; near-ties go to the lowest frequency.
    largest = max(abs(g) for _, g in crossings)
    best_w, best_g = min((item for item in crossings if abs(item[1]) >= largest * (1 - 1e-9)), key=lambda item: item[0])
    ku = sign / abs(best_g)
    return UltimatePoint(ku=float(ku), tu=2.0 * math.pi / best_w, wu=float(best_w))


def relay_experiment(
    plant: Plant | DiscretePlant,
    *,
    amplitude: float = 1.0,
    hysteresis: float = 0.0,
    dt: float | None = None,
    periods: int = 20,
    duration: float | None = None,
    output: int = 0,
    input: int = 0,
) -> RelayResult:
    """Simulate Åström–Hägglund relay feedback and estimate the ultimate point.

    The loop is ``u = d*sign(r - y)`` with ``r = 0`` (a relay with hysteresis
    ``eps`` switches to ``+d`` when ``e > eps`` and to ``-d`` when
    ``e < -eps``), started with ``u = +d``. The plant is the exact ZOH
    sampled-data model ``plant.discretize(dt)`` (dead time exact), so the
    relay acts at the sample instants like a digital implementation.

    Estimates: ``tu`` is the mean spacing of the upward zero crossings of
    ``y`` over the second half of the record, ``a`` half its peak-to-peak
    swing, and ``ku = 4*d/(pi*a)`` (the describing function of the relay).
    With hysteresis the describing function is
    ``N(a) = 4*d/(pi*a**2) * (sqrt(a**2 - eps**2) - j*eps)``: ``|N| = 4*d/(pi*a)``
    is unchanged, but the oscillation sits where ``G`` has the phase
    ``-180° + asin(eps/a)`` (reported as ``phase_deg``), i.e. below the true
    ultimate frequency. The describing function neglects the harmonics, so
    expect a few per cent of error against :func:`ultimate_point`.

    Parameters
    ----------
    plant
        A continuous :class:`Plant` (sampled here at ``dt``) or a
        :class:`DiscretePlant` (simulated at its own sample time).
    amplitude
        Relay amplitude ``d`` > 0.
    hysteresis
        Relay hysteresis ``eps`` >= 0 in output units.
    dt
        Simulation sample time; default ``tu/200`` from :func:`ultimate_point`.
    periods
        How many expected periods to simulate (at least 6).
    duration
        Length of the record in seconds (default ``periods`` expected periods).
    output, input
        The channel.

    Raises
    ------
    NotApplicableError
        When no steady oscillation appears, or when no expected period is
        available (phase never reaches -180°) and ``dt``/``duration`` are not given.
    """
    if not (math.isfinite(amplitude) and amplitude > 0):
        raise NotApplicableError(f"the relay amplitude must be a positive number, found {amplitude!r}")
    if not (math.isfinite(hysteresis) and hysteresis >= 0):
        raise NotApplicableError(f"the relay hysteresis must be >= 0, found {hysteresis!r}")
    if periods < 6:
        raise NotApplicableError(f"simulate at least 6 periods to reach a steady limit cycle, found periods={periods}")
    siso = siso_channel(plant, output, input)
    info = _classify(siso)
    sign = _gain_sign(siso, info)

    expected: float | None = None
    try:
        expected = ultimate_point(siso).tu
    except NotApplicableError as exc:
        if (dt is None and not isinstance(siso, DiscretePlant)) or duration is None:
            raise NotApplicableError(
                f"cannot plan the relay experiment: {exc}. Pass dt= and duration= to simulate anyway"
            ) from exc

    if isinstance(siso, DiscretePlant):
        sampled = siso
        step = siso.dt
    else:
        if dt is not None:
            step = float(dt)
        elif expected is not None:
            step = expected / 200.0
        else:  # (not reached: without an expected period and dt, the except clause above has raised)
            raise NotApplicableError("cannot plan the relay experiment without an expected period: pass dt=")
        if not (math.isfinite(step) and step > 0):
            raise NotApplicableError(f"the simulation sample time must be positive, found {dt!r}")
        sampled = siso.discretize(step)
    # Hysteresis lowers the oscillation frequency: leave room for the longer period.
    if duration is not None:
        length = duration
    elif expected is not None:
        length = periods * expected * (1.0 + 4.0 * hysteresis / amplitude + 0.25)
    else:  # (not reached: without an expected period and duration, the except clause above has raised)
        raise NotApplicableError("cannot plan the relay experiment without an expected period: pass duration=")
    n = math.ceil(length / step) + 1

    A, B, C, D = sampled.A, sampled.B[:, 0], sampled.C[0], float(sampled.D[0, 0])
    x = np.zeros(A.shape[0])
    y = np.empty(n)
    u = np.empty(n)
    level = sign * amplitude
    u_prev = level
    for k in range(n):
        # The relay sees the sample before its new decision; D acts with the held input.
        yk = float(C @ x) + D * u_prev
        e = -yk
        if e > hysteresis:
            uk = level
        elif e < -hysteresis:
            uk = -level
        else:
            uk = u_prev
        y[k] = yk
        u[k] = uk
        x = A @ x + B * uk
        u_prev = uk
    t = np.arange(n) * step
    return _analyse_relay(t, y, u, amplitude, hysteresis, sign, step)


def _analyse_relay(
    t: np.ndarray, y: np.ndarray, u: np.ndarray, d: float, eps: float, sign: float, step: float
) -> RelayResult:
    half = t.size // 2
    ts, ys = t[half:], y[half:]
    centre = 0.5 * (ys.max() + ys.min())
    yc = ys - centre
    up = np.flatnonzero((yc[:-1] < 0) & (yc[1:] >= 0))
    if up.size < 4:
        raise NotApplicableError(
            "no steady relay oscillation: fewer than four periods in the second half of the "
            "record. Simulate longer (periods=, duration=) or check that the loop can oscillate"
        )
    frac = -yc[up] / (yc[up + 1] - yc[up])
    crossings = ts[up] + frac * (ts[up + 1] - ts[up])
    spacing = np.diff(crossings)
    tu = float(np.mean(spacing))
    if np.std(spacing) > 0.02 * tu + 2 * step:
        raise NotApplicableError(
            f"the relay oscillation has not settled (period varies by {np.std(spacing) / tu:.1%}); "
            "simulate longer or reduce the sample time"
        )
    a = 0.5 * float(ys.max() - ys.min())
    if not a > 0:
        raise NotApplicableError("the plant output does not oscillate under relay feedback")
    # First harmonics over whole periods give the Nyquist point the limit cycle sits on.
    mask = (t >= crossings[0]) & (t < crossings[-1])
    w = 2 * math.pi / tu
    basis = np.exp(-1j * w * t[mask])
    y1 = np.sum((y[mask] - centre) * basis)
    u1 = np.sum(u[mask] * basis)
    point = complex(y1 / u1) if abs(u1) > 0 else complex("nan")
    ku = sign * 4.0 * d / (math.pi * a)
    phase = -180.0 + (math.degrees(math.asin(min(eps / a, 1.0))) if eps > 0 else 0.0)
    return RelayResult(
        ku=float(ku),
        tu=tu,
        amplitude=d,
        oscillation_amplitude=a,
        t=t,
        y=y,
        u=u,
        hysteresis=eps,
        phase_deg=phase,
        point=point,
        dt=step,
    )
