"""The classical toolbox of ``pidsynth analyze``: each test as a section of JSON data and printable blocks.

A :class:`ToolboxTarget` is what the user gave (a parsed expression or a
plant), with the controller, the sample time and the discretization method;
it builds the continuous loop (for the Routh array) and the sampled loop (for
Jury's test, a z-plane root locus and the w-transform) of
:mod:`pidsynth.analysis.classical` when a test asks for them. Each test
returns a :class:`ToolboxSection`: the numbers for ``--json`` and the tables
and lines the command prints, so the command line only parses, calls and prints.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from pidsynth.analysis.classical import ClassicalLoop, classical_loop, open_loop_factors
from pidsynth.analysis.gainpoly import GainPolynomial
from pidsynth.analysis.gainrange import describe_range, jury_gain_range, routh_gain_range
from pidsynth.analysis.locusreport import LocusReport, locus_report
from pidsynth.analysis.polyexpr import ParsedExpression
from pidsynth.analysis.rootlocus import GainInterval
from pidsynth.analysis.stability import jury_table, routh_table
from pidsynth.analysis.wplane import w_plane
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant

__all__ = [
    "TextLine",
    "TextTable",
    "ToolboxSection",
    "ToolboxTarget",
    "factors_section",
    "jury_section",
    "locus_section",
    "locus_equation",
    "routh_section",
    "w_plane_section",
]


@dataclass(frozen=True)
class TextTable:
    """A table to print: title, column headings, rows of cells."""

    title: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]


@dataclass(frozen=True)
class TextLine:
    """A line to print; ``alarm`` marks a verdict of instability."""

    text: str
    alarm: bool = False


@dataclass(frozen=True)
class ToolboxSection:
    """One test's result: ``data`` for ``--json`` (JSON-ready), ``blocks`` to print in order."""

    key: str
    data: dict[str, Any]
    blocks: tuple[TextTable | TextLine, ...]


def _fmt(value: float | None) -> str:
    """A number as the command line prints it: 6 significant digits, ``inf``, ``undefined`` for NaN."""
    if value is None:
        return "-"
    if math.isnan(value):
        return "undefined"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.6g}"


def _complex(value: complex) -> str:
    if abs(value.imag) <= 1e-12 * max(1.0, abs(value)):
        return _fmt(float(value.real))
    return f"{value.real:.6g}{value.imag:+.6g}j"


def _poly(values: Iterable[float], variable: str) -> str:
    return GainPolynomial.from_numbers([float(v) for v in values], variable).text()


def _range_line(intervals: Sequence[GainInterval], note: str | None, what: str) -> TextLine:
    if note:
        return TextLine(f"{what}: no K ({note})", alarm=True)
    if not intervals:
        return TextLine(f"{what}: no real K", alarm=True)
    return TextLine(f"{what}: {describe_range(intervals)}")


class ToolboxTarget:
    """The loops of a target (an expression or a plant) with a controller, built when first asked for.

    Parameters
    ----------
    subject
        A parsed expression (:func:`pidsynth.analysis.polyexpr.parse_expression`) or a SISO plant.
    gains
        The controller, or None.
    sample_time
        The sample time (s) of the sampled loop, or None.
    method
        The controller's discretization in the sampled loop.
    """

    def __init__(
        self,
        subject: ParsedExpression | Plant,
        gains: PIDGains | None = None,
        sample_time: float | None = None,
        method: str = "tustin",
    ) -> None:
        self.subject = subject
        self.gains = gains
        self.sample_time = sample_time
        self.method = method
        self.variable = subject.variable if isinstance(subject, ParsedExpression) else "s"

    @property
    def discrete(self) -> bool:
        """True when the target is in z or is to be sampled."""
        return self.variable == "z" or self.sample_time is not None

    def continuous(self) -> ClassicalLoop:
        """The continuous loop (raises for an expression in z)."""
        if self.variable == "z":
            raise NotApplicableError("tests a continuous polynomial in s; the expression is in z (use Jury's test)")
        return classical_loop(self.subject, self.gains)

    def sampled(self, what: str = "G(z) in z") -> ClassicalLoop:
        """The discrete loop: the expression in z, or the plant sampled by ZOH (raises without a sample time)."""
        if self.variable == "s" and self.sample_time is None:
            raise NotApplicableError(
                f"needs a discrete loop: give {what}, or the plant in s with a sample time (--sample-time, ZOH)"
            )
        return classical_loop(self.subject, self.gains, sample_time=self.sample_time, method=self.method)


def _degree_check(polynomial: GainPolynomial) -> None:
    if polynomial.degree < 1:
        raise NotApplicableError(f"{polynomial.text()} has no roots to test; give a polynomial of degree >= 1")


