"""Tests of pidsynth.analysis.step.

Reference values come from
* MATLAB's ``stepinfo`` documentation example (also pinned in python-control's
  ``control/tests/timeresp_test.py``, 0.10.x, ``siso_tf_step_matlab``);
* python-control's ``control/tests/timeresp_test.py`` (``siso_tf_kpos``,
  ``siso_tf_kneg``, ``siso_tf_asymptotic_from_neg1``) with that file's own
  tolerances (times within its sample step, percentages within 0.5 %);
* closed forms (first-order lag, standard second-order system, the
  all-pass ``(1-s)/(1+s)``);
* ``control.step_info`` run on the same data.
Step responses are computed with python-control, not with the code under test.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from pidsynth.analysis.step import StepInfo, step_info


def _response(num, den, t):
    return np.asarray(control.step_response(control.tf(num, den), t).outputs, dtype=float)


# --------------------------------------------------------------------------- MATLAB example
MATLAB_NUM, MATLAB_DEN = [1, 5, 5], [1, 1.65, 5, 6.5, 2]
DT = 1e-3


@pytest.fixture(scope="module")
def matlab_case():
    t = np.arange(0.0, 60.0, DT)
    return t, _response(MATLAB_NUM, MATLAB_DEN, t)


def test_matlab_stepinfo_example(matlab_case):
    # MATLAB doc: RiseTime 3.8456, SettlingTime 27.9762, SettlingMin 2.0689, SettlingMax 2.6873,
    # Overshoot 7.4915, Undershoot 0, Peak 2.6873, PeakTime 8.0530 (final value = dcgain = 2.5)
    t, y = matlab_case
    info = step_info(t, y, final_value=2.5)
    assert info.rise_time == pytest.approx(3.8456, rel=1e-3)
    assert info.settling_time == pytest.approx(27.9762, rel=1e-3)
    assert info.settling_min == pytest.approx(2.0689, rel=1e-3)
    assert info.settling_max == pytest.approx(2.6873, rel=1e-3)
    assert info.peak == pytest.approx(2.6873, rel=1e-3)
    # MATLAB's overshoot and peak time come from its own, coarser sample grid around a flat
    # peak; python-control's test accepts 0.5 % on percentages and one sample on times.
    assert info.overshoot == pytest.approx(7.4915, rel=5e-3)
    assert info.peak_time == pytest.approx(8.0530, abs=0.05)
    assert info.undershoot == 0.0
    assert info.steady_state == 2.5
    assert info.settled


def test_matlab_example_peak_matches_exact_extremum(matlab_case):
    # The exact peak is where the impulse response C exp(At) B vanishes (independent computation).
    t, y = matlab_case
    ss = control.ss(control.tf(MATLAB_NUM, MATLAB_DEN))
    A, B, C = ss.A, ss.B, ss.C

    def impulse(tau):
        return float((C @ scipy.linalg.expm(A * tau) @ B)[0, 0])

    def step(tau):
        return float((C @ np.linalg.solve(A, (scipy.linalg.expm(A * tau) - np.eye(A.shape[0])) @ B))[0, 0])

    t_peak = brentq(impulse, 7.0, 9.0, xtol=1e-12)
    info = step_info(t, y, final_value=2.5)
    assert info.peak_time == pytest.approx(t_peak, abs=DT)
    assert info.peak == pytest.approx(step(t_peak), rel=1e-7)
    assert info.overshoot == pytest.approx(100 * (step(t_peak) - 2.5) / 2.5, rel=1e-6)


def test_matlab_example_crossings_match_exact_levels(matlab_case):
    # Interpolated crossings agree with root-finding on the exact response to far below one sample.
    t, y = matlab_case
    ss = control.ss(control.tf(MATLAB_NUM, MATLAB_DEN))

    def step(tau):
        return float((ss.C @ np.linalg.solve(ss.A, (scipy.linalg.expm(ss.A * tau) - np.eye(4)) @ ss.B))[0, 0])

    def first_crossing(level):
        k = int(np.flatnonzero(y >= level)[0])  # bracket from the samples, root from the exact response
        return brentq(lambda x: step(x) - level, t[k - 1], t[k], xtol=1e-13)

    t10, t90 = first_crossing(0.25), first_crossing(2.25)
    info = step_info(t, y, final_value=2.5)
    assert info.rise_time == pytest.approx(t90 - t10, abs=1e-6)
    # last exit from the 2 % band: the response is at 2.5 +- 0.05 at the settling time
    assert abs(step(info.settling_time) - 2.5) == pytest.approx(0.05, abs=1e-6)


# --------------------------------------------------------------------------- python-control values
# (system, reference values, time step of python-control's own grid used as its tolerance)
PYCONTROL_CASES = [
    pytest.param(
        ([-1, 1], [1, 1, 1]),
        dict(
            rise_time=1.242,
            settling_time=9.110,
            settling_min=0.90,
            settling_max=1.208,
            overshoot=20.840,
            undershoot=28.0,
            peak=1.208,
            peak_time=4.282,
            steady_state=1.0,
        ),
        0.2513,
        id="siso_tf_kpos",
    ),
    pytest.param(
        ([1, -1], [1, 1, 1]),
        dict(
            rise_time=1.242,
            settling_time=9.110,
            settling_min=-1.208,
            settling_max=-0.90,
            overshoot=20.840,
            undershoot=28.0,
            peak=1.208,
            peak_time=4.282,
            steady_state=-1.0,
        ),
        0.2513,
        id="siso_tf_kneg",
    ),
    pytest.param(
        ([-1, 1], [1, 1]),
        dict(
            rise_time=2.197,
            settling_time=4.605,
            settling_min=0.9,
            settling_max=1.0,
            overshoot=0.0,
            undershoot=100.0,
            peak=1.0,
            peak_time=0.0,
            steady_state=1.0,
        ),
        0.1382,
        id="siso_tf_asymptotic_from_neg1",
    ),
]


@pytest.mark.parametrize(("system", "ref", "dt_ref"), PYCONTROL_CASES)
def test_python_control_reference_values(system, ref, dt_ref):
    t = np.arange(0.0, 30.0, DT)
    y = _response(*system, t)
    info = step_info(t, y, final_value=ref["steady_state"])
    for key in ("rise_time", "settling_time", "peak_time"):
        assert getattr(info, key) == pytest.approx(ref[key], abs=dt_ref), key
    for key in ("overshoot", "undershoot", "peak", "steady_state"):
        assert getattr(info, key) == pytest.approx(ref[key], rel=5e-3, abs=1e-12), key
    for key in ("settling_min", "settling_max"):
        assert getattr(info, key) == pytest.approx(ref[key], rel=5e-3), key


def test_python_control_docstring_example():
    # control.step_info docstring for (-s+1)/(s^2+s+1), printed to 4 significant digits on its auto grid:
    # Overshoot 20.85, Undershoot 27.88, Peak 1.208, SettlingMax 1.208.
    t = np.arange(0.0, 30.0, DT)
    info = step_info(t, _response([-1, 1], [1, 1, 1], t), final_value=1.0)
    assert info.overshoot == pytest.approx(20.85, rel=5e-3)
    assert info.undershoot == pytest.approx(27.88, rel=5e-3)
    assert info.peak == pytest.approx(1.208, rel=1e-3)
    assert info.settling_max == pytest.approx(1.208, rel=1e-3)


# --------------------------------------------------------------------------- closed forms
def test_allpass_closed_form():
    # (1-s)/(1+s): y = 1 - 2 exp(-t); 10 % at ln(2/0.9), 90 % at ln 20, 2 % band left at ln 100
    t = np.arange(0.0, 12.0, DT)
    info = step_info(t, 1 - 2 * np.exp(-t), final_value=1.0)
    assert info.rise_time == pytest.approx(math.log(9.0), abs=1e-6)
    assert info.settling_time == pytest.approx(math.log(100.0), abs=1e-6)
    assert info.undershoot == pytest.approx(100.0, rel=1e-12)
    assert info.overshoot == 0.0
    assert info.peak == pytest.approx(1.0)
    assert info.peak_time == 0.0


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
@pytest.mark.parametrize("wn", [1.0, 10.0])
def test_second_order_closed_form(zeta, wn):
    # Standard forms: Mp = exp(-zeta pi / sqrt(1 - zeta^2)), tp = pi / (wn sqrt(1 - zeta^2)).
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 12.0 / (zeta * wn), 60001)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)
    info = step_info(t, y, final_value=1.0)
    assert info.overshoot == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-6)
    assert info.peak_time == pytest.approx(math.pi / wd, abs=t[1] - t[0])
    yf = lambda x: 1 - math.exp(-zeta * wn * x) * math.sin(wd * x + phi) / math.sqrt(1 - zeta**2)  # noqa: E731
    t10 = brentq(lambda x: yf(x) - 0.1, 1e-9, math.pi / wd)
    t90 = brentq(lambda x: yf(x) - 0.9, t10, math.pi / wd)
    assert info.rise_time == pytest.approx(t90 - t10, abs=1e-6 / wn)
    assert abs(yf(info.settling_time) - 1) == pytest.approx(0.02, abs=1e-7)


def test_first_order_lag_closed_form():
    tau = 0.3
    t = np.arange(0.0, 5.0, 1e-4)
    info = step_info(t, 4.0 * (1 - np.exp(-t / tau)), final_value=4.0, reference=5.0)
    assert info.rise_time == pytest.approx(tau * math.log(9.0), abs=1e-8)
    assert info.settling_time == pytest.approx(tau * math.log(50.0), abs=1e-8)
    assert info.overshoot == 0.0 and info.undershoot == 0.0
    assert info.steady_state_error == pytest.approx(1.0)
    assert info.relative_steady_state_error == pytest.approx(0.2)


# --------------------------------------------------------------------------- against control.step_info
TABLE = [
    ([1, 5, 5], [1, 1.65, 5, 6.5, 2]),
    ([-1, 1], [1, 1, 1]),
    ([1, -1], [1, 1, 1]),
    ([-1, 1], [1, 1]),
    ([2], [1, 3, 2]),
    ([4], [1, 0.4, 4]),
    ([-3, 1], [2, 3, 1]),
    ([1, 2], [1, 2, 2, 1]),
]


@pytest.mark.parametrize(("num", "den"), TABLE)
def test_sample_times_equal_python_control(num, den):
    t = np.arange(0.0, 60.0, 0.01)
    y = _response(num, den, t)
    ref = control.step_info(y, t)
    info = step_info(t, y, interpolate=False)
    mapping = {
        "rise_time": "RiseTime",
        "settling_time": "SettlingTime",
        "settling_min": "SettlingMin",
        "settling_max": "SettlingMax",
        "overshoot": "Overshoot",
        "undershoot": "Undershoot",
        "peak": "Peak",
        "peak_time": "PeakTime",
        "steady_state": "SteadyStateValue",
    }
    for ours, theirs in mapping.items():
        assert getattr(info, ours) == pytest.approx(ref[theirs], rel=1e-12, abs=1e-12), ours


@pytest.mark.parametrize(("num", "den"), TABLE)
def test_interpolated_times_within_one_sample_of_python_control(num, den):
    t = np.arange(0.0, 60.0, 0.01)
    y = _response(num, den, t)
    ref = control.step_info(y, t)
    info = step_info(t, y)
    assert info.rise_time == pytest.approx(ref["RiseTime"], abs=0.01 + 1e-12)
    assert info.settling_time == pytest.approx(ref["SettlingTime"], abs=0.01 + 1e-12)
    assert info.settling_time <= ref["SettlingTime"] + 1e-12


# --------------------------------------------------------------------------- invariances
def test_initial_value_and_scale_invariance():
    t = np.arange(0.0, 30.0, 0.01)
    y = _response([-1, 1], [1, 1, 1], t)
    base = step_info(t, y, final_value=1.0)
    moved = step_info(t, 3.0 - 2.5 * y, final_value=0.5, initial_value=3.0)
    for key in ("rise_time", "settling_time", "overshoot", "undershoot", "peak_time"):
        assert getattr(moved, key) == pytest.approx(getattr(base, key), rel=1e-10), key
    assert moved.peak == pytest.approx(2.5 * base.peak, rel=1e-12)


# --------------------------------------------------------------------------- edge cases
def test_never_reaches_upper_level():
    t = np.linspace(0, 1, 101)
    info = step_info(t, 0.5 * t, final_value=1.0)
    assert info.rise_time == math.inf
    assert math.isnan(info.settling_min)
    assert info.settling_time == math.inf and not info.settled
    assert any("never reaches 90 %" in n for n in info.notes)


def test_zero_final_value_gives_nan_with_reason():
    t = np.linspace(0, 10, 1001)
    y = t * np.exp(-t)  # a disturbance response that returns to zero
    info = step_info(t, y, final_value=0.0)
    assert math.isnan(info.rise_time) and math.isnan(info.overshoot) and math.isnan(info.settling_time)
    assert info.peak == pytest.approx(math.exp(-1.0), rel=1e-4)
    assert info.peak_time == pytest.approx(1.0, abs=0.01)
    assert "final value equals the initial value" in info.notes[0]


def test_diverging_response_is_not_settled():
    t = np.linspace(0, 10, 1001)
    info = step_info(t, np.exp(0.5 * t) - 1.0)
    assert not info.settled and info.settling_time == math.inf
    assert "still moves" in info.notes[-1]


def test_explicit_final_value_detects_unsettled_end():
    t = np.linspace(0, 10, 1001)
    y = 1 + 0.5 * np.sin(3 * t)  # never settles around 1
    info = step_info(t, y, final_value=1.0)
    assert info.settling_time == math.inf and not info.settled


def test_non_finite_response():
    t = np.linspace(0, 1, 11)
    y = np.linspace(0, 1, 11)
    y[7:] = np.inf
    info = step_info(t, y)
    assert info.settling_time == math.inf and not info.settled
    assert info.peak_time == pytest.approx(0.7)
    assert "not finite" in info.notes[0]


def test_already_settled_from_start():
    t = np.linspace(0, 1, 11)
    info = step_info(t, np.ones(11), final_value=1.0)
    assert info.settling_time == 0.0 and info.rise_time == 0.0 and info.overshoot == 0.0


def test_as_dict_round_trip():
    t = np.linspace(0, 20, 2001)
    info = step_info(t, 1 - np.exp(-t), reference=1.0)
    data = info.as_dict()
    assert data["rise_time"] == info.rise_time and data["notes"] == []
    assert isinstance(info, StepInfo)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(t=[0, 1, 2], y=[0, 1]), "same length"),
        (dict(t=[0], y=[0]), "at least two samples"),
        (dict(t=[0, 2, 1], y=[0, 1, 1]), "strictly increasing"),
        (dict(t=[0, 1, 2], y=np.ones((2, 3))), "1-D"),
        (dict(t=[0, 1, 2], y=[0, 1, 1], rise_levels=(0.9, 0.1)), "rise_levels"),
        (dict(t=[0, 1, 2], y=[0, 1, 1], settling_band=2.0), "settling_band"),
        (dict(t=[0, 1, 2], y=[0, 1, 1], tail_fraction=1.0), "tail_fraction"),
        (dict(t=[0, 1, 2], y=[0, 1, 1], final_value=math.nan), "final_value must be finite"),
    ],
)
def test_bad_input(kwargs, match):
    t = kwargs.pop("t")
    y = kwargs.pop("y")
    with pytest.raises(ValueError, match=match):
        step_info(t, y, **kwargs)
