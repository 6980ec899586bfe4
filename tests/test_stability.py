"""Tests of pidsynth.analysis.stability.

References: the textbook chapter's problem 5 (the printed polynomials; their roots are
checked with numpy.roots in the test), the textbook chapter's example 5.3.2 (Routh array of
``s^3 + 15 s^2 + 50 s + 50 Kp``, critical gain Kp = 15 at ``s = +-j sqrt(50)``),
the thesis chapter's axis polynomials ``s^2 + a3 s + a2``, and textbook examples
(Ogata, Modern Control Engineering, 5th ed., section 5-6) whose root counts
are checked against numpy.roots.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidsynth.analysis.stability import is_hurwitz, is_schur, jury_table, routh_table


def _rhp(poly) -> int:
    return int(np.sum(np.roots(poly).real > 0))


# --------------------------------------------------------------------------- Jury: the textbook chapter's problem 5
PROBLEM_5 = [
    pytest.param([1, 0.8, 0.17, 0.01], True, id="a-roots-0.1-0.2-0.5"),
    pytest.param([1, 1.4, 0.65, 0.112, 0.006], True, id="b-roots-0.1-0.2-0.5-0.6"),
    pytest.param([1, 2.39, 2.036, 0.7555, 0.1169, 0.0059], True, id="c-largest-0.990"),
    pytest.param([1, 11.4, 14.65, 6.612, 1.126, 0.06], False, id="d-root-at-minus-10"),
]


@pytest.mark.parametrize(("poly", "stable"), PROBLEM_5)
def test_seed_problem_5(poly, stable):
    table = jury_table(poly)
    assert table.is_stable is stable
    assert is_schur(poly) is stable
    assert len(table.conditions) == len(poly)  # n + 1 conditions
    assert bool(np.all(np.abs(np.roots(poly)) < 1)) is stable


def test_seed_problem_5_root_facts():
    # the facts the chapters' errata state about the printed polynomials, checked independently
    np.testing.assert_allclose(np.sort(np.roots([1, 0.8, 0.17, 0.01]).real), [-0.5, -0.2, -0.1], atol=1e-9)
    np.testing.assert_allclose(
        np.sort(np.roots([1, 1.4, 0.65, 0.112, 0.006]).real), [-0.6, -0.5, -0.2, -0.1], atol=1e-7
    )
    assert max(abs(np.roots([1, 2.39, 2.036, 0.7555, 0.1169, 0.0059]))) == pytest.approx(0.990, abs=5e-4)
    assert min(np.roots([1, 11.4, 14.65, 6.612, 1.126, 0.06]).real) == pytest.approx(-10.0, abs=1e-6)


def test_problem_5d_fails_the_minus_one_condition():
    table = jury_table([1, 11.4, 14.65, 6.612, 1.126, 0.06])
    failed = [c.description for c in table.failed]
    assert failed[0] == "(-1)^5 F(-1) > 0"
    # the roots -10 and -0.1 are a reciprocal pair, so the last row is palindromic (|d_0| = |d_2|)
    assert failed[1:] == ["|d_0| > |d_2|"]
    assert table.rows[-2][0] == pytest.approx(table.rows[-2][-1], rel=1e-9)
    # F(-1) = -1 + 11.4 - 14.65 + 6.612 - 1.126 + 0.06
    assert table.conditions[1].lhs == pytest.approx(-(-1 + 11.4 - 14.65 + 6.612 - 1.126 + 0.06))


def test_constructed_barely_stable_polynomial():
    poly = np.poly([0.99, 0.5, -0.3])
    assert is_schur(poly)
    assert not is_schur(np.poly([1.01, 0.5, -0.3]))
    assert not is_schur(np.poly([1.0, 0.5, -0.3]))  # on the circle: not asymptotically stable


def test_jury_rows_follow_kuo_layout():
    # F(z) = z^3 + a2 z^2 + a1 z + a0 with a = (0.1, 0.2, 0.3): b_k = a0 a_k - a3 a_{3-k}
    a0, a1, a2, a3 = 0.1, 0.2, 0.3, 1.0
    table = jury_table([a3, a2, a1, a0])
    np.testing.assert_allclose(table.rows[0], [a0, a1, a2, a3])
    np.testing.assert_allclose(table.rows[1], [a3, a2, a1, a0])
    np.testing.assert_allclose(table.rows[2], [a0 * a0 - a3 * a3, a0 * a1 - a3 * a2, a0 * a2 - a3 * a1])
    assert table.conditions[-1].description == "|b_0| > |b_2|"


def test_jury_first_order_and_constant():
    assert is_schur([1, -0.5]) and not is_schur([1, -1.5]) and not is_schur([1, 1.0])
    assert is_schur([3.0])  # no roots at all
    assert is_schur([-2, 1])  # -2 z + 1: root 0.5, sign normalisation


# --------------------------------------------------------------------------- Routh
ROUTH = [
    pytest.param([1, 1, 2, 8], 2, id="s3+s2+2s+8"),
    pytest.param([1, 2, 2, 4, 11, 10], 2, id="s5+2s4+2s3+4s2+11s+10-epsilon"),
    pytest.param([1, 2, 3, 4, 5], 2, id="s4+2s3+3s2+4s+5"),
    pytest.param([1, 15, 50, 700], 0, id="seed-5.3.2-Kp14"),
    pytest.param([1, 15, 50, 800], 2, id="seed-5.3.2-Kp16"),
    pytest.param([1, 6, 11, 6], 0, id="(s+1)(s+2)(s+3)"),
    pytest.param([1, -1, -1, 1, 0.5], 2, id="mixed"),
    pytest.param([2, 0, -1], 1, id="2s2-1"),
]


@pytest.mark.parametrize(("poly", "changes"), ROUTH)
def test_routh_sign_changes_count_rhp_roots(poly, changes):
    table = routh_table(poly)
    assert table.sign_changes == changes
    assert table.sign_changes == _rhp(poly)
    assert table.is_stable is (changes == 0 and table.imaginary_axis_roots == 0)
    assert is_hurwitz(poly) is table.is_stable


def test_routh_epsilon_case_is_recorded():
    table = routh_table([1, 2, 2, 4, 11, 10])
    assert table.epsilon_rows == (2,)  # the s^3 row starts with 2*2 - 1*4 = 0
    assert table.first_column[2] > 0 and table.first_column[3] < 0
    assert not table.is_stable


def test_routh_rows_of_a_cubic():
    # a3 s^3 + a2 s^2 + a1 s + a0: third row (a2 a1 - a3 a0)/a2, fourth row a0
    table = routh_table([1, 15, 50, 50 * 9])
    np.testing.assert_allclose(table.first_column, [1, 15, (15 * 50 - 50 * 9) / 15, 450])


@pytest.mark.parametrize(("a3", "a2"), [(0.5, 4000.0), (2.0, 1e5), (1e-3, 10.0)])
def test_seed_000_axis_polynomials(a3, a2):
    # s^2 + a3 s + a2 with a2 = 2kx/M > 0 and a3 = 2bx/M > 0: stable (the thesis chapter's section 4)
    table = routh_table([1, a3, a2])
    np.testing.assert_allclose(table.first_column, [1, a3, a2])
    assert table.is_stable
    assert not routh_table([1, -a3, a2]).is_stable  # negative damping
    assert routh_table([1, 0.0, a2]).imaginary_axis_roots == 2  # undamped: +-j sqrt(a2)


def test_seed_532_critical_gain_auxiliary_polynomial():
    # Kp = 15: the s^1 row vanishes; the auxiliary polynomial 15 s^2 + 750 gives s = +-j sqrt(50)
    table = routh_table([1, 15, 50, 50 * 15])
    assert len(table.auxiliary_polynomials) == 1
    aux = table.auxiliary_polynomials[0]
    np.testing.assert_allclose(aux, [15, 0, 750])
    np.testing.assert_allclose(np.sort(np.roots(aux).imag), [-math.sqrt(50), math.sqrt(50)])
    assert table.imaginary_axis_roots == 2 and table.sign_changes == 0 and not table.is_stable
    assert table.left_half_plane_roots == 1


@pytest.mark.parametrize(
    ("poly", "imaginary", "rhp"),
    [
        ([1, 1, 1, 1], 2, 0),  # (s+1)(s^2+1)
        ([1, 0, 2, 0, 1], 4, 0),  # (s^2+1)^2, nested auxiliary polynomials
        ([1, 2, 8, 12, 20, 16, 16], 4, 0),  # (s^2+2s+2)(s^2+2)(s^2+4)... Ogata-style example
        ([1, 0, -1, 0], 0, 1),  # s(s-1)(s+1): origin root + symmetric pair
        ([1, 0, 0, 0, -1], 2, 1),  # s^4 - 1: +-1, +-j
    ],
)
def test_routh_auxiliary_cases(poly, imaginary, rhp):
    table = routh_table(poly)
    roots = np.roots(poly)
    assert table.imaginary_axis_roots == imaginary
    assert table.imaginary_axis_roots == int(np.sum((np.abs(roots.real) < 1e-6) & (np.abs(roots) > 1e-9)))
    assert table.sign_changes == rhp
    assert not table.is_stable


def test_routh_origin_roots():
    table = routh_table([1, 3, 2, 0, 0])
    assert table.origin_roots == 2 and table.sign_changes == 0 and not table.is_stable
    assert table.degree == 4 and table.left_half_plane_roots == 2


def test_routh_negative_leading_coefficient():
    assert is_hurwitz([-1, -3, -2])
    assert routh_table([-1, 1, 2]).sign_changes == 1


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    st.lists(st.floats(-3, 3).filter(lambda x: abs(x) > 0.05), min_size=1, max_size=3),
    st.lists(st.tuples(st.floats(-3, 3).filter(lambda x: abs(x) > 0.05), st.floats(0.1, 3)), max_size=2),
    st.floats(0.2, 5.0),
)
def test_routh_and_jury_agree_with_roots(real_roots, pairs, gain):
    roots = list(real_roots) + [complex(a, b) for a, b in pairs] + [complex(a, -b) for a, b in pairs]
    poly = gain * np.real(np.poly(roots))
    assert routh_table(poly).sign_changes == sum(1 for r in roots if r.real > 0)
    scaled = np.array(roots) / 3.5  # |root| <= about 1.2
    if np.min(np.abs(np.abs(scaled) - 1)) > 1e-3:
        assert is_schur(np.real(np.poly(scaled))) is bool(np.all(np.abs(scaled) < 1))


@pytest.mark.parametrize("func", [routh_table, jury_table, is_hurwitz, is_schur])
@pytest.mark.parametrize(
    ("poly", "match"), [([], "finite polynomial"), ([0, 0], "zero polynomial"), ([1, np.nan], "finite polynomial")]
)
def test_bad_polynomials(func, poly, match):
    with pytest.raises(ValueError, match=match):
        func(poly)


def test_jury_of_a_high_degree_polynomial_does_not_underflow():
    # a sampled loop with dead time: 20 poles at the origin pushed a little by the loop, and a slow pair;
    # the rows square from row to row, and would underflow to 0 > 0 without the power-of-two rescaling
    roots = [0.98 * np.exp(0.1j), 0.98 * np.exp(-0.1j), 0.97, 0.9] + [
        0.3 * np.exp(2j * np.pi * k / 20) for k in range(20)
    ]
    poly = np.real(np.poly(roots))
    table = jury_table(poly)
    assert bool(np.all(np.abs(np.roots(poly)) < 1)) is table.is_stable is True
    assert len(table.conditions) == poly.size
    assert all(np.all(np.isfinite(row)) and np.max(np.abs(row)) > 2.0**-101 for row in table.rows)
    outside = np.real(np.poly([*roots[:-1], 1.05]))
    assert not jury_table(outside).is_stable


def test_tables_as_dicts():
    routh = routh_table([1, 3, 2, 7]).as_dict()
    assert routh["row_powers"] == [3, 2, 1, 0] and routh["right_half_plane_roots"] == 2
    assert routh["first_column"] == pytest.approx([1, 3, 2 - 7 / 3, 7]) and routh["stable"] is False
    jury = jury_table([1, 11.4, 14.65, 6.612, 1.126, 0.06]).as_dict()
    assert jury["failed"] == ["(-1)^5 F(-1) > 0", "|d_0| > |d_2|"] and jury["stable"] is False
    assert jury["rows"][0] == pytest.approx([0.06, 1.126, 6.612, 14.65, 11.4, 1])
