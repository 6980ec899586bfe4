"""Checks for hand-written tests and CI: does a stored controller still meet its spec?

Two entry points:

* :func:`check` re-verifies the controller a spec stores (each loop's
  ``gains``, or the ``result.json`` named by ``check: {result: ...}``) against
  the spec's *current* plant and requirements, without optimizing;
* :func:`assert_meets` raises an :class:`AssertionError` whose message lists
  every requirement that is not met, one line each::

      x: overshoot 7.2 % > limit 5 % (scenario step-x)

The pytest plugin (:mod:`pidsynth.pytest_plugin`) builds on both.

A spec whose plant is a ``model`` is checked on the linearization and again
on the nonlinear equations with the deployed recurrence in the loop
(:mod:`pidsynth.verification.nonlinear`): a stored controller meets its spec
only when every hard requirement holds on both, and a failure on the
nonlinear model reads ``... (scenario step-y2) on the nonlinear model``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pidsynth.constraints.base import Requirement, RequirementResult
from pidsynth.constraints.registry import REQUIREMENT_TYPES
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import SpecError
from pidsynth.pipeline import nonlinear_check, problem_from_spec
from pidsynth.problem import LoopConfig, Problem
from pidsynth.spec import ResolvedLoop, Spec, load_spec, resolve, spec_error
from pidsynth.synthesis.result import SynthesisResult
from pidsynth.verification.nonlinear import NonlinearReport, NonlinearRow
from pidsynth.verification.robust import verify_gains, verify_models
from pidsynth.verification.verdict import Verdict

__all__ = [
    "CheckResult",
    "Finding",
    "assert_meets",
    "check",
    "check_design",
    "describe_finding",
    "findings",
    "has_stored_design",
    "nonlinear_finding",
    "stored_design",
]


@dataclass(frozen=True)
class CheckResult:
    """A stored controller re-verified against a spec.

    Attributes
    ----------
    name
        The problem's name (the spec's ``name`` or its file stem).
    problem
        The resolved :class:`~pidsynth.problem.Problem`.
    gains
        One :class:`PIDGains` per loop, in the problem's loop order.
    verdict
        The verified :class:`~pidsynth.synthesis.synthesize.Verdict`.
    source
        Where the gains came from: ``"stored gains"`` or the result.json path.
    worst_models
        Robust specs: per verdict row, the label of the plant model whose
        result it is (each row is the requirement on its worst model); empty otherwise.
    nonlinear
        A ``model`` plant: the controller verified on the nonlinear equations
        (one row per verdict row); None for the other plant kinds.
    """

    name: str
    problem: Problem
    gains: tuple[PIDGains, ...]
    verdict: Verdict
    source: str
    worst_models: tuple[str, ...] = ()
    nonlinear: NonlinearReport | None = None

    @property
    def met(self) -> bool:
        """Every hard requirement verified as met, on the nonlinear model too when there is one."""
        return bool(self.verdict.met) and (self.nonlinear is None or self.nonlinear.met)


@dataclass(frozen=True)
class Finding:
    """One requirement instance, in display units, ready to be printed.

    Attributes
    ----------
    name, loop, scenario
        Requirement type (or its spec label), loop name (None: the whole loop
        set, e.g. stability) and scenario (None for frequency-domain ones).
    measured, limit
        Verified value and limit in display units (``%``, ``deg``, ``dB``, ...).
    unit
        The display unit (may be empty).
    upper
        True for an upper limit (``measured <= limit``).
    met, hard
        The verdict and whether the requirement is a constraint.
    margin
        Signed distance to the limit in display units (>= 0 met).
    model
        Robust specs: the plant model the value belongs to (the requirement's worst); else None.
    nonlinear
        True when the value was measured on the nonlinear equations of a ``model`` plant.
    """

    name: str
    loop: str | None
    scenario: str | None
    measured: float
    limit: float
    unit: str
    upper: bool
    met: bool
    hard: bool
    margin: float
    model: str | None = None
    nonlinear: bool = False


#: A spec as the checks take it: validated, or the path of its file.
SpecSource = Spec | str | Path
#: A result as :func:`findings` and :func:`assert_meets` take it (see there).
ResultSource = SynthesisResult | CheckResult | Verdict | Mapping[str, Any] | str | Path


# ---------------------------------------------------------------------- the stored design
def _load(spec: SpecSource) -> Spec:
    """The validated spec of ``spec``; a TypeError for anything else (the checks are called from user code)."""
    if isinstance(spec, Spec):
        return spec
    if isinstance(spec, (str, Path)):
        return load_spec(spec)
    raise TypeError(
        f"expected a Spec or the path of a spec file, found {type(spec).__name__}; "
        "load one with pidsynth.spec.load_spec"
    )


def _result_path(spec: Spec, result: str) -> Path:
    """``check.result`` (``result``) as a path: relative to the spec file, else to the working directory."""
    written = Path(result)
    if written.is_absolute():
        return written
    source = Path(str(spec.source))
    base = source.parent if source.suffix in (".yaml", ".yml") and source.exists() else Path.cwd()
    return base / written


def _gains_from_rows(
    rows: Sequence[Mapping[str, Any]],
    loops: Sequence[ResolvedLoop | LoopConfig],
    where: str,
    spec: Spec | None = None,
) -> tuple[PIDGains, ...]:
    by_name = {str(row.get("name")): row for row in rows}
    gains = []
    for lp in loops:
        row = by_name.get(lp.name)
        if row is None:
            message = (
                f"{where} has no gains for loop {lp.name!r} (it has {', '.join(sorted(by_name)) or 'none'}); "
                "rerun 'pidsynth run' for this spec or rename the loop"
            )
            if spec is not None:
                raise spec_error(spec, "check.result", message)
            raise SpecError(message)
        try:
            kd = float(row.get("kd") or 0.0)
            gains.append(
                PIDGains(
                    kp=float(row["kp"]),
                    ki=float(row.get("ki") or 0.0),
                    kd=kd,
                    tf=float(row.get("tf") or 0.0) if kd else 0.0,
                    b=float(row.get("b", 1.0)),
                    c=float(row.get("c", 1.0)),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise SpecError(f"{where}: loop {lp.name!r} needs numbers kp, ki, kd, tf: {exc}") from exc
    return tuple(gains)


def stored_design(spec: SpecSource) -> tuple[tuple[PIDGains, ...], str]:
    """The controller a spec stores and where it came from (``"stored gains"`` or a path).

    Raises
    ------
    SpecError
        When the spec stores no complete design, or ``check.result`` cannot be read.
    """
    spec = _load(spec)
    resolved = resolve(spec)
    if spec.check is not None:
        if any(lp.spec.gains is not None for lp in resolved.loops):
            raise spec_error(spec, "check.result", "give either 'check.result' or the loops' 'gains', not both")
        path = _result_path(spec, spec.check.result)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise spec_error(
                spec,
                "check.result",
                f"cannot read {path}: {exc.strerror or exc}; write it with 'pidsynth run SPEC --out DIR'",
            ) from exc
        except json.JSONDecodeError as exc:
            raise spec_error(spec, "check.result", f"{path} is not JSON ({exc.msg} at line {exc.lineno})") from exc
        rows = data.get("loops") if isinstance(data, dict) else None
        if not isinstance(rows, list):
            raise spec_error(spec, "check.result", f"{path} has no 'loops' list; is it a pidsynth result.json?")
        return _gains_from_rows(rows, resolved.loops, str(path), spec), str(path)
    stored = [lp.stored_gains for lp in resolved.loops]
    gains = tuple(g for g in stored if g is not None)
    if len(gains) != len(stored):
        missing = [lp.name for lp, g in zip(resolved.loops, stored) if g is None]
        raise spec_error(
            spec,
            "controller.loops",
            f"check mode needs a stored controller: loop(s) {', '.join(missing)} have no 'gains'; "
            "add 'gains: {kp: ..., ki: ..., kd: ...}' to every loop or 'check: {result: result.json}'",
        )
    return gains, "stored gains"


def has_stored_design(spec: SpecSource) -> bool:
    """Whether ``spec`` names a ``check.result`` or gives ``gains`` for at least one loop.

    A spec that stores gains for some loops but not all is a mistake that
    :func:`stored_design` reports; this only tells a spec meant for checking
    from one meant for synthesis.
    """
    spec = _load(spec)
    return spec.check is not None or any(lp.gains is not None for lp in spec.controller.loops or ())


def check_design(spec: SpecSource) -> CheckResult:
    """Re-verify the stored controller of ``spec`` (a :class:`~pidsynth.spec.Spec` or a path).

    Nothing is optimized: the gains are verified on the spec's current plant
    by the same independent verifier that ``pidsynth run`` reports, and for a
    ``model`` plant on its nonlinear equations too.
    """
    spec = _load(spec)
    gains, source = stored_design(spec)
    problem = problem_from_spec(spec)
    if problem.robust is not None:
        checked = verify_models(problem, list(gains))
        nonlinear = nonlinear_check(spec, problem, gains, checked.verdict, checked.evaluation)
        return CheckResult(problem.name, problem, gains, checked.verdict, source, checked.worst_models, nonlinear)
    verdict, evaluation = verify_gains(problem, list(gains))
    nonlinear = nonlinear_check(spec, problem, gains, verdict, evaluation)
    return CheckResult(problem.name, problem, gains, verdict, source, nonlinear=nonlinear)


def worst_model(outcome: CheckResult | SynthesisResult, index: int) -> str | None:
    """The plant model of row ``index`` of a robust check or result (None for a single-model design)."""
    if isinstance(outcome, CheckResult):
        models = outcome.worst_models
    else:
        models = outcome.robust.worst_models if outcome.robust is not None else ()
    return models[index] if 0 <= index < len(models) else None


def check(spec: SpecSource) -> Verdict:
    """The verified :class:`~pidsynth.synthesis.synthesize.Verdict` of the spec's stored controller.

    The linear verdict only; :func:`check_design` also gives the nonlinear
    model's rows of a ``model`` plant (:attr:`CheckResult.nonlinear`).
    """
    return check_design(spec).verdict


# ---------------------------------------------------------------------- findings
def _nan_if_none(value: float | None) -> float:
    """A display value, NaN where there is none (as for a result.json row without it)."""
    return math.nan if value is None else value


def _finding(
    req: Requirement,
    where: tuple[str, str | None, str | None],
    measured: float | None,
    verdict: tuple[bool, bool],
    problem: Problem | None,
    model: str | None = None,
    *,
    nonlinear: bool = False,
) -> Finding:
    """One row in display units; ``where`` is (name, loop, scenario), ``verdict`` (met, hard)."""
    name, loop, scenario = where
    shown = _nan_if_none(req.to_display(measured))
    limit = _nan_if_none(req.to_display(req.limit))
    unit = req.unit
    if req.kind == "peak_control" and problem is not None:
        # a peak control limit is in the plant input's own unit
        for lp in problem.loops:
            if lp.name == loop:
                unit = problem.plant.input_units[lp.input] or ""
    margin = (limit - shown) if req.upper else (shown - limit)
    met, hard = verdict
    return Finding(
        name,
        loop,
        scenario,
        shown,
        limit,
        unit,
        bool(req.upper),
        bool(met),
        bool(hard),
        margin,
        model,
        nonlinear=nonlinear,
    )


def finding_of(
    r: RequirementResult, name: str | None = None, problem: Problem | None = None, model: str | None = None
) -> Finding:
    return _finding(r.requirement, (name or r.name, r.loop, r.scenario), r.measured, (r.met, r.hard), problem, model)


def nonlinear_finding(outcome: CheckResult | SynthesisResult, index: int, name: str | None = None) -> Finding | None:
    """Row ``index`` of the verdict as measured on the nonlinear model (None: no model, or a frequency-domain row)."""
    report = outcome.nonlinear
    if report is None or not 0 <= index < len(report.rows):
        return None
    return _nonlinear_finding_of(report.rows[index], name, outcome.problem)


def _nonlinear_finding_of(row: NonlinearRow, name: str | None, problem: Problem) -> Finding | None:
    if not row.applicable or row.measured is None:
        return None
    where = (name or row.name, row.loop, row.scenario)
    return _finding(row.requirement, where, row.measured, (bool(row.met), row.hard), problem, nonlinear=True)


def _nonlinear_findings(report: NonlinearReport | None, problem: Problem) -> tuple[Finding, ...]:
    if report is None:
        return ()
    found = (_nonlinear_finding_of(row, None, problem) for row in report.rows)
    return tuple(f for f in found if f is not None)


def _finding_from_row(row: Mapping[str, Any]) -> Finding:
    def number(value: Any) -> float:
        if value is None:
            return math.nan
        return float(value)  # "inf" strings of result.json parse as floats

    measured, limit = number(row.get("measured_display")), number(row.get("limit_display"))
    kind = REQUIREMENT_TYPES.get(str(row.get("name")))
    upper = bool(kind.upper) if kind is not None else measured > limit
    margin = (limit - measured) if upper else (measured - limit)
    if math.isnan(margin):
        margin = number(row.get("margin"))
    met = bool(row.get("met"))
    return Finding(
        str(row.get("name")),
        row.get("loop"),
        row.get("scenario"),
        measured,
        limit,
        str(row.get("unit") or ""),
        upper,
        met,
        bool(row.get("hard", True)),
        margin,
    )


def _nonlinear_from_row(row: Mapping[str, Any]) -> Finding | None:
    """The nonlinear cell of a result.json requirement row as a finding (None where it has none)."""
    cell = row.get("nonlinear")
    if not isinstance(cell, Mapping):
        return None
    linear = _finding_from_row(row)
    measured = math.nan if cell.get("measured_display") is None else float(cell["measured_display"])
    margin = (linear.limit - measured) if linear.upper else (measured - linear.limit)
    return replace(linear, measured=measured, met=bool(cell.get("met")), margin=margin, nonlinear=True)


def findings(result: ResultSource, spec: SpecSource | None = None) -> tuple[Finding, ...]:
    """Every requirement instance of a result, verified (see :func:`assert_meets` for the inputs)."""
    if spec is not None:
        verdict, problem, nonlinear = _reverify(result, spec)
        linear = tuple(finding_of(r, problem=problem) for r in verdict.requirements)
        return linear + _nonlinear_findings(nonlinear, problem)
    if isinstance(result, (str, Path)) and Path(result).suffix in (".yaml", ".yml"):
        result = check_design(result)
    if isinstance(result, (SynthesisResult, CheckResult)):
        linear = tuple(finding_of(r, problem=result.problem) for r in result.verdict.requirements)
        return linear + _nonlinear_findings(result.nonlinear, result.problem)
    if isinstance(result, Verdict):
        return tuple(finding_of(r) for r in result.requirements)
    data = _result_data(result)
    rows = data.get("requirements")
    if not isinstance(rows, list):
        raise ValueError(
            "expected a pidsynth result.json with a 'requirements' list; "
            f"found keys {', '.join(map(str, data)) or 'none'}"
        )
    cells = (_nonlinear_from_row(row) for row in rows)
    return tuple(_finding_from_row(row) for row in rows) + tuple(f for f in cells if f is not None)


def _result_data(result: ResultSource) -> Mapping[str, Any]:
    if isinstance(result, Mapping):
        return result
    if isinstance(result, (str, Path)):
        path = Path(result)
        if path.is_dir():
            path = path / "result.json"
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise FileNotFoundError(
                f"cannot read the result {path}: {exc.strerror or exc}; "
                "pass a result.json, its directory, a SynthesisResult or a spec file"
            ) from exc
    raise TypeError(
        f"expected a SynthesisResult, CheckResult, Verdict, result.json path or dict, found {type(result).__name__}"
    )


def _reverify(result: ResultSource, spec: SpecSource) -> tuple[Verdict, Problem, NonlinearReport | None]:
    """The verdict of ``result``'s gains on ``spec``'s plant and requirements, the problem and the nonlinear check."""
    spec = _load(spec)
    problem = problem_from_spec(spec)
    if isinstance(result, (SynthesisResult, CheckResult)):
        rows = [
            {"name": lp.name, "kp": g.kp, "ki": g.ki, "kd": g.kd, "tf": g.tf, "b": g.b, "c": g.c}
            for lp, g in zip(result.problem.loops, result.gains)
        ]
        where = "the result"
    else:
        rows = _result_data(result).get("loops") or []
        where = str(result) if isinstance(result, (str, Path)) else "the result"
    gains = _gains_from_rows(rows, problem.loops, where)
    verdict, evaluation = verify_gains(problem, list(gains))
    return verdict, problem, nonlinear_check(spec, problem, gains, verdict, evaluation)


def _number(value: float) -> str:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.4g}"


def describe_finding(f: Finding) -> str:
    """``"x: overshoot 7.2 % > limit 5 % (scenario step-x)"`` (or ``<=`` when met)."""
    unit = f" {f.unit}" if f.unit else ""
    if f.met:
        op = "<=" if f.upper else ">="
    else:
        op = ">" if f.upper else "<"
    where = f" (scenario {f.scenario})" if f.scenario else ""
    if f.model is not None:
        where += f" on model {f.model}"
    if f.nonlinear:
        where += " on the nonlinear model"
    soft = "" if f.hard else " [soft]"
    return (
        f"{f.loop or 'all loops'}: {f.name} {_number(f.measured)}{unit} {op} limit "
        f"{_number(f.limit)}{unit}{where}{soft}"
    )


def assert_meets(result: ResultSource, spec: SpecSource | None = None) -> None:
    """Fail with one line per unmet hard requirement.

    Parameters
    ----------
    result
        A :class:`~pidsynth.synthesis.synthesize.SynthesisResult`, a
        :class:`CheckResult`, a ``Verdict``, a ``result.json`` path (or its
        directory, or the loaded dict), or a spec file path (its stored
        controller is checked).
    spec
        Optional spec (object or path): the result's gains are re-verified
        against this spec's plant and requirements instead of trusting the
        verdict stored with the result.

    Raises
    ------
    AssertionError
        With a header (how many requirements failed) and one line per failure.
    """
    table = findings(result, spec)
    failed = [f for f in table if f.hard and not f.met]
    if not failed:
        return
    label = _label(result, spec)
    # a requirement that fails on the linearization and on the nonlinear model is one requirement, two lines
    linear_failed = {(f.name, f.loop, f.scenario) for f in failed if not f.nonlinear}
    only_nonlinear = {(f.name, f.loop, f.scenario) for f in failed if f.nonlinear} - linear_failed
    count = sum(not f.nonlinear for f in failed) + len(only_nonlinear)
    total = sum(f.hard for f in table if not f.nonlinear)
    lines = [f"{count} of {total} hard requirements not met{label}:"]
    lines += [f"  {describe_finding(f)}" for f in failed]
    soft = [f for f in table if not f.hard and not f.met]
    if soft:
        lines.append(f"  (and {len(soft)} soft requirement(s) not met)")
    raise AssertionError("\n".join(lines))


def _label(result: ResultSource, spec: SpecSource | None) -> str:
    if spec is not None:
        return f" (spec {Path(str(spec if isinstance(spec, (str, Path)) else spec.source)).name})"
    name = getattr(getattr(result, "problem", None), "name", None)
    if name:
        return f" ({name})"
    if isinstance(result, (str, Path)):
        return f" ({Path(result).name})"
    return ""
