"""Tests of pidsynth.analysis.gainpoly: exact polynomials and rational functions of the gain K.

References: hand-expanded products and quotients; real roots checked with ``numpy.roots``.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from pidsynth.analysis.gainpoly import GainFunction, GainPolynomial, gain_text, poly_eval, real_roots

F = Fraction


def test_rational_functions_stay_in_lowest_terms():
    # (K^2 - 1)/(K - 1) = K + 1
    f = GainFunction((F(-1), F(0), F(1)), (F(-1), F(1)))
    assert f.numerator == (F(1), F(1)) and f.denominator == (F(1),)
    g = GainFunction((F(6), F(-1))) / GainFunction.constant(3)
    assert g.text() == "(6 - K)/3" and g.value(F(3)) == 1
    h = GainFunction((F(-1), F(2))) / GainFunction((F(0), F(1)))
    assert h.text() == "(2 K - 1)/K" and h.critical_gains() == (0.0, 0.5)
    assert (f - f).is_zero and (f * GainFunction.constant(0)).is_zero
    with pytest.raises(ZeroDivisionError):
        f / GainFunction.constant(0)
    with pytest.raises(ZeroDivisionError):
        h.value(F(0))


def test_text_of_polynomials_in_k():
    assert gain_text((F(-2), F(1))) == "K - 2"
    assert gain_text((F(6), F(-1))) == "6 - K"
    assert gain_text((F(0), F(0), F(-1))) == "-K^2"
    assert gain_text(()) == "0"
    assert GainFunction((F(342), F(-125)), (F(125),)).text() == "(342 - 125 K)/125"


def test_real_roots_exact_and_multiple():
    assert real_roots((F(-6), F(1))) == (6.0,)
    # (K - 1)^2 (K + 2) (K^2 + 1): the double root comes back once, the complex pair not at all
    poly = np.polymul(np.polymul([1, -1], [1, -1]), np.polymul([1, 2], [1, 0, 1]))
    roots = real_roots(tuple(F(int(c)) for c in poly[::-1]))
    assert roots == (-2.0, 1.0)
    irrational = real_roots((F(-2), F(0), F(1)))
    np.testing.assert_allclose(irrational, [-(2**0.5), 2**0.5], rtol=1e-15)
    assert poly_eval((F(1), F(2), F(3)), F(2)) == 17


def test_gain_polynomials():
    p = GainPolynomial(((F(1),), (F(-2), F(1)), (F(1), F(1))), "z")
    assert p.degree == 2 and p.gain_degree == 1 and p.has_gain
    assert p.text() == "z^2 + (K - 2) z + (K + 1)"
    assert p.at(3).tolist() == [1, 1, 4]
    assert p.exact_at(F(1, 2)) == (F(1), F(-3, 2), F(3, 2))
    den, num = p.split()
    assert den.tolist() == [1, -2, 1] and num.tolist() == [0, 1, 1]
    with pytest.raises(ValueError, match="depends on K"):
        p.at()
    q = GainPolynomial.from_linear([1, 3, 2, 0], [1], "s")
    assert q.text() == "s^3 + 3 s^2 + 2 s + K"
    assert GainPolynomial.from_numbers([0, 0, 2, 1]).degree == 1  # leading zeros dropped
