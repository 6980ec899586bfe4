"""Exact polynomials with a symbolic gain ``K``: the coefficients of a characteristic polynomial.

A characteristic polynomial such as ``s^3 + 3 s^2 + 2 s + K`` is a polynomial
in the variable (``s``, ``z`` or ``w``) whose coefficients are polynomials in
the gain ``K`` (:class:`GainPolynomial`). The symbolic Routh array divides
such coefficients, so its entries are rational functions of ``K``
(:class:`GainFunction`). Every coefficient is a :class:`fractions.Fraction`:
the arithmetic is exact, a number given as a float is taken at its exact
binary value, and only printed or plotted values are rounded.

Polynomials in ``K`` alone are tuples of Fractions in **ascending** powers
(``(6, -1)`` is ``6 - K``); polynomials in the variable list their
coefficients highest power first, as ``numpy.roots`` does.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from functools import reduce

import numpy as np

__all__ = [
    "GainFunction",
    "GainPolynomial",
    "gain_text",
    "poly_eval",
    "real_roots",
]

Coefficients = tuple[Fraction, ...]  # a polynomial in K, ascending powers

#: a rational root is recognised exactly when its denominator is at most this
_MAX_ROOT_DENOMINATOR = 10**6
#: the printed coefficients are rescaled to integers when the common denominator is at most this
_MAX_PRINT_DENOMINATOR = 1000


# ---------------------------------------------------------------------- polynomials in K
def _trim(c: Iterable[Fraction]) -> Coefficients:
    out = list(c)
    while out and out[-1] == 0:
        out.pop()
    return tuple(out)


def _add(a: Coefficients, b: Coefficients) -> Coefficients:
    n = max(len(a), len(b))
    return _trim((a[i] if i < len(a) else Fraction(0)) + (b[i] if i < len(b) else Fraction(0)) for i in range(n))


def _scale(a: Coefficients, factor: Fraction) -> Coefficients:
    return _trim(c * factor for c in a)


def _sub(a: Coefficients, b: Coefficients) -> Coefficients:
    return _add(a, _scale(b, Fraction(-1)))


def _mul(a: Coefficients, b: Coefficients) -> Coefficients:
    if not a or not b:
        return ()
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return _trim(out)


def _divmod(a: Coefficients, b: Coefficients) -> tuple[Coefficients, Coefficients]:
    if not b:
        raise ZeroDivisionError("division by the zero polynomial")
    remainder = list(a)
    quotient = [Fraction(0)] * max(len(a) - len(b) + 1, 0)
    lead = b[-1]
    for shift in range(len(a) - len(b), -1, -1):
        factor = remainder[shift + len(b) - 1] / lead
        quotient[shift] = factor
        if factor:
            for j, c in enumerate(b):
                remainder[shift + j] -= factor * c
    return _trim(quotient), _trim(remainder)


def _monic(a: Coefficients) -> Coefficients:
    return _scale(a, 1 / a[-1]) if a else a


def _gcd(a: Coefficients, b: Coefficients) -> Coefficients:
    """The monic greatest common divisor (Euclid over the rationals)."""
    while b:
        a, b = b, _divmod(a, b)[1]
    return _monic(a) if a else (Fraction(1),)


def _derivative(a: Coefficients) -> Coefficients:
    return _trim(k * c for k, c in enumerate(a) if k)


def poly_eval(a: Sequence[Fraction], k: Fraction) -> Fraction:
    """The polynomial ``a`` (ascending powers of K) at ``K = k``, exactly (Horner)."""
    value = Fraction(0)
    for c in reversed(a):
        value = value * k + c
    return value


def real_roots(a: Sequence[Fraction]) -> tuple[float, ...]:
    """The distinct real roots of a polynomial in K (ascending powers), sorted.

    The square-free part is solved (multiple roots would come back from
    ``numpy.roots`` as clusters with small imaginary parts); a root that is a
    rational number of small denominator is found exactly.
    """
    poly = _trim(Fraction(c) for c in a)
    if len(poly) <= 1:
        return ()
    square_free = _divmod(poly, _gcd(poly, _derivative(poly)))[0]
    if len(square_free) <= 1:
        return ()
    # scale before converting: exact coefficients may lie outside the float range
    big = max(abs(c) for c in square_free)
    floats = np.array([float(c / big) for c in reversed(square_free)])
    candidates = np.roots(floats)
    found: list[float] = []
    for r in candidates:
        if abs(r.imag) > 1e-7 * max(1.0, abs(r)):
            continue
        x = float(r.real)
        exact = Fraction(x).limit_denominator(_MAX_ROOT_DENOMINATOR)
        if poly_eval(square_free, exact) == 0:
            x = float(exact)
        found.append(x)
    found.sort()
    distinct: list[float] = []
    for x in found:
        if not distinct or abs(x - distinct[-1]) > 1e-12 * max(1.0, abs(x)):
            distinct.append(x)
    return tuple(distinct)


def _number(value: Fraction) -> str:
    if value.denominator == 1:
        return str(value.numerator)
    return f"{float(value):.6g}"


def _terms(coefficients: Sequence[Fraction], powers: Sequence[int], symbol: str) -> str:
    """``c_0 x^p_0 + c_1 x^p_1 + ...`` with signs folded into the operators, zero terms left out."""
    parts: list[str] = []
    for c, p in zip(coefficients, powers):
        if c == 0:
            continue
        magnitude = abs(c)
        monomial = "" if p == 0 else (symbol if p == 1 else f"{symbol}^{p}")
        if not monomial:
            body = _number(magnitude)
        elif magnitude == 1:
            body = monomial
        else:
            body = f"{_number(magnitude)} {monomial}"
        if not parts:
            parts.append(f"-{body}" if c < 0 else body)
        else:
            parts.append(f"{'-' if c < 0 else '+'} {body}")
    return " ".join(parts) if parts else "0"


def gain_text(a: Sequence[Fraction], symbol: str = "K") -> str:
    """A polynomial in K as text: ``(-2, 1)`` -> ``"K - 2"``, ``(6, -1)`` -> ``"6 - K"``.

    Highest power first, unless that would lead with a minus sign and the constant is positive.
    """
    coefficients, powers = list(a), list(range(len(a)))
    if not (coefficients and coefficients[-1] < 0 and coefficients[0] > 0):
        coefficients, powers = coefficients[::-1], powers[::-1]
    return _terms(coefficients, powers, symbol)


def _integer_scale(values: Iterable[Fraction]) -> Fraction:
    """The factor that makes small-denominator rationals integers (1 when the denominators are large)."""
    denominators = [v.denominator for v in values if v]
    lcm = reduce(math.lcm, denominators, 1)
    return Fraction(lcm) if lcm <= _MAX_PRINT_DENOMINATOR else Fraction(1)


# ---------------------------------------------------------------------- rational functions of K
@dataclass(frozen=True)
class GainFunction:
    """A rational function ``N(K)/D(K)`` in lowest terms, ``D`` monic (coefficients ascending in K).

    The entries of the symbolic Routh array. Arithmetic (``+ - * /``) is exact
    and keeps the lowest terms.
    """

    numerator: Coefficients
    denominator: Coefficients = (Fraction(1),)

    def __post_init__(self) -> None:
        num = _trim(Fraction(c) for c in self.numerator)
        den = _trim(Fraction(c) for c in self.denominator)
        if not den:
            raise ZeroDivisionError("a rational function with a zero denominator")
        if not num:
            den = (Fraction(1),)
        else:
            common = _gcd(num, den)
            if len(common) > 1:
                num, den = _divmod(num, common)[0], _divmod(den, common)[0]
            lead = den[-1]
            num, den = _scale(num, 1 / lead), _scale(den, 1 / lead)
        object.__setattr__(self, "numerator", num)
        object.__setattr__(self, "denominator", den)

    @classmethod
    def constant(cls, value: Fraction | int) -> GainFunction:
        return cls((Fraction(value),))

    @property
    def is_zero(self) -> bool:
        return not self.numerator

    @property
    def is_constant(self) -> bool:
        return len(self.numerator) <= 1 and len(self.denominator) == 1

    def __add__(self, other: GainFunction) -> GainFunction:
        return GainFunction(
            _add(_mul(self.numerator, other.denominator), _mul(other.numerator, self.denominator)),
            _mul(self.denominator, other.denominator),
        )

    def __neg__(self) -> GainFunction:
        return GainFunction(_scale(self.numerator, Fraction(-1)), self.denominator)

    def __sub__(self, other: GainFunction) -> GainFunction:
        return self + (-other)

    def __mul__(self, other: GainFunction) -> GainFunction:
        return GainFunction(_mul(self.numerator, other.numerator), _mul(self.denominator, other.denominator))

    def __truediv__(self, other: GainFunction) -> GainFunction:
        if other.is_zero:
            raise ZeroDivisionError("division by a rational function that is identically zero")
        return GainFunction(_mul(self.numerator, other.denominator), _mul(self.denominator, other.numerator))

    def value(self, k: Fraction) -> Fraction:
        """The value at ``K = k`` (exact); raises ZeroDivisionError at a pole."""
        return poly_eval(self.numerator, k) / poly_eval(self.denominator, k)

    def critical_gains(self) -> tuple[float, ...]:
        """The real gains where the function is zero or has a pole: the only places it can change sign."""
        return tuple(sorted(set(real_roots(self.numerator)) | set(real_roots(self.denominator))))

    def text(self, symbol: str = "K") -> str:
        """E.g. ``"(6 - K)/3"``; small-denominator rationals are shown over an integer denominator."""
        scale = _integer_scale(self.numerator + self.denominator)
        num = _scale(self.numerator, scale)
        den = _scale(self.denominator, scale)
        content = reduce(math.gcd, [c.numerator for c in num + den if c.denominator == 1 and c], 0)
        if content > 1 and all(c.denominator == 1 for c in num + den):
            num, den = _scale(num, Fraction(1, content)), _scale(den, Fraction(1, content))
        top = gain_text(num, symbol)
        if den == (Fraction(1),):
            return top
        bottom = gain_text(den, symbol)
        top = top if sum(1 for c in num if c) == 1 and not top.startswith("-") else f"({top})"
        bottom = bottom if sum(1 for c in den if c) == 1 else f"({bottom})"
        return f"{top}/{bottom}"


# ---------------------------------------------------------------------- polynomials in the variable
@dataclass(frozen=True)
class GainPolynomial:
    """A polynomial in ``variable`` whose coefficients are polynomials in the gain ``K``.

    Attributes
    ----------
    coefficients
        Highest power of the variable first; each entry a polynomial in K,
        ascending powers (``((1,), (3,), (2,), (0, 1))`` is ``s^3 + 3 s^2 + 2 s + K``).
        Leading zero entries are removed.
    variable
        ``"s"``, ``"z"`` or ``"w"``.
    """

    coefficients: tuple[Coefficients, ...]
    variable: str = "s"

    def __post_init__(self) -> None:
        coeffs = [_trim(Fraction(c) for c in entry) for entry in self.coefficients]
        while len(coeffs) > 1 and not coeffs[0]:
            coeffs.pop(0)
        object.__setattr__(self, "coefficients", tuple(coeffs) if coeffs else ((),))

    @classmethod
    def from_numbers(cls, coefficients: Iterable[float | Fraction], variable: str = "s") -> GainPolynomial:
        """A polynomial without K, from numbers highest power first (floats are taken exactly)."""
        return cls(tuple((Fraction(c),) for c in coefficients), variable)

    @classmethod
    def from_linear(cls, den: Iterable[float], num: Iterable[float], variable: str) -> GainPolynomial:
        """``den + K num`` (numbers highest power first): the characteristic polynomial of ``1 + K num/den``."""
        d, n = [Fraction(c) for c in den], [Fraction(c) for c in num]
        size = max(len(d), len(n))
        d, n = [Fraction(0)] * (size - len(d)) + d, [Fraction(0)] * (size - len(n)) + n
        return cls(tuple((a, b) for a, b in zip(d, n)), variable)

    @property
    def degree(self) -> int:
        return len(self.coefficients) - 1

    @property
    def gain_degree(self) -> int:
        """The highest power of K (0 when K does not appear)."""
        return max((len(c) - 1 for c in self.coefficients if c), default=0)

    @property
    def has_gain(self) -> bool:
        return self.gain_degree > 0

    @property
    def is_zero(self) -> bool:
        return self.degree == 0 and not self.coefficients[0]

    def at(self, gain: Fraction | float | None = None) -> np.ndarray:
        """The numeric coefficients (highest power first) at ``K = gain`` (``None``: K must not appear)."""
        if gain is None:
            if self.has_gain:
                raise ValueError("the polynomial depends on K; give the gain to evaluate it at")
            gain = Fraction(0)
        k = Fraction(gain)
        return np.array([float(poly_eval(c, k)) for c in self.coefficients])

    def exact_at(self, gain: Fraction) -> tuple[Fraction, ...]:
        """The exact coefficients (highest power first) at ``K = gain``."""
        return tuple(poly_eval(c, gain) for c in self.coefficients)

    def split(self) -> tuple[np.ndarray, np.ndarray]:
        """``(den, num)`` with this polynomial ``= den + K num`` (numbers, highest power first).

        Raises
        ------
        ValueError
            When K appears with a power above 1 (the root locus needs a gain that enters linearly).
        """
        if self.gain_degree > 1:
            raise ValueError(
                f"K appears with power {self.gain_degree}; a root locus needs a characteristic polynomial "
                "den + K num, linear in K"
            )
        den = np.array([float(c[0]) if c else 0.0 for c in self.coefficients])
        num = np.array([float(c[1]) if len(c) > 1 else 0.0 for c in self.coefficients])
        return den, num

    def text(self, symbol: str = "K") -> str:
        """E.g. ``"s^3 + 3 s^2 + 2 s + K"`` or ``"z^2 + (K - 2) z + (K + 1)"``."""
        parts: list[str] = []
        n = self.degree
        for i, c in enumerate(self.coefficients):
            if not c:
                continue
            power = n - i
            monomial = "" if power == 0 else (self.variable if power == 1 else f"{self.variable}^{power}")
            inner = gain_text(c, symbol)
            single = sum(1 for x in c if x) == 1
            negative = single and c[next(j for j, x in enumerate(c) if x)] < 0
            if single:
                magnitude = gain_text(tuple(abs(x) for x in c), symbol)
                if monomial and magnitude == "1":
                    body = monomial
                else:
                    body = f"{magnitude} {monomial}".strip()
                sign = "-" if negative else "+"
            else:
                body = f"({inner}) {monomial}".strip()
                sign = "+"
            if not parts:
                parts.append(f"-{body}" if sign == "-" else body)
            else:
                parts.append(f"{sign} {body}")
        return " ".join(parts) if parts else "0"
