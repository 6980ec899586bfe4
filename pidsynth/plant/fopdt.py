"""First-order-plus-dead-time models ``K exp(-L s) / (T s + 1)``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Unpack

from pidsynth.errors import PlantError
from pidsynth.plant.lti import Plant, PlantLabels


@dataclass(frozen=True)
class FOPDT:
    """A first-order-plus-dead-time model.

    Parameters
    ----------
    K
        Static gain (output units per input unit).
    T
        Time constant in seconds (> 0).
    L
        Apparent dead time in seconds (>= 0).
    method
        How the model was obtained (``"given"``, ``"tangent"``, ``"two-point"``, ``"least-squares"``).
    """

    K: float
    T: float
    L: float
    method: str = "given"

    def __post_init__(self) -> None:
        for name in ("K", "T", "L"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise PlantError(f"FOPDT {name} must be a finite number, found {value!r}")
        if self.T <= 0:
            raise PlantError(f"FOPDT time constant T must be > 0 s, found {self.T}")
        if self.L < 0:
            raise PlantError(f"FOPDT dead time L must be >= 0 s, found {self.L}")
        if self.K == 0:
            raise PlantError("FOPDT gain K is zero: the plant does not respond to its input")

    @property
    def a(self) -> float:
        """The normalized gain ``a = K L / T`` of the Ziegler–Nichols tables."""
        return self.K * self.L / self.T

    @property
    def tau(self) -> float:
        """The normalized dead time ``L / (L + T)`` (0 = lag-dominated, 1 = delay-dominated)."""
        return self.L / (self.L + self.T)

    def plant(self, **labels: Unpack[PlantLabels]) -> Plant:
        """As a :class:`Plant` with an exact delay."""
        return Plant.from_tf([self.K], [self.T, 1.0], self.L, **labels)

    def as_dict(self) -> dict[str, float | str]:
        return {"K": self.K, "T": self.T, "L": self.L, "method": self.method}
