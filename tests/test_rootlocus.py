"""Tests of pidsynth.analysis.rootlocus.

References: the textbook chapter's examples 4.6.1 and 4.6.2 with the corrections of
the chapter's errata (breakaway points z = 1 and z = -3, not -1; critical gain
2.736 = (1+1)(1+0.368)/1 at z = -1, k = K/0.316 = 8.65); the textbook locus
of ``1/(s(s+1)(s+2))`` (asymptotes 60, 180, 300 deg through -1, breakaway
``-1 + 1/sqrt(3)``, imaginary-axis crossing at K = 6, w = sqrt(2) from the
Routh array of ``s^3 + 3 s^2 + 2 s + K``); departure/arrival angles from the
angle condition written out with atan2 in the test; python-control's
``root_locus_map`` for the closed-loop roots.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidsynth.analysis.rootlocus import (
    arrival_angles,
    asymptotes,
    breakaway_points,
    crossing_gains,
    departure_angles,
    locus_gain,
    root_locus,
    stable_gain_intervals,
)
from pidsynth.errors import PlantError

# --------------------------------------------------------------------------- seed 4.6.1
NUM_461, DEN_461 = [1, 1], [1, -2, 1]  # (z+1)/(z-1)^2


def test_461_breakaway_points_are_1_and_minus_3():
    np.testing.assert_allclose(breakaway_points(NUM_461, DEN_461), [-3.0, 1.0], atol=1e-9)
    # d/dz[(z-1)^2/(z+1)] = 0  <=>  (z-1)(z+3) = 0; the gain is 0 at the double pole, 8 at z = -3
    assert locus_gain(NUM_461, DEN_461, 1.0) == pytest.approx(0.0, abs=1e-12)
    assert locus_gain(NUM_461, DEN_461, -3.0) == pytest.approx(16 / 2)


def test_461_no_gain_stabilises_the_double_integrator():
    assert stable_gain_intervals(NUM_461, DEN_461, "z") == ()
    assert crossing_gains(NUM_461, DEN_461, "z") == ()
    locus = root_locus(NUM_461, DEN_461, domain="z", gains=np.logspace(-3, 3, 200))
    assert not np.any(locus.stable())
    # closed form: the product of the roots of z^2 + (K-2) z + (1+K) is 1 + K > 1
    np.testing.assert_allclose(np.prod(locus.roots, axis=1).real, 1 + locus.gains, rtol=1e-9)


def test_461_asymptote():
    a = asymptotes(NUM_461, DEN_461)
    assert a.angles_deg == (180.0,)
    assert a.centroid == pytest.approx((1 + 1 - (-1)) / 1)  # 3, as printed in the textbook chapter


# --------------------------------------------------------------------------- seed 4.6.2
NUM_462, DEN_462 = [1, 0], [1, -1.368, 0.368]  # z/((z-1)(z-0.368))


def test_462_critical_gain_at_minus_one():
    critical = (1 + 1) * (1 + 0.368) / 1  # |(-1-1)(-1-0.368)| / |-1|
    crossings = crossing_gains(NUM_462, DEN_462, "z")
    assert len(crossings) == 1
    assert crossings[0].gain == pytest.approx(critical, rel=1e-12)
    assert crossings[0].point == pytest.approx(-1.0 + 0j)
    assert crossings[0].omega == pytest.approx(math.pi)
    intervals = stable_gain_intervals(NUM_462, DEN_462, "z")
    assert len(intervals) == 1
    assert intervals[0].low == 0.0 and intervals[0].high == pytest.approx(critical, rel=1e-12)
    assert intervals[0].high / 0.316 == pytest.approx(8.65, abs=0.01)  # k = K/0.316


def test_462_stability_either_side_of_critical_gain():
    locus = root_locus(NUM_462, DEN_462, domain="z", gains=[0.5, 2.7, 2.78, 5.0])
    np.testing.assert_array_equal(locus.stable(), [True, True, False, False])


def test_462_breakaway_points():
    np.testing.assert_allclose(breakaway_points(NUM_462, DEN_462), [-math.sqrt(0.368), math.sqrt(0.368)], rtol=1e-9)


# --------------------------------------------------------------------------- 1/(s(s+1)(s+2))
NUM_3, DEN_3 = [1], [1, 3, 2, 0]


def test_third_order_textbook_locus():
    a = asymptotes(NUM_3, DEN_3)
    assert a.angles_deg == (60.0, 180.0, 300.0)
    assert a.centroid == pytest.approx(-1.0)
    # 3 s^2 + 6 s + 2 = 0: -1 +- 1/sqrt(3); only -0.4226 is on the locus (K > 0)
    np.testing.assert_allclose(breakaway_points(NUM_3, DEN_3), [-1 + 1 / math.sqrt(3)], rtol=1e-12)
    crossings = crossing_gains(NUM_3, DEN_3, "s")
    assert len(crossings) == 1
    assert crossings[0].gain == pytest.approx(3 * 2, rel=1e-12)  # Routh: 3*2 - K = 0
    assert crossings[0].omega == pytest.approx(math.sqrt(2), rel=1e-12)
    assert crossings[0].point == pytest.approx(1j * math.sqrt(2))
    (interval,) = stable_gain_intervals(NUM_3, DEN_3)
    assert interval.low == 0.0 and interval.high == pytest.approx(6.0, rel=1e-12)


def test_seed_532_ultimate_gain_by_locus():
    # the textbook chapter's example 5.3.2: 1/(s(0.1s+1)(0.2s+1)) has Ku = 15 at wu = sqrt(50)
    (c,) = crossing_gains([1], np.polymul([0.1, 1], np.polymul([0.2, 1], [1, 0])))
    assert c.gain == pytest.approx(15.0, rel=1e-12) and c.omega == pytest.approx(math.sqrt(50), rel=1e-12)


def test_crossing_through_origin():
    # (s + 1)/(s^2 - 1): s^2 + K s + K - 1 has a root at the origin at K = 1 and is Hurwitz beyond
    (c,) = crossing_gains([1, 1], [1, 0, -1])
    assert c.gain == pytest.approx(1.0) and c.omega == 0.0
    (interval,) = stable_gain_intervals([1, 1], [1, 0, -1])
    assert interval.low == pytest.approx(1.0) and interval.high == math.inf


# --------------------------------------------------------------------------- angles
def _deg(z: complex) -> float:
    return math.degrees(math.atan2(z.imag, z.real))


def test_departure_angle_closed_form():
    # (s+2)/(s^2+2s+2): from p = -1 + j, 180 + arg(p + 2) - arg(p - conj p) = 180 + 45 - 90 = 135
    angles = {round(a.point.imag, 6): a.angle_deg for a in departure_angles([1, 2], [1, 2, 2])}
    assert angles[1.0] == pytest.approx(135.0)
    assert angles[-1.0] == pytest.approx(-135.0)
    # (s+2)/(s^2+2s+3), poles -1 +- j sqrt(2): 180 + atan(sqrt 2) - 90 = 144.74 deg
    p = complex(-1, math.sqrt(2))
    expected = 180 + _deg(p + 2) - _deg(p - p.conjugate())
    (upper,) = [a for a in departure_angles([1, 2], [1, 2, 3]) if a.point.imag > 0]
    assert upper.angle_deg == pytest.approx(expected) and upper.angle_deg == pytest.approx(144.7356, abs=1e-4)


def test_arrival_angle_closed_form():
    # zeros -1 +- 2j of (s^2 + 2 s + 5)/(s (s + 4) (s + 6)):  180 + sum arg(z - p) - arg(z - conj z)
    zero = complex(-1, 2)
    expected = 180 + sum(_deg(zero - p) for p in (0, -4, -6)) - _deg(zero - zero.conjugate())
    expected = (expected + 180) % 360 - 180
    (upper,) = [a for a in arrival_angles([1, 2, 5], np.poly([0, -4, -6])) if a.point.imag > 0]
    assert upper.angle_deg == pytest.approx(expected)


def test_departure_from_double_complex_pole():
    # 1/(s^2+1)^2: q = 2 at p = j; the other poles are -j (twice): 2 theta = 180 + 360 l - 2*90
    angles = sorted(a.angle_deg for a in departure_angles([1], [1, 0, 2, 0, 1]) if a.point.imag > 0)
    expected = sorted((180 + 360 * ell - 2 * 90) / 2 for ell in range(2))
    assert angles == pytest.approx(expected, abs=1e-5)


def test_real_poles_have_no_departure_angles():
    assert departure_angles([1], [1, 3, 2, 0]) == ()
    assert arrival_angles([1, 1], [1, 3, 2, 0]) == ()


# --------------------------------------------------------------------------- the locus itself
@pytest.mark.parametrize(
    ("num", "den"),
    [([1], [1, 3, 2, 0]), ([1, 2], [1, 2, 3]), ([1, 3], [1, 5, 6, 0, 0]), ([0.5, 1], [1, 1.2, 0.45, 0.05])],
)
def test_roots_match_python_control(num, den):
    gains = np.concatenate([[0.0], np.logspace(-2, 2, 41)])
    locus = root_locus(num, den, gains=gains)
    ref = control.root_locus_map(control.tf(num, den), gains).loci
    for ours, theirs in zip(locus.roots, ref):
        np.testing.assert_allclose(np.sort_complex(ours), np.sort_complex(theirs), atol=1e-6)


def test_branches_are_continuous_and_start_at_poles():
    locus = root_locus([1, 3], [1, 5, 6, 0, 0])
    np.testing.assert_allclose(np.sort_complex(locus.roots[0]), np.sort_complex(np.roots([1, 5, 6, 0, 0])), atol=1e-9)
    steps = np.abs(np.diff(locus.roots, axis=0))
    spread = np.abs(locus.roots).max(axis=1)[1:] + 1.0
    assert np.all(steps.max(axis=1) < 0.5 * spread)
    # one branch ends at the zero -3
    assert np.min(np.abs(locus.roots[-1] + 3.0)) < 1e-2


def test_default_gains_cover_the_crossing():
    locus = root_locus(NUM_3, DEN_3)
    assert locus.gains[0] == 0.0 and locus.gains[-1] > 6.0
    assert pytest.approx(locus.gains[np.argmin(np.abs(locus.gains - 6.0))]) == 6.0
    stable = locus.stable()
    assert stable[1] and not stable[-1]


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: root_locus([1, 0, 0], [1, 1]), PlantError, "improper"),
        (lambda: root_locus([0], [1, 1]), PlantError, "non-zero numerator"),
        (lambda: root_locus([1], [1, 1], domain="w"), ValueError, "domain must be"),
        (lambda: root_locus([-1, 0], [1, 1], gains=[0.5, 1.0]), PlantError, "loses degree"),
        (lambda: root_locus([1], [1, np.inf]), PlantError, "finite"),
        (lambda: root_locus([1], [1, 1], gains=[]), ValueError, "non-empty"),
    ],
)
def test_bad_input(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_a_rounded_zero_on_the_circle_is_no_crossing():
    # the ZOH double integrator T^2 (z + 1)/(2 (z - 1)^2) at T = 1, its zero at -1 as sampling rounds it:
    # num(-1) ~ 1e-16 must not become a crossing at K = 4/num(-1) ~ 1e16
    num = [0.5, 0.5 * (1 + 2e-16)]
    assert crossing_gains(num, DEN_461, "z") == ()
    assert stable_gain_intervals(num, DEN_461, "z") == ()
    # a genuine crossing next to it is kept: 1 + K z/((z - 1)(z - 0.368)) at z = -1
    (c,) = crossing_gains([1, 0], [1, -1.368, 0.368], "z")
    assert c.gain == pytest.approx(2.736, rel=1e-12)
