"""The objective measured on the verifier's fine-grid responses (the number reports and rankings use)."""

from __future__ import annotations

import math

import numpy as np

from pidsynth.constraints.base import Evaluation
from pidsynth.constraints.time_domain import input_scales
from pidsynth.controller.gains import PIDGains
from pidsynth.problem import ObjectiveKind, Problem

__all__ = ["verified_objective"]


def verified_objective(problem: Problem, ev: Evaluation, gains: list[PIDGains]) -> float:
    """The objective from the verifier's fine-grid responses (trapezoidal integrals)."""
    kind = problem.objective.kind
    if kind is ObjectiveKind.MAX_INTEGRAL_GAIN:
        return -sum(math.log(abs(g.ki)) for g in gains if g.ki)
    u_scale = input_scales(problem)
    total = 0.0
    for sc in problem.scenarios:
        weight = problem.objective.weights.get(sc.name, 1.0)
        resp = ev.responses[sc.name]
        t = resp.t
        if kind is not ObjectiveKind.EFFORT:
            for j, lp in enumerate(problem.loops):
                e = (resp.y[lp.output] - resp.target[lp.output]) / problem.reference_size(j)
                integrand = {
                    ObjectiveKind.IAE: np.abs(e),
                    ObjectiveKind.ITAE: t * np.abs(e),
                    ObjectiveKind.ISE: e**2,
                    ObjectiveKind.ITSE: t * e**2,
                }[kind]
                total += weight * float(np.trapezoid(integrand, t))
        effort = problem.objective.effort_weight if kind is not ObjectiveKind.EFFORT else 1.0
        if effort:
            for lp in problem.loops:
                total += weight * effort * float(np.trapezoid((resp.u[lp.input] / u_scale[lp.input]) ** 2, t))
    return total
