"""Discrete PID recurrences: seed formulas, python-control's c2d, and form equivalence."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidsynth.controller.discretize import (
    Method,
    discretize_pid,
    recurrence_coefficients,
)
from pidsynth.controller.gains import PIDGains
from pidsynth.plant.lti import Plant

T = 0.01


def _response(rec, omega):
    zinv = np.exp(-1j * omega * rec.dt)
    num = sum(c * zinv**j for j, c in enumerate(rec.by))
    den = sum(c * zinv**j for j, c in enumerate(rec.a))
    return num / den


def _continuous_tf(g: PIDGains):
    s = control.tf("s")
    c = g.kp + (g.ki / s if g.ki else 0)
    if g.kd:
        c = c + g.kd * s / (g.tf * s + 1)
    return c


@pytest.mark.parametrize("kp, ki", [(2.0, 10.0), (0.946, 3.4056), (5.0, 0.0)])
def test_seed_pi_recurrence(kp, ki):
    """The textbook chapter (end of chapter), Tustin PI: u_k = u_{k-1} + a e_k + b e_{k-1},
    a = Kp + Ki T/2, b = Ki T/2 - Kp (the text's 'replace s by (z-1)/T' is forward Euler; the
    formula it prints is Tustin's)."""
    rec = discretize_pid(PIDGains(kp=kp, ki=ki), T, "tustin")
    if ki:
        assert rec.a == pytest.approx((1.0, -1.0))
        assert rec.b == pytest.approx((kp + ki * T / 2, ki * T / 2 - kp), rel=1e-14)
    else:
        assert rec.a == (1.0,) and rec.b == pytest.approx((kp,))


_PYCONTROL_METHOD = {"tustin": "tustin", "backward": "backward_diff", "forward": "euler", "zoh": "zoh"}


@pytest.mark.parametrize("method", ["tustin", "backward", "forward", "zoh"])
@pytest.mark.parametrize(
    "gains",
    [
        PIDGains(kp=2.0, ki=5.0, kd=0.3, tf=0.02),
        PIDGains(kp=1.0, ki=0.0, kd=0.05, tf=0.01),
        PIDGains(kp=0.7, ki=3.0),
    ],
    ids=["pid", "pd", "pi"],
)
def test_matches_python_control_c2d(method, gains):
    """Each method equals python-control's sample_system of the whole controller transfer function."""
    ref = control.sample_system(_continuous_tf(gains), T, method=_PYCONTROL_METHOD[method])
    rec = discretize_pid(gains, T, method)
    omega = np.logspace(-1, math.log10(0.9 * math.pi / T), 40)
    expected = np.squeeze(ref(np.exp(1j * omega * T)))
    np.testing.assert_allclose(_response(rec, omega), expected, rtol=1e-9)


def test_matched_pd_matches_python_control():
    gains = PIDGains(kp=1.0, kd=0.05, tf=0.01)
    ref = control.sample_system(_continuous_tf(gains), T, method="matched")
    rec = discretize_pid(gains, T, "matched")
    omega = np.logspace(-1, 2.4, 20)
    np.testing.assert_allclose(_response(rec, omega), np.squeeze(ref(np.exp(1j * omega * T))), rtol=1e-9)


def test_matched_pid_maps_poles_and_zeros():
    gains = PIDGains(kp=2.0, ki=5.0, kd=0.3, tf=0.02)
    rec = discretize_pid(gains, T, "matched")
    c = _continuous_tf(gains)
    np.testing.assert_allclose(np.sort_complex(np.roots(rec.a)), np.sort_complex(np.exp(c.poles() * T)), rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(np.roots(rec.by)), np.sort_complex(np.exp(c.zeros() * T)), rtol=1e-10)
    # integrator residue preserved: lim (z-1)/T C(z) = ki
    den_red = np.polydiv(rec.a, [1.0, -1.0])[0]
    assert np.polyval(rec.by, 1.0) / np.polyval(den_red, 1.0) / T == pytest.approx(gains.ki, rel=1e-12)


def test_tustin_prewarp_is_exact_at_the_prewarp_frequency():
    gains = PIDGains(kp=2.0, ki=5.0, kd=0.3, tf=0.02)
    w0 = 120.0
    rec = discretize_pid(gains, T, "tustin", prewarp=w0)
    assert _response(rec, np.array([w0]))[0] == pytest.approx(gains.frequency_response([w0])[0], rel=1e-12)
    plain = discretize_pid(gains, T, "tustin")
    assert abs(_response(plain, np.array([w0]))[0] - gains.frequency_response([w0])[0]) > 1e-3


@pytest.mark.parametrize("method", list(Method))
@pytest.mark.parametrize("b, c", [(1.0, 1.0), (0.5, 0.0), (0.0, 0.0)])
def test_incremental_form_equals_positional_form(method, b, c):
    rng = np.random.default_rng(7)
    r, y = rng.normal(size=200), rng.normal(size=200)
    rec = discretize_pid(PIDGains(kp=2.0, ki=5.0, kd=0.3, tf=0.02, b=b, c=c), T, method)
    np.testing.assert_allclose(rec.incremental().simulate(r, y), rec.simulate(r, y), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("method", list(Method))
def test_two_dof_paths(method):
    """With b, c the r-path is kp*b + ki/s + kd*c*s/(tf s+1); the y-path is the full controller."""
    g = PIDGains(kp=2.0, ki=5.0, kd=0.3, tf=0.02, b=0.4, c=0.0)
    rec = discretize_pid(g, T, method)
    r_path = discretize_pid(
        PIDGains(kp=g.kp * g.b, ki=g.ki, kd=g.kd * g.c, tf=g.tf) if g.c else PIDGains(kp=g.kp * g.b, ki=g.ki), T, method
    )
    omega = np.logspace(0, 2.4, 15)
    zinv = np.exp(-1j * omega * T)
    resp_r = sum(cf * zinv**j for j, cf in enumerate(rec.br)) / sum(cf * zinv**j for j, cf in enumerate(rec.a))
    expect_r = sum(cf * zinv**j for j, cf in enumerate(r_path.by)) / sum(cf * zinv**j for j, cf in enumerate(r_path.a))
    np.testing.assert_allclose(resp_r, expect_r, rtol=1e-9)


def test_symbolic_coefficients_equal_numeric():
    casadi = pytest.importorskip("casadi")
    kp, ki, kd, tf = (casadi.SX.sym(n) for n in ("kp", "ki", "kd", "tf"))

    class Ops:
        exp = staticmethod(casadi.exp)
        tan = staticmethod(casadi.tan)

    for method in ("tustin", "backward", "forward", "zoh"):
        br, by, a = recurrence_coefficients(kp, ki, kd, tf, 0.5, 0.0, T, method, ops=Ops)
        f = casadi.Function("f", [kp, ki, kd, tf], [casadi.vertcat(*br), casadi.vertcat(*by), casadi.vertcat(*a)])
        num = discretize_pid(PIDGains(kp=2.0, ki=5.0, kd=0.3, tf=0.02, b=0.5, c=0.0), T, method)
        got = f(2.0, 5.0, 0.3, 0.02)
        np.testing.assert_allclose(np.asarray(got[0]).ravel(), num.br, rtol=1e-13)
        np.testing.assert_allclose(np.asarray(got[1]).ravel(), num.by, rtol=1e-13)
        np.testing.assert_allclose(np.asarray(got[2]).ravel(), num.a, rtol=1e-13)


def test_seed_example_4_7_1_zoh_and_w_transform():
    """The textbook chapter's example 4.7.1: 2/(s+1) with ZOH at T = 0.1 s is 0.1903/(z - 0.9048); in the w-plane
    1.9989 (1 - 0.05 w)/(1 + w)."""
    plant = Plant.from_tf([2.0], [1.0, 1.0]).discretize(0.1)
    z = np.array([1.3, -0.5 + 0.2j, np.exp(0.7j)])
    g = np.array([plant.frequency_response([0.0])[0, 0, 0]])  # DC: 2
    assert g[0] == pytest.approx(2.0, rel=1e-12)
    A, B, C = plant.A[0, 0], plant.B[0, 0], plant.C[0, 0]
    assert pytest.approx(0.9048, abs=5e-5) == A
    assert pytest.approx(0.1903, abs=5e-5) == B * C
    gz = C * B / (z - A)
    np.testing.assert_allclose(gz, 0.1903 / (z - 0.9048), rtol=3e-4)
    w = np.array([0.1, 1.0, 3.0 + 1.0j])
    zw = (1 + w * 0.05) / (1 - w * 0.05)
    # the printed w-plane form rounds the pole 0.9995 w to w: agreement to 1e-3
    np.testing.assert_allclose(C * B / (zw - A), 1.9989 * (1 - 0.05 * w) / (1 + w), rtol=1e-3)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(gains=PIDGains(kp=1, kd=0.1), dt=0.01, method="tustin"), "tf > 0"),
        (dict(gains=PIDGains(kp=1, kd=0.1, tf=0.001), dt=0.01, method="forward"), "dt < 2\\*tf"),
        (dict(gains=PIDGains(kp=1), dt=0.0, method="tustin"), "positive"),
        (dict(gains=PIDGains(kp=1), dt=0.01, method="euler"), "not a valid Method"),
        (dict(gains=PIDGains(kp=1), dt=0.01, method="zoh", prewarp=10.0), "tustin method only"),
        (dict(gains=PIDGains(kp=1), dt=0.01, method="tustin", prewarp=1e4), "pre-warp frequency"),
    ],
)
def test_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        discretize_pid(**kwargs)


def test_backward_allows_unfiltered_derivative():
    rec = discretize_pid(PIDGains(kp=1.0, kd=0.1), 0.01, "backward")
    # kd (1 - z^-1)/T: the classic velocity-form derivative
    assert rec.by == pytest.approx((1.0 + 0.1 / 0.01, -0.1 / 0.01))
