"""The range of a gain ``K`` that keeps a characteristic polynomial stable, exactly.

Two constructions, both on exact rational arithmetic
(:mod:`pidsynth.analysis.gainpoly`):

* :func:`routh_gain_range` builds the Routh array of ``a_n(K) s^n + ... +
  a_0(K)`` with entries that are rational functions of K. A polynomial is
  Hurwitz exactly when every first-column entry is non-zero and all have one
  sign (a Hurwitz polynomial never meets the special cases of the array);
* :func:`jury_gain_range` writes Jury's conditions (Kuo, *Digital Control
  Systems*, 2nd ed., section 6-4; the layout of
  :func:`pidsynth.analysis.stability.jury_table`) as polynomials in K: the rows
  of Jury's array are fraction-free, and ``|b_0| > |b_{n-1}|`` is
  ``b_0^2 - b_{n-1}^2 > 0``. ``F(z)`` is Schur exactly when every condition
  holds strictly. Their degree in K doubles from row to row, so above degree
  :data:`MAX_JURY_DEGREE` the Routh array of the bilinear transform
  ``(1 - w)^n F((1 + w)/(1 - w))`` (roots inside the unit circle <-> roots in
  the left half-plane) gives the same range instead.

Either way every condition is a rational function of K, which can change sign
only at its real zeros and poles. Those *critical gains* split the real line
into open intervals; each is decided by evaluating the conditions exactly at
a rational point inside it. A critical gain itself is never stable (a
condition is zero there, or an entry before it is), so the stable set is a
union of open intervals whose ends are the real roots of exact polynomials: a
rational root of small denominator is found exactly, the others in double
precision (``numpy.roots`` of the exact square-free part).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from pidsynth.analysis.gainpoly import GainFunction, GainPolynomial
from pidsynth.analysis.rootlocus import GainInterval
from pidsynth.errors import NotApplicableError
from pidsynth.json_numbers import json_value

__all__ = [
    "MAX_JURY_DEGREE",
    "describe_range",
    "SymbolicJuryCondition",
    "SymbolicJuryTable",
    "SymbolicRouthTable",
    "jury_gain_range",
    "routh_gain_range",
]


#: the highest degree of a polynomial whose Jury conditions are written in K (their K-degree doubles per row)
MAX_JURY_DEGREE = 6


@dataclass(frozen=True)
class SymbolicRouthTable:
    """The Routh array of a polynomial whose coefficients depend on K, and the K that make it Hurwitz.

    Attributes
    ----------
    polynomial
        The characteristic polynomial.
    rows
        Row ``i`` belongs to ``s^(n-i)``; its entries are rational functions of K.
        The array stops early at a row whose first entry is zero for every K.
    first_column
        The first entry of every row.
    stable
        The open intervals of K (ends may be infinite) for which every root
        has a negative real part; empty when no K is stable.
    critical_gains
        The real gains where a first-column entry is zero or has a pole.
    note
        Why no K is stable, when a first-column entry vanishes for every K; else None.
    """

    polynomial: GainPolynomial
    rows: tuple[tuple[GainFunction, ...], ...]
    first_column: tuple[GainFunction, ...]
    stable: tuple[GainInterval, ...]
    critical_gains: tuple[float, ...]
    note: str | None

    def as_dict(self, symbol: str = "K") -> dict[str, Any]:
        """JSON-ready mapping: entries as text, interval ends as numbers (inf as ``"inf"``)."""
        n = self.polynomial.degree
        return json_value(
            {
                "polynomial": self.polynomial.text(symbol),
                "gain": symbol,
                "row_powers": [n - i for i in range(len(self.rows))],
                "rows": [[f.text(symbol) for f in row] for row in self.rows],
                "first_column": [f.text(symbol) for f in self.first_column],
                "stable_gains": [{"low": i.low, "high": i.high} for i in self.stable],
                "stable_range": describe_range(self.stable, symbol),
                "critical_gains": list(self.critical_gains),
                "note": self.note,
            }
        )


@dataclass(frozen=True)
class SymbolicJuryCondition:
    """One of Jury's conditions as ``expression(K) > 0`` (``expression`` a polynomial in K)."""

    description: str
    expression: GainFunction


