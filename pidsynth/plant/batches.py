"""The Åström–Hägglund test batch of process models (the AMIGO batch).

The batch is the set of plants on which the AMIGO tuning rules were fitted and
checked. Families and parameter values follow

* K. J. Åström and T. Hägglund, "Revisiting the Ziegler–Nichols step response
  method for PID control", *J. Process Control* 14 (2004) 635–650, eq. (4)
  (the test batch, processes P1–P9), and
* K. J. Åström and T. Hägglund, *Advanced PID Control*, ISA (2006), ch. 7
  (the same batch, used for the AMIGO rules).

Implemented families (numbered G1…G9 as in the issue; G7, the lag-dominated
family with an integrator-like gain ``T``, is not part of this set):

===== =================================================== ===============================================
name  transfer function                                    parameter values
===== =================================================== ===============================================
G1    ``e^{-s} / (1 + sT)``                                T = 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1,
                                                           1.3, 1.5, 2, 4, 6, 8, 10, 20, 50, 100, 200,
                                                           500, 1000
G2    ``e^{-s} / (1 + sT)^2``                              T = 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7,
                                                           1, 1.3, 1.5, 2, 4, 6, 8, 10, 20, 50, 100, 200,
                                                           500
G3    ``1 / ((1 + s)(1 + sT)^2)``                          T = 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 2,
                                                           5, 10
G4    ``1 / (s + 1)^n``                                    n = 3, 4, 5, 6, 7, 8
G5    ``1 / ((1+s)(1+as)(1+a^2 s)(1+a^3 s))``              a = 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9
G6    ``e^{-sL} / (s (1 + (1 - L) s))``                    L = 0.01, 0.02, 0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 1
G8    ``(1 - a s) / (s + 1)^3``                            a = 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9,
                                                           1, 1.1
G9    ``1 / ((s + 1)((sT)^2 + 1.4 sT + 1))``               T = 0.1, 0.2, …, 1.0
===== =================================================== ===============================================

Time is in seconds throughout. Dead times are exact (no Padé approximation).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pidsynth.errors import PlantError
from pidsynth.plant.lti import Plant

__all__ = ["FAMILIES", "BatchPlant", "amigo_test_batch", "batch_plant"]

#: parameter values per family (name of the parameter, values), after Åström & Hägglund (2004), eq. (4)
FAMILIES: dict[str, tuple[str, tuple[float, ...]]] = {
    "G1": (
        "T",
        (
            0.02,
            0.05,
            0.1,
            0.2,
            0.3,
            0.5,
            0.7,
            1.0,
            1.3,
            1.5,
            2.0,
            4.0,
            6.0,
            8.0,
            10.0,
            20.0,
            50.0,
            100.0,
            200.0,
            500.0,
            1000.0,
        ),
    ),
    "G2": (
        "T",
        (
            0.01,
            0.02,
            0.05,
            0.1,
            0.2,
            0.3,
            0.5,
            0.7,
            1.0,
            1.3,
            1.5,
            2.0,
            4.0,
            6.0,
            8.0,
            10.0,
            20.0,
            50.0,
            100.0,
            200.0,
            500.0,
        ),
    ),
    "G3": ("T", (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 2.0, 5.0, 10.0)),
    "G4": ("n", (3.0, 4.0, 5.0, 6.0, 7.0, 8.0)),
    "G5": ("a", (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)),
    "G6": ("L", (0.01, 0.02, 0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0)),
    "G8": ("a", (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1)),
    "G9": ("T", (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)),
}

#: the representative handful of ``amigo_test_batch(subset=True)``: delay- and lag-dominated FOPDT,
#: SOPDT, a lag chain, integrating with delay, non-minimum phase, oscillatory poles
_SUBSET: tuple[tuple[str, float], ...] = (
    ("G1", 0.1),
    ("G1", 10.0),
    ("G2", 1.0),
    ("G3", 0.5),
    ("G4", 4.0),
    ("G5", 0.5),
    ("G6", 0.5),
    ("G8", 0.5),
    ("G9", 0.5),
)


@dataclass(frozen=True)
class BatchPlant:
    """One member of the test batch.

    Attributes
    ----------
    family
        ``"G1"`` … ``"G9"``.
    label
        A unique short label, e.g. ``"G1 T=0.1"``.
    parameters
        The family parameter, e.g. ``{"T": 0.1}`` (seconds for time constants and delays).
    plant
        The SISO plant with its exact dead time.
    """

    family: str
    label: str
    parameters: dict[str, float] = field(hash=False)
    plant: Plant = field(repr=False, hash=False)


def _poly(*factors: list[float]) -> np.ndarray:
    out = np.array([1.0])
    for f in factors:
        out = np.polymul(out, np.asarray(f, dtype=float))
    return out


def _format(value: float) -> str:
    return f"{value:g}"


def batch_plant(family: str, value: float) -> BatchPlant:
    """The member of ``family`` with parameter ``value`` (any value in the family's range, not only the tabled ones).

    Raises
    ------
    PlantError
        For an unknown family or a parameter outside the family's range.
    """
    if family not in FAMILIES:
        raise PlantError(f"unknown test-batch family {family!r}; expected one of {', '.join(FAMILIES)}")
    name, _ = FAMILIES[family]
    v = float(value)
    delay = 0.0
    num: list[float]
    den: list[float] | np.ndarray
    if family == "G1":
        _positive(family, name, v)
        num, den, delay = [1.0], [v, 1.0], 1.0
    elif family == "G2":
        _positive(family, name, v)
        num, den, delay = [1.0], _poly([v, 1.0], [v, 1.0]), 1.0
    elif family == "G3":
        _positive(family, name, v)
        num, den = [1.0], _poly([1.0, 1.0], [v, 1.0], [v, 1.0])
    elif family == "G4":
        if v != round(v) or v < 1:
            raise PlantError(f"test-batch family G4: n must be a positive integer, found {value!r}")
        num, den = [1.0], _poly(*([[1.0, 1.0]] * int(v)))
    elif family == "G5":
        _positive(family, name, v)
        num, den = [1.0], _poly([1.0, 1.0], [v, 1.0], [v**2, 1.0], [v**3, 1.0])
    elif family == "G6":
        if not 0 < v <= 1:
            raise PlantError(f"test-batch family G6: L must be in (0, 1] s, found {value!r}")
        lag = 1.0 - v
        num, den, delay = [1.0], _poly([1.0, 0.0], [lag, 1.0]) if lag > 0 else np.array([1.0, 0.0]), v
    elif family == "G8":
        _positive(family, name, v)
        num, den = [-v, 1.0], _poly([1.0, 1.0], [1.0, 1.0], [1.0, 1.0])
    else:  # G9
        _positive(family, name, v)
        num, den = [1.0], _poly([1.0, 1.0], [v**2, 1.4 * v, 1.0])
    label = f"{family} {name}={_format(v)}"
    plant = Plant.from_tf(num, den, delay, name=label)
    return BatchPlant(family, label, {name: v}, plant)


def _positive(family: str, name: str, value: float) -> None:
    if not (value > 0 and np.isfinite(value)):
        raise PlantError(f"test-batch family {family}: {name} must be a positive number, found {value!r}")


def amigo_test_batch(*, subset: bool = False) -> tuple[BatchPlant, ...]:
    """The test batch of Åström & Hägglund (see the module docstring for the families and values).

    Parameters
    ----------
    subset
        ``True``: a representative handful (one or two per family) for quick tests.

    Returns
    -------
    tuple of BatchPlant
        In family order, parameter values ascending within a family.
    """
    if subset:
        return tuple(batch_plant(f, v) for f, v in _SUBSET)
    return tuple(batch_plant(f, v) for f, (_, values) in FAMILIES.items() for v in values)
