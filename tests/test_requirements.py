"""Requirement objects: measurement on closed-form responses, violation signs, display units."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.constraints.base import (
    Evaluation,
    Instance,
    Response,
    evaluate_requirements,
)
from pidsynth.constraints.frequency_domain import (
    GainMargin,
    PhaseMargin,
    SensitivityPeak,
    Stability,
)
from pidsynth.constraints.time_domain import (
    Coupling,
    Overshoot,
    PeakControl,
    SettlingTime,
    SteadyStateError,
)
from pidsynth.plant.lti import Plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario

ZETA, WN = 0.3, 2.0


def _second_order(t):
    """Unit step of wn^2/(s^2 + 2 zeta wn s + wn^2) in closed form."""
    wd = WN * math.sqrt(1 - ZETA**2)
    phi = math.acos(ZETA)
    return 1 - np.exp(-ZETA * WN * t) * np.sin(wd * t + phi) / math.sqrt(1 - ZETA**2)


def _evaluation(poles=None, dt=None):
    plant2 = Plant(np.diag([-1.0, -2.0]), np.eye(2), np.eye(2), np.zeros((2, 2)))
    problem = Problem(
        plant=plant2,
        loops=(LoopConfig("a", 0, 0, "pi"), LoopConfig("b", 1, 1, "pi")),
        scenarios=(Scenario("step-a", "reference_step", 2.0, loop=0),),
        requirements=(),
        objective=Objective(),
        horizon=30.0,
    )
    t = np.linspace(0, 30, 300_001)
    y = np.vstack([2.0 * _second_order(t), 0.1 * np.sin(t) * np.exp(-t)])
    u = np.vstack([3.0 * np.exp(-t), -0.5 * np.ones_like(t)])
    resp = Response(problem.scenarios[0], t, y, u, np.array([2.0, 0.0]))
    w = np.logspace(-2, 2, 500)
    s = np.vstack([1 / (1 + 2 / (1j * w * (1j * w + 1))), np.ones_like(w)])
    return Evaluation(
        problem=problem,
        responses={"step-a": resp},
        omega=w,
        sensitivity=s,
        poles=poles if poles is not None else np.array([-1.0, -0.5 + 1j, -0.5 - 1j]),
        dt=dt,
    )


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


@pytest.mark.parametrize(
    "req, measured, violated",
    [
        (Overshoot(0.05), 0.04, False),
        (Overshoot(0.05), 0.06, True),
        (GainMargin(2.0), 2.5, False),
        (GainMargin(2.0), 1.5, True),
        (PhaseMargin(math.radians(45)), math.radians(50), False),
        (PhaseMargin(math.radians(45)), math.radians(40), True),
        (SensitivityPeak(1.4), 1.39, False),
        (SensitivityPeak(1.4), 1.41, True),
        (Stability(0.0), 0.1, False),
        (Stability(0.0), -0.1, True),
        (Stability(5.0), 4.0, True),
        (Overshoot(0.05), float("nan"), True),
    ],
)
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

    from pidsynth.constraints.frequency_domain import (
        GainMargin,
        PhaseMargin,
        SensitivityPeak,
    )
    from pidsynth.controller.discretize import discretize_pid
    from pidsynth.controller.gains import PIDGains
    from pidsynth.verification.robust import verify_gains

    requirement = {
        "phase_margin": PhaseMargin(math.radians(45.0)),
        "gain_margin": GainMargin(2.0),
        "ms": SensitivityPeak(1.6),
    }[kind]
    dt = 0.05
    problem = Problem(
        plant=Plant.from_tf([1.0], [1.0, 1.0], delay=1.0),
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(requirement,),
        objective=Objective(),
        horizon=20.0,
        dt=dt,
    )
    gains = [PIDGains(kp=0.9, ki=0.6)]
    _, ev = verify_gains(problem, gains)
    w = requirement.measured_frequency(ev, 0)
    rec = discretize_pid(gains[0], dt, problem.method)
    loop = (
        control.sample_system(control.tf([1.0], [1.0, 1.0]), dt, "zoh")
        * control.tf([1], [1] + [0] * 20, dt)
        * control.tf(list(rec.by), list(rec.a), dt)
    )
    if kind == "ms":
        grid = np.linspace(1e-3, math.pi / dt, 200_001)
        want = grid[np.argmax(np.abs(1.0 / (1.0 + np.squeeze(loop(np.exp(1j * grid * dt))))))]
        tolerance = grid[1] - grid[0]  # the brute grid's resolution
    else:
        _, _, wcg, wcp = control.margin(loop)
        want = wcp if kind == "phase_margin" else wcg
        tolerance = 1e-4 * want  # both refine the crossover itself, not a grid point
    assert w == pytest.approx(want, abs=tolerance)


def _phase_rows(limit_deg: float, L: np.ndarray) -> np.ndarray:
    """The NLP's phase-margin row evaluated at loop gains L (through S = 1/(1 + L), as the NLP sees them)."""
    from types import SimpleNamespace

    import casadi as ca

    re, im = ca.SX.sym("re"), ca.SX.sym("im")
    row = PhaseMargin(math.radians(limit_deg)).constraints(SimpleNamespace(s_re=[re], s_im=[im]), Instance(0, None))
    f = ca.Function("row", [re, im], [row])
    s = 1.0 / (1.0 + L)
    return np.array([float(f(a, b)) for a, b in zip(s.real, s.imag)])


