"""Tests of pidsynth.verification.simulate (the verifier's closed-loop responses).

Independent reference: the closed loop stepped one fine sample at a time, written out below in
plain numpy (plant ``x+ = A x + B (u + d)`` at the fine step, each loop's direct-form recurrence
updated every ``oversample`` fine steps and its output held in between), against the verifier's
controller-rate composition, on sampled and continuous designs, with and without dead time,
with reference and disturbance steps, and for an unstable design.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pidsynth.controller.gains import PIDGains
from pidsynth.pipeline import problem_from_spec
from pidsynth.problem import Problem
from pidsynth.spec.loader import load_spec
from pidsynth.verification.simulate import design_recurrences, simulate_designs, simulate_scenarios

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def reference_responses(problem: Problem, gains: list[PIDGains], oversample: int) -> dict[str, np.ndarray]:
    """y of every scenario, stepping the fine grid sample by sample."""
    ctrl_dt = problem.dt if problem.dt is not None else problem.step / oversample
    fine = oversample if problem.dt is not None else 1
    recs = design_recurrences(problem, gains, ctrl_dt)
    plant = problem.plant.discretize(ctrl_dt / fine)
    n_fine = (math.ceil(problem.horizon / ctrl_dt)) * fine + 1
    out = {}
    for sc in problem.scenarios:
        signals = problem.scenario_signals(sc)
        x = np.zeros(plant.nstates)
        u = np.zeros(plant.ninputs)
        past = [([0.0] * len(rec.br), [0.0] * len(rec.by), [0.0] * (len(rec.a) - 1)) for rec in recs]
        ys = np.empty((plant.noutputs, n_fine))
        for k in range(n_fine):
            y = plant.C @ x
            if k % fine == 0:
                for i, (lp, rec) in enumerate(zip(problem.loops, recs)):
                    rs, yy, us = past[i]
                    rs.insert(0, signals.r[i])
                    rs.pop()
                    yy.insert(0, y[lp.output])
                    yy.pop()
                    value = sum(b * v for b, v in zip(rec.br, rs)) - sum(b * v for b, v in zip(rec.by, yy))
                    value -= sum(a * v for a, v in zip(rec.a[1:], us))
                    if us:
                        us.insert(0, value)
                        us.pop()
                    u[lp.input] = value
            ys[:, k] = y
            x = plant.A @ x + plant.B @ (u + signals.d)
        out[sc.name] = ys
    return out


CASES = [
    # (example spec with stored gains, oversample): the stage (MIMO, 2-DOF PID, 5 kHz), a dead-time
    # process, a load step, the quadruple tank (MIMO PI), and two continuous designs (one with dead time)
    ("stage.pidsynth.yaml", 4),
    ("delay_process.pidsynth.yaml", 3),
    ("load_disturbance_fopdt.pidsynth.yaml", 2),
    ("quadruple_tank_minimum_phase.pidsynth.yaml", 2),
    ("textbook_5_3_2_zn_ultimate_pid.pidsynth.yaml", 2),
    ("textbook_5_4_2_root_locus_pi.pidsynth.yaml", 3),
]


def _problem(name: str) -> Problem:
    return problem_from_spec(load_spec(EXAMPLES / name))


@pytest.mark.parametrize(("name", "oversample"), CASES)
def test_responses_equal_the_sample_by_sample_loop(name: str, oversample: int) -> None:
    problem = _problem(name)
    assert problem.start_gains is not None
    gains = list(problem.start_gains)
    got = simulate_scenarios(problem, gains, oversample=oversample)
    expected = reference_responses(problem, gains, oversample)
    for sc in problem.scenarios:
        y = got[sc.name].y
        assert y.shape == expected[sc.name].shape
        scale = max(np.max(np.abs(expected[sc.name])), 1e-300)
        np.testing.assert_allclose(y, expected[sc.name], rtol=0, atol=1e-11 * scale)
        # the controller output is held between its samples
        u = got[sc.name].u
        fine = oversample if problem.dt is not None else 1
        held = u[:, : (u.shape[1] - 1) // fine * fine].reshape(u.shape[0], -1, fine)
        np.testing.assert_array_equal(held, np.repeat(held[:, :, :1], fine, axis=2))


def test_unstable_design_grows_as_the_sample_by_sample_loop() -> None:
    problem = _problem("stage.pidsynth.yaml")
    gains = [PIDGains(kp=10.0 * g.kp, ki=g.ki, kd=0.0, tf=g.tf) for g in problem.start_gains or []]
    got = simulate_scenarios(problem, gains, oversample=2)
    expected = reference_responses(problem, gains, 2)
    name = problem.scenarios[0].name
    assert np.max(np.abs(expected[name])) > 1e3 * problem.scenarios[0].size  # it is unstable
    np.testing.assert_allclose(got[name].y, expected[name], rtol=1e-9, atol=1e-12)


def test_designs_simulated_together_equal_each_design_alone():
    # a continuous design with 1 s of dead time: hundreds of delay registers, so the designs are stepped
    # together as one block-diagonal sparse matrix
    from pidsynth.spec import parse_spec

    text = """
name: fopdt-continuous
plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}
controller:
  loops: [{output: 0, structure: pi, gains: {kp: 0.3, ki: 0.3}}]
scenarios:
  - {name: step, size: 1}
  - {name: load, type: load_step, input: 0, size: 1}
horizon: 10 s
requirements:
  - {type: ms, limit: 1.6}
"""
    problem = problem_from_spec(parse_spec(text, source="fopdt-continuous.yaml"))
    assert problem.dt is None and problem.plant.discretize(problem.step / 2).nstates > 96
    designs = [[PIDGains(kp=0.3 * f, ki=0.3 * f)] for f in (0.5, 1.0, 4.0)]  # the last one is unstable
    together = simulate_designs(problem, designs, oversample=2)
    for design, got in zip(designs, together):
        alone = simulate_scenarios(problem, design, oversample=2)
        expected = reference_responses(problem, design, 2)
        for name, response in alone.items():
            np.testing.assert_array_equal(got[name].y, response.y)
            np.testing.assert_array_equal(got[name].u, response.u)
            scale = max(np.max(np.abs(expected[name])), 1e-300)
            np.testing.assert_allclose(got[name].y, expected[name], rtol=1e-9, atol=1e-11 * scale)


def test_poles_are_remembered_per_problem_object_and_read_only():
    """A repeat for the same problem object and gains is the same (read-only) array; any change computes again."""
    from dataclasses import replace

    from pidsynth.analysis.closedloop import discrete_closed_loop
    from pidsynth.verification.simulate import closed_loop_poles

    problem = _problem("delay_process.pidsynth.yaml")
    gains = list(problem.start_gains)
    poles, dt = closed_loop_poles(problem, gains)
    again, _ = closed_loop_poles(problem, gains)
    assert again is poles and not poles.flags.writeable
    # an independent computation: the eigenvalues of the sampled loop itself
    reference = np.linalg.eigvals(
        discrete_closed_loop(problem.plant.discretize(dt), design_recurrences(problem, gains), problem.pairing).A
    )
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(reference), atol=1e-12)
    louder = [replace(g, kp=2 * g.kp) for g in gains]
    assert closed_loop_poles(problem, louder)[0] is not poles
    equal_problem = replace(problem)
    assert closed_loop_poles(equal_problem, gains)[0] is not poles
    np.testing.assert_array_equal(closed_loop_poles(equal_problem, gains)[0], poles)
