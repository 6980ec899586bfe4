"""Frequency-domain requirements of each loop with the other loops closed, and closed-loop stability.

Frequency-domain forms are disk conditions ``|1 + L_i(jw_k)| >= r`` on a grid,
which imply the margin (GM >= 1/(1-r), PM >= 2 asin(r/2), Ms <= 1/r). The
verifier then measures the actual values.
"""

from __future__ import annotations

import functools
import math
from abc import abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from pidsynth.analysis.margins import LoopResponse, Margins, stability_margins, stability_margins_of
from pidsynth.constraints.base import (
    BACKOFF_FREQUENCY,
    CROSSOVER_BAND,
    CROSSOVER_FADE,
    Evaluation,
    Instance,
    Measurement,
    Requirement,
)
from pidsynth.problem import Problem

__all__ = [
    "ComplementarySensitivityPeak",
    "DiskRequirement",
    "FrequencyRequirement",
    "GainMargin",
    "PhaseMargin",
    "SensitivityPeak",
    "Stability",
]


# ---------------------------------------------------------------------- frequency domain
@dataclass(frozen=True)
class FrequencyRequirement(Requirement):
    """A requirement on each loop's frequency response with the other loops closed."""

    #: the field of :class:`~pidsynth.analysis.margins.Margins` with the frequency where the value is measured
    measured_at: ClassVar[str] = ""

    def instances(self, problem: Problem) -> list[Instance]:
        """One instance per loop, with no scenario (the frequency response is scenario-free)."""
        return [Instance(i, None) for i in self.loop_indices(problem)]

    def _margins(self, ev: Evaluation, loop: int) -> Margins | None:
        loop_gain = ev.loop_gain
        if loop_gain is None:
            return None
        if ("margins", loop) in ev.cache:
            cached: Margins = ev.cache[("margins", loop)]
            return cached
        w = ev.omega
        lo, hi = float(w[0]), float(w[-1])
        grid = ev.loop_gain_grid
        gains_at = ev.loop_gains_at
        if gains_at is not None and grid is not None and grid.shape[0] > 1:
            # every loop at once: each evaluation of the loop gains serves the searches of all loops
            loops = [
                LoopResponse(evaluate=functools.partial(loop_gain, i), dt=ev.dt, omega_range=(lo, hi))
                for i in range(grid.shape[0])
            ]

            def together(omega: np.ndarray, which: np.ndarray) -> np.ndarray:
                flat = np.ravel(omega)
                return gains_at(flat)[np.ravel(which), np.arange(flat.size)].reshape(np.shape(omega))

            every = stability_margins_of(
                loops, points=max(2000, w.size), known=[(w, row) for row in grid], evaluate=together
            )
            for i, m in enumerate(every):
                ev.cache[("margins", i)] = m
            return every[loop]
        response = LoopResponse(evaluate=lambda omega: loop_gain(loop, omega), dt=ev.dt, omega_range=(lo, hi))
        known = (w, grid[loop]) if grid is not None else None
        margins = stability_margins(response, points=max(2000, w.size), known=known)
        ev.cache[("margins", loop)] = margins
        return margins

    def measured_frequency(self, ev: Evaluation, loop: int) -> float | None:
        """The frequency (rad/s) where the verified value of ``loop`` is measured, or None.

        A phase margin is measured at the gain crossover and a gain margin at the
        phase crossover, neither of them in general near the sensitivity peak.
        """
        margins = self._margins(ev, loop) if self.measured_at else None
        w = getattr(margins, self.measured_at, None) if margins is not None else None
        return float(w) if w is not None and math.isfinite(w) and w > 0 else None


