"""Tests of pidsynth.plant.lti (Plant, DiscretePlant).

Independent references: python-control (``c2d``, ``sample_system``, ``pade``,
evaluation of ``StateSpace`` at complex points), closed-form step responses
(first order K(1 - exp(-(t - L)/T)), second order, two-lag), the textbook
modified z-transform of a ZOH first-order lag with fractional dead time, and
the the textbook chapter's example 4.7.1 (2/(s+1), T = 0.1 s: G(z) = 0.1903/(z - 0.9048)).
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidsynth.errors import PlantError
from pidsynth.plant.fopdt import FOPDT
from pidsynth.plant.lti import DiscretePlant, Plant

OMEGA = np.array([0.01, 0.3, 1.0, 3.0, 10.0, 31.4])


def fopdt_step(t: np.ndarray, K: float, T: float, L: float) -> np.ndarray:
    shifted = t - L
    return np.where(shifted >= 0, K * (1 - np.exp(-np.clip(shifted, 0, None) / T)), 0.0)


def sopdt_step(t: np.ndarray, K: float, T1: float, T2: float, L: float) -> np.ndarray:
    """Step of K exp(-Ls)/((T1 s+1)(T2 s+1)), T1 != T2."""
    tau = np.clip(t - L, 0, None)
    y = K * (1 - (T1 * np.exp(-tau / T1) - T2 * np.exp(-tau / T2)) / (T1 - T2))
    return np.where(t - L >= 0, y, 0.0)


# ---------------------------------------------------------------------- construction
BAD_CONSTRUCTION = [
    (lambda: Plant(np.ones((2, 3)), np.ones((2, 1)), np.ones((1, 2)), [[0.0]]), r"A must be square"),
    (lambda: Plant(np.eye(2), np.ones((3, 1)), np.ones((1, 2)), [[0.0]]), r"B must be 2x1"),
    (lambda: Plant(np.eye(2), np.ones((2, 1)), np.ones((1, 3)), [[0.0]]), r"C must be 1x2"),
    (lambda: Plant(np.eye(2), np.ones((2, 2)), np.ones((1, 2)), [[0.0]]), r"B must be 2x1"),
    (lambda: Plant([[np.nan]], [[1.0]], [[1.0]], [[0.0]]), r"A must be finite"),
    (lambda: Plant([[-1.0]], [[np.inf]], [[1.0]], [[0.0]]), r"B must be finite"),
    (
        lambda: Plant([[-1.0]], [[1.0]], [[1.0]], [[0.0]], input_delay=(-0.1,)),
        r"input delays must be finite and non-negative",
    ),
    (lambda: Plant([[-1.0]], [[1.0]], [[1.0]], [[0.0]], output_delay=(np.nan,)), r"output delays must be finite"),
    (
        lambda: Plant(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), input_delay=(0.1, 0.2, 0.3)),
        r"expected 2 input delays, found 3",
    ),
    (lambda: Plant(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), input_names=("a",)), r"expected 2 u names"),
    (lambda: Plant.from_tf([1.0, 0.0, 0.0], [1.0, 1.0]), r"improper"),
    (lambda: Plant.from_tf([1.0], [0.0, 0.0]), r"denominator is zero"),
    (lambda: Plant.from_tf([np.nan], [1.0, 1.0]), r"finite"),
    (lambda: Plant.from_tf([1.0], [1.0, 1.0], delay=-1.0), r"non-negative"),
    (lambda: Plant.from_control(control.tf([1], [1, 1], 0.1)), r"continuous-time"),
]


@pytest.mark.parametrize(("build", "pattern"), BAD_CONSTRUCTION)
def test_bad_construction(build, pattern: str) -> None:
    with pytest.raises(PlantError, match=pattern):
        build()


def test_delays_broadcast_and_accept_arrays() -> None:
    plant = Plant(
        -np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)), input_delay=np.array([0.1, 0.2]), output_delay=0.3
    )
    assert plant.input_delay == (0.1, 0.2)
    assert plant.output_delay == (0.3, 0.3)
    assert plant.total_delay(1, 0) == pytest.approx(0.4)
    assert plant.has_delay


def test_default_labels() -> None:
    plant = Plant(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))
    assert plant.input_names == ("u0", "u1")
    assert plant.output_names == ("y0", "y1")
    assert plant.input_units == ("", "")
    siso = Plant.from_tf([1.0], [1.0, 1.0], input_units=("A",), output_units=("um",))
    assert siso.input_names == ("u",) and siso.output_names == ("y",)
    assert siso.input_units == ("A",) and siso.output_units == ("um",)


def test_from_tf_normalises_and_keeps_polynomials() -> None:
    plant = Plant.from_tf([0.0, 4.0, 2.0], [2.0, 6.0, 4.0], delay=0.5)
    num, den = plant.tf()
    np.testing.assert_allclose(num, [2.0, 1.0])
    np.testing.assert_allclose(den, [1.0, 3.0, 2.0])
    assert plant.input_delay == (0.5,)
    # controllable canonical form has the denominator as characteristic polynomial
    np.testing.assert_allclose(np.poly(plant.A), den, rtol=1e-14)


def test_static_gain_plant() -> None:
    plant = Plant.from_tf([3.0], [1.0], delay=0.2)
    assert plant.nstates == 0
    np.testing.assert_allclose(plant.frequency_response([1.0])[0, 0], 3 * np.exp(-0.2j))
    np.testing.assert_allclose(plant.step_response([0.0, 0.1, 0.2, 1.0])[0], [0, 0, 3, 3])


def test_from_zpk_matches_formula() -> None:
    plant = Plant.from_zpk([-2.0], [-1.0, -1.0 + 2.0j, -1.0 - 2.0j], gain=4.0, delay=0.1)
    s = 1j * OMEGA
    expected = 4 * (s + 2) / ((s + 1) * (s**2 + 2 * s + 5)) * np.exp(-0.1 * s)
    np.testing.assert_allclose(plant.frequency_response(OMEGA)[0, 0], expected, rtol=1e-12)


def test_from_control_round_trip() -> None:
    system = control.tf([1.0, 3.0], [1.0, 2.0, 10.0])
    plant = Plant.from_control(system, input_delay=0.05)
    s = 1j * OMEGA
    expected = (s + 3) / (s**2 + 2 * s + 10) * np.exp(-0.05 * s)
    np.testing.assert_allclose(plant.frequency_response(OMEGA)[0, 0], expected, rtol=1e-12)
    back = Plant.from_control(system).to_control()
    np.testing.assert_allclose([complex(np.squeeze(back(x))) for x in s], (s + 3) / (s**2 + 2 * s + 10), rtol=1e-12)


# ---------------------------------------------------------------------- continuous responses
def mimo_plant() -> Plant:
    A = np.array([[-1.0, 0.0, 0.0], [0.0, -2.0, 1.0], [0.0, -5.0, -2.0]])
    B = np.array([[1.0, 0.5], [0.0, 1.0], [2.0, 0.0]])
    C = np.array([[1.0, 0.0, 0.0], [0.3, 1.0, 0.0]])
    D = np.array([[0.0, 0.0], [0.1, 0.0]])
    return Plant(A, B, C, D, input_delay=(0.05, 0.13), output_delay=(0.0, 0.2))


def test_mimo_frequency_response_against_python_control() -> None:
    plant = mimo_plant()
    reference = control.ss(plant.A, plant.B, plant.C, plant.D)
    got = plant.frequency_response(OMEGA)
    for k, w in enumerate(OMEGA):
        G = np.asarray(reference(1j * w))
        delays = np.exp(-1j * w * (np.array(plant.output_delay)[:, None] + np.array(plant.input_delay)[None, :]))
        np.testing.assert_allclose(got[:, :, k], G * delays, rtol=1e-12)


def test_fopdt_step_response_closed_form() -> None:
    K, T, L = 2.0, 1.0, 0.2
    t = np.linspace(0.0, 6.0, 301)
    got = FOPDT(K, T, L).plant().step_response(t)[0]
    np.testing.assert_allclose(got, fopdt_step(t, K, T, L), atol=1e-12)


def test_second_order_step_response_closed_form_nonuniform_grid() -> None:
    wn, zeta = 5.0, 0.3
    plant = Plant.from_tf([wn**2], [1.0, 2 * zeta * wn, wn**2], delay=0.1)
    t = np.concatenate([np.linspace(0, 0.5, 7), np.geomspace(0.6, 5.0, 40)])
    tau = np.clip(t - 0.1, 0, None)
    wd = wn * math.sqrt(1 - zeta**2)
    expected = 1 - np.exp(-zeta * wn * tau) * (np.cos(wd * tau) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tau))
    expected[t < 0.1] = 0.0
    np.testing.assert_allclose(plant.step_response(t)[0], expected, atol=1e-12)


def test_mimo_step_response_shifts_each_channel() -> None:
    # diagonal first-order channels with known closed forms
    A = np.diag([-1.0, -4.0])
    plant = Plant(A, np.diag([1.0, 8.0]), np.eye(2), np.zeros((2, 2)), input_delay=(0.1, 0.3), output_delay=(0.2, 0.0))
    t = np.linspace(0, 3, 61)
    y0 = plant.step_response(t, input=0)
    y1 = plant.step_response(t, input=1)
    np.testing.assert_allclose(y0[0], fopdt_step(t, 1.0, 1.0, 0.3), atol=1e-12)
    np.testing.assert_allclose(y0[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(y1[1], fopdt_step(t, 2.0, 0.25, 0.3), atol=1e-12)


def test_step_response_needs_increasing_grid() -> None:
    plant = Plant.from_tf([1.0], [1.0, 1.0])
    for grid in ([0.0], [0.0, 1.0, 0.5], [[0.0, 1.0]]):
        with pytest.raises(PlantError, match="increasing 1-D time grid"):
            plant.step_response(grid)


def test_dc_gain_and_poles() -> None:
    assert FOPDT(2.5, 3.0, 0.4).plant().dc_gain()[0, 0] == pytest.approx(2.5)
    assert Plant.from_tf([5.0], [1.0, 1.0, 0.0]).dc_gain()[0, 0] == np.inf
    plant = mimo_plant()
    # hand: blocks -1 and [[-2, 1], [-5, -2]] -> -2 +- j sqrt(5)
    expected = sorted([-1.0, -2 + 1j * math.sqrt(5), -2 - 1j * math.sqrt(5)], key=lambda z: (z.real, z.imag))
    got = sorted(plant.poles(), key=lambda z: (round(z.real, 9), round(z.imag, 9)))
    np.testing.assert_allclose(got, expected, atol=1e-12)
    assert plant.is_stable()
    assert not Plant.from_tf([1.0], [1.0, -1.0]).is_stable()


# ---------------------------------------------------------------------- transformations
def test_subsystem_picks_channel_and_sums_delays() -> None:
    plant = mimo_plant()
    sub = plant.subsystem(1, 0)
    assert sub.is_siso
    assert sub.input_delay == pytest.approx((0.05 + 0.2,))
    np.testing.assert_allclose(sub.frequency_response(OMEGA)[0, 0], plant.frequency_response(OMEGA)[1, 0], rtol=1e-12)
    assert sub.name == "plant[y1<-u0]"


def test_tf_of_state_space_plant() -> None:
    # (s+3)/(s^2+2s+10) realised as state space
    reference = control.ss(control.tf([1.0, 3.0], [1.0, 2.0, 10.0]))
    num, den = Plant(reference.A, reference.B, reference.C, reference.D).tf()
    np.testing.assert_allclose(np.trim_zeros(num, "f"), [1.0, 3.0], rtol=1e-12)
    np.testing.assert_allclose(den, [1.0, 2.0, 10.0], rtol=1e-12)
    with pytest.raises(PlantError, match="needs a SISO plant"):
        mimo_plant().tf()


TF_CASES = [
    # (numerator, denominator): relative degree 0 to 3, poles and zeros spread over six decades
    ([2.0, 1.0], [1.0, 3.0]),
    ([1.0, 3.0], [1.0, 2.0, 10.0]),
    ([5.0e8], [1.0, 1.2e3, 4.0e6, 1.0e8]),
    ([1.0e-6, 0.0, 3.0e-3], [1.0, 0.5, 1.0e-2, 2.0e-4]),
    ([-0.5, 1.0], [0.01, 0.3, 1.0]),
    # a small gain beside fast poles: the zero must survive (its terms are small in any unit)
    ([1e-8, 1e-8], [1.0, 1.0002e4, 2.0e4]),
    ([1e-3, 1e-3], [1.0, 1.000000002e9, 2.0e9]),
]


@pytest.mark.parametrize(("num", "den"), TF_CASES)
def test_tf_round_trip_through_python_control_realization(num: list[float], den: list[float]) -> None:
    # python-control realizes the transfer function; tf() must recover it (den monic, no leading zeros)
    sys = control.ss(control.tf(num, den))
    got_num, got_den = Plant(sys.A, sys.B, sys.C, sys.D).tf()
    np.testing.assert_allclose(got_den, np.asarray(den) / den[0], rtol=1e-9)
    np.testing.assert_allclose(got_num, np.asarray(num) / den[0], rtol=1e-8, atol=1e-12 * max(map(abs, num)))


def test_with_delay_adds() -> None:
    plant = mimo_plant().with_delay(input_delay=(0.01, 0.02), output_delay=0.1)
    assert plant.input_delay == pytest.approx((0.06, 0.15))
    assert plant.output_delay == pytest.approx((0.1, 0.3))


@pytest.mark.parametrize("order", [1, 3, 5])
def test_pade_matches_python_control(order: int) -> None:
    plant = FOPDT(2.0, 1.0, 0.3).plant()
    approx = plant.pade(order)
    assert approx.delay_model == f"pade-{order}"
    assert not approx.has_delay
    assert approx.nstates == 1 + order
    num, den = control.pade(0.3, order)
    reference = control.tf(num, den) * control.tf([2.0], [1.0, 1.0])
    s = 1j * OMEGA
    np.testing.assert_allclose(approx.frequency_response(OMEGA)[0, 0], [complex(reference(x)) for x in s], rtol=1e-10)
    # a Padé approximant is all-pass: the magnitude is the exact one
    magnitude = np.abs(approx.frequency_response(OMEGA)[0, 0])
    np.testing.assert_allclose(magnitude, np.abs(plant.frequency_response(OMEGA)[0, 0]), rtol=1e-10)


@pytest.mark.parametrize("delay", [1e-3, 0.05, 2.0])
@pytest.mark.parametrize("order", [2, 6, 10])
def test_pade_stays_accurate_for_short_delays_and_high_orders(delay: float, order: int) -> None:
    # reference: python-control's Padé coefficients evaluated directly as polynomials
    approx = Plant.from_tf([1.0], [1.0, 1.0], delay=delay).pade(order)
    num, den = control.pade(delay, order)
    s = 1j * OMEGA
    expected = np.polyval(num, s) / np.polyval(den, s) / (s + 1)
    np.testing.assert_allclose(approx.frequency_response(OMEGA)[0, 0], expected, rtol=1e-9)


def test_pade_of_mimo_with_output_delay() -> None:
    plant = mimo_plant()
    approx = plant.pade(4)
    w = np.array([0.1, 1.0])  # Padé-4 of <= 0.33 s is accurate to ~1e-9 at these frequencies
    np.testing.assert_allclose(approx.frequency_response(w), plant.frequency_response(w), rtol=1e-8)
    for bad in (0, -2, 2.5, True):
        with pytest.raises(PlantError, match="integer of at least 1"):
            plant.pade(bad)


def test_series_lags_match_formula() -> None:
    plant = mimo_plant()
    lagged = plant.series_input_lag((0.02, 0.0)).series_output_lag((0.0, 0.05))
    assert lagged.nstates == plant.nstates + 2
    s = 1j * OMEGA
    expected = plant.frequency_response(OMEGA).copy()
    expected[:, 0, :] /= 0.02 * s + 1
    expected[1, :, :] /= 0.05 * s + 1
    np.testing.assert_allclose(lagged.frequency_response(OMEGA), expected, rtol=1e-12)
    assert plant.series_input_lag(0.0) is plant


def test_to_control_refuses_delays() -> None:
    with pytest.raises(PlantError, match="dead time"):
        FOPDT(1.0, 1.0, 0.1).plant().to_control()


# ---------------------------------------------------------------------- discretisation
def test_seed_example_4_7_1_zoh() -> None:
    # the textbook chapter's example 4.7.1: 2/(s+1), ZOH, T = 0.1 s -> 0.1903/(z - 0.9048)
    discrete = Plant.from_tf([2.0], [1.0, 1.0]).discretize(0.1)
    assert discrete.poles() == pytest.approx([0.9048], abs=5e-5)
    gain = discrete.C @ discrete.B
    assert gain[0, 0] == pytest.approx(0.1903, abs=5e-5)
    assert discrete.delay_method == "exact ZOH (no delay)"


@pytest.mark.parametrize("dt", [0.01, 0.1, 0.37])
def test_delay_free_zoh_matches_python_control(dt: float) -> None:
    plant = Plant(*(getattr(mimo_plant(), name) for name in "ABCD"))
    discrete = plant.discretize(dt)
    reference = control.c2d(control.ss(plant.A, plant.B, plant.C, plant.D), dt, "zoh")
    for name in "ABCD":
        np.testing.assert_allclose(getattr(discrete, name), getattr(reference, name), rtol=1e-12, atol=1e-14)
    got = discrete.frequency_response(OMEGA)
    for k, w in enumerate(OMEGA):
        np.testing.assert_allclose(got[:, :, k], np.asarray(reference(np.exp(1j * w * dt))), rtol=1e-11)
    assert isinstance(discrete, DiscretePlant)
    assert discrete.to_control().dt == dt


def test_zoh_poles_are_exponentials_of_continuous_poles() -> None:
    plant = mimo_plant()
    dt = 0.05
    poles = plant.discretize(dt).poles()
    expected = np.exp(plant.poles() * dt)
    for pole in expected:
        assert np.min(np.abs(poles - pole)) < 1e-12
    # the remaining poles are the delay registers, at the origin
    assert np.sum(np.abs(poles) < 1e-12) == len(poles) - len(expected)


# FOPDT (K, T, L) with delays that are whole samples, fractional, and shorter than one sample
FOPDT_CASES = [
    (2.0, 1.0, 0.2, 0.1),
    (2.0, 1.0, 0.23, 0.1),
    (1.5, 0.4, 0.03, 0.1),
    (-0.7, 2.0, 0.95, 0.2),
    (1.0, 0.5, 0.0, 0.05),
    (1.0, 1.0, 0.3, 0.1),  # 0.3/0.1 is 2.9999999999999996 in binary
]


@pytest.mark.parametrize(("K", "T", "L", "dt"), FOPDT_CASES)
def test_delayed_zoh_step_equals_continuous_step_at_samples(K: float, T: float, L: float, dt: float) -> None:
    discrete = FOPDT(K, T, L).plant().discretize(dt)
    steps = 60
    y = discrete.simulate(np.ones((1, steps)))[0]
    t = dt * np.arange(steps)
    np.testing.assert_allclose(y, fopdt_step(t, K, T, L), atol=1e-12)


@pytest.mark.parametrize(("K", "T", "L", "dt"), FOPDT_CASES)
def test_delayed_zoh_matches_modified_z_transform(K: float, T: float, L: float, dt: float) -> None:
    # L = d*dt + tau; G(z) = K z^-d (b1 z^-1 + b2 z^-2)/(1 - a z^-1),
    # a = e^{-dt/T}, b1 = 1 - e^{-(dt - tau)/T}, b2 = e^{-(dt - tau)/T} - a (Franklin, Powell & Workman, sec. 4.3)
    d = math.floor(L / dt + 1e-9)
    tau = max(L - d * dt, 0.0)
    if tau < 1e-9 * dt:
        tau = 0.0
    a = math.exp(-dt / T)
    b1 = 1 - math.exp(-(dt - tau) / T)
    b2 = math.exp(-(dt - tau) / T) - a
    discrete = FOPDT(K, T, L).plant().discretize(dt)
    w = np.array([0.1, 1.0, 5.0, 0.9 * math.pi / dt])
    zi = np.exp(-1j * w * dt)
    expected = K * zi**d * (b1 * zi + b2 * zi**2) / (1 - a * zi)
    np.testing.assert_allclose(discrete.frequency_response(w)[0, 0], expected, rtol=1e-10)
    assert discrete.nstates == 1 + d + (1 if tau > 0 else 0)


def test_sopdt_with_siso_output_delay_is_exact() -> None:
    K, T1, T2 = 1.2, 0.8, 0.15
    plant = Plant.from_tf([K], np.polymul([T1, 1.0], [T2, 1.0]))
    plant = Plant(plant.A, plant.B, plant.C, plant.D, input_delay=0.07, output_delay=0.115)
    dt = 0.05
    discrete = plant.discretize(dt)
    y = discrete.simulate(np.ones((1, 80)))[0]
    t = dt * np.arange(80)
    np.testing.assert_allclose(y, sopdt_step(t, K, T1, T2, 0.185), atol=1e-12)


def test_mimo_discretisation_with_input_and_whole_sample_output_delays() -> None:
    # two first-order channels plus a direct feedthrough; each output's step at the samples has a closed form
    A = np.diag([-1.0, -4.0])
    B = np.array([[1.0, 0.0], [0.0, 8.0]])
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    D = np.array([[0.0, 0.0], [0.5, 0.0]])
    dt = 0.1
    plant = Plant(A, B, C, D, input_delay=(0.13, 0.05), output_delay=(0.2, 0.3))
    discrete = plant.discretize(dt)
    steps = 50
    t = dt * np.arange(steps)
    u0 = np.vstack([np.ones(steps), np.zeros(steps)])
    u1 = np.vstack([np.zeros(steps), np.ones(steps)])
    y0, y1 = discrete.simulate(u0), discrete.simulate(u1)
    # u0 -> y0: 1/(s+1), delay 0.13 + 0.2; u0 -> y1: feedthrough 0.5, delay 0.13 + 0.3 (sampled step)
    np.testing.assert_allclose(y0[0], fopdt_step(t, 1.0, 1.0, 0.33), atol=1e-12)
    np.testing.assert_allclose(y0[1], np.where(t >= 0.43 - 1e-12, 0.5, 0.0), atol=1e-12)
    # u1 -> y1: 8/(s+4) = 2/(0.25 s + 1), delay 0.05 + 0.3
    np.testing.assert_allclose(y1[1], fopdt_step(t, 2.0, 0.25, 0.35), atol=1e-12)
    np.testing.assert_allclose(y1[0], 0.0, atol=1e-15)
    assert discrete.delay_method.startswith("exact")
    assert discrete.input_names == plant.input_names


def test_fractional_output_delay_on_mimo_is_refused() -> None:
    plant = mimo_plant()  # output delay 0.2 s
    with pytest.raises(PlantError, match="not whole multiples of the sample time"):
        plant.discretize(0.15)
    assert plant.discretize(0.1).noutputs == 2


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_sample_time(dt: float) -> None:
    with pytest.raises(PlantError, match="sample time must be positive and finite"):
        Plant.from_tf([1.0], [1.0, 1.0]).discretize(dt)


@pytest.mark.parametrize("points", [1, 255, 256, 257, 700])  # around and across the stacked-solve chunk
def test_frequency_response_over_many_points_against_python_control(points) -> None:
    """Continuous and ZOH-discrete MIMO responses on grids longer than one chunk of stacked solves."""
    plant = mimo_plant()
    w = np.logspace(-2, 1.4, points)
    got = plant.frequency_response(w)
    reference = control.ss(plant.A, plant.B, plant.C, plant.D)
    delays = np.exp(
        -1j
        * w[None, None, :]
        * (np.array(plant.output_delay)[:, None, None] + np.array(plant.input_delay)[None, :, None])
    )
    expected = np.stack([np.asarray(reference(1j * wk)) for wk in w], axis=-1) * delays
    np.testing.assert_allclose(got, expected, rtol=1e-11)
    free = Plant(plant.A, plant.B, plant.C, plant.D)
    dt = 0.05
    discrete = free.discretize(dt)
    reference_z = control.sample_system(control.ss(plant.A, plant.B, plant.C, plant.D), dt, "zoh")
    expected_z = np.stack([np.asarray(reference_z(np.exp(1j * wk * dt))) for wk in w], axis=-1)
    np.testing.assert_allclose(discrete.frequency_response(w), expected_z, rtol=1e-10, atol=1e-13)


def test_frequency_response_in_small_chunks_equals_one_point_at_a_time(monkeypatch) -> None:
    """The chunk size follows the matrix size; every chunking gives the per-point values."""
    from pidsynth.plant import sampled

    rng = np.random.default_rng(3)
    n = 12
    A = rng.normal(size=(n, n)) - 4 * np.eye(n)
    B, C, D = rng.normal(size=(n, 2)), rng.normal(size=(3, n)), rng.normal(size=(3, 2))
    points = 1j * np.logspace(-1, 2, 41)
    expected = np.stack([C @ np.linalg.solve(p * np.eye(n) - A, B) + D for p in points], axis=-1)
    whole = sampled.resolvent_response(A, B, C, D, points)
    monkeypatch.setattr(sampled, "_RESOLVENT_ENTRIES", 5 * n * n)  # chunks of 5 points
    chunked = sampled.resolvent_response(A, B, C, D, points)
    np.testing.assert_allclose(whole, expected, rtol=1e-12)
    np.testing.assert_array_equal(chunked, whole)
    assert sampled.resolvent_response(A, B, C, D, points[:0]).shape == (3, 2, 0)
