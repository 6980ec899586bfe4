"""End-to-end synthesis: feasible, infeasible and coupled problems, checked independently."""

from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest
from problem_cases import FOPDT
from problem_cases import fopdt_siso as _siso

from pidsynth.analysis.closedloop import discrete_closed_loop
from pidsynth.analysis.margins import LoopResponse, stability_margins
from pidsynth.constraints.frequency_domain import SensitivityPeak
from pidsynth.constraints.time_domain import Coupling, Overshoot, SettlingTime
from pidsynth.controller.discretize import discretize_pid
from pidsynth.pipeline import exit_code
from pidsynth.plant.lti import Plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    Problem,
    Scenario,
    SolverOptions,
)
from pidsynth.synthesis.synthesize import synthesize


def _independent_ms(problem, gains):
    """Ms of the exported recurrence with the ZOH plant, from python-control's c2d and a brute grid."""
    import control

    g = control.sample_system(control.tf([1.0], [1.0, 1.0]), problem.dt, "zoh") * control.tf(
        [1], [1] + [0] * 20, problem.dt
    )  # 1 s = 20 samples of dead time
    rec = discretize_pid(gains, problem.dt, problem.method)
    c = control.tf(list(rec.by), list(rec.a), problem.dt)
    w = np.linspace(1e-4, np.pi / problem.dt, 200_001)
    z = np.exp(1j * w * problem.dt)
    return float(np.max(np.abs(1.0 / (1.0 + np.squeeze(g(z)) * np.squeeze(c(z))))))


@pytest.fixture(scope="module")
def feasible():
    return synthesize(_siso((Overshoot(0.05), SensitivityPeak(1.4))))


def test_feasible_siso_meets_its_requirements(feasible):
    assert feasible.status == "met" and exit_code(feasible) == 0
    gains = feasible.gains[0]
    assert _independent_ms(feasible.problem, gains) <= 1.4 * (1 + 1e-6)
    # the verified overshoot comes from the fine-step simulation; recompute it from python-control
    rec = discretize_pid(gains, feasible.problem.dt)
    cl = discrete_closed_loop(FOPDT.discretize(feasible.problem.dt), [rec], [(0, 0)])
    resp = cl.simulate(np.ones((1, 400)))
    assert resp.y[0].max() <= 1.05 + 1e-9


def test_optimum_beats_every_feasible_baseline(feasible):
    feasible_baselines = [b for b in feasible.baselines if b.verdict.met]
    assert feasible_baselines, "the test needs a rule that meets the requirements"
    for b in feasible_baselines:
        assert feasible.verdict.objective <= b.verdict.objective * (1 + 1e-3), b.rule


def test_result_names_its_start(feasible):
    # a rule, pole placement, or the coarse grid around the best of them (a single loop)
    assert feasible.solver.start_point in ("amigo", "chr-setpoint-0", "pole-placement", "grid")
    assert feasible.solver.start_point in feasible.solver.starts_tried
    assert feasible.solver.iterations > 0 and feasible.solver.solve_time_s > 0


def test_infeasible_spec_gives_a_compromise_and_names_the_conflict():
    # a 1 s dead time cannot settle within 0.8 s
    result = synthesize(_siso((Overshoot(0.01), SettlingTime(0.8), SensitivityPeak(1.4))))
    assert result.status == "not_met" and exit_code(result) == 1
    failed = {r.name for r in result.verdict.requirements if not r.met}
    assert "settling_time" in failed
    assert any(c.startswith("settling_time") for c in result.solver.conflicting)
    assert result.verdict.stable


