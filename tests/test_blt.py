"""Luyben's BLT tuning against the literature's Wood–Berry settings and an independent log modulus."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.analysis.interaction import biggest_log_modulus
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.classical.blt import blt_tuning

# Wood and Berry (1973), minutes: G_ij = K e^{-L s}/(T s + 1)
K = np.array([[12.8, -18.9], [6.6, -19.4]])
T = np.array([[16.7, 21.0], [10.9, 14.4]])
L = np.array([[1.0, 3.0], [7.0, 3.0]])


def wood_berry(omega: np.ndarray) -> np.ndarray:
    s = 1j * np.asarray(omega)
    return K[:, :, None] * np.exp(-L[:, :, None] * s) / (T[:, :, None] * s + 1.0)


CHANNELS = [Plant.from_tf([K[i, i]], [T[i, i], 1.0], delay=L[i, i]) for i in range(2)]


def _log_modulus_2x2(gains: tuple[PIDGains, ...], w: float) -> float:
    # W = -1 + det(I + G C) = g11 c1 + g22 c2 + (g11 g22 - g12 g21) c1 c2, written out for 2x2
    g = wood_berry(np.array([w]))[:, :, 0]
    c1, c2 = (gn.kp + gn.ki / (1j * w) for gn in gains)
    big_w = g[0, 0] * c1 + g[1, 1] * c2 + (g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]) * c1 * c2
    return 20 * math.log10(abs(big_w / (1 + big_w)))


def test_wood_berry_blt_reproduces_luyben():
    design = blt_tuning(CHANNELS, wood_berry)
    # Luyben (1986), Table I: F = 2.55, Kc = 0.375 / -0.075, tau_I = 8.29 / 23.6 min
    assert design.factor == pytest.approx(2.55, abs=0.01)
    (kc1, ti1, _), (kc2, ti2, _) = design.controller_settings
    assert kc1 == pytest.approx(0.375, abs=0.001)
    assert kc2 == pytest.approx(-0.075, abs=0.001)
    assert ti1 == pytest.approx(8.29, abs=0.01)
    assert ti2 == pytest.approx(23.6, abs=0.05)
    assert design.target_db == 4.0
    assert design.biggest_log_modulus_db == pytest.approx(4.0, abs=1e-6)


def test_wood_berry_ziegler_nichols_starting_point():
    design = blt_tuning(CHANNELS, wood_berry)
    # Luyben (1986), Table I: Ziegler–Nichols Kc 0.96 / -0.19, tau_I 3.25 / 9.2 min (rounded)
    zn1, zn2 = design.ziegler_nichols
    assert zn1.kp == pytest.approx(0.96, abs=0.01)
    assert zn2.kp == pytest.approx(-0.19, abs=0.005)
    assert zn1.kp / zn1.ki == pytest.approx(3.25, abs=0.01)
    assert zn2.kp / zn2.ki == pytest.approx(9.2, abs=0.1)


def test_the_peak_is_the_independent_log_modulus_maximum():
    design = blt_tuning(CHANNELS, wood_berry)
    grid = np.logspace(-3, 1, 20001)
    independent = max(_log_modulus_2x2(design.gains, w) for w in grid)
    assert design.biggest_log_modulus_db == pytest.approx(independent, abs=1e-3)
    assert _log_modulus_2x2(design.gains, design.peak_frequency) == pytest.approx(
        design.biggest_log_modulus_db, abs=1e-9
    )


def test_single_loop_log_modulus_is_the_complementary_sensitivity_peak():
    g = wood_berry(np.array([0.2]))[:1, :1]
    c = np.array([[0.5 + 0.1 / 0.2j]])
    expected = 20 * math.log10(abs(g[0, 0, 0] * c[0, 0] / (1 + g[0, 0, 0] * c[0, 0])))
    assert biggest_log_modulus(g, c)[0] == pytest.approx(expected, rel=1e-12)


def test_pid_detunes_the_derivative_too():
    design = blt_tuning(CHANNELS, wood_berry, structure=Structure.PID)
    f = design.factor
    for zn, g in zip(design.ziegler_nichols, design.gains, strict=True):
        assert g.kp == pytest.approx(zn.kp / f, rel=1e-12)
        assert (g.kp / g.ki) == pytest.approx((zn.kp / zn.ki) * f, rel=1e-12)
        assert (g.kd / g.kp) == pytest.approx((zn.kd / zn.kp) / f, rel=1e-12)
    assert design.biggest_log_modulus_db == pytest.approx(4.0, abs=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"structure": Structure.PD}, "PI or PID"),
        ({"target_db": -40.0}, r"even detuned by F = 100"),
    ],
)
def test_blt_refuses(kwargs, match):
    with pytest.raises(NotApplicableError, match=match):
        blt_tuning(CHANNELS, wood_berry, **kwargs)