@dataclass(frozen=True)
class DiskRequirement(FrequencyRequirement):
    """A frequency requirement that the NLP holds as a disk around -1: ``|1 + L_i(jw_k)| >= r``."""

    #: the solver's claim is the value its disk condition implies on the grid (else: measured on the grid)
    claims_from_disk: ClassVar[bool] = True

    @abstractmethod
    def radius(self) -> float:
        """Disk radius r around -1 that the Nyquist curve must avoid."""

    @abstractmethod
    def from_radius(self, r: float) -> float:
        """The value of the requirement that a disk of radius ``r`` implies."""

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """``|S_i(jw_k)|^2 r^2 - 1 <= 0`` at every grid frequency: the Nyquist curve avoids the disk."""
        r = self.radius() * (1 + BACKOFF_FREQUENCY)
        return (sym.s_re[inst.loop] ** 2 + sym.s_im[inst.loop] ** 2) * r**2 - 1.0

    def claim(self, claimed: Evaluation, inst: Instance) -> float | None:
        """The value the disk condition implies on the NLP's grid, where the NLP has no loop gain."""
        if self.claims_from_disk and claimed.loop_gain is None and inst.loop is not None:
            return self.claimed_from_grid(claimed, inst.loop)
        return super().claim(claimed, inst)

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


@dataclass(frozen=True)
class GainMargin(DiskRequirement):
    """Gain margin of each loop with the other loops closed (absolute; displayed in dB)."""

    kind: ClassVar[str] = "gain_margin"
    unit: ClassVar[str] = "dB"
    measured_at: ClassVar[str] = "wcg"
    upper: ClassVar[bool] = False

    def to_display(self, value: float | None) -> float | None:
        """The gain margin in dB (inf and -inf kept)."""
        if value is None:
            return None
        return (
            20 * math.log10(value)
            if value > 0 and math.isfinite(value)
            else (math.inf if value == math.inf else -math.inf)
        )

    def radius(self) -> float:
        """``1 - 1/GM``: the disk that excludes a gain of ``GM`` at the phase crossover."""
        return 1.0 - 1.0 / self.limit

    def crossover_mask(self, s: np.ndarray) -> np.ndarray:
        """Near the phase crossover inside the unit circle, where the NLP applies the GM disk."""
        with np.errstate(divide="ignore", invalid="ignore"):
            L = 1.0 / s - 1.0
        return (np.abs(L) < 1.0) & (L.real < 0) & (np.abs(L.imag) < np.abs(L.real))

    def from_radius(self, r: float) -> float:
        """``1/(1 - r)``: the gain margin a disk of radius ``r`` guarantees."""
        return math.inf if r >= 1 else 1.0 / (1.0 - r)

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Gain margin at the phase crossover; a lower bound from the disk where no loop gain is given."""
        loop = inst.loop_index()
        m = self._margins(ev, loop)
        if m is None:
            return Measurement(self.claimed_from_grid(ev, loop), "lower bound from the disk condition")
        return Measurement(
            float(m.gm), f"at {m.wcg:.4g} rad/s" if m.wcg and math.isfinite(m.wcg) else "no phase crossover"
        )


@dataclass(frozen=True)
class PhaseMargin(DiskRequirement):
    """Phase margin of each loop with the other loops closed (rad; displayed in deg)."""

    kind: ClassVar[str] = "phase_margin"
    unit: ClassVar[str] = "deg"
    measured_at: ClassVar[str] = "wcp"
    display_scale: ClassVar[float] = 180.0 / math.pi
    upper: ClassVar[bool] = False

    def radius(self) -> float:
        """``2 sin(PM/2)``: the disk that the unit circle leaves at a phase margin of ``PM``."""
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
        """``2 asin(r/2)``: the phase margin a disk of radius ``r`` guarantees."""
        return math.pi if r >= 2 else 2.0 * math.asin(r / 2.0)

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Phase margin at the gain crossover (rad); a lower bound from the disk where no loop gain is given."""
        loop = inst.loop_index()
        m = self._margins(ev, loop)
        if m is None:
            return Measurement(self.claimed_from_grid(ev, loop), "lower bound from the disk condition")
        pm = float(m.pm)
        return Measurement(
            math.radians(pm) if math.isfinite(pm) else math.inf,
            f"at {m.wcp:.4g} rad/s" if m.wcp and math.isfinite(m.wcp) else "no gain crossover",
        )


