"""Verification of one design on several plant models (robust synthesis).

A robust :class:`~pidsynth.problem.Problem` carries a
:class:`~pidsynth.problem.ModelSet`: the optimization models
besides the nominal plant and, optionally, Monte Carlo models sampled from
the same parameter ranges but not used in the optimization. Here every
requirement is verified on every optimization model with the ordinary
single-model verifier; the combined verdict keeps, per requirement instance,
the result of the model with the smallest margin (so the design is ``met``
only if it is met on every model) and names that model. The Monte Carlo
check verifies the same gains on the held-out models and reports their
count, the worst case per requirement instance and the fraction of models
that meet every hard requirement.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

from pidsynth.constraints.base import Evaluation, RequirementResult
from pidsynth.controller.gains import PIDGains
from pidsynth.problem import Problem, RobustObjective
from pidsynth.verification.blas import single_blas_thread
from pidsynth.verification.simulate import simulate_designs
from pidsynth.verification.verdict import Verdict, verify_single_model

__all__ = [
    "ModelVerdict",
    "MonteCarloReport",
    "RobustCheck",
    "RobustReport",
    "WorstCase",
    "combine_verdicts",
    "monte_carlo_check",
    "robust_report",
    "verify_designs",
    "verify_gains",
    "verify_models",
]


@dataclass(frozen=True)
class ModelVerdict:
    """The verified requirement table of one plant model."""

    label: str
    verdict: Verdict


@dataclass(frozen=True)
class WorstCase:
    """The worst result of one requirement instance over a set of models."""

    name: str
    loop: str | None
    scenario: str | None
    limit: float
    measured: float
    margin: float
    met: bool
    hard: bool
    model: str
    unit: str = ""
    measured_display: float | None = None
    limit_display: float | None = None


@dataclass(frozen=True)
class MonteCarloReport:
    """The design verified on models sampled from the parameter ranges, not used in the optimization.

    Attributes
    ----------
    count
        Number of sampled models.
    seed
        The sampling seed.
    met
        Number of models on which every hard requirement is met.
    worst
        Per requirement instance, the worst model and its value.
    failed_models
        Labels of the models that fail a hard requirement.
    """

    count: int
    seed: int | None
    met: int
    worst: tuple[WorstCase, ...]
    failed_models: tuple[str, ...] = ()

    @property
    def fraction_met(self) -> float:
        """Share of sampled models that meet every hard requirement (NaN for none)."""
        return self.met / self.count if self.count else math.nan


@dataclass(frozen=True)
class RobustReport:
    """Requirements on every optimization model, and the Monte Carlo check.

    Attributes
    ----------
    objective
        ``"worst"`` or ``"mean"``: how the model objectives were combined.
    models
        The verified table of each optimization model, the nominal first.
    worst_models
        For each row of the combined verdict (``SynthesisResult.verdict``), the
        label of the model whose result it is (the one with the smallest margin).
    monte_carlo
        The Monte Carlo check, or None when the spec asks for none.
    """

    objective: str
    models: tuple[ModelVerdict, ...]
    worst_models: tuple[str, ...]
    monte_carlo: MonteCarloReport | None = None

    @property
    def met_on_all(self) -> bool:
        """Whether every hard requirement is met on every optimization model."""
        return all(m.verdict.met for m in self.models)


@dataclass(frozen=True)
class RobustCheck:
    """What :func:`verify_models` returns: the combined verdict, the nominal evaluation, per-model tables."""

    verdict: Verdict
    evaluation: Evaluation
    models: tuple[ModelVerdict, ...]
    worst_models: tuple[str, ...]


def _severity(r: RequirementResult) -> tuple[bool, float]:
    """Sort key, worst first: failed before met, then by margin relative to the limit."""
    margin = r.margin if math.isfinite(r.margin) else (-math.inf if r.margin < 0 or math.isnan(r.margin) else math.inf)
    return (r.met, margin / max(abs(r.limit), 1e-12))


def combine_verdicts(
    verdicts: Sequence[Verdict], labels: Sequence[str], objective: RobustObjective | str = RobustObjective.WORST
) -> tuple[Verdict, tuple[str, ...]]:
    """One verdict from the verdicts of several models of the same problem.

    Each row is the worst model's result of that requirement instance (its
    ``detail`` names the model); the objective is the worst or the mean of the
    model objectives; the design is stable only if stable on every model.

    Returns
    -------
    tuple
        The combined :class:`~pidsynth.synthesis.synthesize.Verdict` and, per
        row, the label of the worst model.
    """
    if not verdicts or len(verdicts) != len(labels):
        raise ValueError(f"expected one label per verdict, found {len(verdicts)} verdicts and {len(labels)} labels")
    rows = len(verdicts[0].requirements)
    if any(len(v.requirements) != rows for v in verdicts):
        raise ValueError("the verdicts to combine must come from the same requirements (equal row counts)")
    combined, worst = [], []
    for k in range(rows):
        candidates = [(v.requirements[k], label) for v, label in zip(verdicts, labels)]
        result, label = min(candidates, key=lambda item: _severity(item[0]))
        if len(verdicts) > 1:
            note = f"worst model {label}"
            result = replace(result, detail=f"{result.detail}; {note}" if result.detail else note)
        combined.append(result)
        worst.append(label)
    objectives = [v.objective for v in verdicts]
    if RobustObjective(objective) is RobustObjective.MEAN:
        value = sum(objectives) / len(objectives)
    else:
        value = max(objectives)
    return Verdict(tuple(combined), value, all(v.stable for v in verdicts)), tuple(worst)


def verify_models(
    problem: Problem, gains: list[PIDGains], claimed: Evaluation | Sequence[Evaluation | None] | None = None
) -> RobustCheck:
    """Verify ``gains`` on every optimization model of ``problem`` (see the module docstring).

    ``claimed`` is the solver's view per model (a sequence aligned with
    ``problem.models``) or of the nominal model only.
    """
    claims: list[Evaluation | None]
    if claimed is None or isinstance(claimed, Evaluation):
        claims = [claimed] + [None] * (len(problem.models) - 1)
    else:
        claims = list(claimed) + [None] * (len(problem.models) - len(claimed))
    verdicts: list[Verdict] = []
    nominal: Evaluation | None = None  # the nominal model's evaluation (the first model's)
    for k, plant in enumerate(problem.models):
        verdict, ev = verify_single_model(problem.for_model(plant), gains, claims[k])
        verdicts.append(verdict)
        if nominal is None:
            nominal = ev
    if nominal is None:
        raise ValueError("verify_models needs a problem with at least one plant model")
    labels = problem.model_labels
    objective = problem.robust.objective if problem.robust is not None else RobustObjective.WORST
    verdict, worst = combine_verdicts(verdicts, labels, objective)
    models = tuple(ModelVerdict(label, v) for label, v in zip(labels, verdicts))
    return RobustCheck(verdict, nominal, models, worst)


def _worst_cases(verdicts: Sequence[Verdict], labels: Sequence[str]) -> tuple[WorstCase, ...]:
    out = []
    for k in range(len(verdicts[0].requirements)):
        r, label = min(((v.requirements[k], lb) for v, lb in zip(verdicts, labels)), key=lambda it: _severity(it[0]))
        req = r.requirement
        out.append(
            WorstCase(
                r.name,
                r.loop,
                r.scenario,
                r.limit,
                r.measured,
                r.margin,
                r.met,
                r.hard,
                label,
                req.unit,
                req.to_display(r.measured),
                req.to_display(r.limit),
            )
        )
    return tuple(out)


def monte_carlo_check(problem: Problem, gains: list[PIDGains]) -> MonteCarloReport | None:
    """Verify ``gains`` on the problem's Monte Carlo models (None when it has none)."""
    if problem.robust is None or not problem.robust.monte_carlo:
        return None
    verdicts = [verify_single_model(problem.for_model(plant), gains)[0] for plant in problem.robust.monte_carlo]
    labels = problem.robust.monte_carlo_labels
    met = sum(v.met for v in verdicts)
    failed = tuple(label for label, v in zip(labels, verdicts) if not v.met)
    return MonteCarloReport(len(verdicts), problem.robust.monte_carlo_seed, met, _worst_cases(verdicts, labels), failed)


