"""What a synthesis returns: the verified design, the solver's report, the classical baselines."""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field

from pidsynth.constraints.base import Evaluation
from pidsynth.controller.discretize import Recurrence
from pidsynth.controller.gains import PIDGains
from pidsynth.problem import Problem
from pidsynth.synthesis.starts import StartPoint
from pidsynth.verification.robust import RobustReport, verify_gains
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

    @property
    def met(self) -> bool:
        return self.status is SynthesisStatus.MET

    def recurrences(self) -> tuple[Recurrence, ...]:
        """The exported recurrence of each loop (at the simulation step for a continuous design)."""
        return design_recurrences(self.problem, list(self.gains), self.problem.step)


def verify_baselines(problem: Problem, starts: list[StartPoint]) -> list[Baseline]:
    """Every classical rule's controller, verified like an optimum."""
    return [Baseline(st.name, st.gains, verify_gains(problem, list(st.gains))[0], st.notes, st.source) for st in starts]
