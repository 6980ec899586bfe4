"""What a synthesis returns: the verified design, the solver's report, the classical baselines."""

from __future__ import annotations

import enum
import html
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from pidsynth.constraints.base import Evaluation, RequirementResult
from pidsynth.controller.discretize import Recurrence
from pidsynth.controller.gains import PIDGains
from pidsynth.controller.transfer import LoopController
from pidsynth.errors import NotApplicableError, did_you_mean
from pidsynth.plots import figure_svg, step_responses
from pidsynth.problem import Problem
from pidsynth.synthesis.starts import StartPoint
from pidsynth.verification.nonlinear import NonlinearReport
from pidsynth.verification.robust import RobustReport, verify_designs
from pidsynth.verification.simulate import design_recurrences
from pidsynth.verification.verdict import Verdict

__all__ = ["Baseline", "Progress", "SolverReport", "SynthesisResult", "SynthesisStatus", "verify_baselines"]

#: receives one-line progress messages
Progress = Callable[[str], None]


class SynthesisStatus(enum.StrEnum):
    """The outcome of a synthesis, as ``result.json``'s ``status`` writes it."""

    MET = "met"
    NOT_MET = "not_met"
    SOLVER_FAILED = "solver_failed"
    TIME_LIMIT = "time_limit"

    @classmethod
    def from_verdict(cls, verdict: Verdict) -> SynthesisStatus:
        """``met`` or ``not_met`` for a stable design, ``solver_failed`` for an unstable one."""
        if not verdict.stable:
            return cls.SOLVER_FAILED
        return cls.MET if verdict.met else cls.NOT_MET


@dataclass(frozen=True)
class Baseline:
    """A classical rule's controller, verified like the optimum."""

    rule: str
    gains: tuple[PIDGains, ...]
    verdict: Verdict
    notes: tuple[str, ...] = ()
    source: str = ""


@dataclass(frozen=True)
class SolverReport:
    """How the optimizer ran."""

    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    start_point: str
    starts_tried: tuple[str, ...]
    history: tuple[tuple[int, float, float], ...]
    elastic: bool = False
    grid_rounds: int = 1
    conflicting: tuple[str, ...] = ()
    #: the design is the compromise of an infeasible spec: the relaxable limits in conflict were moved as
    #: little as possible (a weighted fraction of each), the other requirements kept
    compromise: bool = False


@dataclass(frozen=True)
class SynthesisResult:
    """The outcome of :func:`synthesize`.

    Attributes
    ----------
    status
        :class:`SynthesisStatus`: ``met`` (every hard requirement verified met),
        ``not_met`` (best compromise; see :attr:`verdict`), ``solver_failed``
        or ``time_limit``.
    gains
        One :class:`PIDGains` per loop (the verified design).
    verdict
        Verified requirements (with the solver's claims) and objective.
    baselines
        The classical rules, verified the same way.
    robust
        Robust synthesis: the requirements on every model and the Monte Carlo
        check (None for a single-model problem); :attr:`verdict` then holds,
        per requirement, the worst model's result.
    nonlinear
        A plant of kind ``model``: the design verified again on the nonlinear
        equations (:class:`~pidsynth.verification.nonlinear.NonlinearReport`),
        None for the other plant kinds. :attr:`status` is ``met`` only when
        every hard requirement holds on the linearization and on the nonlinear model.
    """

    problem: Problem = field(repr=False)
    status: SynthesisStatus
    gains: tuple[PIDGains, ...]
    verdict: Verdict
    solver: SolverReport
    baselines: tuple[Baseline, ...]
    discrepancies: tuple[str, ...] = ()
    evaluation: Evaluation | None = field(default=None, repr=False)
    robust: RobustReport | None = None
    nonlinear: NonlinearReport | None = None

    @property
    def met(self) -> bool:
        return self.status is SynthesisStatus.MET

    def recurrences(self) -> tuple[Recurrence, ...]:
        """The exported recurrence of each loop (at the simulation step for a continuous design)."""
        return design_recurrences(self.problem, list(self.gains), self.problem.step)

    def controller(self, name: str) -> LoopController:
        """One loop's designed controller: gains, structure, sample time and method, and ``to_control()``.

        Parameters
        ----------
        name
            The loop's name (``problem.loops[i].name``, as in the spec).

        Returns
        -------
        LoopController
            Frozen; :meth:`LoopController.to_control() <pidsynth.LoopController.to_control>`
            gives the python-control transfer function of its feedback path ``C_y``
            (from ``-y`` to ``u``), ``to_control("r")`` the reference path.

        Raises
        ------
        NotApplicableError
            A ``ValueError``: no loop of that name (the message suggests the nearest one).
        """
        names = [lp.name for lp in self.problem.loops]
        if name not in names:
            hint = did_you_mean(str(name), names) or f"; the loops are {', '.join(names)}"
            raise NotApplicableError(f"no loop named {name!r} in this design{hint}")
        i = names.index(name)
        sampled = self.problem.dt is not None
        return LoopController(
            name=name,
            gains=self.gains[i],
            structure=self.problem.loops[i].structure,
            sample_time=self.problem.dt,
            method=self.problem.method if sampled else None,
            prewarp=self.problem.prewarp if sampled else None,
        )

    def _repr_html_(self) -> str:
        """A compact, self-contained HTML view for Jupyter: verdict, gains per loop, the step responses.

        The figure is inline SVG and the styles are inline attributes: the
        notebook makes no request to show it. matplotlib is imported here (by
        :mod:`pidsynth.plots`), not when pidsynth is.
        """
        problem = self.problem
        nonlinear_met = self.nonlinear is None or self.nonlinear.met
        met = self.verdict.met and self.verdict.stable and nonlinear_met
        colour = "#1a7f37" if met else "#b42318"
        headline = f'<span style="color: {colour}; font-weight: bold">{"met" if met else "not met"}</span>'
        if self.status.value not in ("met", "not_met"):
            headline += f" (status {html.escape(self.status.value)})"
        if not self.verdict.stable:
            headline += ": the closed loop is unstable"
        objective = self.verdict.objective
        parts = [
            '<div class="pidsynth-result" style="font-family: sans-serif; font-size: 13px; line-height: 1.4">',
            f"<div><b>{html.escape(problem.name)}</b>: requirements {headline}"
            + (f"; objective {objective:.6g}" if math.isfinite(objective) else "")
            + "</div>",
        ]
        if self.robust is not None:
            models = len(self.robust.models)
            on_all = "met on all" if self.robust.met_on_all else "not met on all"
            parts.append(f"<div>robust: {on_all} {models} models (each requirement: its worst model)</div>")
        if self.nonlinear is not None:
            on_model = "met" if nonlinear_met else "not met"
            parts.append(f"<div>nonlinear model: {on_model} (the time-domain requirements simulated again)</div>")
        failed = self.verdict.failed()
        if failed:
            label = "failing requirements" if any(r.hard for r in failed) else "soft requirements not met"
            parts.append(f'<div>{label}:</div><ul style="margin: 0.2em 0">')
            parts.extend(f"<li>{html.escape(_failure_line(r))}</li>" for r in failed)
            parts.append("</ul>")
        parts.append(_gains_table(self))
        if problem.dt is not None:
            prewarp = f", pre-warped at {problem.prewarp:g} rad/s" if problem.prewarp else ""
            timing = f"sampled every {problem.dt:g} s ({problem.method.value}{prewarp})"
        else:
            timing = "continuous-time design"
        parts.append(f'<div style="color: #555">{timing}; gains in the parallel form, plant units</div>')
        parts.append(_step_figure(self))
        parts.append("</div>")
        return "\n".join(parts)


