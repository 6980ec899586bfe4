"""Figures of a synthesis result, as matplotlib ``Figure`` objects for notebooks and scripts.

Every function draws the *verified* evaluation that the result carries
(:attr:`SynthesisResult.evaluation <pidsynth.SynthesisResult.evaluation>`: the
fine-grid closed-loop responses, the dense frequency grid, the loop gains with
the other loops closed), so a figure shows the numbers the verdict was measured
on, not the solver's samples. A result without one (rebuilt by hand) is
evaluated again by the independent verifier.

The figures are built on :class:`matplotlib.figure.Figure` directly: no
``pyplot``, no global state, no ``plt.show()``. Show one in Jupyter as a cell's
value (inline backend), or write it with ``fig.savefig("step.png")``;
:func:`figure_svg` gives the inline SVG text that ``SynthesisResult._repr_html_``
embeds. matplotlib is imported inside the functions only: importing pidsynth
does not load it.

This module sits below :mod:`pidsynth.synthesis` in the layers (it needs the
result's evaluation and problem only, and refers to
:class:`~pidsynth.SynthesisResult` for annotations alone), so that a result's
HTML view draws its figure with the same code as :func:`step_responses`.
"""

from __future__ import annotations

import io
import math
import re
from typing import TYPE_CHECKING

import numpy as np

from pidsynth.analysis.margins import LoopResponse, Margins, stability_margins
from pidsynth.constraints.base import Evaluation
from pidsynth.constraints.frequency_domain import ComplementarySensitivityPeak, SensitivityPeak
from pidsynth.errors import NotApplicableError, did_you_mean
from pidsynth.problem import Problem
from pidsynth.verification.simulate import evaluate_design

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from pidsynth.synthesis.result import SynthesisResult

__all__ = ["bode", "figure_svg", "sensitivities", "step_responses"]

_LIMIT_COLOUR = "#b2182b"
_GUIDE = {"color": "0.55", "linewidth": 0.8, "linestyle": ":"}


# ---------------------------------------------------------------------- helpers
def _evaluation(result: SynthesisResult) -> Evaluation:
    """The verified evaluation of the result's gains (evaluated again when the result carries none)."""
    if result.evaluation is not None:
        return result.evaluation
    return evaluate_design(result.problem, list(result.gains))


def _new_figure(rows: int, cols: int, *, width: float, height: float, sharex: bool = True) -> tuple[Figure, np.ndarray]:
    """A figure of its own (no pyplot) and its axes as a 2-D array."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharex=sharex)
    return fig, axes


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _loop_indices(problem: Problem, loop: str | int | None) -> list[int]:
    """Every loop (None), or the one named (or numbered) ``loop``."""
    if loop is None:
        return list(range(len(problem.loops)))
    names = [lp.name for lp in problem.loops]
    if isinstance(loop, int) and not isinstance(loop, bool):
        if 0 <= loop < len(names):
            return [loop]
        raise NotApplicableError(f"loop index {loop} is out of range: the design has {len(names)} loops")
    if loop in names:
        return [names.index(loop)]
    hint = did_you_mean(str(loop), names) or f"; the loops are {', '.join(names)}"
    raise NotApplicableError(f"no loop named {loop!r} in this design{hint}")


def _scenario_names(problem: Problem, ev: Evaluation, scenario: str | None) -> list[str]:
    names = [sc.name for sc in problem.scenarios if sc.name in ev.responses]
    if scenario is None:
        return names
    if scenario in ev.responses:
        return [scenario]
    hint = did_you_mean(scenario, names) or f"; the scenarios are {', '.join(names)}"
    raise NotApplicableError(f"no scenario named {scenario!r} in this design{hint}")


def _log_frequency_axis(ax: Axes) -> None:
    ax.set_xscale("log")
    ax.grid(True, which="both", alpha=0.25)


def _margins(ev: Evaluation, loop: int) -> Margins | None:
    """The loop's margins, measured as the verifier measures them (exact loop gain, refined grid)."""
    loop_gain = ev.loop_gain
    if loop_gain is None:
        return None
    cached = ev.cache.get(("margins", loop))  # where the margin requirements left them, if they ran
    if isinstance(cached, Margins):
        return cached
    w = ev.omega
    response = LoopResponse(
        evaluate=lambda omega: loop_gain(loop, omega), dt=ev.dt, omega_range=(float(w[0]), float(w[-1]))
    )
    return stability_margins(response, points=max(2000, w.size))


def _loop_gain(ev: Evaluation, loop: int) -> np.ndarray:
    if ev.loop_gain is not None:
        return np.asarray(ev.loop_gain(loop, ev.omega))
    # without the callable, the loop gain follows from the sensitivity on the grid: L = 1/S - 1
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(1.0 / ev.sensitivity[loop] - 1.0)