def routh_section(target: ToolboxTarget) -> ToolboxSection:
    """The Routh array of the continuous loop; with K, the exact range of K that keeps it Hurwitz."""
    loop = target.continuous()
    polynomial = loop.characteristic("s")
    _degree_check(polynomial)
    head = f"Routh array of {polynomial.text()} ({loop.description})"
    n = polynomial.degree
    if polynomial.has_gain:
        symbolic = routh_gain_range(polynomial)
        rows = tuple(tuple(f.text() for f in row) for row in symbolic.rows)
        line = _range_line(symbolic.stable, symbolic.note, "Hurwitz (every root in the left half-plane) for")
        data = {"loop": loop.description, **symbolic.as_dict()}
        return ToolboxSection("routh", data, (_array(head, "s", n, rows), line))
    table = routh_table(polynomial.at())
    n -= table.origin_roots
    if table.is_stable:
        verdict = TextLine(
            f"stable: no sign change in the first column, all {table.degree} roots in the left half-plane"
        )
    else:
        verdict = TextLine(
            f"UNSTABLE: {table.sign_changes} sign change(s) in the first column, so {table.sign_changes} root(s) in "
            f"the right half-plane; {table.imaginary_axis_roots} on the imaginary axis, {table.origin_roots} at s = 0",
            alarm=True,
        )
    lines = [verdict]
    lines += [
        TextLine(f"row s^{n - i}: a zero first element replaced by a small epsilon > 0") for i in table.epsilon_rows
    ]
    lines += [
        TextLine(f"a row of zeros: auxiliary polynomial {_poly(aux, 's')} (roots symmetric about the origin)")
        for aux in table.auxiliary_polynomials
    ]
    rows = tuple(tuple(_fmt(float(v)) for v in row) for row in table.rows)
    data = {"loop": loop.description, "polynomial": polynomial.text(), **table.as_dict()}
    return ToolboxSection("routh", data, (_array(head, "s", n, rows), *lines))


def _array(head: str, variable: str, degree: int, rows: tuple[tuple[str, ...], ...]) -> TextTable:
    width = max(len(r) for r in rows)
    labelled = tuple((f"{variable}^{degree - i}", *row) for i, row in enumerate(rows))
    return TextTable(head, ("row", *(f"column {k + 1}" for k in range(width))), labelled)


def jury_section(target: ToolboxTarget) -> ToolboxSection:
    """Jury's test of the discrete loop; with K, the exact range of K that keeps every root inside the circle."""
    loop = target.sampled("a polynomial in z")
    polynomial = loop.characteristic("z")
    _degree_check(polynomial)
    head = f"Jury's test of {polynomial.text()} ({loop.description})"
    if polynomial.has_gain:
        symbolic = jury_gain_range(polynomial)
        line = _range_line(symbolic.stable, symbolic.note, "Schur (every root inside the unit circle) for")
        data = {"loop": loop.description, **symbolic.as_dict()}
        if not symbolic.conditions:
            return ToolboxSection("jury", data, (TextLine(f"{head}: by {symbolic.method}"), line))
        table = TextTable(
            head,
            ("Jury's condition", "in K (must be > 0)"),
            tuple((c.description, c.expression.text()) for c in symbolic.conditions),
        )
        return ToolboxSection("jury", data, (table, line))
    jt = jury_table(polynomial.at())
    rows = TextTable(
        head,
        ("row", *(f"z^{k}" for k in range(polynomial.degree + 1))),
        tuple((str(i), *(_fmt(float(v)) for v in row)) for i, row in enumerate(jt.rows, start=1)),
    )
    conditions = TextTable(
        "",
        ("condition", "left side", "right side", "holds"),
        tuple((c.description, _fmt(c.lhs), _fmt(c.rhs), "yes" if c.holds else "NO") for c in jt.conditions),
    )
    if jt.is_stable:
        verdict = TextLine(f"stable: all {len(jt.conditions)} conditions hold, every root inside the unit circle")
    else:
        failed = ", ".join(c.description for c in jt.failed)
        verdict = TextLine(f"UNSTABLE (not every root inside the unit circle): fails {failed}", alarm=True)
    data = {"loop": loop.description, "polynomial": polynomial.text(), **jt.as_dict()}
    return ToolboxSection("jury", data, (rows, conditions, verdict))


def locus_equation(report: LocusReport) -> str:
    """The locus' characteristic equation, e.g. ``"1 + K (z + 1)/(z^2 - 2 z + 1) = 0"``."""

    def wrapped(values: Iterable[float]) -> str:
        text = _poly(values, report.domain)
        return text if " " not in text else f"({text})"

    num, den = wrapped(report.num.tolist()), wrapped(report.den.tolist())
    return f"1 + K/{den} = 0" if num == "1" else f"1 + K {num}/{den} = 0"


