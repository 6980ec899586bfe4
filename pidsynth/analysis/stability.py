"""Algebraic stability tests: the Routh array (continuous) and Jury's table (discrete).

Coefficients are given highest power first, as for ``numpy.roots``:
``[a_n, ..., a_1, a_0]`` is ``a_n s^n + ... + a_1 s + a_0``.

These tests decide stability from the coefficients without computing roots,
which is what the thesis and textbook chapters teach and what a report can show step by step. They
agree with the roots (``numpy.roots``) except within a rounding-level
distance of the stability boundary.

Special cases of the Routh array (documented in every textbook, e.g.
Ogata, *Modern Control Engineering*, 5th ed., section 5-6):

* **roots at the origin** (trailing zero coefficients) are divided out
  first and counted in :attr:`RouthTable.origin_roots`;
* **a zero first-column element in a row that is not all zero** is replaced
  by a small ``epsilon > 0`` and the array continued; sign changes are then
  those for ``epsilon -> 0+``. Such a polynomial is never Hurwitz;
* **an all-zero row** (at ``s^k``) means the row above holds an *auxiliary
  polynomial* ``P_a(s)`` of degree ``k+1`` with roots symmetric about the
  origin, which divides the polynomial. The zero row is replaced by the
  coefficients of ``dP_a/ds``. The rows from ``P_a`` down are then the Routh
  array of ``P_a``: their sign changes count ``P_a``'s right-half-plane roots
  ``r``, and ``P_a`` has ``deg P_a - 2 r`` roots on the imaginary axis.

Jury's test follows Kuo, *Digital Control Systems*, 2nd ed., section 6-4 (the
same array as Ogata, *Discrete-Time Control Systems*, section 4-3, written
with ascending coefficients).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "JuryCondition",
    "JuryTable",
    "RouthTable",
    "is_hurwitz",
    "is_schur",
    "jury_table",
    "routh_table",
]

# An entry whose magnitude is below this fraction of the products it was
# formed from is a cancellation to zero, not a number.
_ZERO_RTOL = 1e-10


def _coefficients(coefficients: ArrayLike, what: str) -> np.ndarray:
    array = np.atleast_1d(np.asarray(coefficients, dtype=float)).ravel()
    if array.size == 0 or not np.all(np.isfinite(array)):
        raise ValueError(f"{what} needs finite polynomial coefficients (highest power first), found {coefficients!r}")
    array = np.trim_zeros(array, "f")
    if array.size == 0:
        raise ValueError(f"{what}: the zero polynomial has no roots to test; check the coefficients")
    return array


@dataclass(frozen=True)
class RouthTable:
    """The Routh array of a polynomial.

    Attributes
    ----------
    coefficients
        The polynomial, highest power first (leading zeros removed).
    rows
        Row ``i`` belongs to ``s^(n-i)`` where ``n`` is the degree after the
        roots at the origin were divided out.
    first_column
        First element of every row (an ``epsilon`` where a zero was replaced).
    sign_changes
        Sign changes down the first column: the number of roots in the open
        right half-plane.
    epsilon_rows
        Indices of rows whose zero first element was replaced by epsilon.
    auxiliary_polynomials
        For every all-zero row, the auxiliary polynomial (highest power
        first) taken from the row above.
    imaginary_axis_roots
        Roots on the imaginary axis (origin excluded), from the auxiliary polynomials.
    origin_roots
        Roots at ``s = 0``.
    """

    coefficients: np.ndarray
    rows: tuple[np.ndarray, ...]
    first_column: np.ndarray
    sign_changes: int
    epsilon_rows: tuple[int, ...]
    auxiliary_polynomials: tuple[np.ndarray, ...]
    imaginary_axis_roots: int
    origin_roots: int

    @property
    def degree(self) -> int:
        return int(self.coefficients.size - 1)

    @property
    def left_half_plane_roots(self) -> int:
        """Roots with negative real part."""
        return self.degree - self.sign_changes - self.imaginary_axis_roots - self.origin_roots

    @property
    def is_stable(self) -> bool:
        """True when every root lies in the open left half-plane (Hurwitz)."""
        return (
            self.sign_changes == 0
            and self.imaginary_axis_roots == 0
            and self.origin_roots == 0
            and not self.epsilon_rows
        )

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping; ``row_powers[i]`` is the power of s that row ``i`` belongs to."""
        n = self.coefficients.size - 1 - self.origin_roots
        return {
            "coefficients": self.coefficients.tolist(),
            "row_powers": [n - i for i in range(len(self.rows))],
            "rows": [row.tolist() for row in self.rows],
            "first_column": self.first_column.tolist(),
            "sign_changes": self.sign_changes,
            "right_half_plane_roots": self.sign_changes,
            "imaginary_axis_roots": self.imaginary_axis_roots,
            "origin_roots": self.origin_roots,
            "left_half_plane_roots": self.left_half_plane_roots,
            "epsilon_rows": list(self.epsilon_rows),
            "auxiliary_polynomials": [a.tolist() for a in self.auxiliary_polynomials],
            "stable": self.is_stable,
        }


