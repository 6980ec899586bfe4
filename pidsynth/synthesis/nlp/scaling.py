"""The NLP's variables: log-gains relative to a reference gain set.

``gain = sign * reference * exp(theta)``: every variable is O(1) near the
start and a gain keeps its sign. An optimized derivative filter ratio ``N``
is a variable of its own (``exp(theta)`` times the reference ratio).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pidsynth.controller.gains import PIDGains
from pidsynth.problem import Problem


@dataclass(frozen=True)
class GainScaling:
    """``gain = sign * reference * exp(theta)`` for every free gain.

    Attributes
    ----------
    entries
        ``(loop index, gain name, sign, reference magnitude)`` per variable.
    """

    entries: tuple[tuple[int, str, float, float], ...]

    @property
    def size(self) -> int:
        return len(self.entries)

    def theta(self, gains: list[PIDGains]) -> np.ndarray:
        """Variables of a gain set (gains with the wrong sign or zero are clipped to 1e-6 of the reference)."""
        out = np.empty(self.size)
        for k, (loop, name, sign, ref) in enumerate(self.entries):
            if name == "n":  # an optimized derivative filter ratio
                value = gains[loop].filter_ratio or ref
            else:
                value = getattr(gains[loop], name) * sign
            out[k] = math.log(max(value, 1e-6 * ref) / ref)
        return out

    def gains_symbolic(self, theta: Any, problem: Problem) -> list[dict[str, Any]]:
        import casadi as ca

        values: list[dict[str, Any]] = [{"kp": 0.0, "ki": 0.0, "kd": 0.0} for _ in problem.loops]
        for i, lp in enumerate(problem.loops):
            values[i].update(lp.fixed)
        for k, (loop, name, sign, ref) in enumerate(self.entries):
            values[loop][name] = sign * ref * ca.exp(theta[k])
        return values

    def gains_numeric(self, theta: np.ndarray, problem: Problem) -> list[PIDGains]:
        values = [{"kp": 0.0, "ki": 0.0, "kd": 0.0} for _ in problem.loops]
        for k, (loop, name, sign, ref) in enumerate(self.entries):
            values[loop][name] = sign * ref * math.exp(float(theta[k]))
        return [lp.gains(**values[i]) for i, lp in enumerate(problem.loops)]

    def bounds(self, problem: Problem) -> tuple[np.ndarray, np.ndarray]:
        lo = np.full(self.size, math.log(1e-4))
        hi = np.full(self.size, math.log(1e4))
        for k, (loop, name, sign, ref) in enumerate(self.entries):
            b = problem.loops[loop].filter_ratio_range if name == "n" else problem.loops[loop].bounds.get(name)
            if b is not None:
                low, high = sorted((b[0] * sign, b[1] * sign))
                lo[k] = math.log(max(low, 1e-12 * ref) / ref)
                hi[k] = math.log(max(high, 1e-12 * ref) / ref)
        return lo, hi


def make_scaling(problem: Problem, reference: list[PIDGains]) -> GainScaling:
    """Variables for every free gain, scaled by a reference gain set (a start point)."""
    entries = []
    for i, lp in enumerate(problem.loops):
        sign = 1.0 if reference[i].kp >= 0 else -1.0
        for name in lp.free_gains:
            if name == "n":
                entries.append((i, name, 1.0, lp.filter_ratio_of(reference[i])))
                continue
            value = abs(getattr(reference[i], name))
            if value == 0.0 or not math.isfinite(value):
                # a missing term in the start: scale from kp and the loop's time scale
                value = abs(reference[i].kp) * (1.0 / problem.horizon if name == "ki" else problem.horizon / 100)
                value = value or 1.0
            entries.append((i, name, sign, value))
    return GainScaling(tuple(entries))
