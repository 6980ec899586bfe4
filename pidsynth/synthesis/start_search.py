"""The starts the NLP is solved from, beyond the classical rules themselves.

Each rule's gains made stable for the coupled loop (:func:`stabilized_starts`, in worker processes where
that pays), ranked by the NLP's own view of them (:func:`rank_starts`), detuned until they meet the
requirements on the NLP's grid (:func:`feasible_starts`), the best point of a coarse grid around the best
start of a single loop (:func:`grid_start`), and random perturbations (:func:`random_starts`).
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import TypeVar

import numpy as np

from pidsynth.controller.gains import PIDGains
from pidsynth.errors import SolverError
from pidsynth.problem import Problem
from pidsynth.synthesis.nlp.solver import SynthesisNLP
from pidsynth.synthesis.starts import StartPoint, instability, stabilize_start
from pidsynth.verification.simulate import POLES_OVERSAMPLE, closed_loop_poles, remember_poles
from pidsynth.workers import forked_map

__all__ = ["feasible_starts", "grid_start", "random_starts", "rank_starts", "stabilized_starts"]

T = TypeVar("T")

_DETUNE_FLOOR = 1e-3  # the smallest factor a start is detuned by to meet the requirements
_DETUNE_BISECTIONS = 12
#: the coarse grid start of a single loop: each free gain times 10^k for these k, around the best start
_GRID_DECADES = (-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0)
_GRID_DETUNED = 3  # the lowest-objective grid points that miss a requirement, detuned as starts
#: the starts left are stabilized or detuned in worker processes once the work has taken this long here (s)
_IN_WORKERS_AFTER = 0.05


def stabilized_starts(
    problem: Problem, starts: list[StartPoint], *, meanwhile: Callable[[], object] | None = None
) -> list[StartPoint]:
    """Every start that :func:`~pidsynth.synthesis.starts.stabilize_start` makes stable, in order.

    Once stabilizing has taken :data:`_IN_WORKERS_AFTER` (a long delay chain's eigenvalue problems,
    many loops), the starts left are stabilized side by side in worker processes, and the closed-loop
    poles found there for a start's own gains and for its stable gains are kept here as if found here
    (the baselines' verification asks for them again). ``meanwhile`` runs once in this process
    (beside the workers where there are any, else at the end).
    """
    results = _in_order_then_workers(problem, [functools.partial(_stabilized, problem, st) for st in starts], meanwhile)
    for _, seeds in results:
        for gains, poles, dt in seeds:
            remember_poles(problem, list(gains), poles, dt, oversample=POLES_OVERSAMPLE)
    return [st for st, _ in results if st is not None]


def _in_order_then_workers(
    problem: Problem, tasks: Sequence[Callable[[], T]], meanwhile: Callable[[], object] | None = None
) -> list[T]:
    """Each task's result, in order: run here until they have taken :data:`_IN_WORKERS_AFTER`, the rest
    side by side in worker processes (``meanwhile`` beside them, or at the end when none are needed).

    Quick work stays in this process (forking costs about 10 ms); the results do not depend on where
    each task ran.
    """
    out: list[T] = []
    t0 = time.perf_counter()
    for k, task in enumerate(tasks):
        if time.perf_counter() - t0 > _IN_WORKERS_AFTER and len(tasks) - k > 1:
            return out + forked_map(tasks[k:], meanwhile=meanwhile, shared=(problem, *problem.models))
        out.append(task())
    if meanwhile is not None:
        meanwhile()
    return out


def _stabilized(
    problem: Problem, start: StartPoint
) -> tuple[StartPoint | None, list[tuple[tuple[PIDGains, ...], np.ndarray, float | None]]]:
    """``stabilize_start`` of one start, and the poles of its own and of its stable gains (one model only)."""
    stable = stabilize_start(problem, start)
    if problem.robust is not None:
        return stable, []  # (each model's poles belong to a problem made for the check)
    seeds = []
    for st in (start, stable):
        if st is not None:
            try:
                poles, dt = closed_loop_poles(problem, list(st.gains), oversample=POLES_OVERSAMPLE)
            except (ValueError, np.linalg.LinAlgError):
                continue  # (no closed loop for these gains: nothing to keep; instability() says inf)
            seeds.append((tuple(st.gains), np.asarray(poles), dt))
    return stable, seeds


def rank_starts(nlp: SynthesisNLP, starts: list[StartPoint]) -> list[StartPoint]:
    """Stable starts, best first: fewest violated constraints, then lowest objective."""
    scored = []
    for st in starts:
        try:
            value = nlp.objective_at(list(st.gains))
        except (ValueError, RuntimeError):
            continue
        if not math.isfinite(value):
            continue
        scored.append((max(nlp.max_violation(nlp.scaling.theta(list(st.gains))), 0.0), value, st))
    if not scored:
        raise SolverError(
            "no starting point gives a stable closed loop (every classical rule and pole placement were tried); "
            "check the plant's signs and units, or give start gains in the spec"
        )
    scored.sort(key=lambda item: (item[0] > 0, item[1]))
    return [s for _, _, s in scored]


def feasible_starts(
    problem: Problem, nlp: SynthesisNLP, starts: list[StartPoint], *, stable_only: bool = True
) -> list[StartPoint]:
    """Each start that violates a requirement on the NLP's grid, detuned along its own direction until it meets them.

    Every gain of every loop is multiplied by one factor ``a < 1`` (the filter is kept), the largest that
    meets every requirement as the NLP sees them (bisection on ``log a``), so that a rule whose design
    misses a limit slightly still starts the NLP from its own shape of controller, ranked by its objective
    beside the feasible starts, instead of losing to a feasible but poor one. A start no factor down to
    :data:`_DETUNE_FLOOR` repairs is left out, and so is one that ends unstable (unless
    ``stable_only`` is False: the caller then checks the one it keeps, since the poles of a loop with
    long dead times cost a large eigenvalue problem each). Once detuning has taken
    :data:`_IN_WORKERS_AFTER`, the starts left are detuned side by side in worker processes.
    """

    tasks = [functools.partial(_detuned, problem, nlp, st, stable_only) for st in starts]
    return [st for st in _in_order_then_workers(problem, tasks) if st is not None]


def _detuned(problem: Problem, nlp: SynthesisNLP, st: StartPoint, stable_only: bool) -> StartPoint | None:
    """One start of :func:`feasible_starts`: detuned into feasibility, or None (also when it needs no detuning)."""

    def scaled(factor: float) -> list[PIDGains] | None:
        out = []
        for lp, g in zip(problem.loops, st.gains):
            clipped = lp.within_bounds(replace(g, kp=g.kp * factor, ki=g.ki * factor, kd=g.kd * factor))
            if clipped is None:
                return None
            out.append(clipped)
        return out

    def violation(factor: float) -> float:
        gains = scaled(factor)
        if gains is None:
            return math.inf
        try:
            value = nlp.max_violation(nlp.scaling.theta(gains))
        except (ValueError, RuntimeError):
            return math.inf
        return value if math.isfinite(value) else math.inf

    if violation(1.0) <= 0:
        return None
    # the first feasible factor on a halving ladder, then bisection between it and the infeasible one above
    high, low = 1.0, 0.5
    while low >= _DETUNE_FLOOR and violation(low) > 0:
        high, low = low, low / 2
    if low < _DETUNE_FLOOR:
        return None
    for _ in range(_DETUNE_BISECTIONS):
        middle = math.sqrt(high * low)
        if violation(middle) > 0:
            high = middle
        else:
            low = middle
    gains = scaled(low)
    if gains is None or (stable_only and instability(problem, gains) >= 0):
        return None
    note = f"detuned: every gain x {low:.3g} to meet the requirements on the NLP grid"
    return replace(st, name=f"{st.name} (detuned)", gains=tuple(gains), notes=(*st.notes, note))


def grid_start(problem: Problem, nlp: SynthesisNLP, base: StartPoint) -> StartPoint | None:
    """The best point of a coarse log grid around ``base`` for a single loop, or None.

    Every free gain of the loop (kp, ki, kd where the structure has them) is multiplied by
    ``10^k`` for ``k`` in :data:`_GRID_DECADES`, independently. The points that meet every
    requirement on the NLP's grid compete with the :data:`_GRID_DETUNED` lowest-objective points
    that miss one, each detuned along its own direction until it meets them (an optimum on a
    requirement's boundary has its best grid neighbours just outside); the stable one with the
    lowest objective is a start when it improves on ``base``. It guards a single loop against a
    basin the rules all miss, at a few hundred evaluations of the NLP's own functions.
    """
    loop = problem.loops[0]
    g = base.gains[0]
    names = [n for n in ("kp", "ki", "kd") if getattr(g, n) != 0]
    grid: list[PIDGains] = []
    for factors in np.array(np.meshgrid(*[_GRID_DECADES] * len(names))).reshape(len(names), -1).T:
        if not np.any(factors):
            continue
        changed = loop.within_bounds(replace(g, **{n: getattr(g, n) * 10.0**k for n, k in zip(names, factors)}))
        if changed is not None:
            grid.append(changed)
    values = nlp.objectives_at([[changed] for changed in grid])
    points = [(float(value), changed) for value, changed in zip(values, grid) if math.isfinite(value)]
    # only the lowest-objective feasible point and the _GRID_DETUNED lowest infeasible ones are used: the
    # requirements are checked in the order of the objective until those are found (a stable sort: the
    # same points as checking them all, at a few dozen checks instead of hundreds)
    points.sort(key=lambda item: item[0])
    feasible: list[tuple[float, PIDGains]] = []
    missing: list[tuple[float, PIDGains]] = []
    for value, changed in points:
        if feasible and len(missing) >= _GRID_DETUNED:
            break
        try:
            violated = nlp.max_violation(nlp.scaling.theta([changed])) > 0
        except (ValueError, RuntimeError):
            continue
        if not violated:
            feasible.append((value, changed))
        elif len(missing) < _GRID_DETUNED:
            missing.append((value, changed))
    note = f"the best of a coarse grid (each gain x 10^k, k in {list(_GRID_DECADES)}) around {base.name}"

    def start(gains: PIDGains) -> StartPoint:
        return StartPoint("grid", (gains,), (note,), "coarse grid around the best start (pidsynth)")

    near = [start(gains) for _, gains in missing[:_GRID_DETUNED]]
    detuned = feasible_starts(problem, nlp, near, stable_only=False)
    candidates = [start(gains) for _, gains in feasible[:1]] + [replace(st, name="grid") for st in detuned]
    try:
        # a feasible base that is better already needs no grid start; an infeasible one always does
        base_feasible = nlp.max_violation(nlp.scaling.theta(list(base.gains))) <= 0
        base_value = nlp.objective_at(list(base.gains)) if base_feasible else math.inf
        scored = sorted((nlp.objective_at(list(st.gains)), k) for k, st in enumerate(candidates))
    except (ValueError, RuntimeError):
        return None
    for value, k in scored:
        if value >= base_value:
            break
        best = candidates[k]
        if instability(problem, list(best.gains)) < 0:
            return best
    return None


def random_starts(problem: Problem, nlp: SynthesisNLP, base: StartPoint, count: int) -> list[StartPoint]:
    if count <= 0:
        return []
    rng = np.random.default_rng(problem.solver.seed)
    theta = nlp.scaling.theta(list(base.gains))
    out: list[StartPoint] = []
    for _ in range(count):
        pert = theta + rng.normal(scale=0.5, size=theta.size)
        # (numbered among the kept ones: random-1 ... random-n, with no gaps where one was dropped)
        start = StartPoint(
            f"random-{len(out) + 1}", tuple(nlp.scaling.gains_numeric(pert, problem)), (f"perturbed {base.name}",)
        )
        # a perturbation of a barely stable start is often unstable, and the NLP needs a stable start
        stable = stabilize_start(problem, start)
        if stable is not None:
            out.append(stable)
    return out
