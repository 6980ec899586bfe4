"""Everything the root-locus rules say about ``1 + K num/den = 0``, and the locus drawn to a file.

:func:`locus_report` collects the constructions of :mod:`pidsynth.analysis.rootlocus`
(poles, zeros, asymptotes and their centroid, breakaway and break-in points
with their gains, departure and arrival angles, the crossings of the stability
boundary and the stable ranges of ``K > 0``) with the locus itself, for
``pidsynth analyze --root-locus``; :func:`plot_locus` draws it (SVG or PNG).
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pidsynth.analysis.rootlocus import (
    Asymptotes,
    BoundaryCrossing,
    Domain,
    GainInterval,
    LocusAngle,
    RootLocus,
    arrival_angles,
    asymptotes,
    breakaway_points,
    crossing_gains,
    departure_angles,
    locus_gain,
    root_locus,
    stable_gain_intervals,
)
from pidsynth.errors import NotApplicableError
from pidsynth.json_numbers import json_value

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["Breakaway", "LocusReport", "PLOT_FORMATS", "locus_report", "plot_locus"]

#: file suffixes :func:`plot_locus` writes
PLOT_FORMATS = (".svg", ".png")


@dataclass(frozen=True)
class Breakaway:
    """A real point where branches meet and leave the real axis (``gain`` > 0), or start there (``gain`` 0)."""

    point: float
    gain: float


@dataclass(frozen=True)
class LocusReport:
    """The root locus of ``1 + K num/den = 0``, ``K >= 0`` (:func:`locus_report`).

    Attributes
    ----------
    num, den
        The loop, highest power first.
    domain
        ``"s"`` (boundary: the imaginary axis) or ``"z"`` (the unit circle).
    poles, zeros
        Open-loop poles and zeros (where the branches start and end).
    asymptotes
        Angles and centroid of the branches that go to infinity.
    breakaways
        Real breakaway and break-in points with the gain there.
    departures, arrivals
        Angles at which branches leave complex poles and reach complex zeros.
    crossings
        Where the locus meets the stability boundary, and the gain there.
    stable_gains
        The open ranges of ``K > 0`` for which the closed loop is stable.
    open_loop_stable
        Whether every open-loop pole is inside the stability region (the loop at K -> 0+).
    locus
        The closed-loop roots along a gain grid (for the plot).
    """

    num: np.ndarray
    den: np.ndarray
    domain: str
    poles: np.ndarray
    zeros: np.ndarray
    asymptotes: Asymptotes
    breakaways: tuple[Breakaway, ...]
    departures: tuple[LocusAngle, ...]
    arrivals: tuple[LocusAngle, ...]
    crossings: tuple[BoundaryCrossing, ...]
    stable_gains: tuple[GainInterval, ...]
    open_loop_stable: bool
    locus: RootLocus

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping: complex numbers as ``[re, im]``, inf as ``"inf"``, nan as null."""

        def pair(p: complex) -> list[float]:
            return [float(np.real(p)), float(np.imag(p))]

        return json_value(
            {
                "plane": self.domain,
                "num": self.num.tolist(),
                "den": self.den.tolist(),
                "poles": [pair(p) for p in self.poles],
                "zeros": [pair(p) for p in self.zeros],
                "branches": int(self.poles.size),
                "asymptote_angles_deg": list(self.asymptotes.angles_deg),
                "centroid": self.asymptotes.centroid,
                "breakaway_points": [{"point": b.point, "gain": b.gain} for b in self.breakaways],
                "departure_angles_deg": [{"pole": pair(a.point), "angle": a.angle_deg} for a in self.departures],
                "arrival_angles_deg": [{"zero": pair(a.point), "angle": a.angle_deg} for a in self.arrivals],
                "boundary_crossings": [
                    {"gain": c.gain, "point": pair(c.point), "omega": c.omega} for c in self.crossings
                ],
                "stable_gains": [{"low": i.low, "high": i.high} for i in self.stable_gains],
                "open_loop_stable": self.open_loop_stable,
            }
        )


