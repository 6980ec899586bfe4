"""``result.json`` (schema 1) and the text summary, written atomically.

JSON has no infinity: ``inf`` is written as the string ``"inf"`` (``"-inf"``),
NaN as ``null``, as everywhere in pidsynth's JSON output. Timings live under
``solver`` and ``timings`` only (and, for a ``model`` plant, in the
``simulation_time_s`` fields of ``nonlinear``), so two runs of one spec differ
nowhere else.

Robust (multi-model) synthesis adds one key, ``robust`` (absent otherwise;
schema 1 is unchanged for single-model results): ``objective`` (``worst`` or
``mean``), ``met_on_all``, ``models`` (per optimization model, nominal first:
``label``, ``met``, ``stable``, ``objective``, ``requirements`` rows as at the
top level), ``worst_models`` (per top-level requirement row, the label of the
model whose result it is: the top-level rows are each requirement's worst model)
and ``monte_carlo`` (``null`` or ``count``, ``seed``, ``met``, ``fraction_met``,
``failed_models`` and ``worst``: per requirement instance ``name``, ``loop``,
``scenario``, ``limit``, ``measured``, ``margin``, ``met``, ``hard``, ``model``,
``unit``, ``limit_display``, ``measured_display``).

Nonlinear verification (a plant of kind ``model``): every requirement row
has a key ``nonlinear``, ``{"measured", "measured_display", "met", "margin",
"detail"}`` where the row was measured again on the nonlinear equations and
``null`` where it is not (a frequency-domain or pole row, a baseline, a plant
without equations). The top-level ``nonlinear`` is ``null`` for the other
plant kinds, else ``met``, ``threshold``, ``left_linear_range`` (scenario
names), ``simulation_time_s``, ``operating_point`` (``states``, ``inputs``,
``outputs``: name -> value), ``loops`` (the deployed limits in deviation
variables: ``name``, ``input``, ``u_min``, ``u_max``, ``rate_limit``,
``anti_windup``) and ``scenarios`` (``name``, ``left_linear_range``,
``deviation``, ``limited``, ``out_of_range``, ``failure``, ``note``,
``simulation_time_s``).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from pidsynth.analysis.loops import json_value
from pidsynth.constraints.base import RequirementResult
from pidsynth.controller.gains import PIDGains
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.result import Baseline, SynthesisResult
from pidsynth.verification.nonlinear import NonlinearReport, NonlinearRow
from pidsynth.verification.verdict import Verdict

SCHEMA = 1


def plant_record(plant: Plant) -> dict[str, Any]:
    """The plant's signals, units and dead times as plain JSON values (no matrices).

    ``input_delay`` has one entry per column of B: per input, or per delay
    channel where ``input_map`` gives each channel's input (a transfer matrix
    whose elements have dead times of their own). ``element_delays`` is the
    total dead time of every element (outputs x inputs, s; null where the
    element is zero), whatever the realization.
    """
    delays = plant.element_delays()
    return {
        "name": plant.name,
        "inputs": list(plant.input_names),
        "outputs": list(plant.output_names),
        "input_units": list(plant.input_units),
        "output_units": list(plant.output_units),
        "input_delay": list(plant.input_delay),
        "output_delay": list(plant.output_delay),
        "input_map": list(plant.input_map) if plant.input_map is not None else None,
        "element_delays": [[None if math.isnan(v) else float(v) for v in row] for row in delays],
        "delay_model": plant.delay_model,
        "states": plant.nstates,
    }


#: how much worse than a baseline that meets every requirement an optimum may be before it is flagged
WORSE_THAN_BASELINE = 0.01


def best_baseline(result: SynthesisResult) -> Baseline | None:
    """The classical baseline with the lowest verified objective that meets every hard requirement.

    Falls back to the lowest objective among the stable baselines; None when no baseline is stable.
    """
    met = [b for b in result.baselines if b.verdict.met and math.isfinite(b.verdict.objective)]
    pool = met or [b for b in result.baselines if b.verdict.stable and math.isfinite(b.verdict.objective)]
    return min(pool, key=lambda b: b.verdict.objective) if pool else None


def worse_than_baseline(result: SynthesisResult) -> str | None:
    """A warning when a classical baseline that meets every hard requirement beats the optimum's objective.

    The optimizer starts from the baselines, so an optimum worse than one of them by more than
    :data:`WORSE_THAN_BASELINE` (relative) means a solve went astray; the message says by how much
    and what to try. None when no baseline does better.
    """
    ours = result.verdict.objective
    best = best_baseline(result)
    if best is None or not best.verdict.met or not math.isfinite(ours):
        return None
    theirs = best.verdict.objective
    if ours <= theirs + WORSE_THAN_BASELINE * abs(theirs):
        return None
    worse = (ours - theirs) / abs(theirs) * 100 if theirs != 0 else math.inf
    return (
        f"the optimum's verified objective {ours:.4g} is {worse:.3g} % worse than the classical baseline "
        f"{best.rule}'s {theirs:.4g}, which meets every hard requirement; rerun with more starts "
        f"(start: {{multistart: 4}}) or start from that rule (start: {{rules: [{best.rule}]}})"
    )


def warnings(result: SynthesisResult) -> list[str]:
    """What the user should know beside the verdict.

    An optimum worse than a met baseline (:func:`worse_than_baseline`), and the operating point's notes
    of a ``model`` plant (an unstable or integrating equilibrium).
    """
    out = [w for w in (worse_than_baseline(result),) if w]
    if result.nonlinear is not None:
        out += [f"operating point: {note}" for note in result.nonlinear.operating_point.notes]
    return out


def _nonlinear_cell(row: NonlinearRow | None) -> dict[str, Any] | None:
    """A requirement row's value on the nonlinear model, or None where it is not measured there."""
    if row is None or not row.applicable:
        return None
    return {
        "measured": row.measured,
        "measured_display": row.requirement.to_display(row.measured),
        "met": row.met,
        "margin": row.margin,
        "detail": row.detail,
    }


