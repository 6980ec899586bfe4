"""Running one sweep point and the record it leaves.

:func:`run_point` is an ordinary run (:func:`pidsynth.pipeline.run_spec`)
reduced to named numbers: status, verified objective, every verified
requirement, the classical baselines' verified values and the gains. It never
raises: a point whose spec is invalid or whose solve fails is recorded with
its error, so a sweep always finishes.

Warm start: a spec whose loops all store ``gains`` is also started from them
(the start ``stored``); with ``warm_start: true`` a serial sweep stores each
finished point's gains in the next point's spec (see
:func:`pidsynth.sweep.run.run_sweep`). Otherwise each point ranks the classical
starts its spec asks for.

Values are in display units: percentages for overshoot, steady-state error
and coupling, degrees for phase margins, dB for gain margins, seconds, 1/s
for the stability decay rate, the signal's unit for peak control.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from pidsynth.constraints.base import RequirementResult
from pidsynth.errors import SpecError
from pidsynth.json_numbers import decode_float, encode_float
from pidsynth.pipeline import run_spec
from pidsynth.problem import Problem
from pidsynth.spec import Spec, parse_spec
from pidsynth.sweep.expand import spec_hash as hash_of

__all__ = [
    "LOWER_LIMIT_TYPES",
    "BaselineValue",
    "LoopGains",
    "PointResult",
    "RequirementValue",
    "point_from_dict",
    "point_to_dict",
    "run_job",
    "run_point",
]

# requirement types whose verified value must stay above the limit (larger is better)
LOWER_LIMIT_TYPES = frozenset({"gain_margin", "phase_margin", "stability"})
FINISHED = ("met", "not_met")


@dataclass(frozen=True)
class RequirementValue:
    """One verified requirement instance of a point (display units).

    Attributes
    ----------
    key
        The metric name in tables and Pareto pairs: the requirement's name,
        with ``/loop`` when the spec has several loops and ``/scenario`` when
        the requirement is measured per scenario of several.
    name, type, loop, scenario, unit
        As in ``result.json``.
    limit, measured
        The limit and the verified value.
    met
        Whether the verified value meets the limit.
    """

    key: str
    name: str
    type: str
    loop: str | None
    scenario: str | None
    unit: str
    limit: float | None
    measured: float | None
    met: bool


@dataclass(frozen=True)
class BaselineValue:
    """A classical rule's design at a point, verified the same way."""

    rule: str
    objective: float | None
    met: bool
    requirements: tuple[RequirementValue, ...] = ()


@dataclass(frozen=True)
class LoopGains:
    """The synthesized gains of one loop (parallel form)."""

    loop: str
    kp: float
    ki: float
    kd: float
    tf: float


@dataclass(frozen=True)
class PointResult:
    """The outcome of one sweep point.

    Attributes
    ----------
    index, base, values, spec_hash
        Which point (see :class:`~pidsynth.sweep.expand.SweepPoint`).
    status
        ``met``, ``not_met``, another solver status, or ``failed`` (an error).
    objective, objective_type
        The verified objective and its kind (``iae``, ...).
    requirements, baselines, gains
        Verified requirements, classical baselines and the design's gains.
    solve_time_s
        The optimizer's time; ``time_s`` the whole run of the point.
    error
        The error's first line when the point failed.
    """

    index: int
    base: str
    values: dict[str, Any]
    spec_hash: str
    status: str
    objective: float | None = None
    objective_type: str | None = None
    requirements: tuple[RequirementValue, ...] = ()
    baselines: tuple[BaselineValue, ...] = ()
    gains: tuple[LoopGains, ...] = ()
    solve_time_s: float | None = None
    time_s: float | None = None
    error: str | None = None
    worker: str | None = field(default=None, compare=False)

    @property
    def finished(self) -> bool:
        """The point produced a verified design (met or not)."""
        return self.status in FINISHED

    def metric(self, key: str) -> float | None:
        """``objective`` or a requirement's verified value by key (None if absent)."""
        return _metric(self.objective, self.requirements, key)


def _metric(objective: float | None, requirements: tuple[RequirementValue, ...], key: str) -> float | None:
    if key == "objective":
        return objective
    for r in requirements:
        if r.key == key:
            return r.measured
    return None


def baseline_metric(baseline: BaselineValue, key: str) -> float | None:
    """A baseline's verified objective or requirement value by key."""
    return _metric(baseline.objective, baseline.requirements, key)


def _number(value: Any) -> float | None:
    if value is None:
        return None
    number = float(value)
    return None if math.isnan(number) else number


def _requirement_values(problem: Problem, rows: Iterable[RequirementResult]) -> tuple[RequirementValue, ...]:
    several_loops = len(problem.loops) > 1
    several_scenarios = len(problem.scenarios) > 1
    values = []
    for r in rows:
        req = r.requirement
        key = r.name
        if several_loops and r.loop:
            key += f"/{r.loop}"
        if several_scenarios and r.scenario:
            key += f"/{r.scenario}"
        values.append(
            RequirementValue(
                key=key,
                name=r.name,
                type=req.kind,
                loop=r.loop,
                scenario=r.scenario,
                unit=req.unit,
                limit=_number(req.to_display(r.limit)),
                measured=_number(req.to_display(r.measured)),
                met=bool(r.met),
            )
        )
    return tuple(values)