def test_coupled_two_by_two_meets_a_coupling_limit():
    """Two first-order channels with 40 % cross-coupling; the other output stays within 25 % of the step."""
    A = np.diag([-1.0, -2.0])
    B = np.array([[1.0, 0.4], [0.8, 2.0]])
    plant = Plant(
        A, B, np.eye(2), np.zeros((2, 2)), input_delay=(0.1, 0.1), input_names=("u1", "u2"), output_names=("y1", "y2")
    )
    loops = (LoopConfig("a", 0, 0, "pi"), LoopConfig("b", 1, 1, "pi"))
    scenarios = (Scenario("step-a", "reference_step", 1.0, loop=0), Scenario("step-b", "reference_step", 1.0, loop=1))
    problem = Problem(
        plant=plant,
        loops=loops,
        scenarios=scenarios,
        requirements=(Overshoot(0.1), Coupling(0.25), SensitivityPeak(1.8)),
        objective=Objective(),
        horizon=8.0,
        dt=0.02,
        solver=SolverOptions(start_rules=("amigo",)),
    )
    result = synthesize(problem)
    assert result.status == "met"
    recs = [discretize_pid(g, problem.dt) for g in result.gains]
    cl = discrete_closed_loop(plant.discretize(problem.dt), recs, problem.pairing)
    assert cl.spectral_radius() < 1
    for i, j in ((0, 1), (1, 0)):
        r = np.zeros((2, 401))
        r[i] = 1.0
        y = cl.simulate(r).y
        assert np.max(np.abs(y[j])) <= 0.25 * (1 + 1e-6)
    # loop-at-a-time Ms of each loop with the other closed, through the margins module
    for k in range(2):
        from pidsynth.verification.simulate import loop_gains

        m = stability_margins(
            LoopResponse(
                evaluate=lambda w, k=k: loop_gains(problem, list(result.gains), w)[k],
                dt=problem.dt,
                omega_range=(1e-3, np.pi / problem.dt),
            )
        )
        assert m.ms <= 1.8 * (1 + 1e-6)


def test_continuous_time_design_without_sample_time():
    """No sample time: the NLP integrates on a fine step; Ms is re-checked with python-control in continuous time."""
    import control

    plant = Plant.from_tf([1.0], [1.0, 3.0, 3.0, 1.0])  # 1/(s+1)^3, AMIGO batch G4 with n = 3
    problem = Problem(
        plant=plant,
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(Overshoot(0.05), SensitivityPeak(1.5)),
        objective=Objective(),
        horizon=30.0,
        dt=None,
        solver=SolverOptions(start_rules=("amigo",)),
    )
    result = synthesize(problem)
    assert result.status == "met"
    g = result.gains[0]
    loop = control.tf([g.kp, g.ki], [1.0, 0.0]) * control.tf([1.0], [1.0, 3.0, 3.0, 1.0])
    w = np.logspace(-3, 2, 100_001)
    ms = np.max(np.abs(1.0 / (1.0 + np.squeeze(loop(1j * w)))))
    assert ms <= 1.5 * (1 + 1e-6)
    assert np.all(np.real(control.feedback(loop, 1).poles()) < 0)


def test_an_unstable_optimum_falls_back_to_the_best_stable_start(monkeypatch):
    """When every solve ends unstable, the result is the best verified-stable start, never the unstable point."""
    import dataclasses

    import control

    from pidsynth.synthesis.nlp.solver import SynthesisNLP

    original = SynthesisNLP.solve

    produced = []

    def diverging(self, start, **kwargs):
        sol = original(self, start, **kwargs)
        # ten times the gain of a loop with a 1 s dead time is far beyond its ultimate gain
        gains = [g.__class__(kp=10 * g.kp + 5, ki=10 * g.ki, kd=g.kd, tf=g.tf) for g in sol.gains]
        produced.append(gains[0])
        return dataclasses.replace(sol, gains=gains)

    monkeypatch.setattr(SynthesisNLP, "solve", diverging)
    result = synthesize(_siso((SensitivityPeak(1.4),)))
    assert produced and result.gains[0] not in produced
    assert result.verdict.stable
    assert result.solver.start_point in ("amigo", "chr-setpoint-0")
    assert result.status in ("met", "not_met")
    # independently: the returned PI on the ZOH plant with python-control has every pole inside the unit circle
    dt = result.problem.dt
    rec = discretize_pid(result.gains[0], dt)
    g = control.sample_system(control.tf([1.0], [1.0, 1.0]), dt, "zoh") * control.tf([1], [1] + [0] * 20, dt)
    loop = control.feedback(control.tf(list(rec.by), list(rec.a), dt) * g, 1)
    assert np.max(np.abs(loop.poles())) < 1


def test_given_start_gains_are_always_solved(feasible):
    import dataclasses

    problem = dataclasses.replace(feasible.problem, start_gains=feasible.gains)
    result = synthesize(problem)
    assert "stored" in result.solver.starts_tried
    assert result.status == "met"
    # starting at the earlier optimum can only keep or improve it
    assert result.verdict.objective <= feasible.verdict.objective * (1 + 1e-6)