def _cell(value: float) -> str:
    return f"{value:.6g}"


def _failure_line(r: RequirementResult) -> str:
    """``overshoot (x, step-x): 7.2 %, limit <= 5 % (soft)``."""
    req = r.requirement
    where = ", ".join(v for v in (r.loop, r.scenario) if v)
    measured = req.to_display(r.measured)
    value = f"{measured:.4g} {req.unit}".strip() if measured is not None else "-"
    soft = "" if r.hard else " (soft)"
    return f"{r.name}" + (f" ({where})" if where else "") + f": {value}, limit {req.describe_limit()}{soft}"


def _gains_table(result: SynthesisResult) -> str:
    cell = 'style="padding: 0.1em 0.7em; text-align: right; border-bottom: 1px solid #ddd"'
    head = 'style="padding: 0.1em 0.7em; text-align: right; border-bottom: 1px solid #888"'
    columns = ("loop", "structure", "kp", "ki", "kd", "tf [s]", "b", "c")
    rows = ['<table style="border-collapse: collapse; margin: 0.4em 0">', "<thead><tr>"]
    rows.extend(f"<th {head}>{c}</th>" for c in columns)
    rows.append("</tr></thead><tbody>")
    for lp, g in zip(result.problem.loops, result.gains):
        values = (g.kp, g.ki, g.kd, g.tf, g.b, g.c)
        rows.append(
            f"<tr><td {cell}>{html.escape(lp.name)}</td><td {cell}>{lp.structure.value.upper()}</td>"
            + "".join(f"<td {cell}>{_cell(v)}</td>" for v in values)
            + "</tr>"
        )
    rows.append("</tbody></table>")
    return "".join(rows)


def _step_figure(result: SynthesisResult) -> str:
    """The optimum's step responses as inline SVG, or a line saying why there is no figure.

    :mod:`pidsynth.plots` sits below this layer (it needs the evaluation and the problem only)
    and imports matplotlib inside its functions, so matplotlib loads when a notebook shows a
    result, not with pidsynth.
    """
    try:
        fig = step_responses(result)
        return figure_svg(fig, title=f"{result.problem.name}: verified step responses")
    except (ImportError, ValueError, RuntimeError) as exc:
        # a view must not fail: the verdict and the gains above stand without the figure
        return f'<div style="color: #555">(no figure: {html.escape(str(exc))})</div>'


def verify_baselines(problem: Problem, starts: list[StartPoint]) -> list[Baseline]:
    """Every classical rule's controller, verified like an optimum."""
    checked = verify_designs(problem, [list(st.gains) for st in starts])
    return [Baseline(st.name, st.gains, verdict, st.notes, st.source) for st, (verdict, _) in zip(starts, checked)]
