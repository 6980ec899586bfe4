"""Loop configuration: clipping a gain set into its search bounds."""

from __future__ import annotations

import pytest

from pidsynth.controller.gains import PIDGains
from pidsynth.problem import LoopConfig


@pytest.mark.parametrize(
    ("structure", "bounds", "fixed", "given", "expected", "outside"),
    [
        # inside: unchanged
        ("pi", {"ki": (0.1, 1.0)}, {}, (0.5, 0.3, 0.0), (0.5, 0.3, 0.0), ()),
        # below and above a bound: to the bound
        ("pi", {"ki": (0.7, 1.0)}, {}, (0.5, 0.3, 0.0), (0.5, 0.7, 0.0), ("ki",)),
        ("pi", {"kp": (0.1, 0.2)}, {}, (0.5, 0.3, 0.0), (0.2, 0.3, 0.0), ("kp",)),
        # a negative gain's bounds are negative, in either order
        ("pi", {"kp": (-0.2, -0.1)}, {}, (-0.5, -0.3, 0.0), (-0.2, -0.3, 0.0), ("kp",)),
        ("pi", {"kp": (-0.1, -0.2)}, {}, (-0.5, -0.3, 0.0), (-0.2, -0.3, 0.0), ("kp",)),
        # a missing integral term in the start is clipped up to its lower bound
        ("pi", {"ki": (0.7, 1.0)}, {}, (0.5, 0.0, 0.0), (0.5, 0.7, 0.0), ("ki",)),
        # a gain the structure does not have is left at zero, whatever its bound
        ("pi", {"kd": (0.1, 1.0)}, {}, (0.5, 0.3, 0.2), (0.5, 0.3, 0.0), ()),
        # a fixed gain keeps its value
        ("pi", {"ki": (0.7, 1.0)}, {"ki": 0.8}, (0.5, 0.3, 0.0), (0.5, 0.8, 0.0), ()),
    ],
)
def test_within_bounds(structure, bounds, fixed, given, expected, outside):
    loop = LoopConfig("l", 0, 0, structure, bounds=bounds, fixed=fixed)
    gains = PIDGains(kp=given[0], ki=given[1], kd=given[2])
    clipped = loop.within_bounds(gains)
    assert (clipped.kp, clipped.ki, clipped.kd) == pytest.approx(expected, rel=1e-12, abs=0)
    assert loop.outside_bounds(gains) == outside
    assert loop.outside_bounds(clipped) == ()


def test_within_bounds_keeps_the_filter_rule():
    """kd / (kp tf) stays the loop's N after kp is clipped."""
    loop = LoopConfig("l", 0, 0, "pid", filter_ratio=8.0, bounds={"kp": (0.1, 0.2)})
    clipped = loop.within_bounds(PIDGains(kp=0.5, ki=0.3, kd=0.4, tf=0.1))
    assert clipped.kp == 0.2
    assert clipped.kd / (clipped.kp * clipped.tf) == pytest.approx(8.0, rel=1e-12)


def test_within_bounds_keeps_an_optimized_filter_ratio():
    """N = kd / (kp tf) of an optimized filter is the start's, after kp is clipped."""
    loop = LoopConfig("l", 0, 0, "pid", filter_ratio=10.0, filter_optimized=True, bounds={"kp": (0.1, 0.2)})
    given = PIDGains(kp=0.5, ki=0.3, kd=0.4, tf=0.4 / (0.5 * 8.0))  # N = 8
    clipped = loop.within_bounds(given)
    assert clipped.kp == 0.2
    assert clipped.kd / (clipped.kp * clipped.tf) == pytest.approx(8.0, rel=1e-12)


@pytest.mark.parametrize(
    ("bounds", "kp"),
    [
        ({"kp": (0.0, 5.0)}, -0.5),  # "kp >= 0" on a loop whose start needs a negative kp
        ({"kp": (0.1, 5.0)}, -0.5),
        ({"kp": (-1.0, 0.0)}, 0.5),
        ({"ki": (0.1, 1.0)}, -0.5),  # an integral bound of the other sign
    ],
)
def test_bounds_that_exclude_the_start_sign_give_none(bounds, kp):
    loop = LoopConfig("l", 0, 0, "pid", bounds=bounds)
    assert loop.within_bounds(PIDGains(kp=kp, ki=kp, kd=kp * 0.1, tf=0.01)) is None
