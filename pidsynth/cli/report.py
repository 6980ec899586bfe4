"""``pidsynth report``: re-render ``report.html`` from a ``result.json`` and its spec.

``result.json`` keeps the gains, the verdict and the solver's record but no
time or frequency responses. The report therefore re-verifies the stored
gains (the optimum's and each baseline's) on the problem the spec describes,
with the same independent verifier a run uses; the solver's record (status,
iterations, history, start, discrepancies) and its claims are taken from the
file. Registered on :data:`pidsynth.cli.common.app` by :mod:`pidsynth.cli`.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer

from pidsynth.cli.common import handle_errors
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import SpecError
from pidsynth.json_numbers import decode_float
from pidsynth.pipeline import problem_from_spec
from pidsynth.reports import write_report
from pidsynth.spec import Spec, load_spec
from pidsynth.synthesis.result import (
    Baseline,
    SolverReport,
    SynthesisResult,
    SynthesisStatus,
)
from pidsynth.verification.robust import verify_gains


def _gains(rows: list[dict[str, Any]], names: list[str], source: str) -> tuple[PIDGains, ...]:
    by_name = {row["name"]: row for row in rows}
    if sorted(by_name) != sorted(names):
        raise SpecError(
            f"{source}: the result has loops {sorted(by_name)} but the spec has {sorted(names)}; "
            "give the spec the result was made from"
        )
    return tuple(
        PIDGains(
            kp=decode_float(by_name[n]["kp"]),
            ki=decode_float(by_name[n]["ki"]),
            kd=decode_float(by_name[n]["kd"]),
            tf=decode_float(by_name[n]["tf"]),
            b=decode_float(by_name[n]["b"]),
            c=decode_float(by_name[n]["c"]),
        )
        for n in names
    )


def result_from_json(data: dict[str, Any], spec: Spec, *, source: str = "result.json") -> SynthesisResult:
    """A :class:`~pidsynth.synthesis.synthesize.SynthesisResult` rebuilt from ``result.json`` and its spec.

    The stored gains are verified again on the spec's problem (responses,
    frequency responses, poles); the solver record and the solver's claims
    come from ``data``.

    Raises
    ------
    SpecError
        When the file is not a schema-1 result or does not belong to the spec.
    """
    problem = problem_from_spec(spec)
    try:
        if data.get("schema") != 1:
            raise SpecError(
                f"{source}: expected a pidsynth result.json of schema 1, found schema {data.get('schema')!r}"
            )
        if data.get("name") != problem.name:
            raise SpecError(
                f"{source}: the result is of {data.get('name')!r} but the spec describes {problem.name!r}; "
                "give the spec the result was made from"
            )
        names = [lp.name for lp in problem.loops]
        gains = _gains(data["loops"], names, source)
        verdict, evaluation = verify_gains(problem, list(gains))
        claims = {(r["name"], r["loop"], r["scenario"]): r.get("claimed") for r in data["requirements"]}
        verdict = replace(
            verdict,
            requirements=tuple(
                replace(r, claimed=decode_float(claims[(r.name, r.loop, r.scenario)]))
                if claims.get((r.name, r.loop, r.scenario)) is not None
                else r
                for r in verdict.requirements
            ),
        )
        baselines = []
        for b in data["baselines"]:
            b_gains = _gains(b["loops"], names, source)
            b_verdict, _ = verify_gains(problem, list(b_gains))
            baselines.append(Baseline(b["rule"], b_gains, b_verdict, tuple(b.get("notes", ())), b.get("source", "")))
        s = data["solver"]
        solver = SolverReport(
            status=s["status"],
            iterations=int(s["iterations"]),
            solve_time_s=decode_float(s["solve_time_s"]),
            build_time_s=decode_float(s["build_time_s"]),
            start_point=s["start_point"],
            starts_tried=tuple(s["starts_tried"]),
            history=tuple(
                (int(h["iteration"]), decode_float(h["objective"]), decode_float(h["infeasibility"]))
                for h in s["history"]
            ),
            grid_rounds=int(s.get("grid_rounds", 1)),
            conflicting=tuple(s.get("conflicting", ())),
        )
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, SpecError):
            raise
        raise SpecError(
            f"{source}: not a complete pidsynth result.json ({type(exc).__name__}: {exc}); "
            "write it again with 'pidsynth run'"
        ) from exc
    status = SynthesisStatus.from_verdict(verdict)
    return SynthesisResult(
        problem, status, gains, verdict, solver, tuple(baselines), tuple(data.get("discrepancies", ())), evaluation
    )


@handle_errors
def report(
    result: Annotated[
        Path, typer.Argument(help="result.json, or the directory holding it.", show_default=False, metavar="RESULT")
    ],
    spec: Annotated[Path, typer.Option("--spec", "-s", help="The spec the result was made from.", show_default=False)],
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="Directory for report.html (default: the result's).")
    ] = None,
) -> None:
    """Re-render DIR/report.html from result.json, re-verifying its stored gains on the spec.

    result.json holds no responses, so the gains are simulated again with the
    independent verifier; the solver's record is read from the file.
    """
    path = result / "result.json" if result.is_dir() else result
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise SpecError(f"{path}: not JSON ({exc.msg} at line {exc.lineno}); expected a pidsynth result.json") from exc
    rebuilt = result_from_json(data, load_spec(spec), source=str(path))
    written = write_report(rebuilt, out if out is not None else path.parent)
    typer.echo(f"wrote {written}")


__all__ = ["report", "result_from_json"]
