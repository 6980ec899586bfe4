"""FOPDT identification from step data (pidsynth.plant.identify).

Reference values are closed forms written in the tests:

* FOPDT data ``K(1 - exp(-(t - L)/T))`` must give K, T, L back for every method.
* For ``1/(s+1)**2`` (step ``1 - (1 + t) exp(-t)``) the inflection point is at
  ``t = 1`` with slope ``1/e``, so the Ziegler–Nichols tangent gives
  ``L = 3 - e`` and ``T = e``; the 28.3 %/63.2 % times are solved with brentq.
* For ``exp(-0.5 s)/(s+1)**3`` (step ``1 - exp(-t')(1 + t' + t'**2/2)``,
  ``t' = t - 0.5``) the inflection is at ``t' = 2`` with slope ``2 exp(-2)``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.identify import METHODS, identify_fopdt, identify_plant_fopdt
from pidsynth.plant.lti import Plant

LEVEL_28 = 1 - math.exp(-1 / 3)
LEVEL_63 = 1 - math.exp(-1)


def fopdt_step(t: np.ndarray, K: float, T: float, L: float) -> np.ndarray:
    return K * (1.0 - np.exp(-np.maximum(t - L, 0.0) / T))


FOPDT_CASES = [
    (2.0, 1.0, 0.2),  # the textbook chapter's example 5.3.1
    (1.5, 3.0, 0.0),  # no dead time
    (-0.7, 0.5, 2.3),  # negative gain, delay-dominant
    (1.0, 1.0, 0.2345678),  # dead time between samples
    (40.0, 0.02, 0.005),  # fast plant
]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize(("K", "T", "L"), FOPDT_CASES)
def test_fopdt_data_is_identified_exactly(method: str, K: float, T: float, L: float) -> None:
    t = np.linspace(0.0, L + 35.0 * T, 35001)
    model = identify_fopdt(t, fopdt_step(t, K, T, L), method=method)
    assert model.method == method
    assert pytest.approx(K, rel=1e-6) == model.K
    assert pytest.approx(T, rel=1e-6) == model.T
    assert pytest.approx(L, abs=1e-6 * T) == model.L


@pytest.mark.parametrize("method", METHODS)
def test_nonuniform_grid_offset_step_and_step_size(method: str) -> None:
    # The step of size 2 is applied at t = 1 s to a plant resting at y = 3.
    K, T, L = 0.8, 2.0, 0.7
    t = np.unique(np.concatenate([np.linspace(0.0, 1.0, 11), 1.0 + np.geomspace(1e-4, 80.0, 40000)]))
    y = 3.0 + 2.0 * fopdt_step(t - 1.0, K, T, L)
    model = identify_fopdt(t, y, step_size=2.0, method=method, initial_value=3.0, step_time=1.0)
    assert pytest.approx((K, T, L), rel=1e-5) == (model.K, model.T, model.L)


def second_order_step(t: np.ndarray) -> np.ndarray:
    return 1.0 - (1.0 + t) * np.exp(-t)


def second_order_time(level: float) -> float:
    return brentq(lambda x: 1.0 - (1.0 + x) * math.exp(-x) - level, 1e-9, 50.0, xtol=1e-14)


def second_order_reference(method: str) -> tuple[float, float]:
    """(T, L) of the graphical methods on 1/(s+1)^2, from closed forms."""
    if method == "tangent":
        return math.e, 3.0 - math.e
    if method == "tangent-63":
        return second_order_time(LEVEL_63) - (3.0 - math.e), 3.0 - math.e
    t28, t63 = second_order_time(LEVEL_28), second_order_time(LEVEL_63)
    T = 1.5 * (t63 - t28)
    return T, t63 - T


@pytest.mark.parametrize("method", ["tangent", "tangent-63", "two-point"])
def test_second_order_data_matches_closed_form(method: str) -> None:
    t = np.linspace(0.0, 40.0, 40001)
    model = identify_fopdt(t, second_order_step(t), method=method)
    T, L = second_order_reference(method)
    assert pytest.approx(1.0, rel=1e-9) == model.K
    assert pytest.approx(T, rel=1e-6) == model.T
    assert pytest.approx(L, rel=1e-6) == model.L


@pytest.mark.parametrize("method", ["tangent", "tangent-63", "two-point"])
def test_second_order_plant_matches_closed_form(method: str) -> None:
    model = identify_plant_fopdt(Plant.from_tf([1.0], [1.0, 2.0, 1.0]), method=method)
    T, L = second_order_reference(method)
    assert pytest.approx(T, rel=1e-6) == model.T
    assert pytest.approx(L, rel=1e-6) == model.L


def test_least_squares_is_a_local_minimum_better_than_its_start() -> None:
    t = np.linspace(0.0, 40.0, 40001)
    y = second_order_step(t)
    fitted = identify_fopdt(t, y, method="least-squares")
    start = identify_fopdt(t, y, method="two-point")

    def sse(K: float, T: float, L: float) -> float:
        return float(np.sum((fopdt_step(t, K, T, L) - y) ** 2))

    best = sse(fitted.K, fitted.T, fitted.L)
    assert best < 0.9 * sse(start.K, start.T, start.L)
    for index in range(3):
        for factor in (0.99, 1.01):
            params = [fitted.K, fitted.T, fitted.L]
            params[index] *= factor
            assert sse(*params) > best
    # A first-order fit of 1/(s+1)^2 stays within 10 % of the final value everywhere.
    assert np.max(np.abs(fopdt_step(t, fitted.K, fitted.T, fitted.L) - y)) < 0.1


def test_third_order_with_dead_time_tangent() -> None:
    model = identify_plant_fopdt(Plant.from_tf([1.0], [1.0, 3.0, 3.0, 1.0], 0.5), method="tangent")
    slope = 2.0 * math.exp(-2.0)
    y_inflection = 1.0 - 5.0 * math.exp(-2.0)
    assert pytest.approx(1.0 / slope, rel=1e-6) == model.T
    assert pytest.approx(0.5 + 2.0 - y_inflection / slope, rel=1e-6) == model.L


@pytest.mark.parametrize(
    "plant",
    [
        Plant.from_tf([1.5], [2.0, 1.0], 0.5),
        Plant.from_zpk([], [-0.5], 0.75, 0.5),
        Plant(
            np.array([[-0.5]]),
            np.array([[1.0]]),
            np.array([[0.75]]),
            np.array([[0.0]]),
            input_delay=(0.3,),
            output_delay=(0.2,),
        ),
    ],
    ids=["tf", "zpk", "state-space"],
)
def test_first_order_plant_is_returned_exactly(plant: Plant) -> None:
    model = identify_plant_fopdt(plant, method="two-point")
    assert model.method == "exact"
    assert pytest.approx((1.5, 2.0, 0.5), rel=1e-12) == (model.K, model.T, model.L)


def test_mimo_channel_is_selected() -> None:
    A = np.diag([-1.0, -4.0])
    B = np.eye(2)
    C = np.array([[2.0, 0.0], [0.0, 8.0]])
    plant = Plant(A, B, C, np.zeros((2, 2)), input_delay=(0.1, 0.4))
    model = identify_plant_fopdt(plant, input=1, output=1, method="tangent")
    assert pytest.approx((2.0, 0.25, 0.4), rel=1e-9) == (model.K, model.T, model.L)


@pytest.mark.parametrize(
    ("plant", "match"),
    [
        (Plant.from_tf([1.0], [1.0, 1.0, 0.0]), "integrates"),
        (Plant.from_tf([1.0], [1.0, 1.0, -2.0]), "unstable"),
        (Plant.from_tf([1.0], [1.0, 0.0, 4.0]), "undamped"),
        (Plant.from_tf([1.0, 0.0], [1.0, 2.0, 1.0]), "zero static gain"),
        (Plant.from_tf([2.0], [1.0]), "static gain"),
        (Plant.from_tf([1.0, 2.0], [1.0, 1.0]), "direct feedthrough"),
    ],
    ids=["integrator", "unstable", "undamped", "zero-gain", "static", "feedthrough"],
)
def test_plants_without_fopdt_model_are_refused(plant: Plant, match: str) -> None:
    with pytest.raises(NotApplicableError, match=match):
        identify_plant_fopdt(plant)


T_OK = np.linspace(0.0, 30.0, 301)
Y_OK = fopdt_step(T_OK, 1.0, 1.0, 0.5)


@pytest.mark.parametrize(
    ("t", "y", "kwargs", "match"),
    [
        (T_OK, Y_OK[:-1], {}, "same length"),
        (T_OK[:5], Y_OK[:5], {}, "at least 10 samples"),
        (T_OK[::-1], Y_OK, {}, "strictly increasing"),
        (T_OK, np.where(T_OK > 3, np.nan, Y_OK), {}, "NaN"),
        (T_OK, fopdt_step(T_OK, 1.0, 20.0, 0.5), {}, "not settled"),
        (T_OK, np.zeros_like(T_OK), {}, "does not change"),
        (T_OK, Y_OK, {"method": "tangents"}, "unknown identification method"),
        (T_OK, Y_OK, {"step_size": 0.0}, "step_size"),
    ],
    ids=["length", "short", "order", "nan", "unsettled", "flat", "method", "step"],
)
def test_bad_data_is_rejected(t: np.ndarray, y: np.ndarray, kwargs: dict, match: str) -> None:
    with pytest.raises(PlantError, match=match):
        identify_fopdt(t, y, **kwargs)
