"""The NLP's log-gain variables: gain = sign * reference * exp(theta), checked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.controller.gains import PIDGains
from pidsynth.plant.lti import Plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario
from pidsynth.synthesis.nlp.scaling import make_scaling


def _problem(*loops: LoopConfig) -> Problem:
    n = len(loops)
    plant = Plant(-np.eye(n), np.eye(n), np.eye(n), np.zeros((n, n)))
    return Problem(
        plant=plant,
        loops=loops,
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(),
        objective=Objective(),
        horizon=10.0,
        dt=0.1,
    )


def test_the_reference_is_theta_zero_and_theta_scales_each_gain():
    problem = _problem(LoopConfig("a", 0, 0, "pid"), LoopConfig("b", 1, 1, "pi"))
    reference = [problem.loops[0].gains(kp=2.0, ki=0.5, kd=0.1), problem.loops[1].gains(kp=-1.0, ki=-0.2)]
    scaling = make_scaling(problem, reference)
    assert [e[:3] for e in scaling.entries] == [
        (0, "kp", 1.0),
        (0, "ki", 1.0),
        (0, "kd", 1.0),
        (1, "kp", -1.0),
        (1, "ki", -1.0),
    ]
    np.testing.assert_allclose(scaling.theta(reference), 0.0, atol=1e-15)
    doubled = scaling.gains_numeric(np.full(scaling.size, math.log(2.0)), problem)
    assert (doubled[0].kp, doubled[0].ki, doubled[0].kd) == pytest.approx((4.0, 1.0, 0.2))
    assert (doubled[1].kp, doubled[1].ki) == pytest.approx((-2.0, -0.4))  # the sign is kept
    assert doubled[0].tf == pytest.approx(0.2 / (4.0 * 10.0))  # tf = kd / (kp N), N = 10


def test_loop_bounds_become_log_bounds_and_other_gains_get_the_default_box():
    problem = _problem(LoopConfig("a", 0, 0, "pi", bounds={"kp": (0.5, 4.0)}))
    scaling = make_scaling(problem, [problem.loops[0].gains(kp=2.0, ki=1.0)])
    lo, hi = scaling.bounds(problem)
    assert (lo[0], hi[0]) == pytest.approx((math.log(0.25), math.log(2.0)))
    assert (lo[1], hi[1]) == pytest.approx((math.log(1e-4), math.log(1e4)))


def test_a_missing_term_is_scaled_from_kp_and_the_horizon():
    problem = _problem(LoopConfig("a", 0, 0, "pi"))
    scaling = make_scaling(problem, [PIDGains(kp=3.0)])
    assert scaling.entries[1] == (0, "ki", 1.0, pytest.approx(3.0 / problem.horizon))


def test_an_optimized_filter_ratio_is_a_variable_of_its_own():
    loop = LoopConfig("a", 0, 0, "pid", filter_optimized=True, filter_ratio_range=(2.0, 50.0))
    problem = _problem(loop)
    reference = [loop.gains(kp=1.0, ki=0.5, kd=0.2, n=8.0)]
    scaling = make_scaling(problem, reference)
    assert scaling.entries[3] == (0, "n", 1.0, pytest.approx(8.0))
    theta = scaling.theta(reference)
    theta[3] = math.log(2.0)
    gains = scaling.gains_numeric(theta, problem)[0]
    assert gains.tf == pytest.approx(0.2 / (1.0 * 16.0))
