"""Ultimate gain and period (pidsynth.synthesis.classical.ultimate).

References:

* the textbook chapter's example 5.3.2 (corrected): ``1/(s(0.1s+1)(0.2s+1))`` has
  Ku = 15, wu = sqrt(50) = 7.0711 rad/s, Tu = 2*pi/wu = 0.8886 s (Routh table).
* ``1/(s+1)**3``: Ku = 8, wu = sqrt(3) (Routh: s^3 + 3s^2 + 3s + 1 + K).
* the textbook chapter's example 4.6.2: ``K z/((z-1)(z-0.368))`` is stable for K < 2.736 and
  crosses the unit circle at z = -1.
* FOPDT ``K exp(-Ls)/(Ts+1)``: ``atan(wT) + wL = pi`` solved with brentq here,
  ``Ku = sqrt(1 + (wT)**2)/K``.
* python-control's ``stability_margins`` (gain margin = Ku, phase-crossover
  frequency = wu) for rational and ZOH-sampled plants.
* The exact relay limit cycle (half-period ``h`` with ``x(h) = -x(0)`` and
  ``y(0) = 0``), computed here with scipy's matrix exponential.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import DiscretePlant, Plant
from pidsynth.synthesis.classical.ultimate import relay_experiment, ultimate_point

SEED_532 = Plant.from_tf([1.0], np.polymul([0.1, 1.0], [0.2, 1.0, 0.0]))
THIRD_ORDER = Plant.from_tf([1.0], [1.0, 3.0, 3.0, 1.0])


def discrete(system: object) -> DiscretePlant:
    ss = control.ss(system)
    return DiscretePlant(ss.A, ss.B, ss.C, ss.D, float(ss.dt), ("u",), ("y",), ("",), ("",), "g", "given")


@pytest.mark.parametrize(
    ("plant", "ku", "wu"),
    [
        (SEED_532, 15.0, math.sqrt(50.0)),
        (THIRD_ORDER, 8.0, math.sqrt(3.0)),
    ],
    ids=["seed-5.3.2", "third-order"],
)
def test_routh_reference_points(plant: Plant, ku: float, wu: float) -> None:
    point = ultimate_point(plant)
    assert point.ku == pytest.approx(ku, rel=1e-9)
    assert point.wu == pytest.approx(wu, rel=1e-9)
    assert point.tu == pytest.approx(2 * math.pi / wu, rel=1e-9)


def test_seed_532_period_as_printed_in_the_notes() -> None:
    assert ultimate_point(SEED_532).tu == pytest.approx(0.8886, abs=5e-5)


@pytest.mark.parametrize(("K", "T", "L"), [(2.0, 1.0, 0.2), (1.0, 1.0, 1.0), (0.5, 0.1, 2.0), (-3.0, 2.0, 0.3)])
def test_fopdt_against_closed_form(K: float, T: float, L: float) -> None:
    w = brentq(lambda x: math.atan(x * T) + x * L - math.pi, 1e-9, math.pi / L, xtol=1e-15)
    point = ultimate_point(Plant.from_tf([K], [T, 1.0], L))
    assert point.wu == pytest.approx(w, rel=1e-9)
    # A reverse-acting plant needs a reverse-acting controller: Ku carries the sign of K.
    assert point.ku == pytest.approx(math.copysign(math.hypot(1.0, w * T) / abs(K), K), rel=1e-9)


def test_second_order_with_delay_against_closed_form() -> None:
    w = brentq(lambda x: 2 * math.atan(x) + 0.1 * x - math.pi, 1e-6, 40.0, xtol=1e-15)
    point = ultimate_point(Plant.from_tf([1.0], [1.0, 2.0, 1.0], 0.1))
    assert point.wu == pytest.approx(w, rel=1e-9)
    assert point.ku == pytest.approx(1.0 + w**2, rel=1e-9)


@pytest.mark.parametrize(
    ("num", "den"),
    [
        ([10.0, 50.0], np.polymul(np.polymul([1, 1], [1, 2]), np.polymul([1, 3], [1, 4]))),
        ([1.0, -2.0, 3.0], np.polymul([1, 1], np.polymul([1, 2], [1, 1, 4]))),  # complex zeros and poles
        ([2.0], [1.0, 0.7, 2.0, 0.0]),  # integrator with a lightly damped pair
    ],
    ids=["zero", "complex", "integrating"],
)
def test_rational_plants_against_python_control(num: list[float], den: np.ndarray) -> None:
    gm, _pm, _sm, wpc, _wgc, _wms = control.stability_margins(control.tf(num, den))
    point = ultimate_point(Plant.from_tf(num, den))
    assert point.ku == pytest.approx(gm, rel=1e-6)
    assert point.wu == pytest.approx(wpc, rel=1e-6)


def test_seed_462_discrete_crossing_at_z_minus_one() -> None:
    point = ultimate_point(discrete(control.tf([1.0, 0.0], [1.0, -1.368, 0.368], 1.0)))
    assert point.ku == pytest.approx(2.736, rel=1e-12)
    assert point.wu == pytest.approx(math.pi, rel=1e-12)


@pytest.mark.filterwarnings("ignore:stability_margins:UserWarning")
@pytest.mark.parametrize("dt", [0.05, 0.2])
def test_zoh_sampled_plant_against_python_control(dt: float) -> None:
    sampled = control.sample_system(control.ss(control.tf([1.0], [1.0, 3.0, 3.0, 1.0])), dt, method="zoh")
    gm, _pm, _sm, wpc, _wgc, _wms = control.stability_margins(sampled)
    point = ultimate_point(THIRD_ORDER.discretize(dt))
    assert point.ku == pytest.approx(gm, rel=1e-6)
    assert point.wu == pytest.approx(wpc, rel=1e-6)
    # Sampling adds lag: the sampled loop goes unstable at a lower gain.
    assert point.ku < 8.0


def test_mimo_channel_is_used() -> None:
    plant = Plant(
        np.diag([-1.0, -2.0]),
        np.eye(2),
        np.eye(2),
        np.zeros((2, 2)),
        input_delay=(0.0, 0.5),
    )
    w = brentq(lambda x: math.atan(x / 2.0) + 0.5 * x - math.pi, 1e-9, 2 * math.pi, xtol=1e-15)
    point = ultimate_point(plant, output=1, input=1)
    assert point.wu == pytest.approx(w, rel=1e-9)
    assert point.ku == pytest.approx(math.hypot(2.0, w), rel=1e-9)


def test_mass_spring_damper_with_amplifier_lag_gets_finite_point() -> None:
    axis = Plant.from_tf([1.0], [0.3, 0.5, 100.0])
    with_lag = axis.series_input_lag(0.002)
    gm, _pm, _sm, wpc, _wgc, _wms = control.stability_margins(
        control.tf([1.0], np.polymul([0.3, 0.5, 100.0], [0.002, 1.0]))
    )
    point = ultimate_point(with_lag)
    assert point.ku == pytest.approx(gm, rel=1e-6)
    assert point.wu == pytest.approx(wpc, rel=1e-6)


@pytest.mark.parametrize(
    ("plant", "match"),
    [
        (Plant.from_tf([1.0], [0.3, 0.5, 100.0]), "ultimate gain is infinite"),
        (Plant.from_tf([1.0], [1.0, 1.0]), "ultimate gain is infinite"),
        (Plant.from_tf([1.0], [1.0, 1.0, -2.0]), "open-loop unstable"),
        (Plant.from_tf([1.0], [1.0, 0.0, 0.0]), "2 integrators"),
        (Plant.from_tf([1.0], [1.0, 0.0, 4.0]), "undamped"),
    ],
    ids=["mass-spring-damper", "first-order", "unstable", "double-integrator", "undamped"],
)
def test_not_applicable(plant: Plant, match: str) -> None:
    with pytest.raises(NotApplicableError, match=match):
        ultimate_point(plant)


# ---------------------------------------------------------------------- relay
def exact_relay_cycle(plant: Plant, d: float) -> tuple[float, float]:
    """(period, output amplitude) of the symmetric relay limit cycle of a delay-free plant."""
    A, B, C = plant.A, plant.B, plant.C
    n = A.shape[0]

    def pieces(h: float) -> tuple[np.ndarray, np.ndarray]:
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A
        M[:n, n:] = B
        E = scipy.linalg.expm(M * h)
        return E[:n, :n], E[:n, n:]

    def start(h: float) -> np.ndarray:
        Phi, Gamma = pieces(h)
        # u = -d on [0, h] after y crosses zero upwards, and x(h) = -x(0).
        return np.linalg.solve(np.eye(n) + Phi, Gamma[:, 0] * d)

    h = brentq(lambda h: float((C @ start(h))[0]), 0.2, 3.0, xtol=1e-14)
    x0 = start(h)
    step_phi, step_gamma = pieces(h / 4000)
    x, peak = x0, 0.0
    for _ in range(4000):
        x = step_phi @ x - step_gamma[:, 0] * d
        peak = max(peak, abs(float((C @ x)[0])))
    return 2 * h, peak


def test_relay_matches_exact_limit_cycle_and_ultimate_point() -> None:
    period, amplitude = exact_relay_cycle(THIRD_ORDER, 2.0)
    fine = relay_experiment(THIRD_ORDER, amplitude=2.0, dt=2 * math.pi / math.sqrt(3.0) / 4000)
    assert fine.tu == pytest.approx(period, rel=2e-3)
    assert fine.oscillation_amplitude == pytest.approx(amplitude, rel=2e-3)
    assert fine.ku == pytest.approx(4 * 2.0 / (math.pi * amplitude), rel=2e-3)
    # At the default dt = Tu/200 the digital relay switches up to a sample late.
    result = relay_experiment(THIRD_ORDER, amplitude=2.0)
    assert result.tu == pytest.approx(period, rel=0.03)
    assert result.oscillation_amplitude == pytest.approx(amplitude, rel=0.03)
    # The describing function is approximate: a few per cent from Ku = 8, Tu = 2*pi/sqrt(3).
    assert result.ku == pytest.approx(8.0, rel=0.05)
    assert result.tu == pytest.approx(2 * math.pi / math.sqrt(3.0), rel=0.05)
    assert result.dt == pytest.approx(2 * math.pi / math.sqrt(3.0) / 200, rel=1e-9)
    assert result.y.shape == result.u.shape == result.t.shape
    assert set(np.unique(result.u)) == {-2.0, 2.0}


def test_relay_on_seed_532_integrating_plant() -> None:
    result = relay_experiment(SEED_532)
    period, amplitude = exact_relay_cycle(SEED_532, 1.0)
    assert result.tu == pytest.approx(period, rel=0.03)
    assert result.oscillation_amplitude == pytest.approx(amplitude, rel=0.05)
    # The integrator's triangular output has strong harmonics: the describing-function error is larger.
    assert result.ku == pytest.approx(15.0, rel=0.08)
    assert result.tu == pytest.approx(0.8886, rel=0.06)


def test_relay_with_hysteresis_sits_below_the_real_axis() -> None:
    eps = 0.05
    result = relay_experiment(THIRD_ORDER, hysteresis=eps)
    expected_phase = -180.0 + math.degrees(math.asin(eps / result.oscillation_amplitude))
    assert result.phase_deg == pytest.approx(expected_phase, rel=1e-12)
    # The first-harmonic point lies near the describing-function prediction and on the Nyquist curve.
    assert math.degrees(np.angle(result.point)) == pytest.approx(expected_phase, abs=2.0)
    nyquist = THIRD_ORDER.frequency_response([2 * math.pi / result.tu])[0, 0, 0]
    assert abs(result.point - nyquist) < 0.02 * abs(nyquist)
    assert result.tu > 2 * math.pi / math.sqrt(3.0)


def test_relay_on_reverse_acting_and_discrete_plants() -> None:
    plant = Plant.from_tf([-1.0], [1.0, 3.0, 3.0, 1.0])
    result = relay_experiment(plant)
    assert result.ku < 0
    assert result.ku == pytest.approx(-8.0, rel=0.05)
    sampled = THIRD_ORDER.discretize(0.02)
    on_sampled = relay_experiment(sampled)
    assert on_sampled.dt == 0.02
    assert on_sampled.ku == pytest.approx(ultimate_point(sampled).ku, rel=0.06)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"amplitude": 0.0}, "amplitude must be a positive"),
        ({"hysteresis": -1.0}, "hysteresis must be >= 0"),
        ({"periods": 3}, "at least 6 periods"),
    ],
)
def test_relay_bad_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(NotApplicableError, match=match):
        relay_experiment(THIRD_ORDER, **kwargs)


def test_relay_needs_a_plan_when_the_phase_never_reaches_180() -> None:
    with pytest.raises(NotApplicableError, match=r"ultimate gain is infinite.*dt= and duration="):
        relay_experiment(Plant.from_tf([1.0], [0.3, 0.5, 100.0]))