@pytest.mark.parametrize("limit_deg", [30.0, 35.0, 45.0, 60.0])
def test_phase_rows_hold_the_phase_condition_in_full_on_the_crossover_band(limit_deg):
    """On the band, a row is satisfied exactly when arg L is the limit (plus the NLP's back-off) away from
    -180 deg; the distance is computed here with numpy's angle."""
    from pidsynth.constraints.base import BACKOFF_FREQUENCY, CROSSOVER_BAND

    mag = np.linspace(CROSSOVER_BAND[0], CROSSOVER_BAND[1], 41)
    phase = np.radians(np.linspace(-270.0, -90.0, 721))
    m, p = np.meshgrid(mag, phase)
    L = (m * np.exp(1j * p)).ravel()
    rows = _phase_rows(limit_deg, L)
    distance = math.pi - np.abs(np.angle(L))
    limit = math.radians(limit_deg) * (1 + BACKOFF_FREQUENCY)
    clear = np.abs(distance - limit) > 1e-9
    assert np.array_equal((rows <= 0)[clear], (distance >= limit)[clear])
    # and the row is the plain phase condition there: -Re L - cos(limit) |L|
    assert np.allclose(rows, -L.real - math.cos(limit) * np.abs(L), atol=1e-12)


@pytest.mark.parametrize("limit_deg", [10.0, 35.0, 89.0, 91.0, 150.0, 179.9, 180.0])
@pytest.mark.parametrize("mag", [0.0, 1e-9, 0.01, 0.3, 0.69, 0.7, 1.8, 1.81, 3.0, 100.0])
def test_phase_rows_restrict_nothing_far_from_the_crossover(mag, limit_deg):
    """At |L| <= 0.7 or >= 1.8 (band 0.9-1.3, fades 0.2 and 0.5) every phase satisfies the row, -180 deg too,
    whatever the limit (cos(limit) < 0 above 90 deg)."""
    L = mag * np.exp(1j * np.radians(np.linspace(-180.0, 180.0, 361)))
    assert np.all(_phase_rows(limit_deg, L) <= 1e-12)


def test_phase_rows_have_finite_gradients_even_at_zero_loop_gain():
    """At a frequency where L = 0 (S = 1) the row is slack and its gradient finite: IPOPT gets no NaN."""
    from types import SimpleNamespace

    import casadi as ca

    re, im = ca.SX.sym("re"), ca.SX.sym("im")
    row = PhaseMargin(math.radians(35.0)).constraints(SimpleNamespace(s_re=[re], s_im=[im]), Instance(0, None))
    both = ca.Function("row_and_gradient", [re, im], [row, ca.jacobian(row, ca.vertcat(re, im))])
    value, gradient = both(1.0, 0.0)
    assert float(value) <= 0.0
    assert np.all(np.isfinite(np.asarray(gradient)))


def test_phase_rows_fade_continuously_out_of_the_band():
    """No row switches on or off as |L| moves: along a sweep through the band edges the row changes by
    no more than its slope allows (|d row / d|L|| <= 1 + (1 - cos) * (1 + 2 |L| f'), bounded here by 12)."""
    mag = np.linspace(0.5, 2.0, 30_001)
    for phase_deg in (-180.0, -150.0, -140.0, -100.0):
        rows = _phase_rows(35.0, mag * np.exp(1j * math.radians(phase_deg)))
        assert np.max(np.abs(np.diff(rows))) <= 12.0 * (mag[1] - mag[0])
        # at -180 deg the condition fails on the band and holds beyond the fades
        if phase_deg == -180.0:
            assert np.all(rows[(mag >= 0.9) & (mag <= 1.3)] > 0)
            assert np.all(rows[(mag <= 0.7) | (mag >= 1.8)] <= 1e-12)