def _requirement_row(r: RequirementResult, nonlinear: NonlinearRow | None = None) -> dict[str, Any]:
    req = r.requirement
    return {
        "name": r.name,
        "loop": r.loop,
        "scenario": r.scenario,
        "limit": r.limit,
        "measured": r.measured,
        "claimed": r.claimed,
        "met": r.met,
        "margin": r.margin,
        "hard": r.hard,
        "unit": req.unit,
        "limit_display": req.to_display(r.limit),
        "measured_display": req.to_display(r.measured),
        "claimed_display": req.to_display(r.claimed),
        # by how much a failed requirement misses its limit, in its display unit (None when met)
        "miss": req.describe_miss(r.measured) or None,
        "detail": r.detail,
        "nonlinear": _nonlinear_cell(nonlinear),
    }


def _gains_row(name: str, structure: str, g: PIDGains) -> dict[str, Any]:
    return {
        "name": name,
        "structure": structure,
        "kp": g.kp,
        "ki": g.ki,
        "kd": g.kd,
        "tf": g.tf,
        "ti": g.ti,
        "td": g.td,
        "b": g.b,
        "c": g.c,
    }


def _verdict(v: Verdict) -> dict[str, Any]:
    return {
        "met": v.met,
        "stable": v.stable,
        "objective": v.objective,
        "requirements": [_requirement_row(r) for r in v.requirements],
    }


def _robust(result: SynthesisResult) -> dict[str, Any] | None:
    rb = result.robust
    if rb is None:
        return None
    mc = rb.monte_carlo
    return {
        "objective": rb.objective,
        "met_on_all": rb.met_on_all,
        "models": [{"label": m.label, **_verdict(m.verdict)} for m in rb.models],
        "worst_models": list(rb.worst_models),
        "monte_carlo": None
        if mc is None
        else {
            "count": mc.count,
            "seed": mc.seed,
            "met": mc.met,
            "fraction_met": mc.fraction_met,
            "failed_models": list(mc.failed_models),
            "worst": [
                {
                    "name": w.name,
                    "loop": w.loop,
                    "scenario": w.scenario,
                    "limit": w.limit,
                    "measured": w.measured,
                    "margin": w.margin,
                    "met": w.met,
                    "hard": w.hard,
                    "model": w.model,
                    "unit": w.unit,
                    "limit_display": w.limit_display,
                    "measured_display": w.measured_display,
                }
                for w in mc.worst
            ],
        },
    }


