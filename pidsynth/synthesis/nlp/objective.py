"""The objective: the NLP's CasADi expression, and the verifier's measurement.

Errors are normalized per output by that loop's reference step size. In the
NLP each integral is the sum over the horizon's samples times the step, and
IAE and ITAE use a smoothed absolute value, ``sqrt(e^2 + d^2) - d``, so the
objective has a gradient at e = 0 (it lies below ``|e|`` by less than ``d`` per
sample). ``d`` is ``ABS_SMOOTHING`` times the scenario's error scale, 1 unless
given: a reference step's error starts at the full step. A load or disturbance
step's errors (normalized like every error: by the loop's reference step, or 1
without one) can be a thousandth of 1 or less (a lag-dominated plant
under a high-gain PID), where a fixed ``d`` smooths them quadratically and the
NLP no longer sees what an oscillating tail adds to the exact IAE; the
synthesis then solves again with the optimum's own error scale. The verifier
integrates its own, finer responses by the trapezoidal rule, with the exact
``|e|``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pidsynth.errors import SolverError
from pidsynth.problem import ObjectiveKind, Problem
from pidsynth.synthesis.nlp.scaling import GainScaling
from pidsynth.synthesis.nlp.symbolic_loop import SymbolicLoop

ABS_SMOOTHING = 1e-4  # d of the smoothed |e| at error scale 1, e normalized by the step size


def objective_expression(
    sym: SymbolicLoop,
    problem: Problem,
    scaling: GainScaling,
    u_scale: np.ndarray,
    error_scale: Mapping[str, float] | None = None,
) -> Any:
    """The spec's objective over every scenario (weighted), as an expression of ``sym``.

    Parameters
    ----------
    sym
        The symbolic closed loop (responses ``y``, ``u`` and targets per scenario).
    problem
        Its objective kind, scenario weights and effort weight.
    scaling
        The gain variables: ``max_integral_gain`` maximizes the sum of the
        log-scaled integral gains.
    u_scale
        Per plant input, the scale of the effort term (see ``input_scales``).
    error_scale
        Per scenario name, the scale of its normalized errors: the smoothing of ``|e|`` is
        ``ABS_SMOOTHING`` times it (1 for a scenario not named).

    Returns
    -------
    casadi.SX
        A scalar to minimize.
    """
    import casadi as ca

    kind = problem.objective.kind
    if kind is ObjectiveKind.MAX_INTEGRAL_GAIN:
        terms = [-sym.theta[k] for k, (_, name, _, _) in enumerate(scaling.entries) if name == "ki"]
        if not terms:
            raise SolverError("objective max_integral_gain needs at least one loop with integral action (pi or pid)")
        return ca.sum1(ca.vertcat(*terms))
    total = 0.0
    t = np.arange(sym.samples) * sym.step
    for sc in problem.scenarios:
        weight = problem.objective.weights.get(sc.name, 1.0)
        if weight == 0:
            continue
        y = sym.y[sc.name]
        d = ABS_SMOOTHING * (error_scale or {}).get(sc.name, 1.0)
        if kind is not ObjectiveKind.EFFORT:
            for j, lp in enumerate(problem.loops):
                scale = problem.reference_size(j)
                e = (y[lp.output, :].T - sym.target[sc.name][lp.output]) / scale
                if kind is ObjectiveKind.IAE:
                    term = ca.sqrt(e**2 + d**2) - d
                elif kind is ObjectiveKind.ITAE:
                    term = ca.DM(t) * (ca.sqrt(e**2 + d**2) - d)
                elif kind is ObjectiveKind.ISE:
                    term = e**2
                else:
                    term = ca.DM(t) * e**2
                total = total + weight * ca.sum1(term) * sym.step
        effort = problem.objective.effort_weight if kind is not ObjectiveKind.EFFORT else 1.0
        if effort:
            u = sym.u[sc.name]
            for lp in problem.loops:
                un = u[lp.input, :].T / u_scale[lp.input]
                total = total + weight * effort * ca.sum1(un**2) * sym.step
    return total