def _db(values: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.asarray(20.0 * np.log10(np.abs(values)))


def _phase_limits(ax: Axes, phase: np.ndarray) -> None:
    """Degrees on multiples of 90; a phase that dead time spins far down is cut at -540 deg.

    Below -540 deg the loop gain is small (the margins lie above); drawn in
    full, thousands of degrees would flatten the crossover region to a line.
    """
    from matplotlib.ticker import MultipleLocator

    finite = phase[np.isfinite(phase)]
    if not finite.size:
        return
    top = 90.0 * math.ceil(float(finite.max()) / 90.0 + 0.01)
    bottom = max(90.0 * math.floor(float(finite.min()) / 90.0 - 0.01), -540.0)
    bottom = min(bottom, -180.0 - 45.0)  # keep the -180 line and a phase margin segment on the axes
    ax.set_ylim(bottom, top)
    ax.yaxis.set_major_locator(MultipleLocator(90.0 if top - bottom <= 720.0 else 180.0))


def _finite(value: float) -> bool:
    return math.isfinite(value) and not math.isnan(value)


# ---------------------------------------------------------------------- step responses
def step_responses(result: SynthesisResult, scenario: str | None = None) -> Figure:
    """The verified closed-loop step responses: outputs and actuator commands of each scenario.

    Parameters
    ----------
    result
        A synthesis result (its verified evaluation is drawn).
    scenario
        One scenario's name; None draws every scenario.

    Returns
    -------
    matplotlib.figure.Figure
        One row per scenario, two axes per row. Left: every plant output (one
        line each, output units) and a dashed line at each non-zero target.
        Right: the command of each loop's plant input (one line per loop); a
        sampled design's commands are held between the samples, as simulated.

    Raises
    ------
    NotApplicableError
        For a scenario name the design does not have (with a did-you-mean).
    """
    problem = result.problem
    ev = _evaluation(result)
    names = _scenario_names(problem, ev, scenario)
    plant = problem.plant
    fig, axes = _new_figure(len(names), 2, width=9.0, height=2.4 * len(names) + 0.5)
    for row, name in enumerate(names):
        response = ev.responses[name]
        ax_y, ax_u = axes[row, 0], axes[row, 1]
        for k, (out, unit) in enumerate(zip(plant.output_names, plant.output_units)):
            ax_y.plot(response.t, response.y[k], linewidth=1.4, label=_label(out, unit))
        for k, target in enumerate(response.target):
            if target != 0:
                ax_y.axhline(
                    float(target), color="0.35", linestyle="--", linewidth=0.9, label=f"target {plant.output_names[k]}"
                )
        for lp in problem.loops:
            label = _label(plant.input_names[lp.input], plant.input_units[lp.input])
            ax_u.plot(response.t, response.u[lp.input], linewidth=1.2, label=label)
        ax_y.set_title(f"{name}: outputs", fontsize=10)
        ax_u.set_title(f"{name}: actuator commands", fontsize=10)
        for ax in (ax_y, ax_u):
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    return fig


# ---------------------------------------------------------------------- loop gains
def bode(result: SynthesisResult, loop: str | int | None = None) -> Figure:
    """Bode plot of each loop gain ``L_i`` (the other loops closed), with the gain and phase margins marked.

    Parameters
    ----------
    result
        A synthesis result.
    loop
        A loop's name (or index); None draws every loop.

    Returns
    -------
    matplotlib.figure.Figure
        One column per loop. Top: ``|L_i|`` in dB, the 0 dB line, and the gain
        margin as a vertical segment at the phase crossover (when finite).
        Bottom: the phase of ``L_i`` in degrees, the −180° line, and the phase
        margin as a vertical segment at the gain crossover (when finite). The
        margins are measured as the verifier measures them; each column's title
        gives them. A sampled design's grid ends at the Nyquist frequency.

    Raises
    ------
    NotApplicableError
        For a loop the design does not have (with a did-you-mean).
    """
    problem = result.problem
    ev = _evaluation(result)
    loops = _loop_indices(problem, loop)
    w = ev.omega
    fig, axes = _new_figure(2, len(loops), width=max(4.5 * len(loops), 6.0), height=5.0)
    for col, i in enumerate(loops):
        ax_mag, ax_phase = axes[0, col], axes[1, col]
        L = _loop_gain(ev, i)
        margins = _margins(ev, i)
        phase = np.degrees(np.unwrap(np.angle(L)))
        if margins is not None and _finite(margins.pm) and _finite(margins.wcp):
            # the curve passes -180 + PM at the gain crossover: pick that branch of the phase
            at_crossover = float(np.interp(math.log(margins.wcp), np.log(w), phase))
            phase = phase + 360.0 * round((-180.0 + margins.pm - at_crossover) / 360.0)
        elif phase.size:
            phase = phase - 360.0 * math.floor(phase[0] / 360.0 + 1.0)  # start in (-360, 0]
        ax_mag.plot(w, _db(L), linewidth=1.4, label="|L|")
        ax_mag.axhline(0.0, **_GUIDE)
        ax_phase.plot(w, phase, linewidth=1.4, label="arg L")
        ax_phase.axhline(-180.0, **_GUIDE)
        _phase_limits(ax_phase, phase)
        title = problem.loops[i].name
        if margins is not None:
            parts = []
            if _finite(margins.gm_db) and _finite(margins.wcg):
                ax_mag.plot([margins.wcg, margins.wcg], [-margins.gm_db, 0.0], color=_LIMIT_COLOUR, linewidth=1.6)
                parts.append(f"GM {margins.gm_db:.3g} dB at {margins.wcg:.3g} rad/s")
            if _finite(margins.pm) and _finite(margins.wcp):
                ax_phase.plot(
                    [margins.wcp, margins.wcp], [-180.0, -180.0 + margins.pm], color=_LIMIT_COLOUR, linewidth=1.6
                )
                parts.append(f"PM {margins.pm:.3g}° at {margins.wcp:.3g} rad/s")
            if parts:
                title += "\n" + ", ".join(parts)
        ax_mag.set_title(title, fontsize=9)
        ax_mag.set_ylabel("|L| [dB]")
        ax_phase.set_ylabel("arg L [deg]")
        ax_phase.set_xlabel("ω [rad/s]")
        for ax in (ax_mag, ax_phase):
            _log_frequency_axis(ax)
    return fig


def sensitivities(result: SynthesisResult) -> Figure:
    """``|S_i|`` and ``|T_i|`` of each loop (the other loops closed), in dB, with their peak limits.

    Parameters
    ----------
    result
        A synthesis result.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per loop (one row each): ``|S_i| = |1/(1 + L_i)|`` and
        ``|T_i| = |L_i/(1 + L_i)|`` (two lines, their peaks Ms and Mt in the
        legend), and a dashed line at each ``ms`` or ``mt`` limit that applies
        to the loop.
    """
    problem = result.problem
    ev = _evaluation(result)
    w = ev.omega
    n = len(problem.loops)
    fig, axes = _new_figure(n, 1, width=7.0, height=2.6 * n + 0.4)
    for i, lp in enumerate(problem.loops):
        ax = axes[i, 0]
        S = np.asarray(ev.sensitivity[i])
        T = 1.0 - S
        margins = _margins(ev, i)
        if margins is not None:
            ms, mt = margins.ms, margins.mt
        else:
            ms, mt = float(np.nanmax(np.abs(S))), float(np.nanmax(np.abs(T)))
        ax.plot(w, _db(S), linewidth=1.4, label=f"|S| (Ms {ms:.3g})")
        ax.plot(w, _db(T), linewidth=1.4, label=f"|T| (Mt {mt:.3g})")
        for req in problem.requirements:
            if isinstance(req, SensitivityPeak | ComplementarySensitivityPeak) and i in req.loop_indices(problem):
                ax.axhline(
                    20.0 * math.log10(req.limit),
                    color=_LIMIT_COLOUR,
                    linestyle="--",
                    linewidth=0.9,
                    label=f"{req.kind} limit {req.limit:.3g}",
                )
        ax.set_title(lp.name, fontsize=10)
        ax.set_ylabel("magnitude [dB]")
        _log_frequency_axis(ax)
        ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel("ω [rad/s]")
    return fig


# ---------------------------------------------------------------------- inline SVG
_BEFORE_SVG = re.compile(r"^.*?(?=<svg)", re.DOTALL)
_METADATA = re.compile(r"<metadata>.*?</metadata>\s*", re.DOTALL)
_XMLNS = re.compile(r'\s+xmlns(:\w+)?="[^"]*"')
_STYLE_ALL = re.compile(r"(<style[^>]*>)\s*\*\{")


def figure_svg(fig: Figure, *, title: str = "") -> str:
    """A figure as one self-contained ``<svg>`` element for an HTML page.

    Parameters
    ----------
    fig
        The figure.
    title
        An accessible title (``<title>`` and ``aria-label``).

    Returns
    -------
    str
        The SVG element: text as text (no embedded fonts), no XML prolog,
        DOCTYPE, metadata or namespace URL, so the page makes no request to
        show it. The HTML parser puts an inline ``<svg>`` in the SVG namespace
        by itself; ``xlink:href`` becomes SVG 2's ``href`` accordingly.
    """
    import html

    import matplotlib

    buf = io.StringIO()
    # a fixed hash salt makes the ids in the SVG (clip paths) the same on every run
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "pidsynth"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None, "Format": None, "Type": None})
    text = _BEFORE_SVG.sub("", buf.getvalue(), count=1)
    text = _METADATA.sub("", text)
    text = _XMLNS.sub("", text)
    text = text.replace("xlink:href=", "href=")
    # matplotlib's style sheet selects every element (`*{...}`); scoped to this figure it leaves the page alone
    text = _STYLE_ALL.sub(r"\1svg.pidsynth-figure *{", text, count=1)
    label = html.escape(title, quote=True)
    attributes = 'class="pidsynth-figure" role="img" style="max-width: 100%; height: auto"'
    if label:
        attributes += f' aria-label="{label}"'
    text = text.replace("<svg ", f"<svg {attributes} ", 1)
    if label:
        text = text.replace(">", f"><title>{label}</title>", 1)
    return text
