"""Dense-grid refinement: which solved start to solve again on a finer NLP grid, and at which frequencies.

The NLP holds the frequency requirements on its own grid; the verifier measures them on a dense one. A
candidate whose only failures lie between the NLP's grid points is solved again from its optimum with
frequencies added where the verified sensitivities peak and where each failed requirement is measured
(:func:`refinable`, :func:`peak_frequencies`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pidsynth.constraints.base import Evaluation, RequirementResult
from pidsynth.constraints.frequency_domain import FrequencyRequirement
from pidsynth.problem import Problem
from pidsynth.synthesis.nlp.solver import NLPSolution, SynthesisNLP
from pidsynth.synthesis.starts import StartPoint
from pidsynth.verification.verdict import Verdict

__all__ = ["Candidate", "frequency_failures", "peak_frequencies", "refinable"]


@dataclass(frozen=True)
class Candidate:
    """One solved start: its solution, its verified verdict and evaluation, and the NLP that solved it."""

    start: StartPoint
    solution: NLPSolution
    verdict: Verdict
    evaluation: Evaluation
    nlp: SynthesisNLP


def refinable(candidates: list[Candidate], best: Candidate, refined: set[int]) -> Candidate | None:
    """The candidate to solve again on a refined grid, or None.

    While no candidate meets every requirement: the best one, when some of its failures lie
    between grid points. Once one does: the lowest-objective candidate below its objective whose
    only failures lie between grid points (a near miss of a good start must not lose to a met but
    poorer design).
    """
    if not best.verdict.met:
        return best if id(best) not in refined and frequency_failures(best.verdict) else None
    pool = [
        c
        for c in candidates
        if id(c) not in refined
        and c.verdict.stable
        and c.verdict.objective < best.verdict.objective
        and c.verdict.failed()
        and len(frequency_failures(c.verdict)) == len(c.verdict.failed())
    ]
    return min(pool, key=lambda c: c.verdict.objective) if pool else None


def frequency_failures(verdict: Verdict) -> list[RequirementResult]:
    """Frequency requirements that fail on the dense grid although the NLP may hold them on its own.

    Per-loop ones count when the solver claimed them met on its grid; full-loop
    ones (MIMO, which the NLP's claim cannot measure) when the verifier says
    where the violation is, since the NLP's grid holds them only at its points.
    """
    out: list[RequirementResult] = []
    for r in verdict.failed():
        if isinstance(r.requirement, FrequencyRequirement) and r.claimed is not None:
            if r.requirement.violation(r.claimed) <= 1e-9 * max(1.0, abs(r.limit)):
                out.append(r)
        elif r.requirement.needs_mimo and r.claimed is None and r.frequency is not None:
            out.append(r)
    return out


def peak_frequencies(problem: Problem, ev: Evaluation, verdict: Verdict) -> np.ndarray:
    """Frequencies to add to the NLP grid.

    Where every loop's verified sensitivity peaks, where each failed per-loop
    frequency requirement is measured (a phase margin at its gain crossover, a
    gain margin at its phase crossover), and where each failed full-loop one peaks.
    """
    extra: list[float] = []
    for i in range(len(problem.loops)):
        mag = np.abs(ev.sensitivity[i])
        k = int(np.argmax(mag))
        lo, hi = max(k - 3, 0), min(k + 4, mag.size)
        extra.extend(ev.omega[lo:hi])
    names = [lp.name for lp in problem.loops]
    top = math.pi / problem.dt if problem.dt is not None else math.inf
    for r in verdict.failed():
        if r.requirement.needs_mimo and r.frequency is not None and math.isfinite(r.frequency):
            extra.extend(v for v in r.frequency * (1 + 1e-3 * np.arange(-3, 4)) if 0 < v < top)
            continue
        if not isinstance(r.requirement, FrequencyRequirement) or r.loop not in names:
            continue
        w = r.requirement.measured_frequency(ev, names.index(r.loop))
        if w is not None:
            extra.extend(v for v in w * (1 + 1e-3 * np.arange(-3, 4)) if v < top)
    return np.asarray(extra)
