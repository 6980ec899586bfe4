"""Synthesis end to end: starts, NLP solves, verification, baselines.

:func:`synthesize` returns a :class:`~pidsynth.synthesis.result.SynthesisResult`
whose requirement verdicts are the **verified** numbers (see
:mod:`pidsynth.verification`); the solver's own claim is kept beside each one.
"""

from __future__ import annotations

import contextlib
import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from pidsynth.constraints.base import Evaluation
from pidsynth.errors import SolverError
from pidsynth.problem import ObjectiveKind, Problem, ScenarioKind
from pidsynth.synthesis.compromise import compromise_nlp, compromise_rank, misses_relaxable, needs_compromise
from pidsynth.synthesis.convex.problem import convex_start
from pidsynth.synthesis.nlp.solver import NLPSolution, SynthesisNLP, claimed_evaluation
from pidsynth.synthesis.refinement import Candidate, peak_frequencies, refinable
from pidsynth.synthesis.result import (
    Baseline,
    Progress,
    SolverReport,
    SynthesisResult,
    SynthesisStatus,
    verify_baselines,
)
from pidsynth.synthesis.start_search import feasible_starts, grid_start, random_starts, rank_starts, stabilized_starts
from pidsynth.synthesis.starts import StartPoint, classical_starts, stabilize_start
from pidsynth.verification.robust import robust_report, verify_gains, verify_models
from pidsynth.verification.simulate import evaluate_design
from pidsynth.verification.verdict import Verdict, discrepancies, verdict_rank
from pidsynth.workers import forked_map, in_worker

__all__ = ["synthesize"]

_DEFAULT_STARTS = 2  # the best two ranked starts are always solved
_BASELINES_PER_TASK = 4  # classical baselines verified together (one simulation of their loops side by side)
_COMPROMISE_STARTS = 1  # the compromise is solved from the best-ranked start (each solve costs about 2 s)
#: a second solve smooths |e| at the optimum's error scale when its peak error is below this fraction of
#: the scale smoothed at (see pidsynth.synthesis.nlp.objective)
_RESMOOTH_BELOW = 0.1
_MIN_ERROR_SCALE = 1e-6  # (the smoothing never below ABS_SMOOTHING times this)