@dataclass(frozen=True)
class SymbolicJuryTable:
    """Jury's conditions for a polynomial whose coefficients depend on K, and the K that make it Schur.

    Attributes
    ----------
    polynomial
        The characteristic polynomial in z.
    conditions
        The ``n + 1`` conditions, each ``expression(K) > 0``: ``a_n F(1)``,
        ``a_n (-1)^n F(-1)``, ``a_n^2 - a_0^2``, then ``b_0^2 - b_{n-1}^2``, ...
        (the factor ``a_n`` makes the first two independent of the sign of the leading coefficient).
    stable
        The open intervals of K for which every root lies strictly inside the unit circle.
    critical_gains
        The real gains where a condition is zero.
    note
        Why no K is stable when a condition vanishes for every K; else None.
    method
        How the range was found: Jury's conditions, or (above degree
        :data:`MAX_JURY_DEGREE`, with ``conditions`` empty) the Routh array of
        the bilinear transform.
    """

    polynomial: GainPolynomial
    conditions: tuple[SymbolicJuryCondition, ...]
    stable: tuple[GainInterval, ...]
    critical_gains: tuple[float, ...]
    note: str | None
    method: str = "Jury's conditions in K"

    def as_dict(self, symbol: str = "K") -> dict[str, Any]:
        """JSON-ready mapping: conditions as text, interval ends as numbers (inf as ``"inf"``)."""
        return json_value(
            {
                "polynomial": self.polynomial.text(symbol),
                "gain": symbol,
                "conditions": [
                    {"condition": c.description, "expression": c.expression.text(symbol)} for c in self.conditions
                ],
                "stable_gains": [{"low": i.low, "high": i.high} for i in self.stable],
                "stable_range": describe_range(self.stable, symbol),
                "critical_gains": list(self.critical_gains),
                "note": self.note,
                "method": self.method,
            }
        )


def _number(value: float) -> str:
    return f"{value:.10g}"


def describe_range(intervals: Sequence[GainInterval], symbol: str = "K") -> str:
    """The stable gains in words: ``"0 < K < 6"``, ``"K > 0.5"``, ``"0 < K < 1 or K > 2"``, ``"no K"``."""
    if not intervals:
        return f"no {symbol}"
    parts = []
    for i in intervals:
        if math.isinf(i.low) and math.isinf(i.high):
            parts.append(f"every {symbol}")
        elif math.isinf(i.high):
            parts.append(f"{symbol} > {_number(i.low)}")
        elif math.isinf(i.low):
            parts.append(f"{symbol} < {_number(i.high)}")
        else:
            parts.append(f"{_number(i.low)} < {symbol} < {_number(i.high)}")
    return " or ".join(parts)


def _require_gain(polynomial: GainPolynomial, what: str) -> None:
    if not polynomial.has_gain:
        raise NotApplicableError(
            f"{what}: the polynomial {polynomial.text()} has no gain K, so it has no range of K to find; "
            "write K into it (e.g. 's^3 + 3*s^2 + 2*s + K') or use the numeric table"
        )
    if polynomial.degree < 1:
        raise NotApplicableError(f"{what}: {polynomial.text()} has no roots to test; give a polynomial of degree >= 1")


def _entries(polynomial: GainPolynomial) -> list[GainFunction]:
    return [GainFunction(c) for c in polynomial.coefficients]


def _probe(low: float, high: float) -> Fraction:
    """A rational gain strictly inside ``(low, high)`` (ends may be infinite)."""
    if math.isinf(low) and math.isinf(high):
        return Fraction(0)
    if math.isinf(low):
        return Fraction(high) - 1 - abs(Fraction(high))
    if math.isinf(high):
        return Fraction(low) + 1 + abs(Fraction(low))
    return (Fraction(low) + Fraction(high)) / 2


