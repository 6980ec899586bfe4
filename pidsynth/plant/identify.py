"""First-order-plus-dead-time (FOPDT) models from step-response data.

:func:`identify_fopdt` fits ``K exp(-L s)/(T s + 1)`` to a recorded step
response by one of the classical graphical methods or by least squares;
:func:`identify_plant_fopdt` does it for a :class:`~pidsynth.plant.lti.Plant`
from its exact step response.

Methods
-------
``"tangent"``
    Ziegler & Nichols (1942): the tangent at the inflection point (the point of
    maximum slope). ``L`` is where it crosses the initial value and ``T`` the
    time it takes from there to reach the final value, i.e. ``T = K/slope``.
``"tangent-63"``
    The same ``L``; ``T = t63 - L`` where ``t63`` is the time the response
    reaches 63.2 % of its change (Åström & Hägglund, *PID Controllers: Theory,
    Design and Tuning*, 2nd ed., ISA 1995). It matches the response better at ``t63``.
``"two-point"``
    C. L. Smith, *Digital Computer Process Control* (1972): with ``t28`` and
    ``t63`` the times to reach ``1 - exp(-1/3)`` (28.3 %) and ``1 - exp(-1)``
    (63.2 %), ``T = 1.5 (t63 - t28)`` and ``L = t63 - T``.
``"least-squares"``
    ``K``, ``T`` and ``L`` minimising the squared output error
    (:func:`scipy.optimize.least_squares`, bounded ``T > 0``, ``L >= 0``),
    started from the two-point estimate.

All four are exact for data that already is an FOPDT step response: the slope
at the point of maximum slope is computed from one-sided local polynomial
fits, so the corner at ``t = L`` of such data is not smeared by a difference
quotient that straddles it, and crossing times are interpolated by local cubics.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

import numpy as np
import scipy

from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.fopdt import FOPDT
from pidsynth.plant.lti import Plant

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["Method", "METHODS", "identify_fopdt", "identify_plant_fopdt"]

Method = Literal["tangent", "tangent-63", "two-point", "least-squares"]
METHODS: tuple[Method, ...] = ("tangent", "tangent-63", "two-point", "least-squares")

_LEVEL_28 = 1.0 - math.exp(-1.0 / 3.0)
_LEVEL_63 = 1.0 - math.exp(-1.0)
# A normalised sample below this has not left the initial value (exact data).
_DEPARTURE = 1e-9


def identify_fopdt(
    t: ArrayLike,
    y: ArrayLike,
    *,
    step_size: float = 1.0,
    method: Method = "tangent",
    initial_value: float | None = None,
    step_time: float | None = None,
) -> FOPDT:
    """Fit an FOPDT model to a step response.

    Parameters
    ----------
    t
        Increasing sample times in seconds (uniform or not).
    y
        Output samples; the record must have settled at its end.
    step_size
        Size of the input step (input units); ``K = (y_final - y_initial)/step_size``.
    method
        ``"tangent"``, ``"tangent-63"``, ``"two-point"`` or ``"least-squares"``
        (see the module documentation).
    initial_value
        Output before the step (default ``y[0]``).
    step_time
        When the step was applied (default ``t[0]``).

    Returns
    -------
    FOPDT
        With ``method`` set to the method used.

    Raises
    ------
    PlantError
        For malformed data, a record that has not settled or shows no response,
        or an unknown method.
    """
    if method not in METHODS:
        raise PlantError(f"unknown identification method {method!r}; expected one of {', '.join(METHODS)}")
    t_arr = np.asarray(t, dtype=float)
    y_arr = np.asarray(y, dtype=float)
    if t_arr.ndim != 1 or y_arr.shape != t_arr.shape:
        raise PlantError(f"t and y must be 1-D arrays of the same length, found shapes {t_arr.shape} and {y_arr.shape}")
    if t_arr.size < 10:
        raise PlantError(f"a step response needs at least 10 samples, found {t_arr.size}")
    if not (np.all(np.isfinite(t_arr)) and np.all(np.isfinite(y_arr))):
        raise PlantError("the step-response data contain NaN or inf")
    if np.any(np.diff(t_arr) <= 0):
        raise PlantError("the sample times t must be strictly increasing")
    if not (isinstance(step_size, (int, float)) and math.isfinite(step_size) and step_size != 0):
        raise PlantError(f"step_size must be a non-zero finite number, found {step_size!r}")
    t0 = float(t_arr[0]) if step_time is None else float(step_time)
    y0 = float(y_arr[0]) if initial_value is None else float(initial_value)
    y_final = float(y_arr[-1])
    change = y_final - y0
    if abs(change) <= 1e-12 * max(1.0, float(np.max(np.abs(y_arr)))):
        raise PlantError(
            "the output does not change between the start and the end of the record: no step response to fit"
        )
    tail = y_arr[-max(2, t_arr.size // 20) :]
    if float(np.max(tail) - np.min(tail)) > 0.01 * abs(change):
        raise PlantError(
            "the record has not settled: the last 5 % of the samples still move by more than "
            "1 % of the total change. Record longer, until the output is steady"
        )
    z = (y_arr - y0) / change
    gain = change / step_size
    if method == "least-squares":
        start = _two_point(t_arr, z, t0)
        K, T, L = _least_squares(t_arr, y_arr, y0, step_size, t0, gain, start)
        return FOPDT(K, T, L, method)
    if method == "two-point":
        T, L = _two_point(t_arr, z, t0)
    else:
        L, T = _tangent(t_arr, z, t0, method)
    return FOPDT(gain, T, L, method)


def identify_plant_fopdt(
    plant: Plant,
    *,
    method: Method = "tangent",
    input: int = 0,
    output: int = 0,
) -> FOPDT:
    """An FOPDT model of one channel of a plant, from its exact step response.

    The step response is computed exactly (matrix exponential, delay as a
    shift) on a uniform grid long enough to settle to ~1e-10 (25 time
    constants of the slowest pole after the dead time), with 20000 samples
    over the response after the dead time. When the channel is exactly first order plus dead time
    (one pole, no zero) the model is returned exactly, with ``method="exact"``.

    Raises
    ------
    NotApplicableError
        For integrating, unstable or undamped plants, plants with direct
        feedthrough and plants with zero static gain: their step response does
        not settle to a non-zero value or jumps at the step,
        which every FOPDT-based rule (zn-step, chr-*, cohen-coon, amigo, simc,
        imc) needs.
    """
    if not isinstance(plant, Plant):
        raise PlantError(f"expected a Plant, found {type(plant).__name__}")
    if not (0 <= output < plant.noutputs and 0 <= input < plant.ninputs):
        raise PlantError(
            f"channel output={output}, input={input} does not exist: the plant has "
            f"{plant.noutputs} output(s) and {plant.ninputs} input(s)"
        )
    siso = plant if plant.is_siso else plant.subsystem(output, input)
    delay = siso.total_delay(0, 0)
    poles = siso.poles()
    mags = np.abs(poles)
    scale = float(mags.max()) if mags.size else 1.0
    fopdt_rules = "zn-step, chr-*, cohen-coon, amigo, simc and imc"
    if np.any(mags <= 1e-9 * max(scale, 1.0)):
        raise NotApplicableError(
            "the plant integrates (a pole at s = 0): its step response ramps and never settles, "
            f"so there is no FOPDT model and the rules that need one ({fopdt_rules}) do not apply. "
            "Rules that need the ultimate point (zn-ultimate, tyreus-luyben) handle a single "
            "integrator; 'rootlocus' works on the model itself"
        )
    if np.any(poles.real >= 0):
        raise NotApplicableError(
            "the plant is unstable or undamped (poles with Re >= 0): its step response does not "
            f"settle, so there is no FOPDT model and {fopdt_rules} do not apply. "
            "Stabilise the loop first or use a model-based design ('rootlocus')"
        )
    if siso.nstates == 0:
        raise NotApplicableError("the plant is a static gain (no dynamics): an FOPDT model needs a time constant")
    if abs(float(siso.D[0, 0])) > 0:
        raise NotApplicableError(
            "the plant has direct feedthrough (D != 0): its output jumps at the step, which no FOPDT "
            f"model reproduces, so {fopdt_rules} do not apply. Use a rule that needs the ultimate point "
            "or the plant model ('zn-ultimate', 'rootlocus')"
        )
    dc = float(np.real(siso.dc_gain()[0, 0]))
    peak = float(np.max(np.abs(siso.frequency_response(np.geomspace(1e-3, 1e3, 61) * float(np.median(mags)))[0, 0])))
    if abs(dc) <= 1e-10 * max(peak, 1e-300):
        raise NotApplicableError(
            "the plant has zero static gain (a zero at s = 0): its step response returns to zero, "
            f"so there is no FOPDT model and {fopdt_rules} do not apply"
        )
    first_order = _single_pole(siso)
    if first_order is not None:
        return FOPDT(dc, first_order, float(delay), "exact")

    slowest = float(np.min(-poles.real))
    settle = 25.0 / slowest
    end = delay + settle
    # 20000 samples over the response itself: the local fits of the methods
    # need the dominant dynamics resolved; a much faster lag only rounds the
    # corner at the dead time, which the corner fit handles.
    count = int(min(200001, math.ceil(20000.0 * end / settle) + 1))
    t = np.linspace(0.0, end, count)
    y = siso.step_response(t)[0]
    return identify_fopdt(t, y, step_size=1.0, method=method, initial_value=0.0, step_time=0.0)


def _single_pole(plant: Plant) -> float | None:
    """The time constant when the channel is one pole and no zero (after cancellations)."""
    num, den = (np.asarray(v, dtype=float) for v in plant.tf())
    num = num[np.flatnonzero(np.abs(num) > 1e-12 * np.max(np.abs(num)))[0] :]
    den = den[np.flatnonzero(np.abs(den) > 1e-12 * np.max(np.abs(den)))[0] :]
    zeros = list(np.roots(num)) if num.size > 1 else []
    poles = list(np.roots(den))
    scale = max([1.0] + [abs(p) for p in poles])
    # Unobservable or uncontrollable states (e.g. of a MIMO channel) show as cancelling pairs.
    for zero in list(zeros):
        match = [p for p in poles if abs(p - zero) <= 1e-7 * scale]
        if match:
            poles.remove(match[0])
            zeros.remove(zero)
    if zeros or len(poles) != 1 or abs(poles[0].imag) > 0:
        return None
    return float(-1.0 / poles[0].real)


# ---------------------------------------------------------------------- graphical methods
def _departure_index(z: np.ndarray) -> int:
    """First sample that has left the initial value."""
    moved = np.flatnonzero(np.abs(z) > _DEPARTURE)
    return int(moved[0]) if moved.size else 0


def _max_slope_point(t: np.ndarray, z: np.ndarray) -> tuple[float, float, float]:
    """(time, normalised value, slope) at the point of maximum slope of ``z``."""
    chords = np.diff(z) / np.diff(t)
    i_max = int(np.argmax(chords))
    j0 = _departure_index(z)
    if i_max in (j0 - 1, j0) and j0 + 4 <= z.size:
        corner = _corner(t, z, j0)
        if corner is not None:
            return corner
    return _inflection(t, z, i_max)


def _corner(t: np.ndarray, z: np.ndarray, j0: int) -> tuple[float, float, float] | None:
    """The response leaves its initial value with its largest slope (a corner, as in FOPDT data).

    A cubic through the first samples after the corner, extrapolated back to
    where it meets the initial value, gives the corner time and the slope just
    after it.
    """
    idx = np.arange(j0, min(j0 + 4, z.size))
    h = float(t[idx[-1]] - t[idx[0]]) / max(idx.size - 1, 1)
    u = (t[idx] - t[j0]) / h
    coef = np.polyfit(u, z[idx], idx.size - 1)
    lower = (t[j0 - 1] - t[j0]) / h if j0 > 0 else -1.0
    roots = np.roots(coef)
    real = roots[np.abs(roots.imag) < 1e-9].real
    # The corner may sit exactly on the last resting sample (u = lower).
    valid = real[(real >= lower - 0.25) & (real <= 1e-9)]
    if valid.size == 0:
        return None
    root = float(valid.max())
    slope = float(np.polyval(np.polyder(coef), root)) / h
    if not slope > 0:
        return None
    return float(t[j0] + root * h), 0.0, slope


def _inflection(t: np.ndarray, z: np.ndarray, i_max: int) -> tuple[float, float, float]:
    """Maximum slope of a smooth response: where a local quartic's second derivative vanishes."""
    lo, hi = max(0, i_max - 4), min(z.size, i_max + 6)
    idx = np.arange(lo, hi)
    centre = t[i_max]
    h = float(t[idx[-1]] - t[idx[0]]) / max(idx.size - 1, 1)
    u = (t[idx] - centre) / h
    degree = min(4, idx.size - 1)
    coef = np.polyfit(u, z[idx], degree)
    d1 = np.polyder(coef)
    d2 = np.polyder(d1)
    candidates = [0.5]
    if d2.size:
        roots = np.roots(d2) if d2.size > 1 else np.array([])
        real = roots[np.abs(roots.imag) < 1e-9].real
        inside = real[(real >= u[0]) & (real <= u[-1])]
        candidates.extend(inside.tolist())
    best = max(candidates, key=lambda v: float(np.polyval(d1, v)))
    slope = float(np.polyval(d1, best)) / h
    return float(centre + best * h), float(np.polyval(coef, best)), slope


