"""The spec's transfer-matrix plants and disturbance inputs (pidsynth.spec.elements)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pidsynth.errors import SpecError
from pidsynth.pipeline import problem_from_spec
from pidsynth.spec import parse_spec, resolve
from pidsynth.spec.robust import build_model_set

EXAMPLE = (Path(__file__).resolve().parents[1] / "examples" / "wood_berry.pidsynth.yaml").read_text()


def build(text: str):
    return resolve(parse_spec(text, source="wb.yaml"))


def test_time_unit_scales_the_elements_to_seconds() -> None:
    plant = build(EXAMPLE).plant
    w = np.logspace(-4, -1, 7)  # rad/s
    s = 1j * w * 60.0  # the elements are written in minutes
    expected_11 = 12.8 * np.exp(-s) / (16.7 * s + 1)
    expected_f2 = 4.9 * np.exp(-3.4 * s) / (13.2 * s + 1)
    response = plant.frequency_response(w)
    np.testing.assert_allclose(response[0, 0], expected_11, rtol=1e-12)
    np.testing.assert_allclose(response[1, 2], expected_f2, rtol=1e-12)


@pytest.mark.parametrize(
    ("old", "new", "check"),
    [
        # {num, den, delay} and an expression give the same element
        ('"6.6*exp(-7*s)/(10.9*s+1)"', "{num: [6.6], den: [10.9, 1], delay: 7}", None),
        # a dead time with a unit of its own is not scaled again
        ('"6.6*exp(-7*s)/(10.9*s+1)"', "{num: [6.6], den: [10.9, 1], delay: 420 s}", None),
        # a zero element: no coupling, no states
        ('"-18.9*exp(-3*s)/(21*s+1)"', "0", (0, 1)),
    ],
)
def test_element_forms(old: str, new: str, check: tuple[int, int] | None) -> None:
    reference = build(EXAMPLE).plant
    plant = build(EXAMPLE.replace(old, new)).plant
    w = np.logspace(-4, -1, 5)
    if check is None:
        np.testing.assert_allclose(plant.frequency_response(w), reference.frequency_response(w), rtol=1e-12)
    else:
        assert np.all(plant.frequency_response(w)[check] == 0)
        assert plant.nstates == reference.nstates - 1
        assert math.isnan(plant.element_delays()[check])


def test_a_disturbance_may_have_its_own_time_unit() -> None:
    text = EXAMPLE.replace('      column: ["3.8', '      time_unit: s\n      column: ["3.8')
    delays = build(text).plant.element_delays()
    np.testing.assert_allclose(delays[:, 2], [8.1, 3.4], rtol=1e-12)
    np.testing.assert_allclose(delays[:, :2], [[60.0, 180.0], [420.0, 180.0]], rtol=1e-12)


DISTURBANCE = (
    '  disturbances:\n    - name: F\n      unit: lb/min\n      column: ["3.8*exp(-8.1*s)/(14.9*s+1)", '
    '"4.9*exp(-3.4*s)/(13.2*s+1)"]\n'
)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        (
            '"-18.9*exp(-3*s)/(21*s+1)"]',
            '"-18.9*exp(-3*s)/(21*s+1)", 0]',
            r"^wb\.yaml:22:9: plant\.transfer_matrix\.elements\[1\]: row 1 has 2 elements, row 0 has 3",
        ),
        (
            "time_unit: min",
            "time_unit: kg",
            r"^wb\.yaml:19:16: plant\.transfer_matrix\.time_unit: expected a time unit",
        ),
        (
            '"4.9*exp(-3.4*s)/(13.2*s+1)"]',
            '"4.9*exp(-3.4*s)/(13.2*s+1)", 1]',
            r"^wb\.yaml:30:15: plant\.disturbances\[0\]\.column: expected 2 transfer functions .* found 3",
        ),
        (
            "disturbance: F",
            "disturbance: G",
            r"scenarios\[2\]\.disturbance: no disturbance named 'G'; the disturbances are F",
        ),
        ("input: S, structure", "input: F, structure", r"controller\.loops\[1\]\.input: input 'F' is a disturbance"),
        (
            "12.8*exp(-s)/(16.7*s+1)",
            "12.8*exp(-s)/(16.7*s+",
            r"^wb\.yaml:21:31: plant\.transfer_matrix\.elements\[0\]\[0\]: the expression ends after '\+'",
        ),
        (
            '"6.6*exp(-7*s)/(10.9*s+1)"',
            "{num: [6.6], den: [10.9, 1], delay: -7}",
            r"elements\[1\]\[0\]\.delay: expected a time >= 0 s, found -7$",
        ),
        (DISTURBANCE, "", r"scenarios\[2\]\.disturbance: the plant has no disturbances; describe them"),
    ],
)
def test_bad_transfer_matrix_specs(old: str, new: str, match: str) -> None:
    assert old in EXAMPLE
    with pytest.raises(SpecError, match=match):
        build(EXAMPLE.replace(old, new))


ROBUST = "\nrobust:\n  variations:\n    gain[XD,R]: 20 %\n    delay: 10 %\n    time_constant[XB,S]: 10 %\n"


def test_robust_variations_scale_gains_time_constants_and_delays() -> None:
    models = build_model_set(parse_spec(EXAMPLE + ROBUST, source="wb.yaml"))
    assert models is not None and len(models.models) == 8  # 2^3 corners
    nominal_delays = np.array([[1.0, 3.0, 8.1], [7.0, 3.0, 3.4]]) * 60.0
    for label, plant in zip(models.labels, models.models):
        gain = 1.2 if "gain[XD,R]+20%" in label else 0.8
        lag = 1.1 if "delay+10%" in label else 0.9
        stretch = 1.1 if "time_constant[XB,S]+10%" in label else 0.9
        np.testing.assert_allclose(plant.dc_gain()[:, :2], [[12.8 * gain, -18.9], [6.6, -19.4]], rtol=1e-12)
        expected = nominal_delays.copy()
        expected[:, :2] *= lag  # the feed's column is not an element of the matrix
        np.testing.assert_allclose(plant.element_delays(), expected, rtol=1e-12)
        taus = np.sort(-1.0 / plant.poles().real) / 60.0
        reference = np.sort([16.7, 21.0, 10.9, 14.4 * stretch, 14.9, 13.2])
        np.testing.assert_allclose(taus, reference, rtol=1e-10)


@pytest.mark.parametrize(
    ("variation", "match"),
    [
        (
            "gain[XD,Q]: 10 %",
            r"wb\.yaml:\d+:5: robust\.variations\.gain\[XD,Q\]: unknown parameter .* did you mean 'gain\[XD,S\]'",
        ),
        (
            "gain: {range: [0.9, 1.1]}",
            r"robust\.variations\.gain\.range\[0\]: 'gain' is a factor on the transfer-matrix",
        ),
        ("delay: 120 %", r"robust\.variations\.delay: expected a relative spread between 0 % and 100 %"),
    ],
)
def test_bad_robust_variations(variation: str, match: str) -> None:
    with pytest.raises(SpecError, match=match):
        build_model_set(parse_spec(EXAMPLE + f"\nrobust:\n  variations:\n    {variation}\n", source="wb.yaml"))


def test_a_disturbance_step_counts_in_requirements_and_the_objective() -> None:
    text = EXAMPLE.replace(
        "  - {type: biggest_log_modulus, limit: 4 dB}",
        "  - {type: biggest_log_modulus, limit: 4 dB}\n"
        "  - {type: steady_state_error, limit: 1 %}\n"
        "  - {type: peak_control, limit: 2, scenarios: [feed]}",
    )
    problem = problem_from_spec(parse_spec(text, source="wb.yaml"))
    feed = next(sc for sc in problem.scenarios if sc.name == "feed")
    assert feed.disturbs_input and problem.plant.input_names[feed.input_index()] == "F"
    assert problem.disturbance_inputs == (2,) and problem.manipulated_inputs == (0, 1)
    by_kind = {r.kind: r for r in problem.requirements}
    assert {i.scenario for i in by_kind["steady_state_error"].instances(problem)} == {"step-XD", "step-XB", "feed"}
    assert {i.scenario for i in by_kind["peak_control"].instances(problem)} == {"feed"}
    assert problem.objective.weights.get("feed", 1.0) == 1.0
