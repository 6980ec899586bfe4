"""Step-response metrics measured on sampled data.

:func:`step_info` measures rise time, settling time, overshoot, undershoot and
peak on a response ``y(t)`` given on a time grid. With ``interpolate=False``
the definitions are exactly those of python-control 0.10's ``step_info`` on
response data (and of MATLAB's ``stepinfo``): every time is a sample time.
With ``interpolate=True`` (the default) the level crossings that define the
rise and settling times are located by linear interpolation between the two
samples that bracket them, so the result no longer moves by a whole sample
when the grid changes.

Definitions (``y0`` the initial value, ``yf`` the final value, ``A = yf - y0``
the step amplitude, ``sgn = sign(A)``):

* rise time: from the first time ``sgn*(y - y0) >= lo*|A|`` to the first time
  ``sgn*(y - y0) >= hi*|A|`` (``rise_levels = (lo, hi)``, default 10 %-90 %);
* settling time: the last time ``|y - yf| >= band*|A|``, i.e. the instant after
  which the response stays inside the band (``settling_band``, default 2 %);
* overshoot: ``100*(max(sgn*(y - y0)) - |A|)/|A|`` percent, at least 0;
* undershoot: ``-100*min(sgn*(y - y0))/|A|`` percent, at least 0 (the initial
  wrong-way excursion of a non-minimum-phase response);
* peak: ``max |y - y0|`` and the first time it is reached;
* settling min / max: extremes of ``y`` from the first sample past the upper
  rise level onwards, the final value included.

For ``y0 = 0`` these coincide with python-control and MATLAB. Cases in which
a metric is undefined give ``nan`` (and ``inf`` where "longer than the
record" is the honest answer); :attr:`StepInfo.notes` says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["StepInfo", "step_info"]


@dataclass(frozen=True)
class StepInfo:
    """Characteristics of one step response.

    Attributes
    ----------
    rise_time
        Seconds from the lower to the upper rise level; ``inf`` when the upper
        level is never reached in the record, ``nan`` when undefined.
    settling_time
        Seconds from the start of the record (``t[0]``) until the response
        enters the settling band for good; ``inf`` when it has not settled
        within the record.
    overshoot, undershoot
        Percent of the step amplitude ``|yf - y0|``.
    peak, peak_time
        Largest ``|y - y0|`` and the first sample time at which it occurs.
    steady_state
        The final value ``yf`` used for the relative measures.
    steady_state_error
        ``reference - steady_state`` in output units, or None without a
        reference.
    settling_min, settling_max
        Extremes of ``y`` after the rise, the final value included.
    settled
        False when the response leaves the settling band in the last sample
        or (final value taken from the data) still moves near the end of the
        record.
    notes
        Plain-language reasons for every ``nan`` or ``inf`` above.
    """

    rise_time: float
    settling_time: float
    overshoot: float
    undershoot: float
    peak: float
    peak_time: float
    steady_state: float
    steady_state_error: float | None
    settling_min: float
    settling_max: float
    settled: bool
    notes: tuple[str, ...] = ()

    @property
    def relative_steady_state_error(self) -> float | None:
        """``steady_state_error / |reference|`` (None without a reference, nan for a zero one)."""
        if self.steady_state_error is None:
            return None
        reference = self.steady_state + self.steady_state_error
        return self.steady_state_error / abs(reference) if reference != 0 else math.nan

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly mapping (floats may be nan or inf)."""
        return {
            "rise_time": self.rise_time,
            "settling_time": self.settling_time,
            "overshoot": self.overshoot,
            "undershoot": self.undershoot,
            "peak": self.peak,
            "peak_time": self.peak_time,
            "steady_state": self.steady_state,
            "steady_state_error": self.steady_state_error,
            "settling_min": self.settling_min,
            "settling_max": self.settling_max,
            "settled": self.settled,
            "notes": list(self.notes),
        }


