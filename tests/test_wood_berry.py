"""The Wood–Berry example: the spec's model, Luyben's settings from it, and the optimum against BLT.

Wood and Berry, Chem. Eng. Sci. 28, 1707-1717 (1973); Luyben, Ind. Eng. Chem. Process Des. Dev. 25,
654-660 (1986), Table I for the Ziegler–Nichols and BLT settings (time in minutes).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pidsynth.pipeline import run_spec
from pidsynth.spec import load_spec, resolve
from pidsynth.synthesis.classical.blt import blt_tuning

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "wood_berry.pidsynth.yaml"
MINUTE = 60.0
#: (gain, time constant min, dead time min): rows XD, XB; columns R, S
ELEMENTS = (((12.8, 16.7, 1.0), (-18.9, 21.0, 3.0)), ((6.6, 10.9, 7.0), (-19.4, 14.4, 3.0)))


@pytest.fixture(scope="module")
def resolved():
    return resolve(load_spec(EXAMPLE))


@pytest.fixture(scope="module")
def result():
    return run_spec(load_spec(EXAMPLE))


def sampled_element(k: float, tau: float, theta: float, h: float, z: np.ndarray) -> np.ndarray:
    """ZOH equivalent of k e^{-theta s}/(tau s + 1) by the modified z-transform (all in seconds)."""
    whole = math.floor(theta / h + 1e-12)
    frac = theta - whole * h
    a = math.exp(-h / tau)
    b = math.exp(-(h - frac) / tau)
    return k * z ** (-whole) * ((1 - b) * z + (b - a)) / (z * (z - a))


def log_modulus_db(gains, h: float, points: int = 40000) -> float:
    """Luyben's L_cm of the sampled loop: every element's exact ZOH model, Tustin PI in each loop."""
    w = np.logspace(-6, math.log10(math.pi / h * (1 - 1e-9)), points)
    z = np.exp(1j * w * h)
    g = np.array(
        [[sampled_element(k, tau * MINUTE, theta * MINUTE, h, z) for k, tau, theta in row] for row in ELEMENTS]
    )
    c = [gn.kp + gn.ki * h / 2 * (z + 1) / (z - 1) for gn in gains]
    det = (1 + g[0, 0] * c[0]) * (1 + g[1, 1] * c[1]) - g[0, 1] * c[1] * g[1, 0] * c[0]
    big_w = det - 1
    return float(np.max(20 * np.log10(np.abs(big_w / (1 + big_w)))))


def test_the_spec_builds_the_column_in_seconds(resolved) -> None:
    plant = resolved.manipulated_plant
    delays = np.array([[theta for _, _, theta in row] for row in ELEMENTS]) * MINUTE
    np.testing.assert_allclose(plant.element_delays(), delays, rtol=1e-12)
    np.testing.assert_allclose(plant.dc_gain(), [[k for k, _, _ in row] for row in ELEMENTS], rtol=1e-12)
    assert plant.nstates == 4  # one state per first-order element, no Padé
    assert resolved.plant.input_names == ("R", "S", "F")
    np.testing.assert_allclose(resolved.plant.element_delays()[:, 2], [8.1 * MINUTE, 3.4 * MINUTE], rtol=1e-12)


def test_luyben_settings_from_the_spec_model(resolved) -> None:
    plant = resolved.manipulated_plant
    channels = [plant.subsystem(i, i) for i in range(2)]
    design = blt_tuning(channels, plant.frequency_response)
    # Luyben (1986), Table I: ZN Kc 0.96 / -0.19, tau_I 3.25 / 9.2 min; BLT F = 2.55,
    # Kc 0.375 / -0.075, tau_I 8.29 / 23.6 min (rounded as printed)
    (zn1, zn2), (blt1, blt2) = design.ziegler_nichols, design.gains
    assert (zn1.kp, zn2.kp) == pytest.approx((0.96, -0.19), abs=0.006)
    assert zn1.kp / zn1.ki / MINUTE == pytest.approx(3.25, abs=0.01)
    assert zn2.kp / zn2.ki / MINUTE == pytest.approx(9.2, abs=0.1)  # 9.28: the table's 9.2 is truncated
    assert design.factor == pytest.approx(2.55, abs=0.01)
    assert (blt1.kp, blt2.kp) == pytest.approx((0.375, -0.075), abs=0.001)
    assert (blt1.kp / blt1.ki / MINUTE, blt2.kp / blt2.ki / MINUTE) == pytest.approx((8.29, 23.6), abs=0.06)


def test_the_optimum_beats_blt_at_no_higher_log_modulus(result) -> None:
    h = result.problem.dt
    assert h == pytest.approx(MINUTE)
    assert result.verdict.met
    (blt,) = [b for b in result.baselines if b.rule == "blt"]
    assert blt.verdict.met
    ours, theirs = log_modulus_db(result.gains, h), log_modulus_db(blt.gains, h)
    # BLT reaches Luyben's 2N = 4 dB on the sampled loop; the optimum stays within the same limit
    assert theirs == pytest.approx(4.0, abs=0.01)
    assert ours <= 4.0 + 1e-3
    assert ours <= theirs + 1e-3
    (row,) = [r for r in result.verdict.requirements if r.name == "biggest_log_modulus"]
    assert row.measured == pytest.approx(ours, abs=0.01)  # the verifier agrees with the computation above
    assert result.verdict.objective < 0.5 * blt.verdict.objective


def test_the_feed_disturbance_is_rejected(result) -> None:
    feed = result.evaluation.responses["feed"]
    peak = np.max(np.abs(feed.y), axis=1)
    assert np.all(peak > 0.05)  # the feed step upsets both compositions
    assert np.all(np.abs(feed.y[:, -1]) < 0.02 * peak)  # and integral action removes it
