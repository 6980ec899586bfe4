"""The NLP's objective against sums over an independent python-control simulation."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidsynth.constraints.time_domain import PeakControl
from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.plant.lti import Plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario
from pidsynth.synthesis.nlp.objective import ABS_SMOOTHING
from pidsynth.synthesis.nlp.solver import SynthesisNLP

DT, HORIZON, SIZE = 0.05, 20.0, 2.0
GAINS = [PIDGains(kp=0.4, ki=0.3)]


def _problem(objective: Objective, requirements=()) -> Problem:
    return Problem(
        plant=Plant.from_tf([1.0], [1.0, 1.0], delay=1.0),
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("step", "reference_step", SIZE, loop=0),),
        requirements=requirements,
        objective=objective,
        horizon=HORIZON,
        dt=DT,
    )


def _reference_signals() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """t, normalized error and actuator of the Tustin PI on the ZOH plant with 20 samples of dead time."""
    n = round(HORIZON / DT) + 1
    t = np.arange(n) * DT
    g = control.sample_system(control.tf([1.0], [1.0, 1.0]), DT, "zoh") * control.tf([1], [1] + [0] * 20, DT)
    rec = discretize_pid(GAINS[0], DT)
    c = control.tf(list(rec.by), list(rec.a), DT)
    r = np.full(n, SIZE)
    e = control.forced_response(control.feedback(1, c * g), T=t, U=r).outputs  # e = r - y
    u = control.forced_response(control.feedback(c, g), T=t, U=r).outputs
    return t, e / SIZE, u


def _smoothed_abs(e):
    return np.sqrt(e**2 + ABS_SMOOTHING**2) - ABS_SMOOTHING


@pytest.mark.parametrize(
    ("objective", "requirements", "integrand"),
    [
        (Objective("iae"), (), lambda t, e, u: _smoothed_abs(e)),
        (Objective("itae"), (), lambda t, e, u: t * _smoothed_abs(e)),
        (Objective("ise"), (), lambda t, e, u: e**2),
        (Objective("itse"), (), lambda t, e, u: t * e**2),
        (Objective("effort"), (), lambda t, e, u: u**2),
        # the effort is scaled by the peak-control limit of the loop's input
        (Objective("effort"), (PeakControl(4.0),), lambda t, e, u: (u / 4.0) ** 2),
        (
            Objective("iae", weights={"step": 0.5}, effort_weight=0.1),
            (),
            lambda t, e, u: 0.5 * (_smoothed_abs(e) + 0.1 * u**2),
        ),
    ],
)
def test_objective_is_the_sample_sum_of_its_integrand(objective, requirements, integrand):
    problem = _problem(objective, requirements)
    nlp = SynthesisNLP(problem, GAINS)
    t, e, u = _reference_signals()
    expected = float(np.sum(integrand(t, e, u)) * DT)
    assert nlp.objective_at(GAINS) == pytest.approx(expected, rel=1e-9)


def test_the_smoothed_iae_is_within_its_bound_of_the_exact_one():
    """Below sum |e| dt by less than d per sample."""
    nlp = SynthesisNLP(_problem(Objective("iae")), GAINS)
    _, e, _ = _reference_signals()
    exact = float(np.sum(np.abs(e)) * DT)
    value = nlp.objective_at(GAINS)
    assert exact - e.size * ABS_SMOOTHING * DT <= value <= exact


@pytest.mark.parametrize(("kind", "weight"), [("iae", lambda t: 1.0), ("itae", lambda t: t)])
@pytest.mark.parametrize("scale", [1e-3, 0.05])
def test_an_error_scale_shrinks_the_smoothing_in_proportion(kind, weight, scale):
    """d = ABS_SMOOTHING * scale for the scenario named; the bound tightens with it."""
    nlp = SynthesisNLP(_problem(Objective(kind)), GAINS, error_scale={"step": scale})
    t, e, _ = _reference_signals()
    d = ABS_SMOOTHING * scale
    expected = float(np.sum(weight(t) * (np.sqrt(e**2 + d**2) - d)) * DT)
    assert nlp.objective_at(GAINS) == pytest.approx(expected, rel=1e-9)
    # a scale for another scenario's name changes nothing
    other = SynthesisNLP(_problem(Objective(kind)), GAINS, error_scale={"elsewhere": scale})
    assert other.objective_at(GAINS) == pytest.approx(float(np.sum(weight(t) * _smoothed_abs(e)) * DT), rel=1e-9)


def test_max_integral_gain_is_minus_the_log_scaled_integral_gain():
    reference = [PIDGains(kp=0.4, ki=0.2)]
    nlp = SynthesisNLP(_problem(Objective("max_integral_gain")), reference)
    assert nlp.objective_at(GAINS) == pytest.approx(-math.log(0.3 / 0.2), rel=1e-12)
