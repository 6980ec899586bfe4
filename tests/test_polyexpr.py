"""Tests of pidsynth.analysis.polyexpr: polynomials, open loops and coefficient lists with a gain K.

References: the expected coefficients are expanded by hand (or by ``numpy.polymul``) from the expressions.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from pidsynth.analysis.polyexpr import parse_expression
from pidsynth.errors import ExpressionError


def at(poly, k=None) -> list[float]:
    return poly.at(k).tolist()


def test_a_characteristic_polynomial_with_k():
    e = parse_expression("s^3 + 3*s^2 + 2*s + K")
    assert e.variable == "s" and e.is_polynomial and e.has_gain and not e.coefficient_list
    poly = e.characteristic()
    assert poly.text() == "s^3 + 3 s^2 + 2 s + K"
    assert at(poly, 5) == [1, 3, 2, 5] and poly.gain_degree == 1


def test_an_open_loop_gives_den_plus_num():
    e = parse_expression("K*(z+1)/(z-1)^2")
    assert e.variable == "z" and not e.is_polynomial
    assert at(e.numerator, 1) == [1, 1] and at(e.denominator) == [1, -2, 1]
    poly = e.characteristic()
    assert poly.text() == "z^2 + (K - 2) z + (K + 1)"
    den, num = poly.split()
    assert den.tolist() == [1, -2, 1] and num.tolist() == [0, 1, 1]


def test_textbook_notation_without_stars():
    # the discrete-control textbook chapter's problem 5 (a), as printed
    e = parse_expression("z^3 + 0.8z^2 + 0.17z + 0.01")
    assert at(e.characteristic()) == [1, 0.8, 0.17, 0.01]
    assert e.characteristic().coefficients[1] == (Fraction(4, 5),)  # exact decimals
    # juxtaposition binds tighter than '/': K/(z-1)(z-0.368) is K/((z-1)(z-0.368))
    e = parse_expression("K/(z-1)(z-0.368)")
    np.testing.assert_allclose(at(e.denominator), np.polymul([1, -1], [1, -0.368]))
    assert at(parse_expression("2K(s+1)").numerator, 1) == [2, 2]
    assert at(parse_expression("(s+1)(s+2)").numerator) == [1, 3, 2]


def test_coefficient_lists_and_constants():
    e = parse_expression("[1, 3, 2, K]")
    assert e.coefficient_list and e.variable is None
    assert e.characteristic("z").variable == "z" and e.characteristic("s").text() == "s^3 + 3 s^2 + 2 s + K"
    assert at(parse_expression("[1, 2*K + 1, 0.5]").characteristic(), 2) == [1, 5, 0.5]
    assert parse_expression("5").variable is None


def test_exp_of_a_number_and_a_dead_time():
    e = parse_expression("K*z*(1-exp(-0.001))/((z-1)*(z-exp(-0.001)))")
    p = math.exp(-0.001)
    np.testing.assert_allclose(at(e.denominator), [1, -(1 + p), p], rtol=1e-15)
    np.testing.assert_allclose(at(e.numerator, 1), [1 - p, 0], rtol=1e-12)
    d = parse_expression("2*exp(-0.2*s)/(s+1)")
    assert d.delay == Fraction(1, 5) and not d.is_polynomial
    with pytest.raises(ExpressionError, match="dead time"):
        d.characteristic()
    assert parse_expression("exp(-0.1*s)*exp(-0.2*s)/(s+1)").delay == Fraction(3, 10)


def test_k_powers_and_negative_leading_terms():
    poly = parse_expression("-s^2 - 2K s - 1").characteristic()
    assert poly.text() == "-s^2 - 2 K s - 1" and at(poly, 2) == [-1, -4, -1]
    poly = parse_expression("s^2 + K^2 s + 3/2").characteristic()
    assert poly.gain_degree == 2 and at(poly, 3) == [1, 9, 1.5]
    with pytest.raises(ValueError, match="power 2"):
        poly.split()


@pytest.mark.parametrize(
    ("text", "match", "position"),
    [
        ("s+", "ends where a number", 2),
        ("1/(s", "missing '\\)'", 2),
        ("x+1", "unknown name 'x'", 0),
        ("k*s", "did you mean 'K'", 0),
        ("s+z", "mixes s and z", 2),
        ("s^-1", "non-negative integer", 2),
        ("s^0.5", "non-negative integer", 2),
        ("2 3", "unexpected '3'", 2),
        ("exp(s)", "prediction", 0),
        ("exp(-0.1*z)", "affine argument in s", 0),
        ("1+exp(-s)", "different dead times", 1),
        ("K/0", "division by zero", 1),
        ("s/(s-s)", "division by zero", 1),
        ("[1, s]", "coefficient list", 4),
        ("[1, 2", "missing ']'", 0),
        ("s-s", "identically zero", 0),
        ("s^65", "exceeds 64", 2),
        ("s # 1", "unexpected character '#'", 2),
    ],
)
def test_bad_expressions_point_at_the_character(text, match, position):
    with pytest.raises(ExpressionError, match=match) as info:
        parse_expression(text)
    assert info.value.position == position
    assert isinstance(info.value, ValueError)


def test_hostile_input_is_bounded():
    with pytest.raises(ExpressionError, match="more than 10000"):
        parse_expression("s+" * 6000 + "1")
    with pytest.raises(ExpressionError, match="nested"):
        parse_expression("(" * 200 + "s" + ")" * 200)
    with pytest.raises(ExpressionError, match="degree"):
        parse_expression("(s+1)^40*(s+2)^40")