def robust_report(problem: Problem, gains: list[PIDGains], checked: RobustCheck | None = None) -> RobustReport | None:
    """The per-model tables and the Monte Carlo check of a design (None for a single-model problem)."""
    if problem.robust is None:
        return None
    checked = checked or verify_models(problem, gains)
    return RobustReport(
        problem.robust.objective.value, checked.models, checked.worst_models, monte_carlo_check(problem, gains)
    )


def verify_gains(
    problem: Problem, gains: list[PIDGains], claimed: Evaluation | Sequence[Evaluation | None] | None = None
) -> tuple[Verdict, Evaluation]:
    """Verified requirement table and objective of one gain set.

    On a robust problem every requirement is verified on every optimization
    model and each row is the worst model's (see :mod:`pidsynth.verification.robust`);
    the evaluation returned is the nominal model's. ``claimed`` is the
    solver's view, of the nominal model or one per model.
    """
    if problem.robust is not None:
        checked = verify_models(problem, gains, claimed)
        return checked.verdict, checked.evaluation
    if claimed is not None and not isinstance(claimed, Evaluation):
        claimed = claimed[0] if claimed else None
    return verify_single_model(problem, gains, claimed)


def verify_designs(problem: Problem, designs: Sequence[Sequence[PIDGains]]) -> list[tuple[Verdict, Evaluation]]:
    """:func:`verify_gains` of several designs (e.g. the classical baselines), simulated together.

    On a single-model problem the designs' closed loops are simulated at once
    (:func:`~pidsynth.verification.simulate.simulate_designs`), which saves the
    per-sample cost where long dead times make every loop a large sparse one;
    the verdicts are the same as one design at a time.
    """
    if problem.robust is not None or not designs:
        return [verify_gains(problem, list(g)) for g in designs]
    with single_blas_thread():
        responses = simulate_designs(problem, designs, oversample=problem.verification.oversample)
        return [verify_single_model(problem, list(g), None, r) for g, r in zip(designs, responses)]