# ---------------------------------------------------------------------- main entry
def synthesize(
    problem: Problem,
    *,
    progress: Progress | None = None,
    time_limit: float | None = None,
    meanwhile: Callable[[], object] | None = None,
) -> SynthesisResult:
    """Tune all loops of ``problem`` at once and verify the result.

    Parameters
    ----------
    problem
        The resolved problem.
    progress
        Optional callable receiving one-line progress messages.
    time_limit
        Wall-clock seconds for the whole synthesis (None: no limit). No solve
        starts after it and no IPOPT run is allowed longer; the best verified
        design so far is returned with status ``"time_limit"`` (the best stable
        classical baseline when no solve finished).
    meanwhile
        Something of the caller's to do in this process, at most once, while the starts are solved
        (in worker processes where there are cores), e.g. preparing what follows the synthesis; its
        value is dropped.

    Returns
    -------
    SynthesisResult
        Verified design, solver report and verified classical baselines.
    """
    say = progress or (lambda _msg: None)
    t_start = time.perf_counter()
    deadline = math.inf if time_limit is None else t_start + time_limit
    if time_limit is not None and time_limit < problem.solver.time_limit:
        problem = replace(problem, solver=replace(problem.solver, time_limit=time_limit))
    timed_out = False
    starts = classical_starts(problem)
    say(f"starting points: {', '.join(s.name for s in starts)}")

    stored = (
        [StartPoint("stored", tuple(problem.start_gains), ("the spec's stored gains",), "the spec's stored gains")]
        if problem.start_gains is not None
        else []
    )
    # a design the spec stores (a published or the running controller) is compared like the rules; the
    # baselines are verified while the starts are solved (in workers), or now if no solve may start
    baselines: list[Baseline] = []
    # (in groups of a fixed size, whatever the number of workers, so that the verdicts do not depend on it)
    groups = [
        (starts + stored)[k : k + _BASELINES_PER_TASK] for k in range(0, len(starts + stored), _BASELINES_PER_TASK)
    ]

    def verify_the_baselines(verified: Sequence[list[Baseline]] | None = None) -> None:
        done = verified if verified is not None else [verify_baselines(problem, group) for group in groups]
        baselines.extend(b for group in done for b in group)
        say(f"{len(starts)} classical baselines" + (" and the stored gains" if stored else "") + " verified")

    if time.perf_counter() > deadline:
        verify_the_baselines()
        return _baseline_result(problem, baselines, say, t_start)

    # the convex start (single PI/PID loop with an ms requirement; None otherwise) is found meanwhile
    found: list[StartPoint | None] = []
    wants_convex = problem.solver.start_rules is None or "convex" in problem.solver.start_rules
    stable_starts = stabilized_starts(
        problem, starts, meanwhile=(lambda: found.append(convex_start(problem))) if wants_convex else None
    )
    if wants_convex:
        convex = stabilize_start(problem, found[0]) if found and found[0] is not None else None
        if convex is not None:
            stable_starts.append(convex)
            say(f"convex start: {convex.notes[0]}")
    given = None
    if problem.start_gains is not None:
        given = stabilize_start(
            problem, StartPoint("stored", tuple(problem.start_gains), ("the given (stored) gains",))
        )
        if given is not None:
            stable_starts.append(given)
    if not stable_starts:
        # the loops whose bounds clipped some start (bounds on absent or fixed gains clip nothing)
        bounded = [
            lp.name for i, lp in enumerate(problem.loops) if any(lp.outside_bounds(st.gains[i]) for st in starts)
        ]
        if bounded:
            raise SolverError(
                "no starting point gives a stable closed loop within the gain bounds of loop "
                f"{', '.join(bounded)}, even detuned (every classical rule and pole placement were clipped into "
                "them); widen the bounds, give stable start gains within them in the spec, or check the "
                "plant's signs and units"
            )
        raise SolverError(
            "no starting point gives a stable closed loop, even detuned (every classical rule and pole "
            "placement were tried); check the plant's signs and units, or bound the gains in the spec"
        )
    # Every requirement is elastic (one slack per requirement instance, exact l1 penalty), except
    # closed-loop stability: the problem is feasible from every stable start, zero slacks mean the
    # hard problem is solved, and positive slacks name the requirements that cannot be met together.
    # (IPOPT on the hard problem from the same starts often stops in its restoration phase.)
    nlp = SynthesisNLP(problem, list(stable_starts[0].gains), elastic=True)
    build_time = nlp.build_time_s
    say(
        f"NLP built: {nlp.scaling.size} variables, {nlp.ng} pointwise constraints ({build_time:.2f} s; "
        f"{nlp.simulation_note})"
    )

    detuned = feasible_starts(problem, nlp, stable_starts)
    for st in detuned:
        say(f"start {st.name}: {st.notes[-1]}")
    ranked = rank_starts(nlp, stable_starts + detuned)
    grid = grid_start(problem, nlp, ranked[0]) if len(problem.loops) == 1 else None
    if grid is not None:
        say(f"start {grid.name}: {grid.notes[-1]}")
        ranked = rank_starts(nlp, [*ranked, grid])
    chosen = ranked[: _DEFAULT_STARTS + max(problem.solver.multistart, 0)]
    if given is not None and given in ranked and given not in chosen:
        # the given design is always solved, in place of the last-ranked classical start
        chosen = [*chosen[:-1], given]
    chosen += random_starts(problem, nlp, ranked[0], problem.solver.multistart)

    candidates: list[Candidate] = []
    tried = []
    solve_time, iterations = 0.0, 0
    rounds = 1
    # (a robust problem's compromise NLP takes seconds to build, and the caller would build it again)
    guess = functools.partial(compromise_nlp, problem, stable_starts[0], nlp) if problem.robust is None else None
    # the starts are independent: solved (and their optima verified) side by side where there are cores
    # (under a time limit the caller verifies every group meanwhile, so that nothing waits behind the solves)
    outs, verified = _solve_starts(
        problem,
        nlp,
        chosen,
        deadline,
        baselines=groups,
        in_workers=time_limit is None,
        meanwhile=meanwhile,
        compromise=guess,
        on_solved=lambda st, out: _say_solved(say, f"start {st.name}", out),
    )
    verify_the_baselines(verified)
    for st, out in zip(chosen, outs):
        if out.timed_out:
            # (a later start may have been solved already, by another worker: it is kept)
            if not timed_out:
                say(f"time limit of {time_limit:g} s reached: no further starts")
            timed_out = True
            continue
        tried.append(st.name)
        if out.solved is None:
            continue
        sol, verdict, ev = out.solved
        solve_time += sol.solve_time_s
        iterations += sol.iterations
        candidates.append(Candidate(st, sol, verdict, ev, nlp))

    if not candidates:
        if timed_out:
            return _baseline_result(problem, baselines, say, t_start)
        raise SolverError(
            f"the solver failed from every start ({', '.join(tried)}); rerun with --debug, or simplify the requirements"
        )
    rank: Callable[[Verdict], tuple] = verdict_rank
    if needs_compromise([c.verdict for c in candidates]) and time.perf_counter() < deadline:
        # The requirements cannot all be met (as far as the starts tell) and some limit that failed can move:
        # the compromise NLP makes every relaxable hard limit a variable and minimizes how far the limits
        # move, each as a weighted fraction of itself, the other requirements kept by the exact penalty.
        rank = compromise_rank(problem)
        relaxed = compromise_nlp(problem, stable_starts[0], nlp)
        build_time += relaxed.build_time_s
        say(f"no start met every requirement: solving for the best compromise ({relaxed.build_time_s:.2f} s build)")
        # (a start whose optimum missed a relaxable limit in a worker had its compromise solved there)
        ahead: list[_Solved | None] = [out.compromise for out in outs[:_COMPROMISE_STARTS]]
        missing = [st for st, out in zip(chosen, ahead) if out is None]
        solved_here = iter(_solve_starts(problem, relaxed, missing, deadline)[0] if missing else [])
        relaxed.solver_build_time_s += sum(out.solver_build_time_s for out in ahead if out is not None)
        for st, out in zip(chosen, [out if out is not None else next(solved_here) for out in ahead]):
            _say_solved(say, f"compromise from {st.name}", out)
            if out.solved is None:
                continue
            sol, verdict, ev = out.solved
            solve_time += sol.solve_time_s
            iterations += sol.iterations
            candidates.append(Candidate(st, sol, verdict, ev, relaxed))
    best = _best(candidates, rank)
    scales = _error_scales(problem, best)
    if scales and time.perf_counter() > deadline:
        timed_out = True
    elif scales:
        # the optimum's errors are far below the smoothing's scale: solve again from it, smoothing at theirs
        smoothed = SynthesisNLP(
            problem,
            list(stable_starts[0].gains),
            omega=best.nlp.omega,
            elastic=best.nlp.elastic,
            reuse=best.nlp,
            error_scale=scales,
        )
        build_time += smoothed.build_time_s
        out = _solve_start(problem, smoothed, replace(best.start, gains=tuple(best.solution.gains)), deadline)
        what = f"smoothing at the optimum's error scale ({', '.join(f'{k} {v:.2g}' for k, v in scales.items())}; "
        if out.timed_out:
            timed_out = True
        elif out.solved is None:
            # (as a start's failure: the met optimum stands)
            say(f"{what}{best.start.name}): failed ({out.failure})")
        else:
            sol, verdict, ev = out.solved
            solve_time += sol.solve_time_s
            iterations += sol.iterations
            say(
                f"{what}{best.start.name}): {sol.status} after {sol.iterations} iterations, "
                f"objective {verdict.objective:.4g} ({'met' if verdict.met else 'not met'})"
            )
            candidates.append(Candidate(best.start, sol, verdict, ev, smoothed))
            best = _best(candidates, rank)
    # Frequency constraints hold on the NLP grid; where the dense grid finds a
    # violation between grid points, add those frequencies and solve again. The
    # candidate refined is the best one that fails only so, also when a met but
    # poorer candidate exists (a near miss of a good start must not lose to it).
    refined: set[int] = set()
    while rounds < 4 and (target := refinable(candidates, best, refined)) is not None:
        if time.perf_counter() > deadline:
            timed_out = True
            break
        refined.add(id(target))
        extra = peak_frequencies(problem, target.evaluation, target.verdict)
        if problem.robust is not None:
            # the violation may be on any model: add every model's sensitivity peaks
            extra = np.concatenate(
                [
                    extra,
                    *(
                        peak_frequencies(pm, evaluate_design(pm, target.solution.gains), target.verdict)
                        for pm in target.nlp.model_problems[1:]
                    ),
                ]
            )
        if extra.size == 0:
            continue
        rounds += 1
        omega = np.unique(np.concatenate([target.nlp.omega, extra]))
        nlp = SynthesisNLP(
            problem,
            list(stable_starts[0].gains),
            omega=omega,
            elastic=target.nlp.elastic,
            compromise=target.nlp.compromise,
            reuse=target.nlp,
            error_scale=target.nlp.error_scale,
        )
        build_time += nlp.build_time_s
        sol = nlp.solve(list(target.solution.gains), deadline=deadline)
        solve_time += sol.solve_time_s
        iterations += sol.iterations
        claimed = _claims(problem, nlp, sol.theta)
        verdict, ev = verify_gains(problem, sol.gains, claimed)
        say(f"grid refinement {rounds} ({target.start.name}): {sol.status}, {'met' if verdict.met else 'not met'}")
        candidates.append(Candidate(target.start, sol, verdict, ev, nlp))
        best = _best(candidates, rank)

    st, sol, verdict, ev, used = best.start, best.solution, best.verdict, best.evaluation, best.nlp
    gains = tuple(sol.gains)
    fallback = None
    if not verdict.stable:
        # every solve ended unstable (verified): the stabilized starts are stable, so the best of them is a
        # truthful compromise; an unstable design is never the answer when a stable one is known
        fallback = _stable_fallback(problem, stable_starts)
        if fallback is not None:
            st, verdict, ev = fallback
            gains = tuple(st.gains)
            say(f"every solve ended unstable; keeping the best stable start {st.name}")
    # requirements whose slack stayed positive and that the verifier confirms as not met
    failed = {(r.name, r.loop) for r in verdict.failed()}
    conflicting = (
        ()
        if fallback is not None
        else tuple(
            sorted(
                {
                    b.requirement.kind
                    + (f"[{problem.loops[b.instance.loop].name}]" if b.instance.loop is not None else "")
                    for k, b in enumerate(used.blocks)
                    if sol.slacks.get(k, 0.0) > 1e-6
                    and b.requirement.hard
                    and (
                        b.requirement.kind,
                        problem.loops[b.instance.loop].name if b.instance.loop is not None else None,
                    )
                    in failed
                }
            )
        )
    )
    status = SynthesisStatus.from_verdict(verdict)
    if timed_out and verdict.stable:
        status = SynthesisStatus.TIME_LIMIT
    report = SolverReport(
        status=sol.status,
        iterations=iterations,
        solve_time_s=solve_time,
        build_time_s=build_time + sum(n.solver_build_time_s for n in {id(c.nlp): c.nlp for c in candidates}.values()),
        start_point=st.name,
        starts_tried=tuple(tried),
        history=sol.history,
        elastic=bool(conflicting),
        grid_rounds=rounds,
        conflicting=conflicting,
        compromise=fallback is None and used.compromise,
    )
    robust = None
    if problem.robust is not None:
        claims = None if fallback is not None else _claims(problem, used, sol.theta)
        robust = robust_report(problem, list(gains), verify_models(problem, list(gains), claims))
        if robust is not None and robust.monte_carlo is not None:
            mc = robust.monte_carlo
            say(f"Monte Carlo check: {mc.met} of {mc.count} sampled models meet every requirement")
    say(f"done in {time.perf_counter() - t_start:.2f} s: {status}")
    return SynthesisResult(
        problem, status, gains, verdict, report, tuple(baselines), discrepancies(problem, verdict), ev, robust
    )