def locus_report(num: ArrayLike, den: ArrayLike, domain: Domain = "s") -> LocusReport:
    """The root-locus constructions of ``1 + K num/den = 0`` in the s- or z-plane.

    Examples
    --------
    The discrete-control textbook chapter's example 4.6.1, ``1 + K (z+1)/(z-1)^2``: breakaway
    at ``z = 1`` (K = 0) and break-in at ``z = -3`` (K = 8); no ``K > 0`` is stable.

    >>> r = locus_report([1, 1], [1, -2, 1], "z")
    >>> [(round(b.point, 9), round(b.gain, 9)) for b in r.breakaways], r.stable_gains
    ([(-3.0, 8.0), (1.0, 0.0)], ())
    """
    locus = root_locus(num, den, domain=domain)
    n = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    d = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    poles = np.roots(d) if d.size > 1 else np.zeros(0, dtype=complex)
    zeros = np.roots(n) if n.size > 1 else np.zeros(0, dtype=complex)
    breakaways = []
    for x in breakaway_points(n, d):
        gain = locus_gain(n, d, x)
        # at a multiple open-loop pole the gain is a rounding residue of zero
        breakaways.append(Breakaway(float(x), gain if gain > 1e-9 * max(1.0, abs(gain)) else 0.0))
    if domain == "s":
        open_stable = bool(np.all(poles.real < 0))
    else:
        open_stable = bool(np.all(np.abs(poles) < 1))
    return LocusReport(
        num=n,
        den=d,
        domain=locus.domain,
        poles=np.asarray(poles, dtype=complex),
        zeros=np.asarray(zeros, dtype=complex),
        asymptotes=asymptotes(n, d),
        breakaways=tuple(breakaways),
        departures=departure_angles(n, d),
        arrivals=arrival_angles(n, d),
        crossings=crossing_gains(n, d, domain),
        stable_gains=stable_gain_intervals(n, d, domain),
        open_loop_stable=open_stable,
        locus=locus,
    )


def _limits(report: LocusReport) -> tuple[float, float, float, float]:
    """A window around the finite features: poles, zeros, breakaways, crossings (and the unit circle)."""
    points = [complex(p) for p in np.concatenate([report.poles, report.zeros])]
    points += [complex(b.point) for b in report.breakaways] + [c.point for c in report.crossings]
    if report.domain == "z":
        points += [1 + 0j, -1 + 0j, 1j, -1j]
    if not math.isnan(report.asymptotes.centroid):
        points.append(complex(report.asymptotes.centroid))
    xs = [p.real for p in points] or [-1.0, 1.0]
    # the locus is symmetric about the real axis: so is the window
    height = max(abs(p.imag) for p in points) if points else 1.0
    span = max(max(xs) - min(xs), 2.0 * height, 1.0)
    pad = 0.35 * span
    return min(xs) - pad, max(xs) + pad, -height - pad, height + pad


def plot_locus(report: LocusReport, path: str | os.PathLike[str], *, title: str | None = None) -> Path:
    """Draw the locus to ``path`` (``.svg`` or ``.png``), written atomically; returns the path.

    Raises
    ------
    NotApplicableError
        For another file suffix, or a directory that does not exist.
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in PLOT_FORMATS:
        raise NotApplicableError(f"the plot is written as .svg or .png, found {target.name!r}")
    if not target.parent.is_dir():
        raise NotApplicableError(f"the directory of {str(target)!r} does not exist")
    # on a Figure with its own Agg canvas, not pyplot: no window, no display, and the caller's
    # matplotlib backend is left as it was
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 5.6))
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    roots = report.locus.roots
    for j in range(roots.shape[1]):
        ax.plot(roots[:, j].real, roots[:, j].imag, color="tab:blue", linewidth=1.4)
    if report.poles.size:
        ax.plot(report.poles.real, report.poles.imag, "x", color="black", markersize=9, label="poles")
    if report.zeros.size:
        ax.plot(report.zeros.real, report.zeros.imag, "o", mfc="none", color="black", markersize=8, label="zeros")
    for b in report.breakaways:
        ax.plot([b.point], [0.0], "s", color="tab:orange", markersize=6)
    if report.breakaways:
        ax.plot([], [], "s", color="tab:orange", label="breakaway / break-in")
    for c in report.crossings:
        ax.plot([c.point.real, c.point.real], [c.point.imag, -c.point.imag], "D", color="tab:red", markersize=6)
    if report.crossings:
        ax.plot([], [], "D", color="tab:red", label="stability boundary")
    x0, x1, y0, y1 = _limits(report)
    centroid = report.asymptotes.centroid
    if not math.isnan(centroid):
        reach = 2.0 * max(x1 - x0, y1 - y0)
        for angle in report.asymptotes.angles_deg:
            a = math.radians(angle)
            ax.plot(
                [centroid, centroid + reach * math.cos(a)],
                [0.0, reach * math.sin(a)],
                linestyle="--",
                color="gray",
                linewidth=0.8,
            )
    if report.domain == "z":
        theta = np.linspace(0.0, 2.0 * math.pi, 361)
        ax.plot(np.cos(theta), np.sin(theta), color="gray", linewidth=0.8)
    else:
        ax.axvline(0.0, color="gray", linewidth=0.8)
    ax.axhline(0.0, color="gray", linewidth=0.5)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("real axis")
    ax.set_ylabel("imaginary axis")
    ax.set_title(title or f"root locus ({report.domain}-plane)")
    ax.legend(loc="best", fontsize="small")
    ax.grid(True, linewidth=0.3)
    # write beside the target and rename: a reader never sees half a file, an earlier plot survives a failure
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    os.close(handle)
    try:
        figure.savefig(temporary, format=suffix[1:])
        os.replace(temporary, target)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)
    return target
