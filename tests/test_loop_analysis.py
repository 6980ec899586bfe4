"""Tests of pidsynth.analysis.loops (the numbers behind ``pidsynth analyze``).

References: closed forms for first-order loops and python-control's
``feedback``/``step_info``; for the loop with dead time, the discrete-control textbook chapter's
example 5.3.1 (``2 e^{-0.2 s}/(s+1)`` with the Ziegler-Nichols PID kp = 3, Ti = 0.4 s, Td = 0.1 s, N = 10),
simulated here independently by the method of steps (scipy ``solve_ivp`` over intervals of one dead
time, the delayed controller output read from the previous interval's dense solution): overshoot
87.134 %. The command-line tests cover the JSON shape.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pidsynth.analysis import loops
from pidsynth.analysis.loops import analyze_loop, json_value
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.lti import Plant


def test_json_value_maps_non_finite_numbers():
    data = {
        "a": math.inf,
        "b": -math.inf,
        "c": math.nan,
        "d": (1, np.float64(2.5)),
        "e": np.bool_(True),
        "f": np.arange(2),
    }
    assert json_value(data) == {"a": "inf", "b": "-inf", "c": None, "d": [1, 2.5], "e": True, "f": [0, 1]}


def test_first_order_loop_closed_forms():
    # P = 2/(s+1), C = 1: T(s) = 2/(s+3), pole -3, final value 2/3; |L| = 1 at sqrt(3) rad/s,
    # PM = 180 - atan(sqrt(3)) = 120 deg; no phase crossover, GM = inf
    result = analyze_loop(Plant.from_tf([2], [1, 1]))
    assert result.closed_loop_poles == pytest.approx([-3.0])
    assert result.stable and result.pole_plane == "s"
    assert result.margins.pm == pytest.approx(120.0, rel=1e-9)
    assert result.margins.wcp == pytest.approx(math.sqrt(3), rel=1e-9)
    assert math.isinf(result.margins.gm)
    step = result.closed_loop_step
    assert step.steady_state == pytest.approx(2 / 3)
    assert step.rise_time == pytest.approx(math.log(9) / 3, rel=1e-3)  # 10-90 % of a first-order lag
    assert result.open_loop_step.steady_state == pytest.approx(2.0)
    assert result.open_loop_step.rise_time == pytest.approx(math.log(9), rel=1e-3)


def test_unstable_loop_has_no_step():
    result = analyze_loop(Plant.from_tf([1], [1, -2]))  # T = 1/(s - 1): pole at +1
    assert not result.stable and result.closed_loop_step is None
    assert "unstable" in result.closed_loop_step_reason
    assert result.open_loop_step is None and "s = 2" in result.open_loop_step_reason


def test_pi_loop_matches_python_control():
    import control

    plant = Plant.from_tf([4], [0.01, 0.17, 0.8, 1])
    gains = PIDGains(kp=1.5, ki=2.0)
    result = analyze_loop(plant, gains)
    s = control.tf("s")
    closed = control.feedback((1.5 + 2 / s) * control.tf([4], [0.01, 0.17, 0.8, 1]), 1)
    np.testing.assert_allclose(np.sort_complex(result.closed_loop_poles), np.sort_complex(closed.poles()), rtol=1e-8)
    t = np.linspace(0, 30, 30_001)
    reference = control.step_info(control.step_response(closed, t).outputs, t)
    assert result.closed_loop_step.overshoot == pytest.approx(reference["Overshoot"], abs=2e-3)
    assert result.closed_loop_step.peak == pytest.approx(reference["Peak"], rel=1e-5)


@pytest.mark.parametrize(
    ("plant", "gains", "options", "error", "message"),
    [
        (Plant(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2))), None, {}, PlantError, r"SISO"),
        (Plant.from_tf([1], [1, 1]), PIDGains(kp=1, kd=0.1), {}, NotApplicableError, r"no filter"),
        (
            Plant.from_tf([1], [1, 1]),
            PIDGains(kp=1, kd=0.1, tf=0.01),
            {"sample_time": 0.1, "method": "forward"},
            NotApplicableError,
            r"forward Euler",
        ),
    ],
    ids=["mimo", "unfiltered-derivative", "forward-euler"],
)
def test_refused_loops(plant, gains, options, error, message):
    with pytest.raises(error, match=message):
        analyze_loop(plant, gains, **options)


def zn_pid_overshoot_by_the_method_of_steps() -> float:
    """Percent overshoot of 2 e^{-0.2 s}/(s+1) under kp (e + ki/kp ∫e) + kd s/(tf s + 1) e, r = step."""
    kp, ki, kd, tf, L = 3.0, 7.5, 0.3, 0.01, 0.2

    def control(z: np.ndarray) -> float:
        x, integral, filtered = z
        e = 1.0 - x
        return kp * e + ki * integral + kd / tf * (e - filtered)

    state, previous, peak = np.zeros(3), None, 0.0
    for k in range(15):  # 3 s: the first peak, near 0.4 s, is the largest of this decaying response

        def rhs(t, z, previous=previous):
            x, _, filtered = z
            e = 1.0 - x
            delayed = 0.0 if previous is None else control(previous(t - L))
            return [-x + 2.0 * delayed, e, (e - filtered) / tf]

        sol = solve_ivp(rhs, (k * L, (k + 1) * L), state, method="Radau", rtol=1e-10, atol=1e-12, dense_output=True)
        peak = max(peak, float(np.max(sol.sol(np.linspace(k * L, (k + 1) * L, 4001))[0])))
        state, previous = sol.y[:, -1], sol.sol
    return 100.0 * (peak - 1.0)


def test_dead_time_loop_overshoot_converges_with_the_derivative_filter(monkeypatch):
    # the fine step must resolve the filter pole 1/tf = 100 rad/s: with only the crossovers (h = 4.3 ms)
    # the derivative kick came out too large and the overshoot read 89.5 %
    plant = Plant.from_tf([2.0], [1.0, 1.0], 0.2)
    gains = PIDGains.from_ideal(3.0, 0.4, 0.1, filter_ratio=10)
    truth = zn_pid_overshoot_by_the_method_of_steps()
    assert truth == pytest.approx(87.134, abs=2e-3)
    result = analyze_loop(plant, gains)
    assert result.simulation_step <= gains.tf / 20 * (1 + 1e-12)
    assert result.closed_loop_step.overshoot == pytest.approx(truth, abs=0.05)
    original = loops._fine_step
    monkeypatch.setattr(loops, "_fine_step", lambda *args: original(*args) / 2)
    halved = analyze_loop(plant, gains)
    assert halved.simulation_step == pytest.approx(result.simulation_step / 2)
    assert halved.closed_loop_step.overshoot == pytest.approx(result.closed_loop_step.overshoot, abs=0.03)
    assert halved.closed_loop_step.overshoot == pytest.approx(truth, abs=0.02)