@dataclass(frozen=True)
class _Solved:
    """One start's solve and the verification of its optimum, as a worker process returns them."""

    solved: tuple[NLPSolution, Verdict, Evaluation] | None = None  # the solution, its verdict and evaluation
    failure: str = ""  # why the solve failed (an IPOPT or evaluation error)
    timed_out: bool = False  # the time limit had passed before the solve began
    solver_build_time_s: float = 0.0  # spent building IPOPT instances for this solve
    #: the compromise solved from the same start in a worker, when the optimum missed a movable limit
    compromise: _Solved | None = None


def _solve_start(
    problem: Problem,
    nlp: SynthesisNLP,
    start: StartPoint,
    deadline: float,
    compromise: Callable[[], SynthesisNLP] | None = None,
) -> _Solved:
    """Solve from one start and verify the optimum (a task of :func:`_solve_starts`).

    With ``compromise`` (the compromise NLP's maker), in a worker process, an optimum that is stable
    but misses a relaxable hard limit has the compromise solved from the same start too, in
    :attr:`_Solved.compromise` (None where that fails: the caller solves it again if it needs it).
    """
    if time.perf_counter() > deadline:
        return _Solved(timed_out=True)
    built = nlp.solver_build_time_s
    try:
        sol = nlp.solve(list(start.gains), deadline=deadline)
    except (RuntimeError, ValueError, ArithmeticError) as exc:
        # one start's failure must not lose the others
        return _Solved(failure=_failure(exc), solver_build_time_s=nlp.solver_build_time_s - built)
    claimed = _claims(problem, nlp, sol.theta)
    verdict, ev = verify_gains(problem, sol.gains, claimed)
    out = _Solved((sol, verdict, ev), solver_build_time_s=nlp.solver_build_time_s - built)
    if compromise is not None and in_worker() and misses_relaxable(verdict):
        # (a guess that fails must not lose this start's optimum: the caller solves it again if it needs it)
        with contextlib.suppress(Exception):
            out = replace(out, compromise=_solve_start(problem, compromise(), start, deadline))
    return out


