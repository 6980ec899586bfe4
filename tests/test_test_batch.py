"""The AMIGO test batch: members against their closed-form transfer functions."""

from __future__ import annotations

import numpy as np
import pytest

from pidsynth.errors import PlantError
from pidsynth.plant.batches import FAMILIES, amigo_test_batch, batch_plant

OMEGA = np.array([0.03, 0.3, 1.0, 3.0, 20.0])


def _closed_form(family: str, v: float, w: np.ndarray) -> np.ndarray:
    s = 1j * w
    return {
        "G1": lambda: np.exp(-s) / (1 + s * v),
        "G2": lambda: np.exp(-s) / (1 + s * v) ** 2,
        "G3": lambda: 1 / ((1 + s) * (1 + s * v) ** 2),
        "G4": lambda: 1 / (s + 1) ** int(v),
        "G5": lambda: 1 / ((1 + s) * (1 + v * s) * (1 + v**2 * s) * (1 + v**3 * s)),
        "G6": lambda: np.exp(-s * v) / (s * (1 + (1 - v) * s)),
        "G8": lambda: (1 - v * s) / (s + 1) ** 3,
        "G9": lambda: 1 / ((s + 1) * ((s * v) ** 2 + 1.4 * s * v + 1)),
    }[family]()


CASES = [
    ("G1", 0.02),
    ("G1", 1000.0),
    ("G2", 0.3),
    ("G3", 0.005),
    ("G4", 8.0),
    ("G5", 0.9),
    ("G6", 0.01),
    ("G6", 1.0),
    ("G8", 1.1),
    ("G9", 0.1),
]


@pytest.mark.parametrize(("family", "value"), CASES)
def test_frequency_response_matches_closed_form(family: str, value: float) -> None:
    member = batch_plant(family, value)
    got = member.plant.frequency_response(OMEGA)[0, 0]
    np.testing.assert_allclose(got, _closed_form(family, value, OMEGA), rtol=1e-9, atol=1e-14)


def test_delays_are_exact_not_pade() -> None:
    for member in amigo_test_batch():
        assert member.plant.delay_model == "exact"
        expected = {"G1": 1.0, "G2": 1.0, "G6": member.parameters.get("L", 0.0)}.get(member.family, 0.0)
        assert member.plant.total_delay() == pytest.approx(expected)


def test_full_batch_has_every_tabled_value_once() -> None:
    batch = amigo_test_batch()
    assert len(batch) == sum(len(values) for _, values in FAMILIES.values())
    assert len({m.label for m in batch}) == len(batch)
    # the counts of the published batch (Åström & Hägglund 2004, eq. (4)), G7 left out
    counts = {f: sum(m.family == f for m in batch) for f in FAMILIES}
    assert counts == {"G1": 21, "G2": 21, "G3": 10, "G4": 6, "G5": 9, "G6": 9, "G8": 11, "G9": 10}


def test_subset_covers_every_family_with_members_of_the_batch() -> None:
    subset = amigo_test_batch(subset=True)
    assert {m.family for m in subset} == set(FAMILIES)
    assert all(1 <= sum(m.family == f for m in subset) <= 2 for f in FAMILIES)
    for m in subset:
        name, values = FAMILIES[m.family]
        assert m.parameters[name] in values


def test_members_are_stable_except_the_integrating_family() -> None:
    for member in amigo_test_batch(subset=True):
        poles = member.plant.poles()
        if member.family == "G6":
            assert np.min(np.abs(poles)) < 1e-12
        else:
            assert np.all(poles.real < 0)


@pytest.mark.parametrize(
    ("family", "value", "match"),
    [
        ("G7", 1.0, "unknown test-batch family"),
        ("G1", 0.0, "T must be a positive"),
        ("G4", 2.5, "positive integer"),
        ("G6", 1.5, r"L must be in \(0, 1\]"),
        ("G8", -1.0, "a must be a positive"),
    ],
)
def test_bad_members_are_rejected(family: str, value: float, match: str) -> None:
    with pytest.raises(PlantError, match=match):
        batch_plant(family, value)