def _intervals(critical: Sequence[float], stable_at: Callable[[Fraction], bool]) -> tuple[GainInterval, ...]:
    bounds = [-math.inf, *critical, math.inf]
    return tuple(GainInterval(low, high) for low, high in itertools.pairwise(bounds) if stable_at(_probe(low, high)))


def _critical(functions: Sequence[GainFunction]) -> tuple[float, ...]:
    found = sorted({k for f in functions for k in f.critical_gains()})
    distinct: list[float] = []
    for k in found:
        if not distinct or abs(k - distinct[-1]) > 1e-12 * max(1.0, abs(k)):
            distinct.append(k)
    return tuple(distinct)


def routh_gain_range(polynomial: GainPolynomial) -> SymbolicRouthTable:
    """The symbolic Routh array of ``polynomial`` and the K for which it is Hurwitz.

    Raises
    ------
    NotApplicableError
        When K does not appear, or the polynomial is a constant.

    Examples
    --------
    ``s^3 + 3 s^2 + 2 s + K``, the loop ``K/(s(s+1)(s+2))``: stable for 0 < K < 6.

    >>> from pidsynth.analysis.polyexpr import parse_expression
    >>> table = routh_gain_range(parse_expression("s^3 + 3*s^2 + 2*s + K").characteristic())
    >>> [f.text() for f in table.first_column], [(i.low, i.high) for i in table.stable]
    (['1', '3', '(6 - K)/3', 'K'], [(0.0, 6.0)])
    """
    _require_gain(polynomial, "the stable range of K")
    coefficients = _entries(polynomial)
    n = polynomial.degree
    width = n // 2 + 1
    zero = GainFunction.constant(0)

    def padded(values: list[GainFunction]) -> tuple[GainFunction, ...]:
        return tuple(values + [zero] * (width - len(values)))

    rows = [padded(coefficients[0::2]), padded(coefficients[1::2])]
    note = None
    while len(rows) < n + 1:
        upper, lower = rows[-2], rows[-1]
        if lower[0].is_zero:
            break
        rows.append(padded([(lower[0] * upper[k + 1] - upper[0] * lower[k + 1]) / lower[0] for k in range(width - 1)]))
    first = tuple(r[0] for r in rows)
    vanishing = next((i for i, f in enumerate(first) if f.is_zero), None)
    if vanishing is not None:
        power = n - vanishing
        note = (
            f"the first entry of the {polynomial.variable}^{power} row is zero for every K "
            "(a row of zeros or a zero pivot), so no K makes the polynomial Hurwitz"
        )
        return SymbolicRouthTable(polynomial, tuple(rows), first, (), (), note)
    critical = _critical(first)

    def hurwitz(k: Fraction) -> bool:
        signs = {(f.value(k) > 0) - (f.value(k) < 0) for f in first}
        return signs in ({1}, {-1})

    return SymbolicRouthTable(polynomial, tuple(rows), first, _intervals(critical, hurwitz), critical, None)