def _solve_starts(
    problem: Problem,
    nlp: SynthesisNLP,
    starts: list[StartPoint],
    deadline: float,
    *,
    baselines: Sequence[list[StartPoint]] = (),
    in_workers: bool = True,
    meanwhile: Callable[[], object] | None = None,
    compromise: Callable[[], SynthesisNLP] | None = None,
    on_solved: Callable[[StartPoint, _Solved], object] | None = None,
) -> tuple[list[_Solved], list[list[Baseline]]]:
    """:func:`_solve_start` of every start, and the verification of each group of ``baselines``.

    They run side by side in worker processes where there are cores: the solves first, the groups of
    baselines as workers come free, the last group in this process meanwhile (every group here when
    ``in_workers`` is false), then ``meanwhile`` (after the solves where they run in order here). A
    start solved in a worker leaves ``nlp`` as it was
    (its IPOPT instances stay there); the time spent building them is counted in
    ``nlp.solver_build_time_s`` either way. With ``compromise``, the tasks of the first
    ``_COMPROMISE_STARTS`` starts that run in a worker solve the compromise too where their optimum
    misses a relaxable limit (see :func:`_solve_start`), so that a conflict's compromise does not wait
    for the other starts; in order in this process it is not guessed at. ``on_solved`` is called with each
    start and its outcome as soon as that is here (for its progress line).
    """
    built = nlp.solver_build_time_s
    tasks: list[Callable[[], object]] = [
        functools.partial(_solve_start, problem, nlp, st, deadline, compromise if k < _COMPROMISE_STARTS else None)
        for k, st in enumerate(starts)
    ]
    here = list(baselines) if not in_workers else list(baselines[-1:])
    tasks += [functools.partial(verify_baselines, problem, group) for group in baselines[: len(baselines) - len(here)]]
    last: list[list[Baseline]] = []

    def verify_last() -> None:
        last.extend(verify_baselines(problem, group) for group in here)

    # (an evaluation made in a worker refers to this process's problem and plants, not to copies)
    shared = (problem, *problem.models)

    def arrived(index: int, out: object) -> None:
        if on_solved is not None and index < len(starts):
            on_solved(starts[index], cast(_Solved, out))

    # the caller's meanwhile runs beside the workers; without them, after the solves (so that it spends
    # none of a time limit before them)
    outs = forked_map(
        tasks, meanwhile=verify_last if baselines else None, shared=shared, idle=meanwhile, on_result=arrived
    )
    solved = cast(list[_Solved], outs[: len(starts)])
    nlp.solver_build_time_s = built + sum(out.solver_build_time_s for out in solved)
    return solved, [*cast(list[list[Baseline]], outs[len(starts) :]), *last]


