"""Closed loop: the exported controllers of a real synthesis result, run against the ZOH plant,
reproduce the verifier's responses (simulate_scenarios with oversample = 1); the CLI and
write_exports on the same result."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from pidsynth.cli import main
from pidsynth.constraints.frequency_domain import SensitivityPeak
from pidsynth.constraints.time_domain import Overshoot
from pidsynth.export import (
    loops_from_json,
    loops_from_result,
    simulate_controller,
    write_exports,
)
from pidsynth.plant.lti import Plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    Problem,
    Scenario,
    SolverOptions,
)
from pidsynth.results import result_dict
from pidsynth.synthesis.synthesize import synthesize
from pidsynth.verification.simulate import simulate_scenarios


@pytest.fixture(scope="module")
def result():
    """A coupled 2x2 stage with input delay, 2-DOF PID and PI loops, designed by the optimizer."""
    A = np.diag([-1.0, -2.0])
    B = np.array([[1.0, 0.4], [0.8, 2.0]])
    plant = Plant(
        A, B, np.eye(2), np.zeros((2, 2)), input_delay=(0.1, 0.1), input_names=("u1", "u2"), output_names=("y1", "y2")
    )
    loops = (LoopConfig("a", 0, 0, "pid", b=0.5, c=0.0), LoopConfig("b", 1, 1, "pi"))
    scenarios = (Scenario("step-a", "reference_step", 1.0, loop=0), Scenario("load-b", "load_step", 0.5, input=1))
    problem = Problem(
        plant=plant,
        loops=loops,
        scenarios=scenarios,
        requirements=(Overshoot(0.1), SensitivityPeak(1.8)),
        objective=Objective(),
        horizon=6.0,
        dt=0.02,
        solver=SolverOptions(start_rules=("amigo",)),
    )
    return synthesize(problem)


def _module(path):
    spec = importlib.util.spec_from_file_location("closed_loop_controllers", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _closed_loop(problem, step_fns, scenario):
    """The exported controllers in feedback with the plant discretized exactly (ZOH) at dt."""
    pd = problem.plant.discretize(problem.dt)
    signals = problem.scenario_signals(scenario)
    n = int(np.ceil(problem.horizon / problem.dt)) + 1
    x = np.zeros(pd.nstates)
    u = np.zeros(pd.ninputs)
    ys, us = np.empty((pd.noutputs, n)), np.empty((pd.ninputs, n))
    for k in range(n):
        y = pd.C @ x
        for i, lp in enumerate(problem.loops):
            u[lp.input] = step_fns[i](signals.r[i], y[lp.output])
        ys[:, k], us[:, k] = y, u
        x = pd.A @ x + pd.B @ (u + signals.d)
    return ys, us


def test_exported_python_reproduces_verified_responses(result, tmp_path):
    problem = result.problem
    paths = write_exports(result, tmp_path, ["python", "json"])
    mod = _module(tmp_path / "export" / "pidsynth_controllers.py")
    verified = simulate_scenarios(problem, list(result.gains), oversample=1)
    for sc in problem.scenarios:
        ctrls = [getattr(mod, f"Controller_{lp.name}")() for lp in problem.loops]
        ys, us = _closed_loop(problem, [c.step for c in ctrls], sc)
        ref = verified[sc.name]
        scale = np.max(np.abs(ref.y)) + np.max(np.abs(ref.u))
        np.testing.assert_allclose(ys, ref.y, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(us, ref.u, rtol=0, atol=1e-9 * scale)
        assert np.max(np.abs(ref.u)) > 0.1  # the loops do work in this scenario
    assert {p.name for p in paths} == {"pidsynth_controllers.py", "controllers.json"}


def test_json_export_of_result_equals_result_recurrences(result, tmp_path):
    write_exports(result, tmp_path, ["json"])
    loops = loops_from_json((tmp_path / "export" / "controllers.json").read_text())
    for loop, rec in zip(loops, result.recurrences()):
        assert (loop.br, loop.by, loop.a, loop.dt) == (rec.br, rec.by, rec.a, result.problem.dt)
    assert loops[0].integral and loops[1].integral  # both loops run in the velocity form
    assert loops[0].br != loops[0].by  # the setpoint weights survive (2-DOF)


def test_cli_export_from_result_json(result, tmp_path, capsys):
    path = tmp_path / "result.json"
    path.write_text(json.dumps(result_dict(result), allow_nan=False))
    out = tmp_path / "code"
    code = main(
        [
            "export",
            str(path),
            "--target",
            "python",
            "--target",
            "c",
            "--target",
            "st",
            "--fixed-point",
            "Q7.24",
            "--u-min",
            "-3",
            "--u-max",
            "3",
            "--anti-windup",
            "back_calculation",
            "--tracking-time",
            "0.1",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert printed.count("fixed point: loop") == 2
    assert sorted(p.name for p in out.iterdir()) == [
        "pidsynth_controllers.c",
        "pidsynth_controllers.h",
        "pidsynth_controllers.py",
        "pidsynth_controllers.st",
        "pidsynth_controllers_fixed.c",
        "pidsynth_controllers_fixed.h",
    ]
    mod = _module(out / "pidsynth_controllers.py")
    loops = loops_from_result(json.loads(path.read_text()))
    r = np.concatenate([np.zeros(5), 4.0 * np.ones(200)])
    y = 0.5 * np.sin(np.arange(205) / 9.0)
    for loop in loops:
        ctrl = getattr(mod, f"Controller_{loop.name}")()
        got = [ctrl.step(a, b) for a, b in zip(r, y)]
        limited = loop.__class__(
            **{
                **{f: getattr(loop, f) for f in ("name", "br", "by", "a", "dt", "method")},
                "u_min": -3.0,
                "u_max": 3.0,
                "anti_windup": "back_calculation",
                "tracking_time": 0.1,
            }
        )
        np.testing.assert_array_equal(got, simulate_controller(limited, r, y))
        assert max(abs(v) for v in got) == 3.0


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--target", "rust"], "unknown export target"),
        (["--target", "json", "--fixed-point", "Q15"], "add the target 'c'"),
        (["--target", "c", "--fixed-point", "Q40"], "<= 32 bits"),
        (["--target", "json", "--anti-windup", "magic"], "--anti-windup must be"),
        (["--target", "json", "--u-min", "1", "--u-max", "0"], "u_min < u_max"),
    ],
)
def test_cli_export_bad_options(result, tmp_path, capsys, argv, match):
    path = tmp_path / "result.json"
    path.write_text(json.dumps(result_dict(result), allow_nan=False))
    code = main(["export", str(path), "--out", str(tmp_path / "o"), *argv])
    assert code == 2
    assert match in capsys.readouterr().err


def test_cli_export_not_json(tmp_path, capsys):
    path = tmp_path / "result.json"
    path.write_text("loops: []")
    assert main(["export", str(path), "--target", "json", "--out", str(tmp_path / "o")]) == 2
    assert "not JSON" in capsys.readouterr().err


def test_write_exports_all_targets_with_advice(result, tmp_path):
    paths = write_exports(result, tmp_path, ["c", "st", "python", "json"], fixed_point="Q15", advice=True)
    names = {p.name for p in paths}
    assert {
        "pidsynth_controllers.c",
        "pidsynth_controllers.h",
        "pidsynth_controllers_fixed.c",
        "pidsynth_controllers_fixed.h",
        "pidsynth_controllers.st",
        "pidsynth_controllers.py",
        "controllers.json",
        "fixed_point_bounds.txt",
        "sample_time_advice.txt",
    } == names
    advice = (tmp_path / "export" / "sample_time_advice.txt").read_text()
    assert advice.startswith(f"sample time {result.problem.dt:.6g} s") and "  a: wc = " in advice
    assert (tmp_path / "export" / "fixed_point_bounds.txt").read_text().count("loop ") == 2