def _crossing(t: np.ndarray, z: np.ndarray, level: float) -> float:
    """First time the normalised response reaches ``level`` (local cubic interpolation)."""
    above = np.flatnonzero(z >= level)
    if above.size == 0:
        raise PlantError(f"the response never reaches {level:.1%} of its final change")
    k = int(above[0])
    if k == 0:
        return float(t[0])
    j0 = _departure_index(z)
    a, b = t[k - 1], t[k]
    # Four samples around [t[k-1], t[k]], all after the response has left its
    # initial value so that a corner (dead time) is not inside the fit.
    for lo in (k - 2, k - 1, k - 3):
        if lo >= max(j0, 0) and lo + 4 <= z.size and lo <= k - 1:
            idx = np.arange(lo, lo + 4)
            h = float(b - a)
            coef = np.polyfit((t[idx] - a) / h, z[idx] - level, 3)
            roots = np.roots(coef)
            real = roots[np.abs(roots.imag) < 1e-9].real
            inside = real[(real >= -1e-9) & (real <= 1 + 1e-9)]
            if inside.size:
                return float(a + inside.min() * h)
            break
    frac = (level - z[k - 1]) / (z[k] - z[k - 1])
    return float(a + frac * (b - a))


def _tangent(t: np.ndarray, z: np.ndarray, t0: float, method: str) -> tuple[float, float]:
    t_point, z_point, slope = _max_slope_point(t, z)
    if not slope > 0:
        raise PlantError("the step response has no rising part to draw a tangent on")
    dead = t_point - z_point / slope - t0
    dead = max(dead, 0.0)
    if method == "tangent":
        lag = 1.0 / slope
    else:
        lag = _crossing(t, z, _LEVEL_63) - t0 - dead
        if not lag > 0:
            raise PlantError(
                "the 63 % point comes before the tangent's dead time; the response is not "
                "FOPDT-like. Try method='two-point' or 'least-squares'"
            )
    return dead, lag