def _sign_changes(values: np.ndarray) -> int:
    signs = np.sign(values[values != 0])
    return int(np.sum(signs[1:] != signs[:-1]))


def routh_table(coefficients: ArrayLike, *, epsilon: float = 1e-9) -> RouthTable:
    """Build the Routh array and count right-half-plane roots.

    Parameters
    ----------
    coefficients
        Polynomial coefficients, highest power first.
    epsilon
        Relative size of the number that replaces a zero first-column element
        (times the largest magnitude in that row).

    Examples
    --------
    ``s^3 + s^2 + 2 s + 8`` has two roots in the right half-plane:

    >>> routh_table([1, 1, 2, 8]).sign_changes
    2
    """
    poly = _coefficients(coefficients, "routh_table")
    original = poly.copy()
    if poly[0] < 0:
        poly = -poly
    origin = 0
    while poly.size > 1 and poly[-1] == 0.0:
        poly = poly[:-1]
        origin += 1
    n = poly.size - 1
    width = n // 2 + 1
    rows: list[np.ndarray] = []
    r0 = np.zeros(width)
    r1 = np.zeros(width)
    r0[: poly[0::2].size] = poly[0::2]
    r1[: poly[1::2].size] = poly[1::2]
    rows.append(r0)
    if n >= 1:
        rows.append(r1)
    epsilon_rows: list[int] = []
    auxiliaries: list[np.ndarray] = []
    aux_starts: list[int] = []

    # row index i is the power s^(n - i)
    i = 1
    while n >= 1 and i <= n:
        row = rows[i]
        scale = float(np.max(np.abs(rows[i - 1]))) if rows[i - 1].size else 1.0
        if np.all(np.abs(row) <= _ZERO_RTOL * max(scale, 1e-300)):
            # all-zero row: differentiate the auxiliary polynomial of the row above
            power = n - (i - 1)
            above = rows[i - 1]
            aux = np.zeros(power + 1)
            aux[0::2] = above[: power // 2 + 1]
            auxiliaries.append(aux)
            aux_starts.append(i - 1)
            deriv = np.polyder(aux)
            new = np.zeros(width)
            coeffs = deriv[0::2]
            new[: coeffs.size] = coeffs
            rows[i] = new
            row = new
        if row[0] == 0.0:
            row = row.copy()
            row[0] = epsilon * max(float(np.max(np.abs(row))), scale)
            rows[i] = row
            epsilon_rows.append(i)
        if i == n:
            break
        upper, lower = rows[i - 1], rows[i]
        nxt = np.zeros(width)
        for k in range(width - 1):
            a, b = upper[0], upper[k + 1]
            c, d = lower[0], lower[k + 1]
            value = (c * b - a * d) / c
            magnitude = (abs(c * b) + abs(a * d)) / abs(c)
            nxt[k] = 0.0 if abs(value) <= _ZERO_RTOL * magnitude else value
        rows.append(nxt)
        i += 1

    first = np.array([r[0] for r in rows])
    changes = _sign_changes(first)
    imaginary = 0
    if auxiliaries:
        # every later auxiliary polynomial lies inside the first one's sub-array and divides it
        rhp = _sign_changes(first[aux_starts[0] :])
        imaginary = (auxiliaries[0].size - 1) - 2 * rhp
    return RouthTable(
        coefficients=original,
        rows=tuple(rows),
        first_column=first,
        sign_changes=changes,
        epsilon_rows=tuple(epsilon_rows),
        auxiliary_polynomials=tuple(auxiliaries),
        imaginary_axis_roots=int(imaginary),
        origin_roots=origin,
    )


@dataclass(frozen=True)
class JuryCondition:
    """One of Jury's conditions: ``lhs > rhs`` must hold."""

    description: str
    lhs: float
    rhs: float
    holds: bool


@dataclass(frozen=True)
class JuryTable:
    """Jury's stability array of ``F(z) = a_n z^n + ... + a_0`` (normalised to ``a_n > 0``).

    Attributes
    ----------
    coefficients
        The polynomial, highest power first.
    rows
        The array's rows in Kuo's layout: row 1 is ``a_0, a_1, ..., a_n``,
        row 2 its reverse, row 3 ``b_0, ..., b_{n-1}`` with
        ``b_k = a_0 a_k - a_n a_{n-k}``, row 4 its reverse, and so on down to
        a row of three elements. A row whose entries would leave the range
        2^-100 .. 2^100 is multiplied by a power of two (which changes no
        condition), so the test holds for high degrees too.
    conditions
        The ``n + 1`` conditions: ``F(1) > 0``, ``(-1)^n F(-1) > 0``,
        ``a_n > |a_0|``, then ``|b_0| > |b_{n-1}|``, ``|c_0| > |c_{n-2}|``, ...
    """

    coefficients: np.ndarray
    rows: tuple[np.ndarray, ...]
    conditions: tuple[JuryCondition, ...]

    @property
    def is_stable(self) -> bool:
        """True when every root lies strictly inside the unit circle (Schur)."""
        return all(c.holds for c in self.conditions)

    @property
    def failed(self) -> tuple[JuryCondition, ...]:
        return tuple(c for c in self.conditions if not c.holds)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (rows in Kuo's layout, ascending powers in row 1)."""
        return {
            "coefficients": self.coefficients.tolist(),
            "rows": [row.tolist() for row in self.rows],
            "conditions": [
                {"condition": c.description, "lhs": c.lhs, "rhs": c.rhs, "holds": c.holds} for c in self.conditions
            ],
            "failed": [c.description for c in self.failed],
            "stable": self.is_stable,
        }


def _rescaled(row: np.ndarray) -> np.ndarray:
    """The row times a power of two when its size leaves 2^-100 .. 2^100, else unchanged.

    Each row of Jury's array is quadratic in the one above, so the sizes square
    from row to row and a polynomial of high degree (a sampled loop with dead
    time) underflows to zero. A positive factor changes none of the conditions
    nor the signs below, and a power of two rounds nothing.
    """
    largest = float(np.max(np.abs(row))) if row.size else 0.0
    if largest == 0.0 or 2.0**-100 <= largest <= 2.0**100:
        return row
    return np.ldexp(row, -math.frexp(largest)[1])


def jury_table(coefficients: ArrayLike, *, rtol: float = 1e-12) -> JuryTable:
    """Jury's test for roots inside the unit circle.

    Parameters
    ----------
    coefficients
        Polynomial coefficients, highest power first.
    rtol
        A condition must hold by more than ``rtol`` times the size of the
        numbers it is computed from; a polynomial within rounding of the
        boundary (a root on the unit circle) is reported as not stable.

    Examples
    --------
    The textbook chapter's problem 5 (a): ``z^3 + 0.8 z^2 + 0.17 z + 0.01`` (roots -0.1, -0.2, -0.5):

    >>> jury_table([1, 0.8, 0.17, 0.01]).is_stable
    True
    """
    poly = _coefficients(coefficients, "jury_table")
    if poly[0] < 0:
        poly = -poly
    n = poly.size - 1
    if n == 0:
        return JuryTable(poly, (poly[::-1].copy(),), ())
    a = poly[::-1].copy()  # ascending: a[k] multiplies z^k

    def strictly(lhs: float, rhs: float, scale: float) -> bool:
        # within rounding of the boundary (a root on the circle) counts as not stable
        return bool(lhs - rhs > rtol * scale)

    total = float(np.sum(np.abs(poly)))
    f1 = float(np.sum(poly))
    fm1 = float((-1) ** n * np.polyval(poly, -1.0))
    conditions = [
        JuryCondition("F(1) > 0", f1, 0.0, strictly(f1, 0.0, total)),
        JuryCondition(f"(-1)^{n} F(-1) > 0", fm1, 0.0, strictly(fm1, 0.0, total)),
        JuryCondition("a_n > |a_0|", float(a[n]), float(abs(a[0])), strictly(a[n], abs(a[0]), abs(a[n]))),
    ]
    rows = [a.copy(), a[::-1].copy()]
    letters = "bcdefghijklmnopqrstuvw"
    current = a
    step = 0
    while current.size > 3:
        m = current.size - 1
        nxt = np.array([current[0] * current[k] - current[m] * current[m - k] for k in range(m)])
        nxt = _rescaled(nxt)
        scale = 2.0 * float(np.max(np.abs(current))) ** 2
        rows.extend([nxt, nxt[::-1].copy()])
        letter = letters[step] if step < len(letters) else f"r{step}"
        lhs, rhs = float(abs(nxt[0])), float(abs(nxt[-1]))
        conditions.append(JuryCondition(f"|{letter}_0| > |{letter}_{m - 1}|", lhs, rhs, strictly(lhs, rhs, scale)))
        current = nxt
        step += 1
    return JuryTable(poly, tuple(rows), tuple(conditions))


def is_hurwitz(poly: ArrayLike) -> bool:
    """True when every root of the polynomial has a negative real part (Routh test)."""
    return routh_table(poly).is_stable


def is_schur(poly: ArrayLike) -> bool:
    """True when every root of the polynomial lies strictly inside the unit circle (Jury test)."""
    return jury_table(poly).is_stable