def _say_solved(say: Progress, what: str, out: _Solved) -> None:
    """The progress line of a solve (``what``: e.g. ``start imc``): how it ended; nothing if it never ran."""
    if out.solved is not None:
        sol = out.solved[0]
        say(f"{what}: {sol.status} after {sol.iterations} iterations ({sol.solve_time_s:.2f} s)")
    elif not out.timed_out:
        say(f"{what}: failed ({out.failure})")


def _failure(exc: Exception) -> str:
    """A solve's failure in one line: the exception's type and its message's first line."""
    first_line = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"{type(exc).__name__}: {first_line}"


def _stable_fallback(problem: Problem, starts: list[StartPoint]) -> tuple[StartPoint, Verdict, Evaluation] | None:
    """The best verified-stable start (fewest and smallest violations, then objective), or None."""
    scored = []
    for start in starts:
        verdict, ev = verify_gains(problem, list(start.gains))
        if verdict.stable:
            scored.append((start, verdict, ev))
    if not scored:
        return None
    return min(scored, key=lambda c: verdict_rank(c[1]))


def _error_scales(problem: Problem, best: Candidate) -> dict[str, float]:
    """Scenarios whose errors at a met optimum lie far below the objective's smoothing: name to their scale.

    The scale is a load or disturbance step's peak normalized error in the verified response, where it is
    below :data:`_RESMOOTH_BELOW` of the scale the NLP smoothed at (1 at first), for an IAE or ITAE
    objective of a single-model problem; empty when no scenario is so (or the optimum is not met, or a
    compromise, whose objective is the misses).
    """
    if (
        problem.objective.kind not in (ObjectiveKind.IAE, ObjectiveKind.ITAE)
        or problem.robust is not None
        or not best.verdict.met
        or best.nlp.compromise
    ):
        return {}
    weights = problem.objective.weights
    scales: dict[str, float] = {}
    for sc in problem.scenarios:
        if sc.kind is ScenarioKind.REFERENCE or weights.get(sc.name, 1.0) == 0:
            continue
        response = best.evaluation.responses[sc.name]
        peak = max(
            float(np.max(np.abs(response.y[lp.output] - response.target[lp.output]))) / problem.reference_size(j)
            for j, lp in enumerate(problem.loops)
        )
        if math.isfinite(peak) and peak < _RESMOOTH_BELOW * best.nlp.error_scale.get(sc.name, 1.0):
            scales[sc.name] = max(peak, _MIN_ERROR_SCALE)
    return scales


