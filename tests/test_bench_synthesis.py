"""The synthesis benchmark's own helpers (benchmarks/bench_synthesis.py is run by hand)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import control
import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_synthesis.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_synthesis", _PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("gain", [200.0, 500.0, 1000.0, 2000.0])
def test_the_baselines_grid_margins_agree_with_python_control(gain):
    """The DE baseline measures margins at the crossovers between its grid points; python-control's
    stability_margins on the same frequency-response data is the reference."""
    w = np.logspace(0, 4, 360)
    s = 1j * w
    L = gain * np.exp(-3e-4 * s) / (s * (s / 300 + 1))
    pm, gm = _bench()._grid_margins(w, L, None)
    want_gm, want_pm, *_ = control.stability_margins(control.frd(L, w))
    assert math.degrees(pm) == pytest.approx(want_pm, abs=0.01)
    assert gm == pytest.approx(want_gm, rel=1e-3)


def test_the_baselines_grid_margins_without_crossovers_are_infinite():
    w = np.logspace(0, 2, 100)
    pm, gm = _bench()._grid_margins(w, 0.5 / (1j * w / 1e4 + 1), None)  # |L| < 1 and Im L never changes sign
    assert pm == math.inf and gm == math.inf


def test_the_baselines_grid_margins_follow_python_controls_conventions():
    """A delay loop with many phase crossovers and a negative phase margin, and a conditionally stable
    loop with a gain-reduction margin: python-control's sign and choice of margin."""
    w = np.logspace(-1, 3, 2000)
    s = 1j * w
    bench = _bench()
    for L in (
        2.0 * np.exp(-1.2 * s) / (s * (s + 1)),  # PM about -47 deg; GM about 0.48, the nearest to 1
        30.0 * (s + 1) ** 2 / (s**3 * (s / 20 + 1)),
    ):  # PM about 38 deg; GM about 0.019 (< 1)
        pm, gm = bench._grid_margins(w, L, None)
        want_gm, want_pm, *_ = control.stability_margins(control.frd(L, w))
        assert math.degrees(pm) == pytest.approx(want_pm, abs=0.05)
        assert gm == pytest.approx(want_gm, rel=1e-2)
