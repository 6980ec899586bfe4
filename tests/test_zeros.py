"""Transmission zeros (pidsynth.analysis.zeros) against closed forms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pidsynth.analysis.zeros import transmission_zeros
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant
from pidsynth.spec import load_spec, resolve
from pidsynth.spec.model import model_operating_point

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_siso_zeros_are_the_numerator_roots() -> None:
    plant = Plant.from_tf([1.0, 2.0], [1.0, 4.0, 3.0])  # (s + 2)/((s + 1)(s + 3))
    np.testing.assert_allclose(transmission_zeros(plant).zeros, [-2.0], atol=1e-10)
    assert transmission_zeros(plant).minimum_phase


@pytest.mark.parametrize(
    ("name", "right_half_plane"),
    [("quadruple_tank_minimum_phase", 0), ("quadruple_tank_nonminimum_phase", 1)],
)
def test_quadruple_tank_zeros_match_johansson(name: str, right_half_plane: int) -> None:
    # K. H. Johansson (2000), eq. (4): the zeros solve (1 + s T3)(1 + s T4) = (1 - g1)(1 - g2)/(g1 g2),
    # T_i = (A_i/a_i) sqrt(2 h_i/g) at the operating point
    spec = load_spec(EXAMPLES / f"{name}.pidsynth.yaml")
    found = model_operating_point(spec)
    assert found is not None
    model, point = found
    p = dict(zip(model.parameter_names, model.parameter_values))
    # the levels are in their written unit (cm), the parameters in SI
    h = {name: value * unit.factor for name, value, unit in zip(model.state_names, point.states, model.state_units)}
    g1, g2 = p["gamma1"], p["gamma2"]
    t3 = p["A3"] / p["a3"] * math.sqrt(2 * h["h3"] / p["g"])
    t4 = p["A4"] / p["a4"] * math.sqrt(2 * h["h4"] / p["g"])
    expected = np.roots([t3 * t4, t3 + t4, 1.0 - (1 - g1) * (1 - g2) / (g1 * g2)])
    zeros = transmission_zeros(resolve(spec).manipulated_plant)
    np.testing.assert_allclose(np.sort(zeros.zeros.real), np.sort(expected.real), rtol=1e-8)
    assert zeros.right_half_plane.size == right_half_plane


def test_zeros_need_a_square_plant() -> None:
    plant = Plant(np.array([[-1.0]]), np.array([[1.0, 1.0]]), np.array([[1.0]]), np.zeros((1, 2)))
    with pytest.raises(NotApplicableError, match=r"as many inputs as outputs; the plant has 2 inputs and 1 outputs"):
        transmission_zeros(plant)