def jury_gain_range(polynomial: GainPolynomial) -> SymbolicJuryTable:
    """Jury's conditions for ``polynomial`` (in z) as polynomials in K, and the K for which it is Schur.

    Raises
    ------
    NotApplicableError
        When K does not appear, or the polynomial is a constant.

    Examples
    --------
    The discrete-control textbook chapter's example 4.6.2, ``(z - 1)(z - 0.368) + K z``: stable for 0 < K < 2.736.

    >>> from pidsynth.analysis.polyexpr import parse_expression
    >>> table = jury_gain_range(parse_expression("(z-1)*(z-0.368) + K*z").characteristic())
    >>> [(i.low, i.high) for i in table.stable]
    [(0.0, 2.736)]
    """
    _require_gain(polynomial, "the stable range of K")
    n = polynomial.degree
    if n > MAX_JURY_DEGREE:
        return _bilinear_range(polynomial)
    a = _entries(polynomial)[::-1]  # ascending: a[k] multiplies z^k
    lead = a[n]
    f1 = sum(a, GainFunction.constant(0))
    fm1 = sum((c * GainFunction.constant((-1) ** (k + n)) for k, c in enumerate(a)), GainFunction.constant(0))
    conditions = [
        SymbolicJuryCondition("a_n F(1) > 0", lead * f1),
        SymbolicJuryCondition(f"a_n (-1)^{n} F(-1) > 0", lead * fm1),
        SymbolicJuryCondition("a_n^2 - a_0^2 > 0 (a_n > |a_0|)", lead * lead - a[0] * a[0]),
    ]
    letters = "bcdefghijklmnopqrstuvw"
    current = a
    step = 0
    while len(current) > 3:
        m = len(current) - 1
        current = [current[0] * current[k] - current[m] * current[m - k] for k in range(m)]
        letter = letters[step] if step < len(letters) else f"r{step}"
        conditions.append(
            SymbolicJuryCondition(
                f"{letter}_0^2 - {letter}_{m - 1}^2 > 0 (|{letter}_0| > |{letter}_{m - 1}|)",
                current[0] * current[0] - current[-1] * current[-1],
            )
        )
        step += 1
    expressions = [c.expression for c in conditions]
    vanishing = next((c for c in conditions if c.expression.is_zero), None)
    if vanishing is not None:
        note = f"Jury's condition {vanishing.description} reads 0 > 0 for every K, so no K makes the polynomial Schur"
        return SymbolicJuryTable(polynomial, tuple(conditions), (), (), note)
    critical = _critical(expressions)

    def schur(k: Fraction) -> bool:
        return all(e.value(k) > 0 for e in expressions)

    return SymbolicJuryTable(polynomial, tuple(conditions), _intervals(critical, schur), critical, None)


def _bilinear_range(polynomial: GainPolynomial) -> SymbolicJuryTable:
    """The Schur range of K from the Routh array of ``(1 - w)^n F((1 + w)/(1 - w))`` (roots |z| < 1 <-> Re w < 0).

    For degrees above :data:`MAX_JURY_DEGREE`, where Jury's conditions in K
    would have degree 2^(n-2). The coefficient of ``w^n`` is ``(-1)^n F(-1)``: where it
    vanishes a root sits at z = -1, and when it vanishes for every K no K is stable.
    """
    n = polynomial.degree
    mapped = [GainFunction.constant(0)] * (n + 1)  # ascending powers of w
    for i, c in enumerate(polynomial.coefficients):
        k = n - i  # the power of z: (1 + w)^k (1 - w)^(n - k)
        for j in range(n + 1):
            # the coefficient of w^j in (1 + w)^k (1 - w)^(n - k)
            terms = range(max(0, j - n + k), min(k, j) + 1)
            weight = sum(math.comb(k, u) * math.comb(n - k, j - u) * (-1) ** (j - u) for u in terms)
            if weight:
                mapped[j] = mapped[j] + GainFunction(c) * GainFunction.constant(weight)
    method = (
        f"the Routh array of (1 - w)^{n} F((1 + w)/(1 - w)) in K (Jury's conditions would have degree 2^{n - 2} in K)"
    )
    if mapped[n].is_zero:
        note = "F(-1) = 0 for every K: a root stays at z = -1, so no K makes the polynomial Schur"
        return SymbolicJuryTable(polynomial, (), (), (), note, method)
    routh = routh_gain_range(GainPolynomial(tuple(f.numerator for f in reversed(mapped)), "w"))
    return SymbolicJuryTable(polynomial, (), routh.stable, routh.critical_gains, routh.note, method)
