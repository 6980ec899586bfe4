"""The convex PI/PID design applied to a spec's problem: setup, NLP start, verified result.

:func:`~pidsynth.synthesis.convex.design.convex_pid_design` works on a plant and its
options; this module reads those from a single-loop :class:`Problem`
(:func:`convex_setup`), offers the design as a start point for the NLP
(:func:`convex_start`), and verifies it like the NLP's optimum
(:func:`synthesize_convex`, ``solver: {method: convex}``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from pidsynth.constraints.frequency_domain import (
    ComplementarySensitivityPeak,
    SensitivityPeak,
)
from pidsynth.controller.discretize import Method
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError, SolverError, SpecError
from pidsynth.plant.lti import Plant
from pidsynth.problem import Problem
from pidsynth.synthesis.convex.design import convex_pid_design
from pidsynth.synthesis.result import (
    SolverReport,
    SynthesisResult,
    SynthesisStatus,
    verify_baselines,
)
from pidsynth.synthesis.starts import StartPoint, classical_starts
from pidsynth.verification.robust import verify_gains
from pidsynth.verification.verdict import discrepancies

SOURCE = (
    "M. Hast, K. J. Åström, B. Bernhardsson, S. Boyd, PID design by convex-concave optimization, "
    "European Control Conference 2013"
)


@dataclass(frozen=True)
class ConvexSetup:
    """The arguments of :func:`convex_pid_design` that a single-loop :class:`Problem` implies."""

    plant: Plant
    options: dict = field(repr=False)


def convex_setup(problem: Problem) -> ConvexSetup:
    """The convex design's plant and options for a problem.

    Raises
    ------
    NotApplicableError
        More than one loop, several plant models, a structure other than PI/PID,
        fixed gains, no hard ``ms`` requirement on the loop, or the matched discretization.
    """
    if len(problem.loops) != 1:
        raise NotApplicableError(
            f"the convex design tunes one SISO loop, the problem has {len(problem.loops)} "
            "loops; use the NLP (solver method nlp) for coupled loops"
        )
    robust = problem.robust
    if robust is not None and robust.models:
        raise NotApplicableError(
            "the convex design tunes for one plant model; use the NLP for robust (multi-model) synthesis"
        )
    loop = problem.loops[0]
    if loop.structure not in (Structure.PI, Structure.PID):
        raise NotApplicableError(
            f"the convex design maximizes the integral gain of a PI or PID loop, loop "
            f"{loop.name} is {loop.structure.value.upper()}"
        )
    if loop.fixed:
        raise NotApplicableError(f"loop {loop.name} fixes {', '.join(loop.fixed)}; the convex design frees every gain")
    if loop.filter_optimized and loop.structure is Structure.PID:
        raise NotApplicableError(
            f"loop {loop.name} optimizes its derivative filter; the convex design holds the filter fixed (use the NLP)"
        )
    ms = [
        r.limit
        for r in problem.requirements
        if isinstance(r, SensitivityPeak) and r.hard and 0 in r.loop_indices(problem)
    ]
    if not ms:
        raise NotApplicableError("the convex design needs a hard ms (sensitivity peak) requirement on the loop")
    mt = [
        r.limit
        for r in problem.requirements
        if isinstance(r, ComplementarySensitivityPeak) and r.hard and 0 in r.loop_indices(problem)
    ]
    dt = problem.dt
    if dt is not None and problem.method is Method.MATCHED:
        raise NotApplicableError(
            "the matched controller discretization is not linear in the gains; "
            "use tustin, backward, forward or zoh with the convex design"
        )
    options = {
        "structure": loop.structure,
        "ms": min(ms),
        "mt": min(mt) if mt else None,
        "dt": dt,
        "method": problem.method if dt is not None else Method.TUSTIN,
        "prewarp": problem.prewarp if dt is not None else None,
        "bounds": dict(loop.bounds) or None,
    }
    if loop.structure is Structure.PID:
        if loop.filter_time_constant is not None:
            options["filter_time_constant"] = loop.filter_time_constant
        else:
            options["filter_ratio"] = loop.filter_ratio or 10.0
    return ConvexSetup(problem.plant.subsystem(loop.output, loop.input), options)


def convex_start(problem: Problem) -> StartPoint | None:
    """The convex design as a named start (``"convex"``) for the NLP; None where it does not apply or fails."""
    try:
        setup = convex_setup(problem)
        design = convex_pid_design(setup.plant, **setup.options)
    except (NotApplicableError, SolverError, SpecError):
        return None
    loop = problem.loops[0]
    g = design.gains
    note = (
        f"{loop.name}: convex design, {design.iterations} iterations ({design.status}), Ms {design.ms:.4g} on its grid"
    )
    return StartPoint("convex", (loop.gains(kp=g.kp, ki=g.ki, kd=g.kd),), (note,), SOURCE)


def synthesize_convex(problem: Problem, *, progress: Callable[[str], None] | None = None) -> SynthesisResult:
    """The convex design of a single-loop problem, verified like the NLP's optimum.

    The convex program maximizes the integral gain under the problem's ``ms``
    (and ``mt``) requirements; every requirement of the problem (including
    time-domain ones it does not model) and the problem's objective are then
    measured by the independent verifier, and the classical rules are verified
    as baselines, exactly as in :func:`~pidsynth.synthesis.synthesize.synthesize`.

    Returns
    -------
    SynthesisResult
        ``solver.start_point`` is ``"convex"``; ``solver.history`` holds
        ``(iteration, -ki, max(0, Ms - limit) on the grid)``.

    Raises
    ------
    NotApplicableError
        See :func:`convex_setup`.
    SolverError
        The convex iteration fails.
    """
    say = progress or (lambda _msg: None)
    t_start = time.perf_counter()
    setup = convex_setup(problem)
    loop = problem.loops[0]
    starts = classical_starts(problem)
    say(f"starting points: {', '.join(s.name for s in starts)}")
    baselines = verify_baselines(problem, starts)
    say(f"{len(baselines)} classical baselines verified")

    design = convex_pid_design(setup.plant, **setup.options)
    say(
        f"convex design: {design.status} after {design.iterations} iterations ({design.solve_time_s:.2f} s), "
        f"{design.solver}"
    )
    g = design.gains
    gains = PIDGains(kp=g.kp, ki=g.ki, kd=g.kd, tf=g.tf, b=loop.b, c=loop.c)
    verdict, ev = verify_gains(problem, [gains])
    status = SynthesisStatus.from_verdict(verdict)
    sign = 1.0 if g.ki >= 0 else -1.0
    history = tuple((k, -sign * v, viol) for k, (v, viol) in enumerate(zip(design.history, design.violations)))
    report = SolverReport(
        status=design.status,
        iterations=design.iterations,
        solve_time_s=design.solve_time_s,
        build_time_s=0.0,
        start_point="convex",
        starts_tried=("convex",),
        history=history,
        grid_rounds=1 + design.refinements,
    )
    say(f"done in {time.perf_counter() - t_start:.2f} s: {status}")
    return SynthesisResult(
        problem, status, (gains,), verdict, report, tuple(baselines), discrepancies(problem, verdict), ev
    )