def locus_section(target: ToolboxTarget) -> tuple[ToolboxSection, LocusReport]:
    """The root locus of ``1 + K L = 0``: z-plane for a discrete target, else s-plane."""
    loop = target.sampled() if target.discrete else target.continuous()
    if loop.variable is None:
        raise NotApplicableError("a coefficient list has no plane; write the loop in s or z")
    num, den = loop.locus()
    report = locus_report(num, den, "z" if target.discrete else "s")
    z = report.domain == "z"
    plane = "z-plane, stable inside the unit circle" if z else "s-plane, stable left of the imaginary axis"
    lines = [f"root locus of {locus_equation(report)} for K >= 0 ({plane}; {loop.description})"]
    poles = ", ".join(_complex(p) for p in report.poles) or "none"
    zeros = ", ".join(_complex(p) for p in report.zeros) or "none"
    lines.append(f"open-loop poles (K = 0): {poles}; zeros (K -> inf): {zeros}; {report.poles.size} branches")
    a = report.asymptotes
    if a.angles_deg:
        angles = ", ".join(f"{x:g}" for x in a.angles_deg)
        lines.append(f"asymptotes: {len(a.angles_deg)} at {angles} deg through the centroid {_fmt(a.centroid)}")
    else:
        lines.append("asymptotes: none (as many zeros as poles)")
    points = ", ".join(f"{_fmt(b.point)} (K = {_fmt(b.gain)})" for b in report.breakaways)
    lines.append(f"breakaway / break-in points on the real axis: {points or 'none'}")
    for label, found in (("departure", report.departures), ("arrival", report.arrivals)):
        lines += [f"{label} angle at {_complex(x.point)}: {x.angle_deg:.4g} deg" for x in found]
    boundary = "the unit circle" if z else "the imaginary axis"
    for c in report.crossings:
        where = f"{_complex(c.point)} (angle {c.omega:.6g} rad)" if z else _complex(c.point)
        lines.append(f"crosses {boundary} at {where} for K = {_fmt(c.gain)}")
    if not report.crossings:
        lines.append(f"does not cross {boundary} for any K > 0")
    blocks = [TextLine(text) for text in lines]
    if report.stable_gains:
        blocks.append(TextLine(f"closed loop stable for {describe_range(report.stable_gains)}"))
    else:
        blocks.append(TextLine("no K > 0 makes the closed loop stable", alarm=True))
    return ToolboxSection("root_locus", {"loop": loop.description, **report.as_dict()}, tuple(blocks)), report


def w_plane_section(target: ToolboxTarget, frequencies: Sequence[float] = ()) -> ToolboxSection:
    """The w-transform of the sampled loop's ``G(z)`` and its Bode data (needs the sample time)."""
    if target.sample_time is None:
        raise NotApplicableError("needs the sample time: give --sample-time (e.g. '0.1 s'), or a spec's sample_time")
    loop = target.sampled()
    num, den = loop.pulse()
    analysis = w_plane(num, den, target.sample_time, list(frequencies) or None)
    g, gw = analysis.sampled, analysis.transformed
    half = _fmt(g.dt / 2)
    table = TextTable(
        f"Bode data of G(w) at w = j nu, nu = (2/T) tan(omega T/2); Nyquist frequency pi/T = "
        f"{_fmt(math.pi / g.dt)} rad/s",
        ("omega [rad/s]", "nu [rad/s]", "|G|", "|G| [dB]", "phase [deg]"),
        tuple(
            tuple(_fmt(v) for v in (p.omega, p.nu, p.magnitude, p.magnitude_db, p.phase_deg)) for p in analysis.points
        ),
    )
    blocks = (
        TextLine(f"G(z) = {g.text()}  (T = {_fmt(g.dt)} s; {loop.description})"),
        TextLine(f"G(w) = {gw.text()}  with z = (1 + {half} w)/(1 - {half} w)"),
        table,
    )
    return ToolboxSection("w_plane", {"loop": loop.description, **analysis.as_dict()}, blocks)


def factors_section(plant: Plant, label: str) -> ToolboxSection:
    """The open-loop characteristic polynomial ``det(sI - A)`` of ``plant``, factored, with a Routh array each."""
    factors = open_loop_factors(plant)
    stable = all(f.routh.is_stable for f in factors)
    table = TextTable(
        f"{label}: det(sI - A) of {plant.name} ({plant.nstates} states), factored by decoupled blocks",
        ("states", "factor", "coefficients > 0", "Routh first column", "verdict"),
        tuple(
            (
                ", ".join(str(i) for i in f.states),
                _poly(f.coefficients.tolist(), "s"),
                "yes" if f.positive_coefficients else "no",
                ", ".join(_fmt(float(v)) for v in f.routh.first_column),
                "stable" if f.routh.is_stable else f"UNSTABLE ({f.routh.sign_changes} in the RHP)",
            )
            for f in factors
        ),
    )
    if stable:
        verdict = TextLine(
            "the plant is open-loop stable: every factor is Hurwitz (for degree <= 2, positive coefficients suffice)"
        )
    else:
        verdict = TextLine("the plant is open-loop UNSTABLE", alarm=True)
    data = {
        "plant": plant.name,
        "states": plant.nstates,
        "open_loop_factors": [
            {
                "states": list(f.states),
                "polynomial": _poly(f.coefficients.tolist(), "s"),
                "from_entries": f.from_entries,
                "positive_coefficients": f.positive_coefficients,
                **f.routh.as_dict(),
            }
            for f in factors
        ],
        "stable": stable,
    }
    return ToolboxSection("routh", data, (table, verdict))