def _nonlinear(report: NonlinearReport | None, result: SynthesisResult) -> dict[str, Any] | None:
    """The top-level ``nonlinear`` summary (None without a nonlinear model)."""
    if report is None:
        return None
    plant, point = result.problem.plant, report.operating_point
    # the model's names are the linearization's (checked when the report was made)
    return {
        "met": report.met,
        "threshold": report.threshold,
        "left_linear_range": list(report.left_linear_range),
        "simulation_time_s": report.time_s,
        "operating_point": {
            "states": dict(zip(report.model.state_names, point.states)),
            "inputs": dict(zip(plant.input_names, point.inputs)),
            "outputs": dict(zip(plant.output_names, point.outputs)),
        },
        "loops": [
            {
                "name": lp.name,
                "input": loop.input_name,
                "u_min": loop.u_min,
                "u_max": loop.u_max,
                "rate_limit": loop.rate_limit,
                "anti_windup": loop.anti_windup.value,
            }
            for lp, loop in zip(result.problem.loops, report.loops)
        ],
        "scenarios": [
            {
                "name": s.name,
                "left_linear_range": s.left_linear_range,
                "deviation": s.deviation,
                "limited": list(s.limited),
                "out_of_range": list(s.out_of_range),
                "failure": s.failure,
                "note": s.note,
                "simulation_time_s": s.time_s,
            }
            for s in report.scenarios
        ],
    }


def _nonlinear_rows(result: SynthesisResult) -> list[NonlinearRow | None]:
    """Per row of the verdict, its nonlinear row (None without a nonlinear report)."""
    report = result.nonlinear
    rows = list(report.rows) if report is not None else []
    return [rows[k] if k < len(rows) else None for k in range(len(result.verdict.requirements))]


