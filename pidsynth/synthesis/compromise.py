"""The best compromise of requirements that cannot all be met: when to look for it, its NLP and its ranking.

When no start's optimum meets every hard requirement and some stable one misses a limit that may move
(a time-domain limit: :attr:`~pidsynth.constraints.base.Requirement.relaxable`), the compromise NLP
makes each such limit a variable and minimizes how far the limits move, each as a weighted fraction of
its :meth:`~pidsynth.constraints.base.Requirement.relaxation_scale`, every other requirement kept by the
exact penalty (see :class:`~pidsynth.synthesis.nlp.solver.SynthesisNLP`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

from pidsynth.problem import Problem
from pidsynth.synthesis.nlp.solver import SynthesisNLP
from pidsynth.synthesis.starts import StartPoint
from pidsynth.verification.verdict import Verdict

__all__ = ["UNBOUNDED_MISS", "compromise_nlp", "compromise_rank", "misses_relaxable", "needs_compromise"]

#: the fraction of its scale that a miss without bound (a response that never settles) counts as
UNBOUNDED_MISS = 1e6


def misses_relaxable(verdict: Verdict) -> bool:
    """Whether a design is stable but misses a hard limit the compromise may move."""
    return verdict.stable and any(r.hard and r.requirement.relaxable for r in verdict.failed())


def needs_compromise(verdicts: Iterable[Verdict]) -> bool:
    """Whether no design meets every hard requirement and some stable one misses a relaxable limit."""
    verdicts = list(verdicts)
    if any(v.met and v.stable for v in verdicts):
        return False
    return any(misses_relaxable(v) for v in verdicts)


def compromise_nlp(problem: Problem, start: StartPoint, nlp: SynthesisNLP) -> SynthesisNLP:
    """The compromise NLP of ``problem``, its simulation handed on by the elastic ``nlp``."""
    return SynthesisNLP(problem, list(start.gains), compromise=True, reuse=nlp)


def compromise_rank(problem: Problem) -> Callable[[Verdict], tuple]:
    """The sort key of designs when the requirements conflict, best first.

    Stable; then the requirements that keep their limits (those that cannot
    move) met, or missed by the least total fraction of their limits; then the
    least weighted sum of the relaxable limits' misses, each a fraction of its
    :meth:`~pidsynth.constraints.base.Requirement.relaxation_scale` (what the
    compromise NLP minimizes); then the objective.
    """

    def fraction(miss: float, scale: float) -> float:
        return min(miss / max(scale, 1e-12), UNBOUNDED_MISS) if math.isfinite(miss) else UNBOUNDED_MISS

    def key(verdict: Verdict) -> tuple:
        kept, relaxed = 0.0, 0.0
        for r in verdict.failed():
            if not r.hard:
                continue
            req = r.requirement
            if req.relaxable:
                relaxed += req.weight * fraction(-r.margin, req.relaxation_scale(problem))
            else:
                kept += fraction(-r.margin, abs(r.limit))
        return (not verdict.stable, kept > 0, kept, relaxed, verdict.objective)

    return key
