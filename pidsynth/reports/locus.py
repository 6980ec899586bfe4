"""The root locus of one loop of a coupled design: its controller scaled, the other loops as designed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pidsynth.analysis.closedloop import discrete_closed_loop
from pidsynth.controller.gains import PIDGains
from pidsynth.problem import Problem
from pidsynth.verification.simulate import closed_loop_poles, design_recurrences

__all__ = ["loop_locus"]


def loop_locus(problem: Problem, gains: tuple[PIDGains, ...], loop: int, factors: np.ndarray) -> np.ndarray | None:
    """The full closed loop's poles with loop ``loop``'s whole controller scaled by each factor.

    Parameters
    ----------
    problem
        The problem (plant, pairing, sample time and discretization).
    gains
        The design, one :class:`PIDGains` per loop.
    loop
        The loop whose ``kp``, ``ki`` and ``kd`` are multiplied by each factor (its filter kept).
    factors
        The gain factors ``k`` (1: the design itself).

    Returns
    -------
    numpy.ndarray or None
        Shape ``(len(factors), n)``: the closed-loop poles at each factor (z-plane when sampled,
        s-plane otherwise), as :func:`~pidsynth.verification.simulate.closed_loop_poles` finds them;
        None when a factor gives no closed loop or the number of poles changes along the sweep.
    """
    # the sampled plant once for every point of the sweep (its ZOH is most of a closed-loop build)
    sampled = problem.plant.discretize(problem.dt) if problem.dt is not None else None
    branches = []
    for k in np.asarray(factors, dtype=float):
        g = gains[loop]
        changed = list(gains)
        changed[loop] = replace(g, kp=g.kp * k, ki=g.ki * k, kd=g.kd * k)
        try:
            if sampled is not None:
                z = discrete_closed_loop(sampled, design_recurrences(problem, changed), problem.pairing).poles()
            else:
                z, _ = closed_loop_poles(problem, changed)
        except (ValueError, RuntimeError, np.linalg.LinAlgError):
            return None
        branches.append(np.asarray(z))
    if not branches or len({b.size for b in branches}) != 1:
        return None
    return np.vstack(branches)
