"""Complex arithmetic on pairs of (CasADi) real expressions, for the NLP's frequency-domain rows.

CasADi's SX has no complex type: a complex value is a pair (re, im) of real
expressions, and the sensitivities of a MIMO loop are determinants of such
pairs. Shared by the MIMO requirements and the NLP's symbolic closed loop.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ComplexPair", "determinant", "principal_minor"]


class ComplexPair:
    """A complex number as a pair of (symbolic) reals."""

    __slots__ = ("im", "re")

    def __init__(self, re: Any, im: Any = 0.0) -> None:
        self.re, self.im = re, im

    def __add__(self, o: ComplexPair) -> ComplexPair:
        return ComplexPair(self.re + o.re, self.im + o.im)

    def __sub__(self, o: ComplexPair) -> ComplexPair:
        return ComplexPair(self.re - o.re, self.im - o.im)

    def __mul__(self, o: ComplexPair) -> ComplexPair:
        return ComplexPair(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)

    def __truediv__(self, o: ComplexPair) -> ComplexPair:
        d = o.re * o.re + o.im * o.im
        return ComplexPair((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)

    def is_zero(self) -> bool:
        return isinstance(self.re, float) and isinstance(self.im, float) and self.re == 0.0 and self.im == 0.0


def determinant(m: list[list[ComplexPair]]) -> ComplexPair:
    """Determinant by cofactor expansion (n <= 3) or elimination without pivoting."""
    n = len(m)
    if n == 1:
        return m[0][0]
    if n == 2:
        return m[0][0] * m[1][1] - m[0][1] * m[1][0]
    if n == 3:
        a = m
        return (
            a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
        )
    # I + K G is the identity plus a perturbation; elimination without pivoting
    # is well defined on the stable set where every leading minor is non-zero.
    a = [row[:] for row in m]
    det = ComplexPair(1.0)
    for k in range(n):
        det = det * a[k][k]
        for i in range(k + 1, n):
            if a[i][k].is_zero():
                continue
            f = a[i][k] / a[k][k]
            for j in range(k + 1, n):
                if not a[k][j].is_zero():
                    a[i][j] = a[i][j] - f * a[k][j]
    return det


def principal_minor(m: list[list[ComplexPair]], i: int) -> list[list[ComplexPair]]:
    """``m`` without its row and column ``i``."""
    return [[m[r][c] for c in range(len(m)) if c != i] for r in range(len(m)) if r != i]
