"""A deterministic excitation that exercises every feature of an exported controller.

Steps and ramps of the setpoint, a measurement with steps, a ramp and a slow
oscillation, a manual episode with a manual output and a reset. Large enough
(``scale``) to drive the output into its limits when the loop has them.
Used by the tests to compare every target against the reference, and handy
to check a controller on the target itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Excitation:
    """Input sequences of one controller (all of length ``n``)."""

    r: np.ndarray
    y: np.ndarray
    manual: np.ndarray
    u_manual: np.ndarray
    reset: np.ndarray

    @property
    def n(self) -> int:
        return int(self.r.size)


def standard_excitation(n: int = 400, scale: float = 1.0, *, modes: bool = True) -> Excitation:
    """The excitation of ``n`` samples; ``modes=False`` leaves out manual mode and reset."""
    if n < 40:
        raise ValueError(f"the excitation needs at least 40 samples, found n = {n}")
    k = np.arange(n)
    r = np.where(k >= n // 20, 1.0, 0.0)
    r = r + np.where(k >= n // 3, -1.6, 0.0)
    ramp = (k >= n // 2) & (k < 3 * n // 4)
    r = r + np.where(ramp, (k - n // 2) / (n / 8.0), 0.0)
    r = r + np.where(k >= 3 * n // 4, 2.0, 0.0)
    y = 0.3 * np.where(k >= n // 10, 1.0, 0.0) + 0.25 * np.sin(2.0 * math.pi * k / (n / 3.0))
    y = y + np.where(k >= 2 * n // 3, 0.002 * (k - 2 * n // 3), 0.0)
    manual = np.zeros(n, bool)
    u_manual = np.zeros(n)
    reset = np.zeros(n, bool)
    if modes:
        manual[int(0.40 * n) : int(0.45 * n)] = True
        u_manual[:] = 0.4 * scale
        reset[int(0.9 * n)] = True
    return Excitation(scale * r, scale * y, manual, u_manual, reset)
