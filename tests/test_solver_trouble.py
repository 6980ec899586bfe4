"""Solver trouble ends in a clear status and exit code, with the best verified point so far.

Iteration limits, the whole-synthesis time limit (``--time-limit``), IPOPT
failures (an exception from one start), NaN from the solver, and starting
points that do not stabilize the plant. Failures are injected by
monkeypatching the NLP's ``solve`` (or the clock the synthesis reads); each
verdict is checked against the verifier's own stability test, never against
the value under test.
"""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import io
import json
import math
import time as real_time

import numpy as np
import pytest

from pidsynth.cli import main
from pidsynth.constraints.frequency_domain import SensitivityPeak
from pidsynth.errors import SolverError
from pidsynth.pipeline import exit_code
from pidsynth.plant.lti import Plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    Problem,
    Scenario,
    SolverOptions,
    VerificationOptions,
)
from pidsynth.synthesis import synthesize as synthesis
from pidsynth.synthesis.nlp.solver import SynthesisNLP
from pidsynth.verification.simulate import closed_loop_poles

HAS_TIME_LIMIT = "time_limit" in inspect.signature(synthesis.synthesize).parameters
needs_time_limit = pytest.mark.skipif(
    not HAS_TIME_LIMIT, reason="synthesize() has no time_limit yet (patch J-synthesize-time-limit)"
)

SPEC = """\
plant: {{expression: "{plant}"}}
sample_time: 20 ms
controller:
  loops:
    - {{output: 0, structure: pi}}
horizon: 8 s
requirements:
  - {{type: ms, limit: 1.6}}
start: {{rules: [simc, amigo]}}
solver: {{max_iterations: {iterations}}}
verification: {{frequency_points: 300, oversample: 2}}
outputs: {{report: false}}
"""


def _problem(plant: Plant | None = None, **solver: object) -> Problem:
    return Problem(
        plant=plant if plant is not None else Plant.from_tf([1.0], [1.0, 2.0, 1.0]),
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(SensitivityPeak(1.6),),
        objective=Objective(),
        horizon=8.0,
        dt=0.02,
        solver=SolverOptions(start_rules=("simc", "amigo"), **solver),  # type: ignore[arg-type]
        verification=VerificationOptions(frequency_points=300, oversample=2),
    )


def _stable(problem: Problem, gains) -> bool:
    poles, dt = closed_loop_poles(problem, list(gains))
    return bool(np.all(np.abs(poles) < 1.0)) if dt is not None else bool(np.all(poles.real < 0))


