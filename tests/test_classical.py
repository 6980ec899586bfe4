"""Tests of pidsynth.analysis.classical: the loop of the classical tests and the open-loop factors of a plant.

References: the PID transfer function ``kp + ki/s + kd s/(tf s + 1)`` over its common denominator
``s (tf s + 1)``; the Tustin PI ``((kp + ki T/2) z + (ki T/2 - kp))/(z - 1)`` (the discrete-control textbook
chapter's recurrence); python-control's ``sample_system`` for the ZOH plant; ``numpy.poly`` of the matrix
for the factored characteristic polynomial.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from pidsynth.analysis.classical import (
    classical_loop,
    controller_polynomials,
    open_loop_factors,
    sampled_controller_polynomials,
)
from pidsynth.analysis.polyexpr import parse_expression
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant
from pidsynth.plant.xytheta import XYThetaLags, xytheta_plant


def test_controller_polynomials_closed_forms():
    kp, ki, kd, tf = 3.0, 7.5, 0.3, 0.01
    num, den = controller_polynomials(PIDGains(kp, ki, kd, tf))
    np.testing.assert_allclose(den, [tf, 1.0, 0.0])
    np.testing.assert_allclose(num, [kp * tf + kd, kp + ki * tf, ki])
    for s in (0.3j, 2.0 + 1j):
        assert np.polyval(num, s) / np.polyval(den, s) == pytest.approx(kp + ki / s + kd * s / (tf * s + 1))
    num, den = controller_polynomials(PIDGains(2.0, 5.0))
    np.testing.assert_allclose(num, [2.0, 5.0]) and np.testing.assert_allclose(den, [1.0, 0.0])
    num, den = controller_polynomials(PIDGains(1.0, kd=0.5))  # an ideal derivative: improper
    np.testing.assert_allclose(num, [0.5, 1.0]) and np.testing.assert_allclose(den, [1.0])


def test_sampled_controller_is_the_tustin_pi():
    kp, ki, T = 1.0, 2.0, 0.1
    num, den = sampled_controller_polynomials(PIDGains(kp, ki), T, "tustin")
    np.testing.assert_allclose(num, [kp + ki * T / 2, ki * T / 2 - kp])
    np.testing.assert_allclose(den, [1.0, -1.0])
    with pytest.raises(NotApplicableError):
        sampled_controller_polynomials(PIDGains(1.0, kd=1.0, tf=0.01), 0.1, "forward")


def test_sampled_loop_matches_python_control():
    gains = PIDGains(1.0, 2.0)
    loop = classical_loop(parse_expression("2/(s+1)"), gains, sample_time=0.1)
    assert loop.variable == "z" and "ZOH" in loop.description
    plant = control.sample_system(control.tf([2], [1, 1]), 0.1, method="zoh")
    controller = control.tf([1 + 0.1, 0.1 - 1], [1, -1], 0.1)
    expected = np.sort_complex(control.feedback(controller * plant, 1).poles())
    found = np.sort_complex(np.roots(loop.characteristic("z").at()))
    np.testing.assert_allclose(found, expected, atol=1e-12)


def test_continuous_loop_with_a_controller():
    loop = classical_loop(parse_expression("1/(s*(s+1)*(s+2))"), PIDGains(7.0))
    assert loop.characteristic("s").at().tolist() == [1, 3, 2, 7]
    loop = classical_loop(Plant.from_tf([1.0], [1.0, 3.0, 2.0, 0.0]), PIDGains(2.0, 1.0))
    # s (s^3 + 3 s^2 + 2 s) + (2 s + 1)
    assert loop.characteristic("s").at().tolist() == [1, 3, 2, 2, 1]


def test_locus_polynomials():
    num, den = classical_loop(parse_expression("(z-1)^2 + K*(z+1)")).locus()
    assert num.tolist() == [1, 1] and den.tolist() == [1, -2, 1]
    num, den = classical_loop(parse_expression("(z+1)/(z-1)^2")).locus()  # K multiplies an open loop
    assert num.tolist() == [1, 1] and den.tolist() == [1, -2, 1]
    with pytest.raises(NotApplicableError, match="needs the gain K"):
        classical_loop(parse_expression("s^2 + 2*s + 1")).locus()
    with pytest.raises(NotApplicableError, match="do not move with K"):
        classical_loop(parse_expression("K/(K*(s+1))")).locus()  # nothing is cancelled: K (s + 2) = 0


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: classical_loop(parse_expression("s^2+1"), PIDGains(1.0)), "characteristic polynomial already"),
        (lambda: classical_loop(parse_expression("s^2+1"), sample_time=0.1), "cannot be sampled"),
        (lambda: classical_loop(parse_expression("K/(s+1)"), sample_time=0.1), "K cannot be sampled"),
        (lambda: classical_loop(parse_expression("1/(z-0.5)"), PIDGains(1.0)), "needs the sample time"),
        (lambda: classical_loop(Plant.from_tf([1.0], [1.0, 1.0], 0.1)).characteristic("s"), "dead time"),
        (lambda: classical_loop(parse_expression("1/(z-0.5)")).pulse(), None),
        (lambda: classical_loop(parse_expression("K/(z-0.5)"), sample_time=0.1).pulse(), "without the gain K"),
        (lambda: classical_loop(parse_expression("1/(s+1)")).pulse(), "needs a sampled plant"),
    ],
)
def test_refused_loops(call, match):
    if match is None:
        num, den = call()
        assert num.tolist() == [1] and den.tolist() == [1, -0.5]
        return
    with pytest.raises(NotApplicableError, match=match):
        call()


def test_open_loop_factors_of_the_stage():
    plant = xytheta_plant(lags=XYThetaLags(amplifier_time_constant=1e-4))
    factors = open_loop_factors(plant)
    product = np.array([1.0])
    for f in factors:
        product = np.polymul(product, f.coefficients)
        assert f.positive_coefficients and f.routh.is_stable and f.from_entries
    # the product of the factors is det(sI - A), coefficient by coefficient
    np.testing.assert_allclose(product, np.real(np.poly(plant.A)), rtol=1e-9)
    assert sorted(i for f in factors for i in f.states) == list(range(plant.nstates))


def test_open_loop_factors_of_a_coupled_block_and_an_unstable_plant():
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]])  # one block of three states
    plant = Plant(A, np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1)))
    (factor,) = open_loop_factors(plant)
    np.testing.assert_allclose(factor.coefficients, [1, 6, 11, 6], rtol=1e-12)
    assert not factor.from_entries and factor.routh.is_stable
    unstable = open_loop_factors(Plant.from_tf([1.0], [1.0, -1.0, 2.0]))
    assert not unstable[0].positive_coefficients and unstable[0].routh.sign_changes == 2