def test_start_gains_need_one_gain_set_per_loop(feasible):
    import dataclasses

    with pytest.raises(ValueError, match="start gains for each of the 1 loops"):
        dataclasses.replace(feasible.problem, start_gains=feasible.gains * 2)


@pytest.mark.parametrize(
    "gains, expected",
    [
        ("{output: 0, structure: pi, gains: {kp: 0.3, ki: 0.2}}", (0.3, 0.2)),
        ("{output: 0, structure: pi}", None),
    ],
)
def test_stored_gains_of_a_spec_become_the_start(gains, expected):
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import parse_spec

    spec = parse_spec(
        f"plant: {{fopdt: {{K: 1, T: 1 s, L: 1 s}}}}\nsample_time: 50 ms\ncontroller: {{loops: [{gains}]}}\n",
        source="s.yaml",
    )
    start = problem_from_spec(spec).start_gains
    assert (None if start is None else (start[0].kp, start[0].ki)) == expected


# ---------------------------------------------------------------------- optimized derivative filter
def _filter_problem(optimized: bool, **loop) -> Problem:
    import control

    from pidsynth.constraints.frequency_domain import SensitivityPeak
    from pidsynth.constraints.time_domain import Overshoot

    plant = Plant.from_control(control.tf([1.0], [1.0, 2.0, 1.0])).series_input_lag(0.1)
    loops = (LoopConfig("l", 0, 0, "pid", filter_ratio=10.0, filter_optimized=optimized, **loop),)
    return Problem(
        plant=plant,
        loops=loops,
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(SensitivityPeak(1.6), Overshoot(0.05)),
        objective=Objective(),
        horizon=10.0,
        dt=0.02,
    )


@pytest.mark.parametrize("ratio_range", [(2.0, 50.0), (5.0, 20.0)])
def test_an_optimized_filter_ratio_is_no_worse_than_the_fixed_one(ratio_range):
    """The fixed-N optimum is a feasible start of the optimized-N problem; from it the objective can only drop."""
    from dataclasses import replace

    fixed = synthesize(_filter_problem(False))
    assert fixed.status == "met"
    g = fixed.gains[0]
    assert g.kd / (g.kp * g.tf) == pytest.approx(10.0)
    free = synthesize(replace(_filter_problem(True, filter_ratio_range=ratio_range), start_gains=tuple(fixed.gains)))
    assert free.status == "met"
    assert free.verdict.objective <= fixed.verdict.objective * (1 + 1e-6)
    g = free.gains[0]
    ratio = g.kd / (g.kp * g.tf)
    assert ratio_range[0] * (1 - 1e-6) <= ratio <= ratio_range[1] * (1 + 1e-6)
    assert abs(ratio - 10.0) > 0.1  # N moved: the filter was a variable


@pytest.mark.parametrize(
    ("loop", "message"),
    [
        ({"filter_time_constant": 0.01}, r"needs a start ratio N, not a fixed time constant"),
        ({"filter_ratio_range": (20.0, 2.0)}, r"0 < low < high < inf, found \[20.0, 2.0\]"),
        ({"filter_ratio_range": (20.0, 50.0)}, r"start filter ratio 10.0 is outside its range \[20.0, 50.0\]"),
    ],
)
def test_optimized_filter_settings_are_checked(loop, message):
    with pytest.raises(ValueError, match=message):
        LoopConfig("l", 0, 0, "pid", filter_ratio=10.0, filter_optimized=True, **loop)


def test_spec_optimized_filter_reaches_the_loop():
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import parse_spec

    text = (
        'plant: {expression: "1/(s+1)^2"}\nsample_time: 20 ms\n'
        "controller: {loops: [{output: 0, derivative_filter: {ratio: 8, optimize: true, ratio_range: [4, 16]}}]}\n"
    )
    loop = problem_from_spec(parse_spec(text, source="spec.yaml")).loops[0]
    assert (loop.filter_optimized, loop.filter_ratio, loop.filter_ratio_range) == (True, 8.0, (4.0, 16.0))
    assert loop.free_gains == ("kp", "ki", "kd", "n")


