"""PID gains and structures.

The controller is the parallel (non-interacting) form with a first-order
derivative filter and setpoint weights::

    U(s) = kp*(b*R - Y) + ki/s*(R - Y) + kd*s/(tf*s + 1)*(c*R - Y)

so ``ti = kp/ki`` and ``td = kd/kp`` in the ideal (ISA) notation. With
``b = c = 1`` it is the 1-DOF controller ``C(s) = kp + ki/s + kd*s/(tf*s+1)``
acting on the error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from pidsynth.errors import NotApplicableError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


class Structure(StrEnum):
    """Which terms a loop's controller has."""

    P = "p"
    PI = "pi"
    PD = "pd"
    PID = "pid"

    @classmethod
    def parse(cls, structure: Structure | str) -> Structure:
        """``"PI"``, ``" pid "`` or a :class:`Structure` as a :class:`Structure`.

        Raises
        ------
        NotApplicableError
            For a name that is not one of p, pi, pd, pid.
        """
        if isinstance(structure, Structure):
            return structure
        try:
            return cls(str(structure).strip().lower())
        except ValueError as exc:
            raise NotApplicableError(
                f"unknown controller structure {structure!r}; expected one of {', '.join(s.value for s in cls)}"
            ) from exc

    @property
    def has_integral(self) -> bool:
        """Whether the structure has an integral term."""
        return "i" in self.value

    @property
    def has_derivative(self) -> bool:
        """Whether the structure has a derivative term."""
        return "d" in self.value


@dataclass(frozen=True)
class PIDGains:
    """Gains of one PID loop (parallel form).

    Parameters
    ----------
    kp
        Proportional gain (plant-input units per output unit).
    ki
        Integral gain, 1/s times ``kp``'s units.
    kd
        Derivative gain, s times ``kp``'s units.
    tf
        Derivative filter time constant in seconds (0 for an ideal derivative).
    b, c
        Setpoint weights on the proportional and derivative terms (2-DOF).
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    tf: float = 0.0
    b: float = 1.0
    c: float = 1.0

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "tf", "b", "c"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"PIDGains.{name} must be a finite number, found {value!r}")
            object.__setattr__(self, name, float(value))
        if self.tf < 0:
            raise ValueError(f"PIDGains.tf is a time constant and must be >= 0, found {self.tf}")

    @property
    def filter_ratio(self) -> float | None:
        """N = kd / (kp tf) of the derivative filter (None without a filtered derivative term)."""
        if self.tf > 0 and self.kp != 0 and self.kd != 0:
            ratio = abs(self.kd / (self.kp * self.tf))
            return ratio if math.isfinite(ratio) else None
        return None

    @classmethod
    def from_ideal(
        cls,
        kp: float,
        ti: float | None = None,
        td: float | None = None,
        *,
        filter_ratio: float | None = None,
        tf: float | None = None,
        b: float = 1.0,
        c: float = 1.0,
    ) -> PIDGains:
        """From the ideal form ``kp*(1 + 1/(ti*s) + td*s)``.

        ``ti=None`` (or inf) means no integral action. The derivative filter is
        ``tf = td/filter_ratio`` when ``filter_ratio`` (N) is given, else ``tf``.
        """
        ki = 0.0 if ti is None or math.isinf(ti) else kp / ti
        kd = 0.0 if td is None else kp * td
        if tf is None:
            tf = (td / filter_ratio) if (td and filter_ratio) else 0.0
        return cls(kp=kp, ki=ki, kd=kd, tf=tf, b=b, c=c)

    @property
    def ti(self) -> float | None:
        """Integral time kp/ki in seconds (None without integral action)."""
        return self.kp / self.ki if self.ki != 0 else None

    @property
    def td(self) -> float | None:
        """Derivative time kd/kp in seconds (None without derivative action)."""
        if self.kd == 0:
            return None
        return self.kd / self.kp if self.kp != 0 else math.inf

    @property
    def structure(self) -> Structure:
        """The structure implied by which gains are non-zero."""
        name = "p" + ("i" if self.ki else "") + ("d" if self.kd else "")
        return Structure(name)

    def with_(self, **changes: float) -> PIDGains:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def frequency_response(self, omega: ArrayLike) -> np.ndarray:
        """``C(j*omega)`` of the 1-DOF (error-driven) controller."""
        s = 1j * np.atleast_1d(np.asarray(omega, dtype=float))
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.kp + self.ki / s + self.kd * s / (self.tf * s + 1)

    def as_dict(self) -> dict[str, float | None]:
        """JSON-friendly mapping with the ideal-form times too."""
        return {
            "kp": self.kp,
            "ki": self.ki,
            "kd": self.kd,
            "tf": self.tf,
            "ti": self.ti,
            "td": self.td,
            "b": self.b,
            "c": self.c,
        }
