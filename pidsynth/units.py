"""Physical quantities in specs: ``"20 ms"``, ``"0.35 kg"``, ``"5 %"``.

Internally everything is SI (s, kg, m, rad, N, A, ...). A spec value may be a
bare number (taken as SI for its dimension) or a string ``"<number> <unit>"``.
"""

from __future__ import annotations

import difflib
import math
import re

# unit -> (dimension, factor to SI)
_UNITS: dict[str, tuple[str, float]] = {
    # time
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "us": ("time", 1e-6),
    "µs": ("time", 1e-6),
    "min": ("time", 60.0),
    # frequency
    "Hz": ("frequency", 2 * math.pi),  # stored as rad/s
    "kHz": ("frequency", 2e3 * math.pi),
    "rad/s": ("frequency", 1.0),
    # length
    "m": ("length", 1.0),
    "mm": ("length", 1e-3),
    "um": ("length", 1e-6),
    "µm": ("length", 1e-6),
    "nm": ("length", 1e-9),
    "cm": ("length", 1e-2),
    # angle
    "rad": ("angle", 1.0),
    "mrad": ("angle", 1e-3),
    "urad": ("angle", 1e-6),
    "µrad": ("angle", 1e-6),
    "deg": ("angle", math.pi / 180),
    # mass and inertia
    "kg": ("mass", 1.0),
    "g": ("mass", 1e-3),
    "kg*m^2": ("inertia", 1.0),
    "kg*m2": ("inertia", 1.0),
    "g*cm^2": ("inertia", 1e-7),
    # stiffness, damping
    "N/m": ("stiffness", 1.0),
    "N/mm": ("stiffness", 1e3),
    "N/um": ("stiffness", 1e6),
    "N*m/rad": ("torsional_stiffness", 1.0),
    "N*s/m": ("damping", 1.0),
    "N*m*s/rad": ("torsional_damping", 1.0),
    # actuators
    "N/A": ("force_constant", 1.0),
    "A": ("current", 1.0),
    "mA": ("current", 1e-3),
    "N": ("force", 1.0),
    # dimensionless
    "%": ("ratio", 1e-2),
    "dB": ("decibel", 1.0),
    "": ("ratio", 1.0),
}

_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def units_of(dimension: str) -> list[str]:
    """The unit symbols accepted for a dimension."""
    return [u for u, (d, _) in _UNITS.items() if d == dimension and u]


def parse_quantity(value: object, dimension: str) -> float:
    """Convert a spec value to SI.

    Parameters
    ----------
    value
        A number (already SI) or a string ``"<number> <unit>"``.
    dimension
        The expected dimension, e.g. ``"time"``, ``"length"``, ``"ratio"``.

    Returns
    -------
    float
        The value in SI units (angles in rad, frequencies in rad/s, ratios as fractions).

    Raises
    ------
    ValueError
        If the string is not a number with a unit of that dimension.
    """
    if isinstance(value, bool):
        raise ValueError(f"expected a {dimension} quantity, found a boolean {value!r}")
    if isinstance(value, (int, float)):
        try:
            result = float(value)
        except OverflowError:
            raise ValueError(
                f"expected a finite {dimension}, found an integer too large for double precision"
            ) from None
    elif isinstance(value, str):
        match = _QUANTITY.match(value)
        if match is None:
            raise ValueError(
                f"expected a number with a {dimension} unit such as '{_example(dimension)}', found {value!r}"
            )
        number, unit = match.groups()
        if unit not in _UNITS:
            raise ValueError(
                f"unknown unit {unit!r} in {value!r}{_did_you_mean(unit, dimension)}; {dimension} units are "
                f"{', '.join(units_of(dimension)) or 'none (plain number)'}"
            )
        unit_dimension, factor = _UNITS[unit]
        if unit_dimension != dimension and not (unit == "" and dimension != "ratio"):
            raise ValueError(
                f"unit {unit!r} is a {unit_dimension}, expected a {dimension} "
                f"({', '.join(units_of(dimension)) or 'plain number'})"
            )
        result = float(number) * factor
        if result == 0 and number.lower().partition("e")[0].lstrip("+-").replace(".", "").strip("0"):
            raise ValueError(f"{number!r} underflows double precision (it rounds to 0); found {value!r}")
    else:
        raise ValueError(
            f"expected a {dimension} quantity (number or string like "
            f"'{_example(dimension)}'), found {type(value).__name__} {value!r}"
        )
    if not math.isfinite(result):
        raise ValueError(f"expected a finite {dimension}, found {value!r}")
    return result


def _did_you_mean(unit: str, dimension: str) -> str:
    """``"; did you mean 'ms'?"`` for a unit that differs only in case or by a typo, else ``""``."""
    options = units_of(dimension)
    by_case = [u for u in options if u.lower() == unit.lower()]
    close = by_case or difflib.get_close_matches(unit, options, n=1, cutoff=0.7)
    return f"; did you mean {close[0]!r}?" if close else ""


def _example(dimension: str) -> str:
    units = units_of(dimension)
    return f"1 {units[0]}" if units else "1"