def test_an_optimized_loop_keeps_the_ratio_of_given_gains():
    """Stored gains, rule gains and detuned starts keep their own N on an optimized loop (clipped to the range)."""
    from pidsynth.controller.gains import PIDGains
    from pidsynth.synthesis.starts import StartPoint, stabilize_start

    loop = LoopConfig("l", 0, 0, "pid", filter_ratio=8.0, filter_optimized=True, filter_ratio_range=(4.0, 30.0))
    given = PIDGains(kp=2.0, ki=1.0, kd=0.5, tf=0.5 / (2.0 * 25.0))  # N = 25
    assert loop.filter_ratio_of(loop.conform(given)) == pytest.approx(25.0)
    wide = PIDGains(kp=2.0, ki=1.0, kd=0.5, tf=0.5 / (2.0 * 100.0))  # N = 100, beyond the range
    assert loop.filter_ratio_of(loop.conform(wide)) == pytest.approx(30.0)
    fixed = LoopConfig("l", 0, 0, "pid", filter_ratio=8.0)
    assert fixed.filter_ratio_of(fixed.conform(given)) == pytest.approx(8.0)

    # an aggressive start on an integrator with 0.3 s dead time must be detuned; the detuned gains keep N = 25
    from dataclasses import replace

    from pidsynth.verification.simulate import closed_loop_poles

    integrator = Plant(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)), input_delay=(0.3,))
    problem = replace(_filter_problem(True, filter_ratio_range=(4.0, 30.0)), plant=integrator)
    loud = PIDGains(kp=10.0, ki=10.0, kd=0.5, tf=0.5 / (10.0 * 25.0))
    assert np.max(np.abs(closed_loop_poles(problem, [loud])[0])) > 1
    detuned = stabilize_start(problem, StartPoint("loud", (loud,), ()))
    assert detuned is not None and detuned.gains[0].kp < loud.kp
    assert np.max(np.abs(closed_loop_poles(problem, list(detuned.gains))[0])) < 1
    assert problem.loops[0].filter_ratio_of(detuned.gains[0]) == pytest.approx(25.0)


def test_the_load_disturbance_design_refuses_an_optimized_filter():
    from dataclasses import replace

    from pidsynth.synthesis.load_disturbance import (
        load_disturbance_problem,
        tune_load_disturbance,
    )

    problem = load_disturbance_problem(
        Plant.from_control(__import__("control").tf([1.0], [1.0, 1.0])).series_input_lag(0.5), structure="pid", ms=1.4
    )
    optimized = replace(problem, loops=(replace(problem.loops[0], filter_optimized=True),))
    with pytest.raises(ValueError, match="optimizes its derivative filter; the load-disturbance design holds"):
        tune_load_disturbance(optimized)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_each_solved_start_says_how_it_ended_once(monkeypatch, workers):
    """A start's progress line comes as its solve comes back (from a worker: before the others), once."""
    import re

    monkeypatch.setenv("PIDSYNTH_WORKERS", workers)
    lines: list[str] = []
    result = synthesize(_siso((Overshoot(0.1), SensitivityPeak(1.6))), progress=lines.append)
    assert len(result.solver.starts_tried) >= 2
    for name in result.solver.starts_tried:
        said = [
            line
            for line in lines
            if re.fullmatch(rf"start {re.escape(name)}: \S.* after \d+ iterations \(.* s\)", line)
        ]
        assert len(said) == 1, (name, lines)
    assert lines.index(next(line for line in lines if line.startswith("done in"))) == len(lines) - 1


def test_gain_bounds_that_exclude_every_stable_loop_are_a_solver_error():
    """ki >= 2 admits no stable PI on e^-s/(s+1) (tests/test_starts.py checks that independently).

    Before the starts were clipped into the bounds, the run fell back to a rule's
    stable start outside the bounds and reported it as met.
    """
    from pidsynth.errors import SolverError

    problem = _siso((Overshoot(0.2),), rules=None)
    problem = dataclasses.replace(problem, loops=(dataclasses.replace(problem.loops[0], bounds={"ki": (2.0, 5.0)}),))
    with pytest.raises(SolverError, match=r"within the gain bounds of loop y.*widen the bounds"):
        synthesize(problem)


def test_the_design_keeps_to_its_gain_bounds():
    problem = _siso((Overshoot(0.2),), rules=("zn-step", "zn-ultimate", "amigo"))
    problem = dataclasses.replace(problem, loops=(dataclasses.replace(problem.loops[0], bounds={"ki": (0.7, 1.0)}),))
    result = synthesize(problem)
    assert 0.7 * (1 - 1e-6) <= result.gains[0].ki <= 1.0 * (1 + 1e-6)
    assert result.verdict.stable


