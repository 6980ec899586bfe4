"""The reference controller: the linear recurrence, anti-windup, rate limit, manual/auto and reset.

Reference values come from :meth:`Recurrence.simulate` (the direct form, an independent code
path) and from the textbook definitions of the features written out here on its increments.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from export_cases import DT, GAIN_CASES, make_loop

from pidsynth.controller.discretize import discretize_pid
from pidsynth.errors import SpecError
from pidsynth.export import (
    AntiWindup,
    ExportLoop,
    simulate_controller,
    standard_excitation,
)

EXC = standard_excitation(400, modes=False)


def _linear(case_id: str) -> np.ndarray:
    _, gains, method = next(c for c in GAIN_CASES if c[0] == case_id)
    return discretize_pid(gains, DT, method).simulate(EXC.r, EXC.y)


@pytest.mark.parametrize("case_id", [c[0] for c in GAIN_CASES])
def test_linear_equals_direct_form(case_id):
    """Without limits the reference is the recurrence (velocity or direct form; rounding only)."""
    u = simulate_controller(make_loop(case_id), EXC.r, EXC.y)
    expected = _linear(case_id)
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(u, expected, rtol=1e-10, atol=1e-12 * scale)


@pytest.mark.parametrize("case_id", ["pi_tustin", "pid_tustin", "pid_2dof_backward", "pid_zoh", "pid_matched"])
@pytest.mark.parametrize(
    "mode, tt", [("none", None), ("clamping", None), ("back_calculation", 0.05), ("back_calculation", None)]
)
def test_anti_windup_on_increments(case_id, mode, tt):
    """Anti-windup written on the increments du_k of the unlimited recurrence (Astrom & Hagglund,
    Advanced PID Control, 2006, sec. 3.5: conditional integration and tracking)."""
    lo, hi = -0.8, 1.1
    loop = make_loop(case_id, u_min=lo, u_max=hi, anti_windup=mode, tracking_time=tt)
    du = np.diff(_linear(case_id), prepend=0.0)
    gain = DT / (tt if tt is not None else DT)
    x, expected = 0.0, []
    for d in du:
        v = x + d
        u = min(max(v, lo), hi)
        if mode == "none":
            x = v
        elif mode == "clamping":
            x = x if (v > hi and d > 0) or (v < lo and d < 0) else v
        else:
            x = v + gain * (u - v)
        expected.append(u)
    u_ref = simulate_controller(loop, EXC.r, EXC.y)
    np.testing.assert_allclose(u_ref, expected, rtol=1e-9, atol=1e-9)
    assert np.max(u_ref) <= hi and np.min(u_ref) >= lo
    assert np.any(u_ref == hi), "the excitation must saturate"
    if mode != "none":  # a wound-up integrator may never come back down to the lower limit
        assert np.any(u_ref == lo), "the excitation must saturate both ways"


def test_anti_windup_leaves_saturation_sooner():
    """After the large setpoint step down the wound-up loop stays at the limit longer."""
    runs = {
        m: simulate_controller(make_loop("pi_tustin", u_min=-0.8, u_max=1.1, anti_windup=m), EXC.r, EXC.y)
        for m in ("none", "clamping", "back_calculation")
    }
    first_step_down = 400 // 3

    def time_at_limit(u):
        return int(np.argmax(u[first_step_down - 60 :] < 1.1))

    assert time_at_limit(runs["clamping"]) < time_at_limit(runs["none"])
    assert time_at_limit(runs["back_calculation"]) < time_at_limit(runs["none"])


@pytest.mark.parametrize("case_id", ["pi_tustin", "pid_zoh", "pd_tustin"])
def test_rate_limit(case_id):
    rate = 15.0
    u = simulate_controller(make_loop(case_id, rate_limit=rate, u_min=-2.0, u_max=2.0), EXC.r, EXC.y)
    steps = np.abs(np.diff(u, prepend=0.0))
    assert np.max(steps) <= rate * DT * (1 + 1e-12)
    assert np.isclose(np.max(steps), rate * DT), "the excitation must hit the rate limit"


def test_bumpless_manual_to_auto():
    """Back in automatic the output continues from the manual value by one increment du_k."""
    exc = standard_excitation(400)
    loop = make_loop("pid_tustin")
    u = simulate_controller(loop, exc.r, exc.y, manual=exc.manual, u_manual=exc.u_manual)
    k_manual = np.flatnonzero(exc.manual)
    np.testing.assert_array_equal(u[k_manual], exc.u_manual[k_manual])
    k_back = k_manual[-1] + 1
    du = np.diff(_linear("pid_tustin"), prepend=0.0)
    assert u[k_back] == pytest.approx(exc.u_manual[k_back] + du[k_back], rel=1e-9)
    # after the transfer it runs on the increments again
    np.testing.assert_allclose(np.diff(u[k_back : k_back + 30]), du[k_back + 1 : k_back + 30], rtol=1e-8, atol=1e-12)


def test_reset_restarts_from_zero():
    exc = standard_excitation(400)
    loop = make_loop("pid_2dof_backward", u_min=-1.0, u_max=1.0)
    u = simulate_controller(loop, exc.r, exc.y, reset=exc.reset)
    k = int(np.flatnonzero(exc.reset)[0])
    restarted = simulate_controller(loop, exc.r[k:], exc.y[k:])
    np.testing.assert_array_equal(u[k:], restarted)


def test_integral_detection_and_velocity_denominator():
    pid = make_loop("pid_tustin")
    assert pid.integral and not make_loop("pd_tustin").integral and not make_loop("p_only").integral
    # a = (1 - z^-1) g
    np.testing.assert_allclose(np.convolve([1.0, -1.0], pid.g), pid.a, atol=1e-15)
    with pytest.raises(SpecError, match="no integral action"):
        _ = make_loop("pd_tustin").g


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"name": "x y"}, "identifier"),
        ({"name": ""}, "identifier"),
        ({"by": (1.0,)}, "same length"),
        ({"a": (2.0, -1.0)}, "a_0 = 1"),
        ({"br": (1.0, math.nan)}, "finite"),
        ({"br": "ab"}, "list of numbers"),
        ({"dt": 0.0}, "sample time"),
        ({"u_min": 1.0, "u_max": 1.0}, "u_min < u_max"),
        ({"rate_limit": 0.0}, "rate limit"),
        ({"anti_windup": "magic"}, "anti_windup must be one of"),
        ({"tracking_time": -1.0}, "tracking time"),
    ],
)
def test_bad_loops(kwargs, match):
    base = {"name": "x", "br": (1.0, -0.9), "by": (1.0, -0.9), "a": (1.0, -1.0), "dt": 0.01}
    base.update(kwargs)
    with pytest.raises(SpecError, match=match):
        ExportLoop(**base)


def test_mode_enum_accepts_names():
    assert make_loop("pi_tustin", anti_windup="back_calculation").anti_windup is AntiWindup.BACK_CALCULATION
