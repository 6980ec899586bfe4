"""The biggest-log-modulus tuning (BLT) of decentralized PI/PID loops (Luyben 1986).

W. L. Luyben, "Simple method for tuning SISO controllers in multivariable systems", Ind. Eng. Chem.
Process Des. Dev. 25(3), 654–660 (1986):

1. tune every loop by Ziegler–Nichols on its own diagonal element (PI: ``Kc = Ku/2.2``,
   ``τI = Pu/1.2``; PID: ``Kc = Ku/1.7``, ``τI = Pu/2``, ``τD = Pu/8``);
2. detune all loops by one common factor ``F``: ``Kc/F``, ``τI·F`` (and ``τD/F``);
3. choose ``F`` so that the biggest log modulus ``L_cm = max_ω 20 log10 |W/(1 + W)|``, with
   ``W(jω) = −1 + det(I + G(jω) C(jω))``, equals ``2N`` dB for ``N`` loops.

For a single loop ``W = GC`` and ``L_cm`` is the peak of the complementary sensitivity in dB, whose
usual limit of 2 dB gives the rule's ``2N``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy

from pidsynth.analysis.interaction import biggest_log_modulus
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.classical.ultimate import UltimatePoint, ultimate_point

__all__ = ["BLTDesign", "biggest_log_modulus", "blt_tuning", "ideal_controller_response"]

#: the detuning factor is searched in [1, F_MAX]
F_MAX = 100.0
#: (Kc/Ku, τI/Pu, τD/Pu) of the Ziegler–Nichols settings BLT starts from
_ZIEGLER_NICHOLS = {Structure.PI: (1 / 2.2, 1 / 1.2, 0.0), Structure.PID: (1 / 1.7, 1 / 2.0, 1 / 8.0)}

FrequencyResponse = Callable[[np.ndarray], np.ndarray]
ControllerResponse = Callable[[Sequence[PIDGains], np.ndarray], np.ndarray]


@dataclass(frozen=True)
class BLTDesign:
    """A BLT design: the detuning factor, the detuned gains and where the log modulus peaks."""

    #: the common detuning factor F (>= 1)
    factor: float
    #: the detuned gains, one per loop (parallel form, ``ki = Kc/τI``, ``kd = Kc τD``)
    gains: tuple[PIDGains, ...]
    #: the Ziegler–Nichols gains before detuning
    ziegler_nichols: tuple[PIDGains, ...]
    #: each loop's ultimate point on its own element
    ultimate: tuple[UltimatePoint, ...]
    #: the biggest log modulus of the design, dB
    biggest_log_modulus_db: float
    #: the frequency of that peak, rad/s
    peak_frequency: float
    #: the target, dB (2N for N loops unless given)
    target_db: float

    @property
    def controller_settings(self) -> tuple[tuple[float, float, float], ...]:
        """``(Kc, τI, τD)`` of each loop (``τI = inf`` without integral action)."""
        out = []
        for g in self.gains:
            ti = g.kp / g.ki if g.ki else math.inf
            td = g.kd / g.kp if g.kd else 0.0
            out.append((g.kp, ti, td))
        return tuple(out)


def ideal_controller_response(gains: Sequence[PIDGains], omega: np.ndarray) -> np.ndarray:
    """``C_i(jω)`` of each loop (ideal PI/PID, no derivative filter), shape ``(n, len(omega))``."""
    s = 1j * omega
    return np.array([g.kp + g.ki / s + g.kd * s for g in gains])


def _detuned(base: Sequence[PIDGains], factor: float) -> tuple[PIDGains, ...]:
    # Kc/F, τI·F, τD/F: ki = Kc/τI falls by F², kd = Kc τD by F²
    return tuple(PIDGains(kp=g.kp / factor, ki=g.ki / factor**2, kd=g.kd / factor**2) for g in base)


def blt_tuning(
    channels: Sequence[Plant],
    frequency_response: FrequencyResponse,
    *,
    structure: Structure = Structure.PI,
    target_db: float | None = None,
    omega: np.ndarray | None = None,
    controller_response: ControllerResponse = ideal_controller_response,
) -> BLTDesign:
    """Luyben's BLT: Ziegler–Nichols on each loop, detuned by one factor until ``L_cm = 2N`` dB.

    Parameters
    ----------
    channels : sequence of Plant
        Each loop's own element ``g_ii`` (SISO, exact dead time), in loop order.
    frequency_response : callable
        ``omega -> G(jω)`` of the full plant, shape ``(n, n, len(omega))``, paired inputs on the
        diagonal; dead time of every element included.
    structure : Structure
        ``Structure.PI`` (the rule's usual form) or ``Structure.PID``.
    target_db : float, optional
        The biggest log modulus to reach (default ``2N`` dB).
    omega : numpy.ndarray, optional
        The frequency grid, rad/s (default: 3000 points, logarithmic, from 1/1000 of the slowest to 100
        times the fastest ultimate frequency).
    controller_response : callable, optional
        ``(gains, omega) -> C(jω)``, shape ``(n, len(omega))``: how the detuned gains act in the
        loop. Default: the ideal continuous PI/PID of the rule. A sampled design passes its
        discrete recurrences (with ``frequency_response`` the plant's exact ZOH response), so that
        ``F`` is found on the loop that will run.

    Returns
    -------
    BLTDesign
        The factor, the detuned gains and the peak.

    Raises
    ------
    NotApplicableError
        When a loop has no ultimate point, the structure is not PI or PID, or no factor in
        ``[1, 100]`` reaches the target.
    """
    if structure not in _ZIEGLER_NICHOLS:
        raise NotApplicableError(f"BLT detunes PI or PID loops, found structure {structure.value!r}")
    n = len(channels)
    if n == 0:
        raise NotApplicableError("BLT needs at least one loop")
    target = 2.0 * n if target_db is None else float(target_db)
    points = tuple(ultimate_point(ch) for ch in channels)
    rk, ri, rd = _ZIEGLER_NICHOLS[structure]
    zn = tuple(
        PIDGains(kp=rk * p.ku, ki=rk * p.ku / (ri * p.tu), kd=rk * p.ku * rd * p.tu if rd else 0.0) for p in points
    )
    if omega is None:
        slow = min(p.wu for p in points)
        fast = max(p.wu for p in points)
        omega = np.logspace(math.log10(slow / 1000.0), math.log10(fast * 100.0), 3000)
    grid = np.asarray(omega, dtype=float)
    g = np.asarray(frequency_response(grid))
    if g.shape != (n, n, grid.size):
        raise ValueError(f"frequency_response must return shape {(n, n, grid.size)}, found {g.shape}")

    def peak_on_grid(factor: float) -> tuple[float, int]:
        lcm = biggest_log_modulus(g, controller_response(_detuned(zn, factor), grid))
        k = int(np.nanargmax(lcm))
        return float(lcm[k]), k

    def peak(factor: float) -> tuple[float, float]:
        value, k = peak_on_grid(factor)
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        if hi <= lo:
            return value, float(grid[k])
        gains = _detuned(zn, factor)

        def negative(w: float) -> float:
            x = np.array([w])
            return -float(biggest_log_modulus(frequency_response(x), controller_response(gains, x))[0])

        best = scipy.optimize.minimize_scalar(negative, bounds=(lo, hi), method="bounded", options={"xatol": lo * 1e-9})
        if -best.fun > value:
            return float(-best.fun), float(best.x)
        return value, float(grid[k])

    def excess(log_factor: float) -> float:
        return peak(math.exp(log_factor))[0] - target

    if excess(0.0) <= 0.0:
        factor = 1.0
    elif excess(math.log(F_MAX)) > 0.0:
        raise NotApplicableError(
            f"even detuned by F = {F_MAX:g} the biggest log modulus stays above {target:g} dB; "
            "the pairing may be wrong (see the interaction analysis)"
        )
    else:
        factor = math.exp(scipy.optimize.brentq(excess, 0.0, math.log(F_MAX), xtol=1e-10))
    lcm, w_peak = peak(factor)
    return BLTDesign(
        factor=factor,
        gains=_detuned(zn, factor),
        ziegler_nichols=zn,
        ultimate=points,
        biggest_log_modulus_db=lcm,
        peak_frequency=w_peak,
        target_db=target,
    )