def test_a_time_limit_result_keeps_to_the_gain_bounds():
    """Out of time before any solve, the result is a baseline, and only one within the bounds may be it."""
    from pidsynth.errors import SolverError
    from pidsynth.synthesis.starts import classical_starts

    problem = _siso((Overshoot(0.2),), rules=("zn-step", "zn-ultimate", "amigo"))
    problem = dataclasses.replace(problem, loops=(dataclasses.replace(problem.loops[0], bounds={"ki": (0.7, 1.0)}),))
    assert all(st.gains[0].ki < 0.7 for st in classical_starts(problem))  # every baseline is outside
    with pytest.raises(SolverError, match="within the gain bounds; raise --time-limit"):
        synthesize(problem, time_limit=1e-9)
    widened = dataclasses.replace(problem, loops=(dataclasses.replace(problem.loops[0], bounds={"ki": (0.0, 1.0)}),))
    result = synthesize(widened, time_limit=1e-9)
    assert result.status == "time_limit" and 0.0 <= result.gains[0].ki <= 1.0


def test_starts_solved_side_by_side_give_the_result_of_one_after_another(monkeypatch):
    """Worker processes change where the starts are solved, not what comes out (the quadruple tank, two starts)."""
    from pathlib import Path

    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import load_spec

    spec = Path(__file__).resolve().parents[1] / "examples" / "quadruple_tank_minimum_phase.pidsynth.yaml"
    results, problems = [], []
    for workers in ("1", "2"):
        monkeypatch.setenv("PIDSYNTH_WORKERS", workers)
        problems.append(problem_from_spec(load_spec(spec)))
        results.append(synthesize(problems[-1]))
    serial, side_by_side = results
    # the evaluation refers to the caller's own problem either way, not to a copy made in a worker
    assert serial.evaluation.problem is problems[0] and side_by_side.evaluation.problem is problems[1]
    assert len(serial.solver.starts_tried) >= 2
    assert side_by_side.gains == serial.gains
    assert side_by_side.verdict == serial.verdict
    assert side_by_side.solver.starts_tried == serial.solver.starts_tried
    assert side_by_side.solver.iterations == serial.solver.iterations


def test_continuous_dead_time_far_below_the_step_meets_ms_and_the_dedicated_iae(tmp_path):
    """AMIGO member G6 L = 0.01 (PID, continuous, 100 s horizon: the step is five dead times) as a spec.

    The reference is the dedicated load-disturbance design on the same plant (its own search and
    evaluator); before the NLP's grid reached 5/L its Ms rows stopped below the crossover and the run
    missed Ms (1.409) with an IAE 25 % above it.
    """
    from pidsynth.pipeline import run_spec
    from pidsynth.plant.batches import batch_plant
    from pidsynth.spec import load_spec
    from pidsynth.synthesis.load_disturbance import tune_load_disturbance

    spec = tmp_path / "g6.pidsynth.yaml"
    spec.write_text(
        "schema: 1\nname: g6\n"
        "plant:\n  transfer_function: {num: [1.0101010101010102], den: [1, 1.0101010101010102, 0], delay: 0.01 s}\n"
        "controller:\n  loops:\n    - {output: 0, structure: pid, derivative_filter: {ratio: 10}}\n"
        "scenarios:\n  - {name: load, type: load_step, input: 0, size: 1}\n"
        "horizon: 100 s\nobjective: {type: iae, scenarios: [load]}\n"
        "requirements:\n  - {type: stability, min_decay_rate: 0}\n  - {type: ms, limit: 1.4}\n",
        encoding="utf-8",
    )
    result = run_spec(load_spec(spec))
    dedicated = tune_load_disturbance(batch_plant("G6", 0.01).plant, structure="pid", horizon=100.0)
    assert result.verdict.met
    assert result.verdict.objective <= 1.01 * dedicated.iae


