"""From a spec file to verified results on disk.

``spec.yaml -> Spec -> ResolvedSpec -> Problem -> synthesize -> SynthesisResult -> files``

A plant of kind ``model`` is verified twice: on the linearization the design
is synthesized for, and on the nonlinear equations with the deployed
recurrence in the loop (:mod:`pidsynth.verification.nonlinear`); the status
is ``met`` only when both hold (:func:`with_nonlinear`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from pidsynth.constraints.base import Evaluation, Requirement
from pidsynth.constraints.registry import REQUIREMENT_TYPES
from pidsynth.controller.discretize import Method
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError, SpecError
from pidsynth.plant.xytheta import XYThetaParameters, default_allocation
from pidsynth.problem import (
    LoopConfig,
    Objective,
    ObjectiveKind,
    Problem,
    Scenario,
    ScenarioKind,
    SolverOptions,
    VerificationOptions,
)
from pidsynth.spec import ResolvedSpec, Spec, resolve, spec_error
from pidsynth.spec.model import model_description, model_operating_point
from pidsynth.spec.robust import build_model_set
from pidsynth.synthesis.convex.problem import synthesize_convex
from pidsynth.synthesis.result import Progress, SynthesisResult, SynthesisStatus
from pidsynth.synthesis.synthesize import synthesize
from pidsynth.verification.blas import single_blas_thread
from pidsynth.verification.nonlinear import NonlinearReport, verify_nonlinear
from pidsynth.verification.verdict import Verdict
from pidsynth.workers import worker_count


def _default_horizon(resolved: ResolvedSpec) -> float:
    """Three times the longest settling-time limit, else 20 s of the slowest open-loop pole."""
    longest = 0.0
    for req in resolved.requirements:
        if req.spec.type in ("settling_time", "rise_time") and req.limit:
            longest = max(longest, req.limit)
    if longest > 0:
        return 3.0 * longest
    poles = resolved.plant.poles()
    slow = min((abs(p) for p in poles if abs(p) > 1e-9), default=1.0)
    return 20.0 / slow


def problem_from_spec(spec: Spec) -> Problem:
    """Resolve a validated :class:`~pidsynth.spec.Spec` into a synthesis :class:`Problem`.

    Raises
    ------
    SpecError
        For a name that does not exist, a limit of the wrong kind, etc. (with the spec's line and column).
    """
    resolved = resolve(spec)
    s = resolved.spec
    loops = []
    for lp in resolved.loops:
        ls = lp.spec
        flt = ls.derivative_filter
        bounds = {}
        if ls.bounds is not None:
            for name in ("kp", "ki", "kd"):
                pair = getattr(ls.bounds, name)
                if pair is not None:
                    bounds[name] = (float(pair[0]), float(pair[1]))
        fixed = {}
        if ls.fixed is not None:
            fixed = {n: float(getattr(ls.fixed, n)) for n in ("kp", "ki", "kd") if getattr(ls.fixed, n) is not None}
        try:
            loops.append(
                LoopConfig(
                    name=lp.name,
                    output=lp.output,
                    input=lp.input,
                    structure=Structure(ls.structure),
                    filter_ratio=flt.ratio if flt.time_constant is None else None,
                    filter_time_constant=flt.time_constant,
                    filter_optimized=flt.optimize,
                    **({"filter_ratio_range": flt.ratio_range} if flt.ratio_range is not None else {}),
                    b=ls.setpoint_weights.b,
                    c=ls.setpoint_weights.c,
                    bounds=bounds,
                    fixed=fixed,
                )
            )
        except ValueError as exc:
            raise spec_error(s, lp.path, str(exc)) from exc
    scenarios = tuple(
        Scenario(name=sc.name, kind=ScenarioKind(sc.type), size=sc.size, loop=sc.loop, input=sc.input)
        for sc in resolved.scenarios
    )
    if not scenarios:
        raise spec_error(
            s,
            "scenarios",
            "expected at least one scenario (a step experiment to tune for); "
            "remove the key for a reference step on each loop",
            at_key=True,
        )
    requirements: list[Requirement] = []
    for req in resolved.requirements:
        cls = REQUIREMENT_TYPES[req.spec.type]
        # the options only some requirement classes have; cls is known at run time only
        options: dict[str, Any] = {}
        if req.spec.type == "settling_time" and req.spec.band is not None:
            options["band"] = float(req.spec.band)
        if req.spec.type == "rise_time" and req.spec.levels is not None:
            options["levels"] = tuple(float(v) for v in req.spec.levels)
        if req.spec.type in ("mimo_ms", "disk_margin") and req.spec.at is not None:
            options["at"] = req.spec.at
        if req.spec.type == "disk_margin" and req.spec.simultaneous is not None:
            options["simultaneous"] = bool(req.spec.simultaneous)
        if req.spec.type in ("gain_margin", "disk_margin") and not req.limit > 1:
            raise spec_error(s, f"{req.path}.limit", f"a gain margin limit must exceed 1 (0 dB), found {req.limit:g}")
        if req.spec.type in ("ms", "mt") and not req.limit >= 1:
            raise spec_error(
                s, f"{req.path}.limit", f"an {req.spec.type} limit is a peak magnitude >= 1, found {req.limit:g}"
            )
        try:
            requirements.append(
                cls(
                    limit=float(req.limit),
                    loops=tuple(req.loops),
                    scenarios=req.scenarios,
                    hard=bool(req.spec.hard),
                    weight=float(req.spec.weight),
                    **options,
                )
            )
        except (TypeError, ValueError) as exc:
            raise spec_error(s, req.path, str(exc)) from exc

    horizon = float(s.horizon) if s.horizon is not None else _default_horizon(resolved)
    solver = SolverOptions(
        max_iterations=s.solver.max_iterations,
        time_limit=float(s.solver.time_limit),
        tolerance=float(s.solver.tolerance),
        frequency_points=s.solver.frequency_points,
        multistart=s.start.multistart,
        seed=s.start.seed,
        start_rules=resolved.start_rules,
        method=s.solver.method,
        compile=s.solver.compile,
    )
    verification = VerificationOptions(
        frequency_points=s.verification.frequency_points,
        oversample=s.verification.oversample,
        tolerance=float(s.verification.tolerance),
    )
    weights = dict(resolved.objective_weights)
    parameters, allocation, operating_point = _physical_description(s)

    robust = build_model_set(s)
    try:
        return Problem(
            plant=resolved.plant,
            loops=tuple(loops),
            scenarios=scenarios,
            requirements=tuple(requirements),
            objective=Objective(
                kind=ObjectiveKind(s.objective.type), weights=weights, effort_weight=float(s.objective.effort_weight)
            ),
            horizon=horizon,
            dt=resolved.sample_time,
            method=Method(s.controller.method),
            prewarp=s.controller.prewarp,
            solver=solver,
            verification=verification,
            name=s.name or Path(str(s.source)).stem,
            plant_parameters=parameters,
            operating_point=operating_point,
            allocation=allocation,
            robust=robust,
            start_gains=_stored_start(resolved, loops),
            disturbance_inputs=resolved.disturbance_inputs,
        )
    except ValueError as exc:
        raise SpecError(str(exc), file=str(s.source)) from exc


def _stored_start(resolved: ResolvedSpec, loops: list[LoopConfig]) -> tuple[PIDGains, ...] | None:
    """The loops' stored gains as a start for the optimizer, when every loop has them."""
    stored = [lp.stored_gains for lp in resolved.loops]
    gains = [g for g in stored if g is not None]
    if not stored or len(gains) != len(stored):
        return None
    return tuple(cfg.conform(g) for cfg, g in zip(loops, gains))


#: (name, value, unit) rows of a plant's description
Rows = tuple[tuple[str, float, str], ...]


def _physical_description(spec: Spec) -> tuple[Rows, tuple[tuple[float, ...], ...] | None, Rows]:
    """Parameter rows (name, value, unit), the allocation matrix and the operating point of the plant.

    An ``xytheta_stage`` plant gives its parameters and allocation; a ``model`` plant its parameters as
    written and its operating point; the other kinds nothing.
    """
    stage = spec.plant.xytheta_stage
    if stage is None:
        parameters, operating_point = model_description(spec)
        return parameters, None, operating_point

    params = XYThetaParameters().replace(**stage.parameters) if stage.parameters else XYThetaParameters()
    units = XYThetaParameters.units()
    rows = tuple(
        (name, float(value), units.get(name, ""))
        for name, value in params.as_dict().items()
        if isinstance(value, (int, float))
    )
    matrix = stage.allocation if stage.allocation is not None else default_allocation(params)
    return rows, tuple(tuple(float(v) for v in row) for row in matrix), ()


_MIN_SAMPLES = 20  # fewer samples per horizon than this is a unit slip, not a design


def run_spec(
    spec: Spec,
    *,
    progress: Progress | None = None,
    time_limit: float | None = None,
    meanwhile: Callable[[], object] | None = None,
) -> SynthesisResult:
    """Synthesize the controllers a spec asks for (no files written); ``time_limit`` in s bounds the whole synthesis.

    ``meanwhile`` is done at most once while the starts are solved (see :func:`~pidsynth.synthesis.synthesize`).
    """
    worker_count()  # (a bad PIDSYNTH_WORKERS is bad input: said before any work)
    with single_blas_thread():
        return _run_spec(spec, progress, time_limit, meanwhile)


def _run_spec(
    spec: Spec, progress: Progress | None, time_limit: float | None, meanwhile: Callable[[], object] | None
) -> SynthesisResult:
    problem = problem_from_spec(spec)
    if problem.samples > 20000:
        raise SpecError(
            f"the horizon {problem.horizon:g} s holds {problem.samples} samples of {problem.step:g} s; "
            "shorten 'horizon' or raise 'sample_time' (at most 20000 samples)",
            file=spec.source,
        )
    if problem.dt is not None and problem.samples < _MIN_SAMPLES:
        raise spec_error(
            spec,
            "sample_time",
            f"the sample time {problem.dt:g} s leaves {problem.samples} samples in the {problem.horizon:g} s "
            f"horizon, fewer than {_MIN_SAMPLES}: is the unit right (ms rather than s)? Shorten 'sample_time' "
            "or lengthen 'horizon'",
        )
    if problem.solver.method == "convex":
        try:
            result = synthesize_convex(problem, progress=progress)
        except NotApplicableError as exc:
            raise SpecError(f"solver.method convex: {exc}", file=spec.source, field="solver.method") from exc
    else:
        result = synthesize(problem, progress=progress, time_limit=time_limit, meanwhile=meanwhile)
    report = nonlinear_check(spec, result.problem, result.gains, result.verdict, result.evaluation)
    if report is not None and progress is not None:
        on_model = "met" if report.met else "NOT met"
        left = f"; outside the linear range: {', '.join(report.left_linear_range)}" if report.left_linear_range else ""
        progress(
            f"nonlinear model: {on_model} ({len(report.scenarios)} scenarios simulated in {report.time_s:.2f} s{left})"
        )
        for note in report.operating_point.notes:
            progress(f"note: {note}")
    return with_nonlinear(result, report)


def nonlinear_check(
    spec: Spec,
    problem: Problem,
    gains: Sequence[PIDGains],
    verdict: Verdict,
    evaluation: Evaluation | None = None,
) -> NonlinearReport | None:
    """The design verified on the nonlinear equations of a ``model`` plant (None for the other plant kinds).

    Parameters
    ----------
    spec
        The spec; its ``plant.model`` section gives the equations and the operating point.
    problem
        The problem from :func:`problem_from_spec` (its plant is the linearization).
    gains
        The design to check.
    verdict
        Its linear verdict: each time-domain row is measured again.
    evaluation
        Its linear evaluation (the linear prediction); None: simulated again.

    Returns
    -------
    NonlinearReport or None
        The rows, the scenarios that left the linear range and the simulation time; None for a plant
        without equations, and for a model whose equations are affine with no state or input limits
        (its linearization is the model: the linear verification is exact).
    """
    found = model_operating_point(spec)
    if found is None:
        return None
    model, point = found
    if model.is_linear:
        # affine equations without limits: the linear verification is already exact
        return None
    return verify_nonlinear(problem, model, point, list(gains), verdict, evaluation)


def with_nonlinear(result: SynthesisResult, report: NonlinearReport | None) -> SynthesisResult:
    """``result`` with its nonlinear report; a ``met`` status becomes ``not_met`` when the nonlinear model fails.

    The other statuses (``not_met``, ``solver_failed``, ``time_limit``) stand
    as they are: the linear verdict already decided them.
    """
    if report is None:
        return result
    status = result.status
    if status is SynthesisStatus.MET and not report.met:
        status = SynthesisStatus.NOT_MET
    return replace(result, status=status, nonlinear=report)


def exit_code(result: SynthesisResult) -> int:
    """The exit code of a run: 0 met, 1 not met, 3 solver failure.

    ``met`` is the status: every hard requirement holds on the linearization
    and, for a ``model`` plant, on the nonlinear model too.
    """
    return {"met": 0, "not_met": 1}.get(result.status, 3)