def _validate(t: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    t_arr = np.asarray(t, dtype=float)
    y_arr = np.asarray(y, dtype=float)
    if y_arr.ndim == 2 and 1 in y_arr.shape:
        y_arr = y_arr.ravel()
    if t_arr.ndim == 2 and 1 in t_arr.shape:
        t_arr = t_arr.ravel()
    if t_arr.ndim != 1 or y_arr.ndim != 1:
        raise ValueError(
            f"step_info measures one response: expected 1-D t and y, found shapes {t_arr.shape} and "
            f"{y_arr.shape}; pass one output channel at a time, e.g. y[0]"
        )
    if t_arr.size != y_arr.size:
        raise ValueError(f"t and y must have the same length, found {t_arr.size} and {y_arr.size}")
    if t_arr.size < 2:
        raise ValueError(f"a step response needs at least two samples, found {t_arr.size}")
    if not np.all(np.isfinite(t_arr)) or np.any(np.diff(t_arr) <= 0):
        raise ValueError("t must be finite and strictly increasing")
    return t_arr, y_arr


def _crossing_time(t: np.ndarray, g: np.ndarray, k: int, interpolate: bool) -> float:
    """Time where ``g`` (negative before sample k, >= 0 at k) crosses zero."""
    if k == 0 or not interpolate:
        return float(t[k])
    g0, g1 = g[k - 1], g[k]
    # g0 < 0 <= g1, so the denominator is positive
    return float(t[k - 1] + (t[k] - t[k - 1]) * (-g0) / (g1 - g0))


def step_info(
    t: ArrayLike,
    y: ArrayLike,
    *,
    final_value: float | None = None,
    initial_value: float = 0.0,
    reference: float | None = None,
    rise_levels: tuple[float, float] = (0.1, 0.9),
    settling_band: float = 0.02,
    interpolate: bool = True,
    tail_fraction: float = 0.1,
) -> StepInfo:
    """Measure a step response.

    Parameters
    ----------
    t, y
        Sample times (strictly increasing, seconds) and response values.
    final_value
        The steady-state value, e.g. the closed loop's DC gain times the step
        size. Default: the last sample ``y[-1]``.
    initial_value
        The value before the step; levels and percentages are relative to
        the amplitude ``final_value - initial_value``.
    reference
        The commanded value, for :attr:`StepInfo.steady_state_error`.
    rise_levels
        Lower and upper rise levels as fractions of the amplitude.
    settling_band
        Half-width of the settling band as a fraction of the amplitude.
    interpolate
        Locate level crossings by linear interpolation between samples
        (True), or report sample times as python-control does (False).
    tail_fraction
        Only when ``final_value`` is taken from the data: a response whose
        settling time falls in the last ``tail_fraction`` of the record is
        reported as not settled, because its last sample is not a trustworthy
        final value (a diverging or slowly drifting response would otherwise
        "settle" on itself).

    Returns
    -------
    StepInfo

    Examples
    --------
    A first-order lag ``1 - exp(-t)`` rises in ``ln 9`` = 2.197 s and settles
    (2 %) at ``ln 50`` = 3.912 s:

    >>> t = np.linspace(0, 20, 20001)
    >>> info = step_info(t, 1 - np.exp(-t), final_value=1.0)
    >>> round(info.rise_time, 3), round(info.settling_time, 3)
    (2.197, 3.912)
    """
    t_arr, y_arr = _validate(t, y)
    lo, hi = (float(v) for v in rise_levels)
    if not (0.0 <= lo < hi <= 1.0):
        raise ValueError(f"rise_levels must satisfy 0 <= low < high <= 1, found {rise_levels!r}")
    if not (0.0 < settling_band < 1.0):
        raise ValueError(f"settling_band is a fraction in (0, 1), e.g. 0.02 for 2 %, found {settling_band!r}")
    if not (0.0 <= tail_fraction < 1.0):
        raise ValueError(f"tail_fraction must lie in [0, 1), found {tail_fraction!r}")
    y0 = float(initial_value)
    inferred = final_value is None
    yf = float(y_arr[-1]) if final_value is None else float(final_value)
    error = None if reference is None else float(reference) - yf
    nan, inf = math.nan, math.inf

    if not np.all(np.isfinite(y_arr)):
        first_bad = int(np.flatnonzero(~np.isfinite(y_arr))[0])
        return StepInfo(
            nan,
            inf,
            inf,
            nan,
            inf,
            float(t_arr[first_bad]),
            nan if inferred else yf,
            None if reference is None or inferred else error,
            nan,
            nan,
            False,
            (
                f"the response is not finite from t = {t_arr[first_bad]:.6g} s on (diverging); "
                "the closed loop is probably unstable",
            ),
        )
    if not math.isfinite(yf):
        raise ValueError(f"final_value must be finite, found {final_value!r}")

    amplitude = yf - y0
    dev = y_arr - y0
    peak_index = int(np.argmax(np.abs(dev)))
    peak = float(abs(dev[peak_index]))
    peak_time = float(t_arr[peak_index])
    if amplitude == 0.0:
        return StepInfo(
            nan,
            nan,
            nan,
            nan,
            peak,
            peak_time,
            yf,
            error,
            nan,
            nan,
            False,
            (
                "the final value equals the initial value, so levels and percentages relative to the "
                "step amplitude are undefined; measure the peak deviation instead",
            ),
        )

    notes: list[str] = []
    sgn = 1.0 if amplitude > 0 else -1.0
    size = abs(amplitude)
    signed = sgn * dev  # the response as if the step were positive

    # Rise time: first crossings of the two levels.
    g_lo = signed - lo * size
    g_hi = signed - hi * size
    reach_lo = np.flatnonzero(g_lo >= 0)
    reach_hi = np.flatnonzero(g_hi >= 0)
    if reach_hi.size == 0:
        rise_time = inf
        settling_min = settling_max = nan
        notes.append(f"the response never reaches {100 * hi:g} % of the step in the record")
    else:
        k_lo, k_hi = int(reach_lo[0]), int(reach_hi[0])
        rise_time = _crossing_time(t_arr, g_hi, k_hi, interpolate) - _crossing_time(t_arr, g_lo, k_lo, interpolate)
        after = y_arr[k_hi:]
        settling_min = float(min(after.min(), yf))
        settling_max = float(max(after.max(), yf))

    # Settling time: the last excursion outside the band.
    band = settling_band * size
    outside = np.flatnonzero(np.abs(y_arr - yf) >= band)
    settled = True
    if outside.size == 0:
        settling_time = float(t_arr[0])
    elif outside[-1] == y_arr.size - 1:
        settling_time = inf
        settled = False
        notes.append(f"the response is outside the {100 * settling_band:g} % band at the end of the record")
    else:
        k = int(outside[-1])
        if interpolate:
            # y_k is outside on one side of yf, y_{k+1} inside: find where y meets that edge
            side = math.copysign(1.0, y_arr[k] - yf)
            h0 = side * (y_arr[k] - yf) - band
            h1 = side * (y_arr[k + 1] - yf) - band
            settling_time = float(t_arr[k] + (t_arr[k + 1] - t_arr[k]) * h0 / (h0 - h1))
        else:
            settling_time = float(t_arr[k + 1])
    if settled and inferred and tail_fraction > 0:
        limit = t_arr[-1] - tail_fraction * (t_arr[-1] - t_arr[0])
        if settling_time > limit:
            settling_time = inf
            settled = False
            notes.append(
                f"the response still moves in the last {100 * tail_fraction:g} % of the record, so its last "
                "sample is no trustworthy final value; simulate longer or pass final_value"
            )

    overshoot = max(0.0, 100.0 * (float(signed.max()) - size) / size)
    undershoot = max(0.0, -100.0 * float(signed.min()) / size)
    return StepInfo(
        float(rise_time),
        float(settling_time),
        overshoot,
        undershoot,
        peak,
        peak_time,
        yf,
        error,
        settling_min,
        settling_max,
        settled,
        tuple(notes),
    )
