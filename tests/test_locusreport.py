"""Tests of pidsynth.analysis.locusreport: the collected root-locus constructions and the plot.

References: the discrete-control textbook chapter's examples 4.6.1 (breakaway 1 and -3, K = 0 and 8) and
4.6.2 (critical gain 2.736 at z = -1), and ``1/(s(s+1)(s+2))`` (asymptotes at 60, 180, 300 deg through
-1, imaginary-axis crossing at K = 6, w = sqrt(2)); closed forms written here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.analysis.locusreport import locus_report, plot_locus
from pidsynth.errors import NotApplicableError


def test_third_order_s_plane():
    report = locus_report([1.0], [1.0, 3.0, 2.0, 0.0], "s")
    assert report.asymptotes.angles_deg == (60.0, 180.0, 300.0) and report.asymptotes.centroid == -1.0
    (crossing,) = report.crossings
    assert crossing.gain == pytest.approx(6.0, rel=1e-9) and crossing.omega == pytest.approx(math.sqrt(2), rel=1e-9)
    ((low, high),) = [(i.low, i.high) for i in report.stable_gains]
    assert low == 0.0 and high == pytest.approx(6.0, rel=1e-9)
    # the breakaway between 0 and -1: dK/ds = -(3 s^2 + 6 s + 2) = 0
    (point,) = [b.point for b in report.breakaways]
    assert point == pytest.approx(-1 + 1 / math.sqrt(3), rel=1e-9)
    assert not report.open_loop_stable  # a pole at s = 0
    data = report.as_dict()
    assert data["branches"] == 3 and data["stable_gains"][0]["high"] == pytest.approx(6.0)


def test_example_461_and_462():
    r461 = locus_report([1.0, 1.0], [1.0, -2.0, 1.0], "z")
    assert [(round(b.point, 9), round(b.gain, 9)) for b in r461.breakaways] == [(-3.0, 8.0), (1.0, 0.0)]
    assert r461.stable_gains == () and r461.crossings == ()
    r462 = locus_report([1.0, 0.0], [1.0, -1.368, 0.368], "z")
    (crossing,) = r462.crossings
    assert crossing.point == pytest.approx(-1.0) and crossing.gain == pytest.approx(2.736, rel=1e-12)
    assert r462.open_loop_stable is False  # the pole at z = 1


def test_zoh_zero_at_minus_one_is_no_crossing():
    # the double integrator sampled by ZOH: num(-1) is a rounding residue, not a crossing at K ~ 1e16
    num = np.array([0.5, 0.5000000000000001])
    report = locus_report(num, [1.0, -2.0, 1.0], "z")
    assert report.crossings == ()


@pytest.mark.parametrize(("name", "magic"), [("locus.svg", b"<svg"), ("locus.png", b"\x89PNG")])
def test_plot_is_written_whole(tmp_path, name, magic):
    report = locus_report([1.0, 0.0], [1.0, -1.368, 0.368], "z")
    path = plot_locus(report, tmp_path / name)
    assert magic in path.read_bytes()[:400]
    assert [p.name for p in tmp_path.iterdir()] == [name]


def test_plot_refuses_other_suffixes_and_missing_directories(tmp_path):
    report = locus_report([1.0], [1.0, 1.0], "s")
    with pytest.raises(NotApplicableError, match=r"\.svg or \.png"):
        plot_locus(report, tmp_path / "locus.pdf")
    with pytest.raises(NotApplicableError, match="does not exist"):
        plot_locus(report, tmp_path / "missing" / "locus.svg")
    assert list(tmp_path.iterdir()) == []
