"""Interaction measures (RGA, Niederlinski index, pairings) against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.analysis.interaction import (
    interaction_analysis,
    niederlinski_index,
    relative_gain_array,
    rga_number,
)
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant

# Wood and Berry (1973), the distillation column in minutes: steady-state gains of
# G11 = 12.8 e^{-s}/(16.7s+1), G12 = -18.9 e^{-3s}/(21s+1), G21 = 6.6 e^{-7s}/(10.9s+1), G22 = -19.4 e^{-3s}/(14.4s+1)
WOOD_BERRY_GAIN = np.array([[12.8, -18.9], [6.6, -19.4]])
WOOD_BERRY_TAU = np.array([[16.7, 21.0], [10.9, 14.4]])


def _first_order_matrix(gain: np.ndarray, tau: np.ndarray, names: tuple[str, ...] = ()) -> Plant:
    """One state per element, x' = -x/tau + u_j, y_i = sum_j K_ij/tau_ij x_ij (delays left out)."""
    p, m = gain.shape
    n = p * m
    a = np.zeros((n, n))
    b = np.zeros((n, m))
    c = np.zeros((p, n))
    for i in range(p):
        for j in range(m):
            k = i * m + j
            a[k, k] = -1.0 / tau[i, j]
            b[k, j] = 1.0
            c[i, k] = gain[i, j] / tau[i, j]
    labels = {"output_names": names[:p], "input_names": names[p:]} if names else {}
    return Plant(a, b, c, np.zeros((p, m)), **labels)


def _hand_rga_2x2(g: np.ndarray) -> float:
    # lambda_11 = 1 / (1 - g12 g21 / (g11 g22))
    return 1.0 / (1.0 - g[0, 1] * g[1, 0] / (g[0, 0] * g[1, 1]))


@pytest.mark.parametrize(
    ("gain", "lambda11"),
    [
        (WOOD_BERRY_GAIN, _hand_rga_2x2(WOOD_BERRY_GAIN)),  # 2.0094, the literature's 2.01
        (np.array([[1.0, 0.5], [0.5, 1.0]]), 1.0 / (1.0 - 0.25)),
        (np.array([[1.0, 2.0], [3.0, 1.0]]), 1.0 / (1.0 - 6.0)),  # negative: pair off-diagonal
        (np.eye(2), 1.0),
    ],
)
def test_rga_of_2x2_matches_the_closed_form(gain, lambda11):
    lam = relative_gain_array(gain)
    expected = np.array([[lambda11, 1 - lambda11], [1 - lambda11, lambda11]])
    np.testing.assert_allclose(lam, expected, rtol=1e-12, atol=1e-12)


def test_wood_berry_rga_is_the_literature_value():
    # Skogestad and Postlethwaite, Example 3.12 / the distillation literature: lambda_11 = 2.01
    assert relative_gain_array(WOOD_BERRY_GAIN)[0, 0] == pytest.approx(2.01, abs=0.005)


def test_rga_rows_and_columns_sum_to_one_for_3x3():
    g = np.array([[1.0, 1.0, -0.3], [0.4, 2.0, 0.9], [-0.2, 0.5, 1.5]])
    lam = relative_gain_array(g)
    np.testing.assert_allclose(lam.sum(axis=0), 1.0, atol=1e-12)
    np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)
    # element by element from the definition: lambda_ij = g_ij * (G^-1)_ji
    inv = np.linalg.inv(g)
    np.testing.assert_allclose(lam[1, 2], g[1, 2] * inv[2, 1], rtol=1e-12)


def test_rga_number_of_diagonal_and_swapped_pairings():
    lam = relative_gain_array(WOOD_BERRY_GAIN)
    l11 = lam[0, 0]
    # Lambda = [[l, 1 - l], [1 - l, l]]: 4 |l - 1| from the identity, 4 |l| from the swap
    assert rga_number(lam, (0, 1)) == pytest.approx(4 * abs(l11 - 1), rel=1e-12)
    assert rga_number(lam, (1, 0)) == pytest.approx(4 * abs(l11), rel=1e-12)


@pytest.mark.parametrize(
    ("gain", "pairing", "expected"),
    [
        # det / (g11 g22) = (12.8 * -19.4 + 18.9 * 6.6) / (12.8 * -19.4) = 123.58 / 248.32 = 0.49766
        (WOOD_BERRY_GAIN, (0, 1), (12.8 * -19.4 + 18.9 * 6.6) / (12.8 * -19.4)),
        # swapped: diagonal of G[:, (1, 0)] is g12 g21; det changes sign
        (WOOD_BERRY_GAIN, (1, 0), -(12.8 * -19.4 + 18.9 * 6.6) / (-18.9 * 6.6)),
        (np.array([[1.0, 2.0], [3.0, 1.0]]), (0, 1), (1.0 - 6.0) / 1.0),
    ],
)
def test_niederlinski_index(gain, pairing, expected):
    assert niederlinski_index(gain, pairing) == pytest.approx(expected, rel=1e-12)


