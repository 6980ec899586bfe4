"""Tests of pidsynth.analysis.gainrange: the exact range of K from the Routh array and from Jury's conditions.

References: closed-form Hurwitz and Schur conditions (a quadratic ``s^2 + a1 s + a0`` is Hurwitz iff
``a1, a0 > 0``; a cubic iff all coefficients are positive and ``a2 a1 > a3 a0``; a quadratic in z
``z^2 + b z + c`` is Schur iff ``|c| < 1`` and ``|b| < 1 + c``), and ``numpy.roots`` at probe gains on a grid.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidsynth.analysis.gainrange import MAX_JURY_DEGREE, describe_range, jury_gain_range, routh_gain_range
from pidsynth.analysis.polyexpr import parse_expression
from pidsynth.analysis.rootlocus import GainInterval
from pidsynth.errors import NotApplicableError


def poly(text: str):
    return parse_expression(text).characteristic()


def inside(k: float, intervals) -> bool:
    return any(i.low < k < i.high for i in intervals)


def roots_check(text_poly, intervals, discrete: bool, gains) -> None:
    for k in gains:
        r = np.roots(text_poly.at(k))
        stable = bool(np.all(np.abs(r) < 1)) if discrete else bool(np.all(r.real < 0))
        assert stable is inside(k, intervals), k


def test_routh_third_order():
    table = routh_gain_range(poly("s^3 + 3*s^2 + 2*s + K"))
    assert [(i.low, i.high) for i in table.stable] == [(0.0, 3.0 * 2.0 / 1.0)]
    assert [f.text() for f in table.first_column] == ["1", "3", "(6 - K)/3", "K"]
    assert table.critical_gains == (0.0, 6.0) and table.note is None
    assert describe_range(table.stable) == "0 < K < 6"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("s^2 + K*s + K^2 - 1", [(1.0, math.inf)]),  # a1 = K > 0 and a0 = K^2 - 1 > 0
        ("s^3 + K*s^2 + 2*s + 1", [(0.5, math.inf)]),  # K > 0 and 2 K > 1
        ("(K - 1)*s^2 + s + 1", [(1.0, math.inf)]),  # the leading coefficient changes sign at K = 1
        ("-s^2 - K*s - 1", [(0.0, math.inf)]),  # a negative leading coefficient: signs all alike
        ("s^2 + s + K*(K - 4)", [(-math.inf, 0.0), (4.0, math.inf)]),
    ],
)
def test_routh_closed_forms(text, expected):
    table = routh_gain_range(poly(text))
    assert [(i.low, i.high) for i in table.stable] == expected
    # off the critical gains: at K = 1 the first example has a root at 0, the third loses its degree
    roots_check(poly(text), table.stable, False, np.linspace(-6, 6, 121) + 0.013)


def test_a_first_column_zero_for_every_k_means_no_k():
    # s^4 + s^3 + 2 s^2 + 2 s + K: the s^2 row starts with (1·2 - 1·2)/1 = 0 whatever K
    table = routh_gain_range(poly("s^4 + s^3 + 2*s^2 + 2*s + K"))
    assert table.stable == () and "zero for every K" in table.note
    roots_check(poly("s^4 + s^3 + 2*s^2 + 2*s + K"), (), False, np.linspace(-5, 5, 41))


def test_jury_example_462_and_problem_6():
    table = jury_gain_range(poly("(z-1)*(z-0.368) + K*z"))
    assert [(i.low, i.high) for i in table.stable] == [(0.0, 2.736)]
    assert [c.expression.text() for c in table.conditions] == ["K", "(342 - 125 K)/125", "0.864576"]
    p = math.exp(-0.001)
    six = jury_gain_range(poly("K*z*(1-exp(-0.001))/((z-1)*(z-exp(-0.001)))"))
    ((low, high),) = [(i.low, i.high) for i in six.stable]
    assert low == 0.0 and high == pytest.approx(2 * (1 + p) / (1 - p), rel=1e-12)


def test_jury_quadratic_closed_form():
    # z^2 + K z + 0.5: Schur iff |K| < 1.5
    table = jury_gain_range(poly("z^2 + K*z + 0.5"))
    assert [(i.low, i.high) for i in table.stable] == [(-1.5, 1.5)]
    roots_check(poly("z^2 + K*z + 0.5"), table.stable, True, np.linspace(-3, 3, 121))


def test_jury_no_k_for_the_double_integrator():
    table = jury_gain_range(poly("K*(z+1)/(z-1)^2"))
    assert table.stable == ()
    roots_check(poly("K*(z+1)/(z-1)^2"), (), True, np.linspace(-10, 10, 101))


def test_high_degree_uses_the_bilinear_routh_array_and_agrees():
    text = "K*(z+0.5)/((z-0.9)*(z-0.8)*(z-0.7)*(z-0.6)*(z-0.5)*(z-0.4)*(z-0.3))"
    table = jury_gain_range(poly(text))
    assert poly(text).degree > MAX_JURY_DEGREE and table.conditions == ()
    assert "Routh array of (1 - w)^7" in table.method
    ((low, high),) = [(i.low, i.high) for i in table.stable]
    probes = np.concatenate([np.linspace(low, high, 9)[1:-1], [low * 1.01, high * 1.01]])
    roots_check(poly(text), table.stable, True, probes)


def test_a_root_at_minus_one_for_every_k():
    # (z + 1)(z^7 + K), degree 8 (the bilinear route): F(-1) = 0 whatever K
    text = "(z+1)*(z^7 + K)"
    table = jury_gain_range(poly(text))
    assert table.stable == () and "z = -1" in table.note


def test_describe_range():
    assert describe_range(()) == "no K"
    assert describe_range((GainInterval(-math.inf, math.inf),)) == "every K"
    assert describe_range((GainInterval(-math.inf, -1.0), GainInterval(2.0, math.inf))) == "K < -1 or K > 2"


@pytest.mark.parametrize("function", [routh_gain_range, jury_gain_range])
def test_needs_k_and_a_degree(function):
    with pytest.raises(NotApplicableError, match="has no gain K"):
        function(poly("s^2 + 2*s + 1"))
    with pytest.raises(NotApplicableError, match="no roots to test"):
        function(poly("K + 1"))


@settings(max_examples=40, deadline=None)
@given(
    roots=st.lists(st.floats(-3.0, -0.2), min_size=1, max_size=4),
    zero=st.floats(-4.0, -0.1),
)
def test_routh_range_agrees_with_the_roots(roots, zero):
    den = np.poly(roots)
    text = f"K*(s - ({zero}))/(" + "*".join(f"(s - ({r}))" for r in roots) + ")"
    p = poly(text)
    table = routh_gain_range(p)
    probes = [k for k in np.linspace(-20, 20, 81) if all(abs(k - c) > 1e-6 for c in table.critical_gains)]
    roots_check(p, table.stable, False, probes)
    assert den.size == p.degree + 1