def _two_point(t: np.ndarray, z: np.ndarray, t0: float) -> tuple[float, float]:
    t28 = _crossing(t, z, _LEVEL_28) - t0
    t63 = _crossing(t, z, _LEVEL_63) - t0
    lag = 1.5 * (t63 - t28)
    if not lag > 0:
        raise PlantError("the 28 % and 63 % points coincide; the data cannot be fitted by the two-point method")
    dead = max(t63 - lag, 0.0)
    return lag, dead


def _least_squares(
    t: np.ndarray, y: np.ndarray, y0: float, step: float, t0: float, gain: float, start: tuple[float, float]
) -> tuple[float, float, float]:
    lag0, dead0 = start
    span = float(t[-1] - t0)
    scale = np.array([abs(gain), lag0, max(lag0, dead0)])

    def model(p: np.ndarray) -> np.ndarray:
        K, T, L = p
        shifted = np.maximum(t - t0 - L, 0.0)
        return y0 + step * K * (1.0 - np.exp(-shifted / T))

    def residual(p: np.ndarray) -> np.ndarray:
        return model(p) - y

    lower = np.array([-np.inf, 1e-9 * lag0, 0.0])
    upper = np.array([np.inf, np.inf, span])
    x0 = np.clip(np.array([gain, lag0, dead0]), lower, upper)
    fit = scipy.optimize.least_squares(
        residual, x0, bounds=(lower, upper), x_scale=scale, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000
    )
    K, T, L = (float(v) for v in fit.x)
    return K, T, L