def run_point(
    spec: Spec, *, index: int = 0, base: str = "", values: dict[str, Any] | None = None, spec_hash: str | None = None
) -> PointResult:
    """Synthesize and verify one point's spec; never raises.

    Parameters
    ----------
    spec
        A validated :class:`~pidsynth.spec.Spec`.
    index, base, values, spec_hash
        Identify the point in its sweep (the hash is computed when not given).

    Returns
    -------
    PointResult
        ``status`` ``failed`` with the error message if anything went wrong.
    """

    started = time.perf_counter()
    worker = f"{platform.node()}:{os.getpid()}"
    digest = spec_hash or hash_of(spec)
    values = dict(values or {})
    try:
        result = run_spec(spec)
        problem = result.problem
        baselines = tuple(
            BaselineValue(
                rule=b.rule,
                objective=_number(b.verdict.objective),
                met=bool(b.verdict.met),
                requirements=_requirement_values(problem, b.verdict.requirements),
            )
            for b in result.baselines
        )
        gains = tuple(
            LoopGains(lp.name, float(g.kp), float(g.ki), float(g.kd), float(g.tf))
            for lp, g in zip(problem.loops, result.gains)
        )
        return PointResult(
            index=index,
            base=base,
            values=values,
            spec_hash=digest,
            status=str(result.status),
            objective=_number(result.verdict.objective),
            objective_type=problem.objective.kind.value,
            requirements=_requirement_values(problem, result.verdict.requirements),
            baselines=baselines,
            gains=gains,
            solve_time_s=_number(result.solver.solve_time_s),
            time_s=time.perf_counter() - started,
            worker=worker,
        )
    except Exception as exc:
        return PointResult(
            index=index,
            base=base,
            values=values,
            spec_hash=digest,
            status="failed",
            time_s=time.perf_counter() - started,
            error=_error_text(exc),
            worker=worker,
        )


def _error_text(exc: BaseException) -> str:
    if isinstance(exc, SpecError):
        return f"{exc.field}: {exc.message}" if exc.field else exc.message
    text = str(exc).strip()
    first = text.splitlines()[0] if text else ""
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


def run_job(job: tuple[str, int, str, dict[str, Any], str]) -> PointResult:
    """Run a point given as ``(spec text, index, base, values, hash)`` (a picklable job for workers)."""
    text, index, base, values, digest = job
    try:
        spec = parse_spec(text, source=f"{base} (point {index})")
    except Exception as exc:
        return PointResult(
            index=index, base=base, values=dict(values), spec_hash=digest, status="failed", error=_error_text(exc)
        )
    return run_point(spec, index=index, base=base, values=values, spec_hash=digest)


# ------------------------------------------------------------------------------ JSON records
def _decode(value: Any) -> float | None:
    return None if value is None else decode_float(value)


def _requirement_dict(r: RequirementValue) -> dict[str, Any]:
    return {
        "key": r.key,
        "name": r.name,
        "type": r.type,
        "loop": r.loop,
        "scenario": r.scenario,
        "unit": r.unit,
        "limit": encode_float(r.limit),
        "measured": encode_float(r.measured),
        "met": r.met,
    }


def _requirement_from(d: dict[str, Any]) -> RequirementValue:
    return RequirementValue(
        key=d["key"],
        name=d["name"],
        type=d["type"],
        loop=d["loop"],
        scenario=d["scenario"],
        unit=d["unit"],
        limit=_decode(d["limit"]),
        measured=_decode(d["measured"]),
        met=bool(d["met"]),
    )


def point_to_dict(point: PointResult) -> dict[str, Any]:
    """A JSON-ready record of a point (infinities as ``"inf"``)."""
    return {
        "index": point.index,
        "base": point.base,
        "values": point.values,
        "spec_hash": point.spec_hash,
        "status": point.status,
        "objective": encode_float(point.objective),
        "objective_type": point.objective_type,
        "requirements": [_requirement_dict(r) for r in point.requirements],
        "baselines": [
            {
                "rule": b.rule,
                "objective": encode_float(b.objective),
                "met": b.met,
                "requirements": [_requirement_dict(r) for r in b.requirements],
            }
            for b in point.baselines
        ],
        "gains": [{"loop": g.loop, "kp": g.kp, "ki": g.ki, "kd": g.kd, "tf": g.tf} for g in point.gains],
        "solve_time_s": point.solve_time_s,
        "time_s": point.time_s,
        "error": point.error,
        "worker": point.worker,
    }


def point_from_dict(d: dict[str, Any]) -> PointResult:
    """The inverse of :func:`point_to_dict`."""
    return PointResult(
        index=int(d["index"]),
        base=d["base"],
        values=dict(d["values"]),
        spec_hash=d["spec_hash"],
        status=d["status"],
        objective=_decode(d["objective"]),
        objective_type=d.get("objective_type"),
        requirements=tuple(_requirement_from(r) for r in d["requirements"]),
        baselines=tuple(
            BaselineValue(
                b["rule"],
                _decode(b["objective"]),
                bool(b["met"]),
                tuple(_requirement_from(r) for r in b["requirements"]),
            )
            for b in d["baselines"]
        ),
        gains=tuple(LoopGains(g["loop"], g["kp"], g["ki"], g["kd"], g["tf"]) for g in d["gains"]),
        solve_time_s=d.get("solve_time_s"),
        time_s=d.get("time_s"),
        error=d.get("error"),
        worker=d.get("worker"),
    )