def _claims(problem: Problem, nlp: SynthesisNLP, theta: np.ndarray) -> Evaluation | tuple[Evaluation, ...]:
    """The solver's own view of its solution: of the plant, or of every model of a robust problem."""
    if problem.robust is None:
        return claimed_evaluation(problem, nlp, theta)
    return tuple(claimed_evaluation(pm, nlp, theta, k) for k, pm in enumerate(nlp.model_problems))


def _baseline_result(problem: Problem, baselines: list[Baseline], say: Progress, t_start: float) -> SynthesisResult:
    """The result when the time limit runs out before any solve: the best stable classical baseline.

    Only a baseline within every loop's gain bounds can be the result (a
    baseline is the rule's own gains, unclipped).
    """
    stable = [
        b
        for b in baselines
        if b.verdict.stable and not any(lp.outside_bounds(g) for lp, g in zip(problem.loops, b.gains))
    ]
    if not stable:
        raise SolverError(
            "the time limit ran out before the solver ran, and no classical baseline gives a "
            "stable closed loop within the gain bounds; raise --time-limit"
        )
    b = min(stable, key=lambda b: verdict_rank(b.verdict))
    verdict, ev = verify_gains(problem, list(b.gains))
    report = SolverReport(
        status="time_limit",
        iterations=0,
        solve_time_s=0.0,
        build_time_s=0.0,
        start_point=b.rule,
        starts_tried=(),
        history=(),
    )
    say(f"done in {time.perf_counter() - t_start:.2f} s: time_limit (best classical baseline {b.rule})")
    return SynthesisResult(
        problem=problem,
        status=SynthesisStatus.TIME_LIMIT,
        gains=tuple(b.gains),
        verdict=verdict,
        solver=report,
        baselines=tuple(baselines),
        discrepancies=(),
        evaluation=ev,
    )


def _best(candidates: list[Candidate], rank: Callable[[Verdict], tuple] = verdict_rank) -> Candidate:
    return min(candidates, key=lambda c: rank(c.verdict))