@dataclass(frozen=True)
class SensitivityPeak(DiskRequirement):
    """Ms = max ``|S_ii(jw)|`` of each loop with the other loops closed."""

    claims_from_disk: ClassVar[bool] = False

    kind: ClassVar[str] = "ms"
    unit: ClassVar[str] = ""
    measured_at: ClassVar[str] = "w_ms"

    def radius(self) -> float:
        """``1/Ms``: the disk around -1 that a sensitivity peak of ``Ms`` leaves free."""
        return 1.0 / self.limit

    def from_radius(self, r: float) -> float:
        """``1/r``: the sensitivity peak a disk of radius ``r`` implies."""
        return 1.0 / r

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Peak of ``|S_ii(jw)|`` and its frequency (on the grid where no loop gain is given)."""
        loop = inst.loop_index()
        m = self._margins(ev, loop)
        if m is None:
            k = int(np.argmax(np.abs(ev.sensitivity[loop])))
            return Measurement(float(np.abs(ev.sensitivity[loop, k])), f"at {ev.omega[k]:.4g} rad/s (grid)")
        return Measurement(float(m.ms), f"at {m.w_ms:.4g} rad/s")

    def describe_limit(self) -> str:
        """The limit, e.g. ``<= 1.4``."""
        return f"<= {self.limit:.4g}"


@dataclass(frozen=True)
class ComplementarySensitivityPeak(FrequencyRequirement):
    """Mt = max ``|T_ii(jw)| = |1 - S_ii(jw)|`` of each loop with the other loops closed."""

    kind: ClassVar[str] = "mt"
    unit: ClassVar[str] = ""
    measured_at: ClassVar[str] = "w_mt"

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """``|1 - S_i(jw_k)| <= limit`` at every grid frequency (backed off)."""
        return (1.0 - sym.s_re[inst.loop]) ** 2 + sym.s_im[inst.loop] ** 2 - (self.limit * (1 - BACKOFF_FREQUENCY)) ** 2

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Peak of ``|T_ii(jw)|`` and its frequency (on the grid where no loop gain is given)."""
        loop = inst.loop_index()
        m = self._margins(ev, loop)
        if m is None:
            t = np.abs(1.0 - ev.sensitivity[loop])
            k = int(np.argmax(t))
            return Measurement(float(t[k]), f"at {ev.omega[k]:.4g} rad/s (grid)")
        return Measurement(float(m.mt), f"at {m.w_mt:.4g} rad/s")

    def describe_limit(self) -> str:
        """The limit, e.g. ``<= 1.3``."""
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
        """One instance: the full closed loop."""
        return [Instance(None, None)]

    def claim(self, claimed: Evaluation, inst: Instance) -> float | None:
        """None: the NLP keeps the loop stable by its constraints, and claims no decay rate."""
        return None

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Decay rate of the slowest closed-loop pole (1/s; ``-ln(max|z|)/dt`` in discrete time)."""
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
        The power is normalized after every squaring and its logarithmic scale
        carried along (``M^(2^j) = e^(L_j) m_j`` with ``||m_j||_F = 1``), so
        neither the value nor its derivatives overflow far from the stable set;
        ``sym.a_cl`` may be an SX or an MX matrix.
        """
        import casadi as ca

        if sym.a_cl is None:
            return None
        step = sym.step
        span = max(100 * sym.problem.horizon, (5.0 / self.limit) if self.limit > 0 else 0.0)
        k = max(1, math.ceil(math.log2(span / step)))
        m = sym.a_cl * math.exp(self.limit * step)
        norm = ca.sqrt(ca.sumsqr(m) + 1e-300)
        scale, m = ca.log(norm), m / norm
        for _ in range(k):
            m = ca.mtimes(m, m)
            norm = ca.sqrt(ca.sumsqr(m) + 1e-300)
            scale, m = 2 * scale + ca.log(norm), m / norm
        n = sym.a_cl.shape[0]
        return 2 * scale + ca.log(ca.sumsqr(m) + 1e-300) - math.log(n)

    def violation(self, measured: float) -> float:
        """``limit - rate``; with a zero limit, any rate that is not strictly positive is violated."""
        if math.isnan(measured):
            return math.inf
        # strictly stable is required even for a zero decay rate
        if self.limit == 0.0:
            return -measured if measured > 0 else max(-measured, 1e-300)
        return self.limit - measured

    def describe_limit(self) -> str:
        """``stable``, or the decay rate asked for."""
        return "stable" if self.limit == 0 else f"decay rate >= {self.limit:.4g} 1/s"
