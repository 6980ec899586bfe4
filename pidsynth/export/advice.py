"""Sampled-data advice: what the chosen sample time costs and which one to use.

For every loop (the other loops closed) the continuous-time controller
``C(s)`` on the plant with its exact delays is compared with the exported
recurrence on the plant sampled with a zero-order hold: the gain-crossover
frequency ``wc`` of the continuous design, the phase margin of both and the
degradation. The rule of thumb of Astrom and Wittenmark (Computer-Controlled
Systems, 3rd ed., 1997, sec. 8.2: ``wc h`` about 0.15 to 0.5; the hold alone
costs about ``wc h / 2`` rad of phase) gives the warning (``wc dt > 0.5``)
and the recommended sample time ``0.2 / wc``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pidsynth.analysis.margins import LoopResponse, stability_margins
from pidsynth.controller.gains import PIDGains
from pidsynth.problem import Problem
from pidsynth.verification.simulate import controller_response, loop_gains, plant_response

TOO_SLOW = 0.5
RECOMMENDED = 0.2


@dataclass(frozen=True)
class LoopAdvice:
    """The sampled-data check of one loop.

    Attributes
    ----------
    loop
        Loop name.
    crossover
        Gain-crossover frequency of the continuous design (rad/s; nan without one).
    phase_margin_continuous, phase_margin_sampled
        Phase margins in degrees (inf without a gain crossover).
    degradation
        ``phase_margin_continuous - phase_margin_sampled`` in degrees.
    normalized
        ``crossover * dt`` (rad).
    recommended_dt
        ``0.2 / crossover`` in seconds (inf without a crossover).
    warning
        Why the sample time is too slow, or None.
    """

    loop: str
    crossover: float
    phase_margin_continuous: float
    phase_margin_sampled: float
    degradation: float
    normalized: float
    recommended_dt: float
    warning: str | None


@dataclass(frozen=True)
class SampleTimeAdvice:
    """The advice for every loop at the sample time ``dt``."""

    dt: float
    loops: tuple[LoopAdvice, ...]

    @property
    def recommended_dt(self) -> float:
        """The largest sample time that satisfies every loop's recommendation."""
        return min(lp.recommended_dt for lp in self.loops)

    @property
    def warnings(self) -> tuple[str, ...]:
        return tuple(lp.warning for lp in self.loops if lp.warning)

    def describe(self) -> str:
        lines = [f"sample time {self.dt:.6g} s (recommended <= {self.recommended_dt:.3g} s):"]
        for lp in self.loops:
            lines.append(
                f"  {lp.loop}: wc = {lp.crossover:.4g} rad/s, wc*dt = {lp.normalized:.3g}, phase margin "
                f"{lp.phase_margin_continuous:.2f} deg continuous -> {lp.phase_margin_sampled:.2f} deg sampled "
                f"({lp.degradation:+.2f} deg lost)"
            )
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def _margins(problem: Problem, gains: list[PIDGains], index: int):
    w_lo = 2 * math.pi / (problem.horizon * 100)
    if problem.dt is None:
        w_hi = 100 * math.pi / problem.step
    else:
        w_hi = math.pi / problem.dt * (1 - 1e-9)
    fr, cfr = plant_response(problem), controller_response(problem, gains)
    loop = LoopResponse(
        evaluate=lambda w: loop_gains(problem, gains, w, fr, cfr)[index], dt=problem.dt, omega_range=(w_lo, w_hi)
    )
    return stability_margins(loop)


def sample_time_advice(problem: Problem, gains: list[PIDGains] | tuple[PIDGains, ...]) -> SampleTimeAdvice:
    """Compare the continuous design with the sampled one at ``problem.dt``.

    Raises
    ------
    ValueError
        For a continuous-time problem (no sample time to judge).
    """
    if problem.dt is None:
        raise ValueError("the problem has no sample time (continuous-time design); give dt to get sampling advice")
    gains = list(gains)
    continuous = replace(problem, dt=None)
    out = []
    for i, lp in enumerate(problem.loops):
        mc = _margins(continuous, gains, i)
        md = _margins(problem, gains, i)
        wc = mc.wcp
        norm = wc * problem.dt if np.isfinite(wc) else 0.0
        rec = RECOMMENDED / wc if np.isfinite(wc) and wc > 0 else math.inf
        warning = None
        if norm > TOO_SLOW:
            warning = (
                f"loop {lp.name}: the sample time {problem.dt:.4g} s is too slow for the crossover "
                f"{wc:.4g} rad/s (wc*dt = {norm:.2f} > {TOO_SLOW}); the hold alone costs "
                f"{math.degrees(norm / 2):.1f} deg of phase; sample at {rec:.3g} s or faster"
            )
        out.append(
            LoopAdvice(
                lp.name, float(wc), float(mc.pm), float(md.pm), float(mc.pm - md.pm), float(norm), float(rec), warning
            )
        )
    return SampleTimeAdvice(float(problem.dt), tuple(out))
