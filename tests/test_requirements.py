"""Requirement objects: measurement on closed-form responses, violation signs, display units."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.constraints.requirements import (
    Coupling,
    Evaluation,
    GainMargin,
    Instance,
    Overshoot,
    PeakControl,
    PhaseMargin,
    Response,
    SensitivityPeak,
    SettlingTime,
    Stability,
    SteadyStateError,
    evaluate_requirements,
)
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.problem import LoopConfig, Objective, Problem, Scenario

ZETA, WN = 0.3, 2.0


def _second_order(t):
    """Unit step of wn^2/(s^2 + 2 zeta wn s + wn^2) in closed form."""
    wd = WN * math.sqrt(1 - ZETA**2)
    phi = math.acos(ZETA)
    return 1 - np.exp(-ZETA * WN * t) * np.sin(wd * t + phi) / math.sqrt(1 - ZETA**2)


def _evaluation(poles=None, dt=None):
    plant2 = Plant(np.diag([-1.0, -2.0]), np.eye(2), np.eye(2), np.zeros((2, 2)))
    problem = Problem(plant=plant2, loops=(LoopConfig("a", 0, 0, "pi"), LoopConfig("b", 1, 1, "pi")),
                      scenarios=(Scenario("step-a", "reference_step", 2.0, loop=0),),
                      requirements=(), objective=Objective(), horizon=30.0)
    t = np.linspace(0, 30, 300_001)
    y = np.vstack([2.0 * _second_order(t), 0.1 * np.sin(t) * np.exp(-t)])
    u = np.vstack([3.0 * np.exp(-t), -0.5 * np.ones_like(t)])
    resp = Response(problem.scenarios[0], t, y, u, np.array([2.0, 0.0]))
    w = np.logspace(-2, 2, 500)
    s = np.vstack([1 / (1 + 2 / (1j * w * (1j * w + 1))), np.ones_like(w)])
    return Evaluation(problem=problem, responses={"step-a": resp}, omega=w, sensitivity=s,
                      poles=poles if poles is not None else np.array([-1.0, -0.5 + 1j, -0.5 - 1j]), dt=dt)


def test_overshoot_and_settling_of_the_standard_second_order_response():
    ev = _evaluation()
    inst = Instance(0, "step-a")
    expected_os = math.exp(-math.pi * ZETA / math.sqrt(1 - ZETA**2))
    assert Overshoot(0.05).measure(ev, inst).value == pytest.approx(expected_os, rel=1e-6)
    # 2 % settling: the last time |y - 1| = 0.02, bracketed by the envelope bounds
    ts = SettlingTime(1.0, band=0.02).measure(ev, inst).value
    lower = -math.log(0.02) / (ZETA * WN) - 2 * math.pi / (WN * math.sqrt(1 - ZETA**2))
    upper = -math.log(0.02 * math.sqrt(1 - ZETA**2)) / (ZETA * WN)
    assert lower < ts <= upper


def test_coupling_peak_and_steady_state_error():
    ev = _evaluation()
    inst = Instance(0, "step-a")
    t = np.linspace(0, 30, 300_001)
    expected = np.max(np.abs(0.1 * np.sin(t) * np.exp(-t))) / 1.0  # loop b's reference size defaults to 1
    assert Coupling(0.5).measure(ev, inst).value == pytest.approx(expected, rel=1e-9)
    assert PeakControl(5.0).measure(ev, inst).value == pytest.approx(3.0)
    sse = SteadyStateError(0.01).measure(ev, inst).value
    assert sse == pytest.approx(abs(2.0 * _second_order(np.array([30.0]))[0] - 2.0) / 2.0, rel=1e-9)


@pytest.mark.parametrize("req, measured, violated", [
    (Overshoot(0.05), 0.04, False), (Overshoot(0.05), 0.06, True),
    (GainMargin(2.0), 2.5, False), (GainMargin(2.0), 1.5, True),
    (PhaseMargin(math.radians(45)), math.radians(50), False), (PhaseMargin(math.radians(45)), math.radians(40), True),
    (SensitivityPeak(1.4), 1.39, False), (SensitivityPeak(1.4), 1.41, True),
    (Stability(0.0), 0.1, False), (Stability(0.0), -0.1, True), (Stability(5.0), 4.0, True),
    (Overshoot(0.05), float("nan"), True),
])
def test_violation_sign(req, measured, violated):
    assert (req.violation(measured) > 0) is violated


def test_display_units():
    assert Overshoot(0.05).to_display(0.05) == pytest.approx(5.0)
    assert GainMargin(2.0).to_display(2.0) == pytest.approx(20 * math.log10(2.0))
    assert PhaseMargin(math.pi / 4).to_display(math.pi / 4) == pytest.approx(45.0)


def test_stability_from_poles_continuous_and_discrete():
    ev = _evaluation()
    assert Stability(0.0).measure(ev, Instance(None, None)).value == pytest.approx(0.5)
    ev_d = _evaluation(poles=np.array([0.9, 0.5j]), dt=0.1)
    assert Stability(0.0).measure(ev_d, Instance(None, None)).value == pytest.approx(-math.log(0.9) / 0.1)


def test_ms_on_the_grid_without_refinement():
    ev = _evaluation()
    w = ev.omega
    expected = np.max(np.abs(1 / (1 + 2 / (1j * w * (1j * w + 1)))))
    assert SensitivityPeak(2.0).measure(ev, Instance(0, None)).value == pytest.approx(expected)


def test_evaluate_requirements_rows():
    ev = _evaluation()
    rows = evaluate_requirements([Overshoot(0.5), Coupling(0.01)], ev)
    assert [(r.name, r.loop, r.met) for r in rows] == [("overshoot", "a", True), ("coupling", "a", False)]


@pytest.mark.parametrize("kind", ["phase_margin", "gain_margin", "ms"])
def test_measured_frequency_is_where_python_control_finds_the_value(kind):
    """G = e^-s/(s+1) sampled at 50 ms with a PI: crossovers from python-control's margin(), the Ms peak
    from a brute grid of the exported loop."""
    import control

    from pidsynth.constraints.requirements import GainMargin, PhaseMargin, SensitivityPeak
    from pidsynth.synthesis.discretize import discretize_pid
    from pidsynth.synthesis.pid import PIDGains
    from pidsynth.synthesis.synthesize import verify_gains

    requirement = {"phase_margin": PhaseMargin(math.radians(45.0)), "gain_margin": GainMargin(2.0),
                   "ms": SensitivityPeak(1.6)}[kind]
    dt = 0.05
    problem = Problem(plant=Plant.from_tf([1.0], [1.0, 1.0], delay=1.0), loops=(LoopConfig("y", 0, 0, "pi"),),
                      scenarios=(Scenario("step", "reference_step", 1.0, loop=0),), requirements=(requirement,),
                      objective=Objective(), horizon=20.0, dt=dt)
    gains = [PIDGains(kp=0.9, ki=0.6)]
    _, ev = verify_gains(problem, gains)
    w = requirement.measured_frequency(ev, 0)
    rec = discretize_pid(gains[0], dt, problem.method)
    loop = (control.sample_system(control.tf([1.0], [1.0, 1.0]), dt, "zoh") * control.tf([1], [1] + [0] * 20, dt)
            * control.tf(list(rec.by), list(rec.a), dt))
    if kind == "ms":
        grid = np.linspace(1e-3, math.pi / dt, 200_001)
        want = grid[np.argmax(np.abs(1.0 / (1.0 + np.squeeze(loop(np.exp(1j * grid * dt))))))]
        tolerance = grid[1] - grid[0]  # the brute grid's resolution
    else:
        _, _, wcg, wcp = control.margin(loop)
        want = wcp if kind == "phase_margin" else wcg
        tolerance = 1e-4 * want  # both refine the crossover itself, not a grid point
    assert w == pytest.approx(want, abs=tolerance)
