"""Tests of pidsynth.analysis.wplane: the ZOH pulse transfer function and the w-transform.

References (closed forms, computed here):

* ZOH of ``K/(τ s + 1)`` at T: ``K (1 - a)/(z - a)``, ``a = e^{-T/τ}`` (the discrete-control textbook
  chapter's example 4.7.1: ``2/(s+1)`` at 0.1 s gives ``0.1903/(z - 0.9048)``);
* ZOH of ``1/s^2``: ``T^2 (z + 1)/(2 (z - 1)^2)``;
* a dead time ``L`` (whole or fractional samples): the sampled step response equals the continuous one at
  ``t = kT``, ``y(kT) = K (1 - e^{-(kT - L)/τ})`` for ``kT >= L``;
* the w-transform ``z = (1 + (T/2) w)/(1 - (T/2) w)``: checked by substitution at sample points, and for
  example 4.7.1 against ``2 (1 - (T/2) w)/(1 + (T/2) coth(T/2) w)`` (the text's ``1.9989 (1 - 0.05w)/(1 + w)``
  is rounded);
* ``G(jν) = G(e^{jωT})`` with ``ν = (2/T) tan(ωT/2)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.analysis.wplane import w_plane, w_transform, zoh_pulse_transfer_function
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.lti import Plant


def step_of(num: np.ndarray, den: np.ndarray, samples: int) -> np.ndarray:
    """The unit-step response of num(z)/den(z) by the difference equation (independent of the package)."""
    n = den.size - 1
    b = np.concatenate([np.zeros(den.size - num.size), num]) / den[0]
    a = den / den[0]
    u = np.ones(samples)
    y = np.zeros(samples)
    for k in range(samples):
        acc = sum(b[j] * u[k - j] for j in range(n + 1) if k - j >= 0)
        acc -= sum(a[i] * y[k - i] for i in range(1, n + 1) if k - i >= 0)
        y[k] = acc
    return y


@pytest.mark.parametrize(("gain", "tau", "T"), [(2.0, 1.0, 0.1), (0.5, 3.0, 0.7), (4.0, 0.02, 0.05)])
def test_zoh_of_a_first_order_lag(gain, tau, T):
    g = zoh_pulse_transfer_function(Plant.from_tf([gain], [tau, 1.0]), T)
    a = math.exp(-T / tau)
    np.testing.assert_allclose(g.num, [gain * (1 - a)], rtol=1e-12)
    np.testing.assert_allclose(g.den, [1.0, -a], rtol=1e-12)
    assert g.dt == T


def test_example_471_text():
    g = zoh_pulse_transfer_function(Plant.from_tf([2.0], [1.0, 1.0]), 0.1)
    assert g.text() == "0.190325 / (z - 0.904837)"


def test_zoh_of_the_double_integrator():
    for T in (1.0, 0.1):
        g = zoh_pulse_transfer_function(Plant.from_tf([1.0], [1.0, 0.0, 0.0]), T)
        np.testing.assert_allclose(g.num, [T**2 / 2, T**2 / 2], rtol=1e-9)
        np.testing.assert_allclose(g.den, [1.0, -2.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("delay", [0.2, 0.25, 0.0])
def test_zoh_with_dead_time_matches_the_continuous_step_at_the_samples(delay):
    K, tau, T = 2.0, 1.0, 0.1
    g = zoh_pulse_transfer_function(Plant.from_tf([K], [tau, 1.0], delay), T)
    t = np.arange(40) * T
    # the pulse transfer function y(k) responds to u(k) at the same k: the step starts at k = 0
    expected = np.where(t >= delay, K * (1 - np.exp(-(t - delay) / tau)), 0.0)
    # the response of a ZOH model at sample k is the continuous output at t = kT
    np.testing.assert_allclose(step_of(g.num, g.den, t.size), expected, atol=1e-12)
    whole = round(delay / T) if abs(delay / T - round(delay / T)) < 1e-9 else math.floor(delay / T) + 1
    assert g.den.size - 1 == 1 + whole  # one plant pole plus the delay register


def test_w_transform_of_example_471():
    T, a = 0.1, math.exp(-0.1)
    result = w_plane([2 * (1 - a)], [1.0, -a], T)
    gw = result.transformed
    assert gw.gain == pytest.approx(2.0, rel=1e-12)
    np.testing.assert_allclose(gw.numerator_form, [1.0, -T / 2], rtol=1e-12)
    np.testing.assert_allclose(gw.denominator_form, [1.0, (T / 2) / math.tanh(T / 2)], rtol=1e-12)
    assert gw.text() == "2 (1 - 0.05 w) / (1 + 1.00083 w)"
    assert gw.integrators == 0


def test_w_transform_is_the_substitution():
    rng = np.random.default_rng(3)
    num, den = rng.normal(size=3), np.concatenate([[1.0], rng.normal(size=3)])
    T = 0.2
    num_w, den_w = w_transform(num, den, T)
    for w in (0.3 + 0.1j, -2.0, 7.5j):
        z = (1 + T / 2 * w) / (1 - T / 2 * w)
        assert np.polyval(num_w, w) / np.polyval(den_w, w) == pytest.approx(np.polyval(num, z) / np.polyval(den, z))
    assert num_w.size == den_w.size == den.size  # the zeros at z = infinity land at w = 2/T


def test_w_plane_of_the_double_integrator_has_two_integrators():
    g = zoh_pulse_transfer_function(Plant.from_tf([1.0], [1.0, 0.0, 0.0]), 1.0)
    gw = w_plane(g.num, g.den, 1.0).transformed
    assert gw.integrators == 2 and gw.gain == pytest.approx(1.0, rel=1e-9)
    np.testing.assert_allclose(gw.numerator_form, [1.0, -0.5], rtol=1e-9)  # (1 - (T/2) w)/w^2
    assert gw.text() == "(1 - 0.5 w) / w^2"


def test_bode_rows_equal_the_frequency_response_on_the_unit_circle():
    T, a = 0.1, math.exp(-0.1)
    result = w_plane([2 * (1 - a)], [1.0, -a], T)
    assert result.points, "a default table"
    omegas = [p.omega for p in result.points]
    assert omegas == sorted(omegas) and max(omegas) < math.pi / T and min(omegas) <= 0.1
    for p in result.points:
        direct = 2 * (1 - a) / (np.exp(1j * p.omega * T) - a)
        assert p.nu == pytest.approx(2 / T * math.tan(p.omega * T / 2), rel=1e-12)
        assert p.magnitude == pytest.approx(abs(direct), rel=1e-10)
        assert p.magnitude_db == pytest.approx(20 * math.log10(abs(direct)), abs=1e-9)
        assert p.phase_deg == pytest.approx(math.degrees(np.angle(direct)), abs=1e-8)
    low = w_plane([2 * (1 - a)], [1.0, -a], T, [1e-3]).points[0]
    assert low.nu == pytest.approx(low.omega, rel=1e-6)  # nu ~ omega well below pi/T
    data = result.as_dict()
    assert data["g_w"]["gain"] == pytest.approx(2.0) and len(data["bode"]) == len(result.points)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: w_plane([1.0], [1.0, -0.5], 0.0), NotApplicableError, "positive sample time"),
        (lambda: w_plane([1.0, 0.0, 1.0], [1.0, -0.5], 0.1), PlantError, "improper"),
        (lambda: w_plane([0.0], [1.0, -0.5], 0.1), PlantError, "non-zero numerator"),
        (lambda: w_plane([1.0], [1.0, -0.5], 0.1, [40.0]), NotApplicableError, "Nyquist"),
        (lambda: w_plane([1.0], [1.0, math.nan], 0.1), PlantError, "finite"),
        (lambda: zoh_pulse_transfer_function(Plant.from_tf([1.0], [1.0, 1.0]), -1.0), NotApplicableError, "positive"),
    ],
    ids=["zero-sample-time", "improper", "zero-numerator", "above-nyquist", "nan", "negative-sample-time"],
)
def test_bad_input(call, error, match):
    with pytest.raises(error, match=match):
        call()