def test_niederlinski_index_3x3_against_the_determinant():
    g = np.array([[2.0, 0.5, 0.1], [0.3, 1.0, 0.2], [0.4, 0.1, 3.0]])
    assert niederlinski_index(g) == pytest.approx(np.linalg.det(g) / 6.0, rel=1e-12)


def test_wood_berry_pairings_ranked_and_explained():
    plant = _first_order_matrix(WOOD_BERRY_GAIN, WOOD_BERRY_TAU, ("xD", "xB", "R", "S"))
    result = interaction_analysis(plant, pairing=(0, 1))
    assert result.rga[0, 0] == pytest.approx(_hand_rga_2x2(WOOD_BERRY_GAIN), rel=1e-9)
    assert result.condition_number == pytest.approx(np.linalg.cond(WOOD_BERRY_GAIN), rel=1e-9)
    assert result.best is not None and result.best.pairing == (0, 1)
    assert result.chosen is not None and result.chosen.viable
    assert result.chosen.niederlinski == pytest.approx(123.58 / 248.32, rel=1e-9)
    swapped = next(a for a in result.pairings if a.pairing == (1, 0))
    assert not swapped.viable
    assert any("negative RGA element" in r for r in swapped.reasons)
    assert any("negative Niederlinski index" in r for r in swapped.reasons)
    assert result.pairings[0].pairing == (0, 1)  # viable first
    assert not result.warnings
    assert result.chosen.describe(result.output_names, result.input_names) == "xD <- R, xB <- S"


def test_a_ruled_out_pairing_is_warned_about_with_the_better_one():
    g = np.array([[1.0, 2.0], [3.0, 1.0]])
    plant = _first_order_matrix(g, np.ones((2, 2)))
    result = interaction_analysis(plant, pairing=(0, 1))
    assert result.best is not None and result.best.pairing == (1, 0)
    assert len(result.warnings) == 1
    assert "is ruled out" in result.warnings[0] and "best viable pairing is" in result.warnings[0]


def test_large_rga_elements_are_warned_about():
    # a near-singular distillation-like gain (the LV column of Skogestad and Postlethwaite): lambda_11 = 35.1
    g = np.array([[87.8, -86.4], [108.2, -109.6]])
    result = interaction_analysis(_first_order_matrix(g, np.full((2, 2), 75.0)), pairing=(0, 1))
    assert result.rga[0, 0] == pytest.approx(_hand_rga_2x2(g), rel=1e-9)
    assert result.rga[0, 0] == pytest.approx(35.1, abs=0.1)
    assert any("ill-conditioned" in w for w in result.warnings)


def test_rga_at_crossover_uses_the_frequency_response():
    plant = _first_order_matrix(WOOD_BERRY_GAIN, WOOD_BERRY_TAU)
    w = 0.1
    result = interaction_analysis(plant, crossover=(w,))
    g = WOOD_BERRY_GAIN / (1j * w * WOOD_BERRY_TAU + 1.0)  # each element K/(tau s + 1) at s = jw
    lam11 = 1.0 / (1.0 - g[0, 1] * g[1, 0] / (g[0, 0] * g[1, 1]))
    assert result.at_crossover[0].rga[0, 0] == pytest.approx(lam11, rel=1e-9)
    diagonal = next(a for a in result.pairings if a.pairing == (0, 1))
    assert diagonal.rga_number_at_crossover[0] == pytest.approx(4 * abs(lam11 - 1), rel=1e-9)


def test_every_pairing_of_a_3x3_is_assessed():
    g = np.array([[1.0, 0.2, 0.1], [0.1, 1.0, 0.3], [0.2, 0.1, 1.0]])
    result = interaction_analysis(_first_order_matrix(g, np.ones((3, 3))))
    assert len(result.pairings) == math.factorial(3)
    assert result.best is not None and result.best.pairing == (0, 1, 2)
    assert result.to_dict()["pairings"][0]["viable"] is True


@pytest.mark.parametrize(
    ("plant", "match"),
    [
        (Plant(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), np.ones((1, 2))), "as many inputs as outputs"),
        (Plant(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.ones((2, 2))), "singular"),
    ],
)
def test_refuses_what_it_cannot_measure(plant, match):
    with pytest.raises(NotApplicableError, match=match):
        interaction_analysis(plant)


@pytest.mark.parametrize("pairing", [(0, 0), (0, 1, 2), (2, 0)])
def test_bad_pairings_are_refused(pairing):
    with pytest.raises(ValueError, match=r"a permutation of 0\.\.1"):
        rga_number(np.eye(2), pairing)
