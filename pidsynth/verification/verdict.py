"""Verdicts: a design's verified requirement table and objective, and how designs are ranked."""

from __future__ import annotations

import math
from dataclasses import dataclass

from pidsynth.constraints.base import (
    Evaluation,
    RequirementResult,
    Response,
    evaluate_requirements,
)
from pidsynth.constraints.frequency_domain import FrequencyRequirement, Stability
from pidsynth.controller.gains import PIDGains
from pidsynth.problem import Problem
from pidsynth.verification.objective import verified_objective
from pidsynth.verification.simulate import evaluate_design

__all__ = ["Verdict", "discrepancies", "verdict_rank", "verify_single_model"]


@dataclass(frozen=True)
class Verdict:
    """A design's verified requirement table and objective."""

    requirements: tuple[RequirementResult, ...]
    objective: float
    stable: bool

    @property
    def met(self) -> bool:
        return all(r.met for r in self.requirements if r.hard)

    @property
    def total_violation(self) -> float:
        total = 0.0
        for r in self.requirements:
            if not r.met:
                scale = max(abs(r.limit), 1e-12)
                total += min(-r.margin / scale, 1e6) if math.isfinite(r.margin) else 1e6
        return total

    def failed(self) -> list[RequirementResult]:
        return [r for r in self.requirements if not r.met]


def verdict_rank(verdict: Verdict) -> tuple:
    """Sort key of verified designs, best first: stable, all met, smallest violation, lowest objective."""
    return (not verdict.stable, not verdict.met, verdict.total_violation if not verdict.met else 0.0, verdict.objective)


def verify_single_model(
    problem: Problem,
    gains: list[PIDGains],
    claimed: Evaluation | None = None,
    responses: dict[str, Response] | None = None,
) -> tuple[Verdict, Evaluation]:
    """Verified requirement table and objective of one gain set on ``problem.plant`` alone.

    ``responses``: the design's simulated responses when already at hand (see
    :func:`~pidsynth.verification.simulate.simulate_designs`).
    """
    ev = evaluate_design(problem, gains, responses)
    requirements = list(problem.requirements)
    if not any(isinstance(r, Stability) for r in requirements):
        requirements.append(Stability(0.0))  # closed-loop stability is always checked
    results = evaluate_requirements(requirements, ev, claimed, tolerance=problem.verification.tolerance * 1e-3)
    stable = all(r.met for r in results if r.name == "stability")
    objective = verified_objective(problem, ev, gains) if stable else math.inf
    return Verdict(tuple(results), objective, stable), ev


def discrepancies(problem: Problem, verdict: Verdict) -> tuple[str, ...]:
    """Where the solver's claim and the verified value disagree beyond the verification tolerance."""
    tol = problem.verification.tolerance
    out = []
    for r in verdict.requirements:
        if r.claimed is None or not math.isfinite(r.claimed) or not math.isfinite(r.measured):
            continue
        # a margin's claim is a lower bound from the solver's disk condition: only a verified value below it disagrees
        kind = r.requirement.kind
        is_margin = isinstance(r.requirement, FrequencyRequirement) and kind in ("gain_margin", "phase_margin")
        if is_margin and r.measured >= r.claimed * (1 - max(tol, 1e-3)):
            continue
        scale = max(abs(r.limit), abs(r.measured), 1e-12)
        if abs(r.claimed - r.measured) / scale > max(tol, 1e-3) * 10:
            where = f"{r.loop}" + (f", {r.scenario}" if r.scenario else "")
            out.append(f"{r.name} ({where}): solver claimed {r.claimed:.6g}, verified {r.measured:.6g}")
    return tuple(out)