def result_dict(result: SynthesisResult, *, exports: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON-ready contents of ``result.json`` (schema 1; extended, never renamed).

    ``exports``, given by ``pidsynth run``, records which code exports were
    asked for, which were written, and why none were (``skipped``).
    """
    p = result.problem
    recs = result.recurrences()
    plant = p.plant
    loops = []
    for lp, g in zip(p.loops, result.gains):
        row = _gains_row(lp.name, lp.structure.value, g)
        row.update({"output": plant.output_names[lp.output], "input": plant.input_names[lp.input]})
        loops.append(row)
    discrete = {
        "sample_time": p.dt,
        "method": recs[0].method if p.dt is not None else None,
        "prewarp": p.prewarp,
        "form": "u_k = sum_j br_j r_(k-j) - sum_j by_j y_(k-j) - sum_(i>=1) a_i u_(k-i)",
        "plant_model": plant.discretize(p.step).delay_method,
        "loops": [
            {
                "name": lp.name,
                "br": list(rec.br),
                "by": list(rec.by),
                "a": list(rec.a),
                "b": list(rec.by) if rec.is_one_dof else None,
                "one_dof": rec.is_one_dof,
            }
            for lp, rec in zip(p.loops, recs)
        ]
        if p.dt is not None
        else [],
    }
    data = {
        "schema": SCHEMA,
        "name": p.name,
        "status": result.status,
        "met": result.met,
        "plant": {**plant_record(plant), "disturbances": [plant.input_names[j] for j in p.disturbance_inputs]},
        "horizon": p.horizon,
        "loops": loops,
        "discrete": discrete,
        "objective": {"type": p.objective.kind.value, "verified": result.verdict.objective},
        "requirements": [_requirement_row(r, n) for r, n in zip(result.verdict.requirements, _nonlinear_rows(result))],
        "nonlinear": _nonlinear(result.nonlinear, result),
        "discrepancies": list(result.discrepancies),
        "warnings": warnings(result),
        "solver": {
            "status": result.solver.status,
            "iterations": result.solver.iterations,
            "solve_time_s": result.solver.solve_time_s,
            "build_time_s": result.solver.build_time_s,
            "start_point": result.solver.start_point,
            "starts_tried": list(result.solver.starts_tried),
            "grid_rounds": result.solver.grid_rounds,
            "conflicting": list(result.solver.conflicting),
            "compromise": result.solver.compromise,
            "history": [{"iteration": i, "objective": f, "infeasibility": inf} for i, f, inf in result.solver.history],
        },
        "baselines": [
            {
                "rule": b.rule,
                "source": b.source,
                "notes": list(b.notes),
                "loops": [_gains_row(lp.name, lp.structure.value, g) for lp, g in zip(p.loops, b.gains)],
                **_verdict(b.verdict),
            }
            for b in result.baselines
        ],
    }
    robust = _robust(result)
    if robust is not None:
        data["robust"] = robust
    if exports is not None:
        data["exports"] = exports
    return json_value(data)


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: never half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        # mkstemp creates 0600; an output file gets the usual permissions under the user's umask
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _fmt(value: float | None, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:.{digits}g}"


def summary_text(result: SynthesisResult, *, exports: dict[str, Any] | None = None) -> str:
    """A plain-text summary: verdict, gains, requirements, baselines, solver (and code exports, if given)."""
    p = result.problem
    verdict_text = "every requirement verified as met" if result.met else "NOT all requirements met"
    if result.nonlinear is not None and result.met:
        verdict_text += ", on the linearization and on the nonlinear model"
    lines = [
        f"pidsynth result: {p.name}",
        f"status: {result.status} ({verdict_text})",
        "",
        "gains (parallel form, C(s) = kp + ki/s + kd s/(tf s + 1)):",
    ]
    for lp, g in zip(p.loops, result.gains):
        lines.append(
            f"  {lp.name:8s} {lp.structure.value:4s} kp={_fmt(g.kp, 6)} ki={_fmt(g.ki, 6)}"
            f" kd={_fmt(g.kd, 6)} tf={_fmt(g.tf, 6)} s"
        )
    nonlinear = result.nonlinear
    column = " | nonlinear model" if nonlinear is not None else ""
    lines += ["", f"requirements (verified | solver's claim{column}):"]
    for r, n in zip(result.verdict.requirements, _nonlinear_rows(result)):
        req = r.requirement
        where = f"{r.loop or 'all'}" + (f" / {r.scenario}" if r.scenario else "")
        mark = "PASS" if r.met else "FAIL"
        lines.append(
            f"  [{mark}] {r.name:20s} {where:24s} {_fmt(req.to_display(r.measured))} {req.unit:4s} "
            f"{req.describe_limit():28s} | claim {_fmt(req.to_display(r.claimed))}"
            + (_nonlinear_column(n) if nonlinear is not None else "")
        )
    lines += _nonlinear_lines(nonlinear)
    if result.discrepancies:
        lines += ["", "claimed vs verified discrepancies:", *[f"  {d}" for d in result.discrepancies]]
    if result.solver.conflicting:
        lines += ["", "requirements that could not be met together: " + ", ".join(result.solver.conflicting)]
    lines += _miss_lines(result)
    lines += _robust_lines(result)
    lines += ["", "classical baselines (verified the same way):"]
    for b in result.baselines:
        failed = sorted({r.name for r in b.verdict.requirements if not r.met})
        verdict = "meets all" if b.verdict.met else "fails " + ", ".join(failed)
        lines.append(f"  {b.rule:16s} objective {_fmt(b.verdict.objective)}  {verdict}")
    lines += [
        "",
        f"optimum objective ({p.objective.kind.value}, verified): {_fmt(result.verdict.objective)}",
        *(f"warning: {w}" for w in warnings(result)),
        f"solver: {result.solver.status}, {result.solver.iterations} iterations, "
        f"{result.solver.solve_time_s:.3f} s solve + {result.solver.build_time_s:.3f} s model build, "
        f"start '{result.solver.start_point}'",
    ]
    if exports is not None and exports.get("requested"):
        lines.append(
            f"code exports: {', '.join(exports['written'])}"
            if exports["skipped"] is None
            else f"code exports: none ({exports['skipped']})"
        )
    return "\n".join(lines) + "\n"


def _miss_lines(result: SynthesisResult) -> list[str]:
    """By how much each failed hard requirement misses its limit (verified), under a heading that says why."""
    failed = [r for r in result.verdict.failed() if r.hard]
    if not failed or not result.verdict.stable:
        return []
    heading = (
        "best compromise (the limits in conflict moved by the least weighted fraction of each; "
        "every other requirement kept), verified misses:"
        if result.solver.compromise
        else "verified misses:"
    )
    lines = ["", heading]
    for r in failed:
        req = r.requirement
        where = f"{r.loop or 'all'}" + (f" / {r.scenario}" if r.scenario else "")
        value = f"{_fmt(req.to_display(r.measured))} {req.unit}".strip()
        lines.append(f"  {r.name} ({where}): {value}, limit {req.describe_limit()}: {req.describe_miss(r.measured)}")
    return lines


def _nonlinear_column(row: NonlinearRow | None) -> str:
    """`` | nonlinear 10.23 FAIL`` (or ``linear only``) for one requirement row."""
    if row is None or not row.applicable:
        return " | nonlinear: linear only"
    mark = "PASS" if row.met else "FAIL"
    return f" | nonlinear {_fmt(row.requirement.to_display(row.measured))} {mark}"


def _nonlinear_lines(report: NonlinearReport | None) -> list[str]:
    if report is None:
        return []
    verdict = "every time-domain requirement met" if report.met else "NOT every time-domain requirement met"
    lines = [
        "",
        f"nonlinear model ({len(report.scenarios)} scenarios with the deployed recurrence, "
        f"{report.time_s:.3f} s): {verdict}",
    ]
    for s in report.scenarios:
        state = s.note if s.left_linear_range else "within the linear range"
        lines.append(f"  {s.name}: {state} (largest deviation from the linear prediction {100 * s.deviation:.3g} %)")
    return lines


def _robust_lines(result: SynthesisResult) -> list[str]:
    rb = result.robust
    if rb is None:
        return []
    lines = [
        "",
        f"robust design ({rb.objective}-case objective) on {len(rb.models)} models "
        f"(the requirement rows above are each requirement's worst model):",
    ]
    for m in rb.models:
        failed = sorted({f"{r.name}[{r.loop}]" if r.loop else r.name for r in m.verdict.failed() if r.hard})
        verdict = "meets all" if m.verdict.met else "fails " + ", ".join(failed)
        lines.append(f"  {m.label:28s} objective {_fmt(m.verdict.objective)}  {verdict}")
    worst = [
        f"{r.name}" + (f"[{r.loop}]" if r.loop else "") + f" -> {label}"
        for r, label in zip(result.verdict.requirements, rb.worst_models)
    ]
    lines.append("  worst model per requirement: " + ", ".join(worst))
    mc = rb.monte_carlo
    if mc is not None:
        lines += [
            "",
            f"Monte Carlo check on {mc.count} models not used in the optimization (seed {mc.seed}): "
            f"{mc.met} of {mc.count} meet every requirement ({100 * mc.fraction_met:.1f} %)",
        ]
        for w in mc.worst:
            where = f"{w.loop or 'all'}" + (f" / {w.scenario}" if w.scenario else "")
            mark = "PASS" if w.met else "FAIL"
            lines.append(
                f"  [{mark}] {w.name:20s} {where:24s} worst {_fmt(w.measured_display)} {w.unit:4s} "
                f"(limit {_fmt(w.limit_display)}) on {w.model}"
            )
    return lines


def write_outputs(result: SynthesisResult, out_dir: Path, *, exports: dict[str, Any] | None = None) -> list[Path]:
    """Write ``result.json`` and ``summary.txt`` into ``out_dir`` (atomically); returns the paths."""
    out_dir = Path(out_dir)
    json_path = out_dir / "result.json"
    text_path = out_dir / "summary.txt"
    write_atomic(json_path, json.dumps(result_dict(result, exports=exports), indent=2, allow_nan=False) + "\n")
    write_atomic(text_path, summary_text(result, exports=exports))
    return [json_path, text_path]
