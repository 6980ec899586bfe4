"""``solver: {method: convex}`` in a spec, and the convex design as a start of the NLP.

Ms is recomputed independently from python-control's ZOH plant (with the 1 s
dead time as 20 samples) and the exported recurrence.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pidsynth.cli import main
from pidsynth.constraints.frequency_domain import SensitivityPeak
from pidsynth.controller.discretize import discretize_pid
from pidsynth.errors import SpecError
from pidsynth.pipeline import problem_from_spec, run_spec
from pidsynth.plant.lti import Plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    Problem,
    Scenario,
    SolverOptions,
    VerificationOptions,
)
from pidsynth.spec.loader import parse_spec
from pidsynth.synthesis.synthesize import synthesize

SPEC = """
name: fopdt-convex
plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}
sample_time: 50 ms
controller:
  loops: [{output: 0, input: 0, structure: pi}]
scenarios:
  - {name: load, type: load_step, input: 0, size: 1}
horizon: 30 s
objective: {type: max_integral_gain}
requirements:
  - {type: ms, limit: 1.4}
start:
  rules: [amigo]
solver: {method: %s}
"""


def _independent_ms(gains, dt=0.05):
    import control

    plant_z = control.sample_system(control.tf([1.0], [1.0, 1.0]), dt, "zoh") * control.tf([1], [1] + [0] * 20, dt)
    rec = discretize_pid(gains, dt)
    w = np.linspace(1e-4, np.pi / dt * (1 - 1e-9), 100_001)
    z = np.exp(1j * w * dt)
    c = np.squeeze(control.tf(list(rec.by), list(rec.a), dt)(z))
    return float(np.max(np.abs(1.0 / (1.0 + np.squeeze(plant_z(z)) * c))))


def test_spec_method_convex_runs_the_convex_design(tmp_path):
    spec_path = tmp_path / "fopdt.yaml"
    spec_path.write_text(SPEC % "convex")
    assert problem_from_spec(parse_spec(SPEC % "convex")).solver.method == "convex"
    code = main(["run", str(spec_path), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 0
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["status"] == "met" and result["solver"]["start_point"] == "convex"
    loop = result["loops"][0]
    from pidsynth.controller.gains import PIDGains

    assert _independent_ms(PIDGains(loop["kp"], loop["ki"])) <= 1.4 * (1 + 1e-5)


def test_spec_method_defaults_to_nlp_and_rejects_unknown_methods():
    assert problem_from_spec(parse_spec(SPEC.replace("solver: {method: %s}\n", ""))).solver.method == "nlp"
    with pytest.raises(SpecError, match="nlp"):
        parse_spec(SPEC % "lp")


def test_method_convex_on_a_problem_it_does_not_apply_to_is_a_spec_error():
    text = (SPEC % "convex").replace("structure: pi", "structure: pd")
    with pytest.raises(SpecError, match="convex"):
        run_spec(parse_spec(text))


def test_solver_options_reject_unknown_methods():
    with pytest.raises(ValueError, match="'nlp' or 'convex'"):
        SolverOptions(method="lp")


def test_nlp_uses_the_convex_start_by_default():
    problem = Problem(
        plant=Plant.from_tf([1.0], [1.0, 1.0], delay=1.0),
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("load", "load_step", 1.0, input=0),),
        requirements=(SensitivityPeak(1.4),),
        objective=Objective("max_integral_gain"),
        horizon=30.0,
        dt=0.05,
        solver=SolverOptions(start_rules=("amigo", "convex")),
        verification=VerificationOptions(oversample=2),
    )
    messages = []
    result = synthesize(problem, progress=messages.append)
    assert any(m.startswith("convex start") for m in messages)
    # the convex start itself, or detuned by a hair where the NLP's backed-off Ms row asks for it
    assert any(name in ("convex", "convex (detuned)") for name in result.solver.starts_tried)
    assert result.status == "met" and _independent_ms(result.gains[0]) <= 1.4 * (1 + 1e-5)