def _lag_dominated_spec(tmp_path):
    """AMIGO member G2 T = 500 (e^{-s}/(1+500s)^2), PID, continuous, unit load step, min IAE s.t. Ms <= 1.4."""
    from pidsynth.plant.batches import batch_plant
    from pidsynth.spec import load_spec
    from pidsynth.synthesis.load_disturbance import default_horizon

    plant = batch_plant("G2", 500.0).plant
    horizon = default_horizon(plant)
    spec = tmp_path / "g2.pidsynth.yaml"
    spec.write_text(
        "schema: 1\nname: g2\n"
        "plant:\n  transfer_function: {num: [1.0], den: [250000.0, 1000.0, 1.0], delay: 1 s}\n"
        "controller:\n  loops:\n    - {output: 0, structure: pid, derivative_filter: {ratio: 10}}\n"
        "scenarios:\n  - {name: load, type: load_step, input: 0, size: 1}\n"
        f"horizon: {horizon} s\nobjective: {{type: iae, scenarios: [load]}}\n"
        "requirements:\n  - {type: stability, min_decay_rate: 0}\n  - {type: ms, limit: 1.4}\n",
        encoding="utf-8",
    )
    return load_spec(spec), plant, horizon


def test_a_lag_dominated_load_response_is_smoothed_at_its_own_error_scale(tmp_path):
    """G2 T = 500 as a spec, against the dedicated load-disturbance design (its own search and evaluator).

    The optimum's load errors peak at about 5e-4 of the step, far below the objective's first
    smoothing scale: the synthesis solves again from the optimum at the errors' own scale. With the
    first smoothing alone the verified IAE was 2.2 % above the dedicated design's.
    """
    from pidsynth.pipeline import run_spec
    from pidsynth.synthesis.load_disturbance import tune_load_disturbance

    spec, plant, horizon = _lag_dominated_spec(tmp_path)
    messages: list[str] = []
    result = run_spec(spec, progress=messages.append)
    dedicated = tune_load_disturbance(plant, structure="pid", horizon=horizon)
    assert result.verdict.met
    assert result.verdict.objective <= 1.01 * dedicated.iae
    assert any(m.startswith("smoothing at the optimum's error scale") for m in messages)


@pytest.mark.parametrize("workers", ["1", "2"])
def test_the_callers_meanwhile_runs_once_and_changes_nothing(monkeypatch, feasible, workers):
    """``meanwhile`` runs in the calling process (its effects stay there), once, and the result is the same."""
    monkeypatch.setenv("PIDSYNTH_WORKERS", workers)
    calls: list[int] = []
    result = synthesize(_siso((Overshoot(0.05), SensitivityPeak(1.4))), meanwhile=lambda: calls.append(os.getpid()))
    assert calls == [os.getpid()]
    assert result.gains == feasible.gains
    assert result.verdict.objective == feasible.verdict.objective


def test_a_failing_second_smoothing_solve_keeps_the_met_optimum(tmp_path, monkeypatch):
    """An error in the second solve is reported and the first optimum stands (as a failed start would)."""
    from pidsynth.pipeline import run_spec
    from pidsynth.synthesis.nlp.solver import SynthesisNLP

    solve = SynthesisNLP.solve

    def failing_when_rescaled(self, *args, **kwargs):
        if self.error_scale:
            raise RuntimeError("IPOPT failed\nsecond line")
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(SynthesisNLP, "solve", failing_when_rescaled)
    spec, _, _ = _lag_dominated_spec(tmp_path)
    messages: list[str] = []
    result = run_spec(spec, progress=messages.append)
    assert result.verdict.met
    (line,) = [m for m in messages if m.startswith("smoothing at the optimum's error scale")]
    assert line.endswith("failed (RuntimeError: IPOPT failed)")


def test_without_workers_the_callers_meanwhile_runs_after_the_solves(monkeypatch):
    """In order in one process, ``meanwhile`` must not spend a time limit before any start is solved."""
    from pidsynth.synthesis.nlp.solver import SynthesisNLP

    monkeypatch.setenv("PIDSYNTH_WORKERS", "1")
    events: list[str] = []
    solve = SynthesisNLP.solve

    def recorded(self, *args, **kwargs):
        events.append("solve")
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(SynthesisNLP, "solve", recorded)
    synthesize(_siso((Overshoot(0.05), SensitivityPeak(1.4))), meanwhile=lambda: events.append("meanwhile"))
    # (the two best-ranked starts are solved by default, SolverOptions.multistart = 0: both before it)
    assert events.index("meanwhile") == 2 and events[:2] == ["solve", "solve"]