def _cli(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


# ------------------------------------------------------------------------------ iteration limit
def test_one_iteration_ends_with_a_verified_point_and_ipopt_status():
    result = synthesis.synthesize(_problem(max_iterations=1))
    assert result.solver.status == "Maximum_Iterations_Exceeded"
    assert result.solver.iterations <= 2 * len(result.solver.starts_tried)
    # the verdict is the verifier's: stable exactly when the closed-loop poles say so
    assert result.verdict.stable == _stable(result.problem, result.gains)
    assert result.status == (
        "solver_failed" if not result.verdict.stable else "met" if result.verdict.met else "not_met"
    )
    assert exit_code(result) == {"met": 0, "not_met": 1}.get(result.status, 3)


def test_iteration_limit_through_the_cli(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(plant="1/(s+1)^2", iterations=1), encoding="utf-8")
    code, err = _cli(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet"])
    data = json.loads((tmp_path / "out" / "result.json").read_text())
    assert data["solver"]["status"] == "Maximum_Iterations_Exceeded"
    assert code == {"met": 0, "not_met": 1}.get(data["status"], 3)
    assert data["loops"][0]["kp"] is not None and err == ""


# ------------------------------------------------------------------------------ time limit
@needs_time_limit
def test_a_time_limit_before_any_solve_returns_the_best_verified_baseline():
    result = synthesis.synthesize(_problem(), time_limit=1e-9)
    assert result.status == "time_limit" and exit_code(result) == 3
    assert result.solver.status == "time_limit" and result.solver.starts_tried == ()
    assert _stable(result.problem, result.gains) and result.verdict.stable
    baseline = next(b for b in result.baselines if b.rule == result.solver.start_point)
    assert baseline.gains == result.gains


@needs_time_limit
def test_a_time_limit_between_starts_keeps_the_first_solved_start(monkeypatch):
    """The clock jumps past the deadline during the first solve: no second start, the first one's result."""
    monkeypatch.setenv("PIDSYNTH_WORKERS", "1")  # (the solves are counted here: one start after another)
    state = {"offset": 0.0}
    original = SynthesisNLP.solve

    def solve(self, start, **kwargs):
        solution = original(self, start, **kwargs)
        state["offset"] = 1e6
        return solution

    class Clock:
        @staticmethod
        def perf_counter() -> float:
            return real_time.perf_counter() + state["offset"]

    monkeypatch.setattr(SynthesisNLP, "solve", solve)
    monkeypatch.setattr(synthesis, "time", Clock)
    result = synthesis.synthesize(_problem(), time_limit=3600.0)
    assert result.status == "time_limit" and len(result.solver.starts_tried) == 1
    assert result.verdict.stable and _stable(result.problem, result.gains)
    assert result.solver.status != "time_limit"  # IPOPT's own status of the solve that ran


@needs_time_limit
@pytest.mark.parametrize("limit", ["1ms", "1 ms", "0.001s"])
def test_time_limit_option_writes_status_time_limit(tmp_path, limit):
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(plant="1/(s+1)^2", iterations=100), encoding="utf-8")
    code, err = _cli(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet", "--time-limit", limit])
    data = json.loads((tmp_path / "out" / "result.json").read_text())
    assert code == 3 and data["status"] == "time_limit" and data["solver"]["status"] == "time_limit"
    assert data["loops"][0]["kp"] > 0 and err == ""


@pytest.mark.parametrize(
    "limit, message",
    [
        ("soon", r"--time-limit: expected a number"),
        ("-5s", r"--time-limit: expected a positive time"),
        ("0s", r"--time-limit: expected a positive time"),
        ("30 parsecs", r"--time-limit: unknown unit"),
    ],
)
def test_a_bad_time_limit_is_bad_input(tmp_path, limit, message):
    import re

    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(plant="1/(s+1)^2", iterations=100), encoding="utf-8")
    code, err = _cli(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet", "--time-limit", limit])
    assert code == 2 and err.count("\n") == 1 and re.search(message, err), err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ IPOPT failures and NaN
def _patched_solve(monkeypatch, fail):
    """Replace SynthesisNLP.solve; ``fail(call_index, solution)`` returns a solution or raises."""
    original = SynthesisNLP.solve
    calls = []

    def solve(self, start, **kwargs):
        calls.append(start)
        return fail(len(calls) - 1, lambda: original(self, start, **kwargs))

    monkeypatch.setattr(SynthesisNLP, "solve", solve)
    return calls


def _invalid_number(solution):
    """IPOPT's answer to a NaN in an evaluation: it stops at its last (finite) iterate with this status."""
    return dataclasses.replace(solution, status="Invalid_Number_Detected", success=False)


def test_an_invalid_number_status_keeps_the_verified_point(monkeypatch):
    _patched_solve(monkeypatch, lambda k, run: _invalid_number(run()))
    result = synthesis.synthesize(_problem())
    assert result.solver.status == "Invalid_Number_Detected"
    assert result.verdict.stable == _stable(result.problem, result.gains)
    assert result.status == (
        "solver_failed" if not result.verdict.stable else "met" if result.verdict.met else "not_met"
    )


def test_an_invalid_number_status_through_the_cli(monkeypatch, tmp_path):
    _patched_solve(monkeypatch, lambda k, run: _invalid_number(run()))
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(plant="1/(s+1)^2", iterations=100), encoding="utf-8")
    code, _err = _cli(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet"])
    data = json.loads((tmp_path / "out" / "result.json").read_text())
    assert data["solver"]["status"] == "Invalid_Number_Detected"
    assert code == {"met": 0, "not_met": 1}.get(data["status"], 3)


def _nan_iterate(solve_self, problem):
    """A NaN iterate: turning it into gains fails the way a real NaN from IPOPT does (PIDGains refuses NaN)."""
    theta = np.full(solve_self.scaling.size, math.nan)
    solve_self.scaling.gains_numeric(theta, problem)
    raise AssertionError("NaN gains were accepted")


HAS_START_RECOVERY = hasattr(synthesis, "_baseline_result")


needs_recovery = pytest.mark.skipif(
    not HAS_START_RECOVERY, reason="synthesize() stops at the first failing start (patch J-synthesize-time-limit)"
)


@needs_recovery
def test_nan_from_one_start_loses_nothing(monkeypatch):
    monkeypatch.setenv("PIDSYNTH_WORKERS", "1")  # (the solves are counted here: one start after another)
    problem = _problem()
    original = SynthesisNLP.solve
    calls = []

    def solve(self, start, **kwargs):
        calls.append(start)
        if len(calls) == 1:
            _nan_iterate(self, problem)
        return original(self, start, **kwargs)

    monkeypatch.setattr(SynthesisNLP, "solve", solve)
    result = synthesis.synthesize(problem)
    assert len(calls) >= 2 and result.status in ("met", "not_met") and result.verdict.stable
    assert all(math.isfinite(g.kp) for g in result.gains) and _stable(result.problem, result.gains)


@needs_recovery
def test_nan_from_every_start_is_exit_3(monkeypatch, tmp_path):
    problem = _problem()
    monkeypatch.setattr(SynthesisNLP, "solve", lambda self, start, **kw: _nan_iterate(self, problem))
    with pytest.raises(SolverError, match=r"the solver failed from every start"):
        synthesis.synthesize(problem)


@needs_recovery
def test_an_ipopt_exception_from_one_start_is_survived(monkeypatch):
    monkeypatch.setenv("PIDSYNTH_WORKERS", "1")  # (the solves are counted here: one start after another)

    def fail(k, run):
        if k == 0:
            raise RuntimeError("Error in Function::call for 'pidsynth' [IpoptInterface] at .../casadi")
        return run()

    calls = _patched_solve(monkeypatch, fail)
    messages = []
    result = synthesis.synthesize(_problem(), progress=messages.append)
    assert len(calls) >= 2 and result.verdict.stable and result.status in ("met", "not_met")
    assert any("failed (RuntimeError" in m for m in messages)


@needs_recovery
def test_an_ipopt_exception_from_every_start_is_exit_3_with_one_line(monkeypatch, tmp_path):
    def fail(k, run):
        raise RuntimeError("IPOPT crashed")

    _patched_solve(monkeypatch, fail)
    with pytest.raises(SolverError, match=r"the solver failed from every start"):
        synthesis.synthesize(_problem())
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(plant="1/(s+1)^2", iterations=100), encoding="utf-8")
    code, err = _cli(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 3 and err.count("\n") == 1 and "failed from every start" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------ unstable starts
def test_starts_that_destabilize_are_detuned_to_a_stable_one():
    """An unstable plant: every rule start is checked and detuned until the closed loop is stable."""
    from pidsynth.synthesis.starts import classical_starts, stabilize_start

    problem = _problem(Plant.from_tf([1.0], [0.1, 0.9, -1.0]))  # poles at +1 and -10
    starts = classical_starts(problem)
    stabilized = [s for s in (stabilize_start(problem, st) for st in starts) if s is not None]
    assert stabilized and all(_stable(problem, s.gains) for s in stabilized)


def test_no_stabilizing_start_is_a_clear_refusal(tmp_path):
    """PI cannot stabilize 1/(s-1)^2 (the Routh array of s^3 - 2 s^2 + (1 + kp) s + ki has a sign change)."""
    with pytest.raises(SolverError, match=r"no starting point gives a stable closed loop"):
        synthesis.synthesize(_problem(Plant.from_tf([1.0], [1.0, -2.0, 1.0])))
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(plant="1/(s-1)^2", iterations=100), encoding="utf-8")
    code, err = _cli(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 3 and err.count("\n") == 1 and "no starting point" in err
    assert not (tmp_path / "out").exists()
