"""How each gain moves the verified metrics (pidsynth.reports.gain_effects), against python-control.

A continuous PI loop on the delay-free plant 1/(s + 1)^3: every number of the table is recomputed in
the test with python-control (margins of C G, the closed-loop step of feedback(C G)), independently
of pidsynth's verifier.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from pidsynth.pipeline import problem_from_spec
from pidsynth.reports.gain_effects import gain_effects, gain_effects_context
from pidsynth.spec import parse_spec
from pidsynth.verification.simulate import evaluate_design

KP, KI = 1.0, 0.4
SPEC = f"""
schema: 1
name: gain-effects
plant:
  expression: "1/(s+1)^3"
controller:
  loops:
    - {{output: 0, structure: pi, gains: {{kp: {KP}, ki: {KI}}}}}
scenarios:
  - {{name: step, size: 1}}
horizon: 60 s
requirements:
  - {{type: overshoot, limit: 50 %}}
outputs: {{export: []}}
"""


def reference(kp: float, ki: float) -> dict[str, float]:
    """python-control's view of the loop: overshoot (%), phase margin (deg), gain margin (dB)."""
    plant = control.tf([1.0], [1.0, 3.0, 3.0, 1.0])
    controller = control.tf([kp, ki], [1.0, 0.0])
    gm, pm, _, _ = control.margin(controller * plant)
    t = np.linspace(0.0, 60.0, 60001)
    _, y = control.step_response(control.feedback(controller * plant), t)
    return {"overshoot": (float(np.max(y)) - 1.0) * 100.0, "phase margin": pm, "gain margin": 20 * math.log10(gm)}


@pytest.fixture(scope="module")
def effects():
    problem = problem_from_spec(parse_spec(SPEC, source="gain-effects.yaml"))
    gains = tuple(problem.start_gains)
    return gain_effects(problem, gains, evaluate_design(problem, list(gains)))


@pytest.mark.parametrize(
    ("gain", "kp", "ki"),
    [("kp", KP * 1.1, KI), ("ki", KP, KI * 1.1)],
)
def test_each_raised_gain_against_python_control(effects, gain: str, kp: float, ki: float) -> None:
    (effect,) = [e for e in effects if e.gain == gain]
    before, after = reference(KP, KI), reference(kp, ki)
    by_name = {c.name: c for c in effect.changes}
    # the verifier simulates a continuous design on a fine ZOH step (horizon/2000, 8x oversampled)
    assert by_name["overshoot"].before == pytest.approx(before["overshoot"], abs=0.1)
    assert by_name["overshoot"].after == pytest.approx(after["overshoot"], abs=0.1)
    assert by_name["phase margin"].before == pytest.approx(before["phase margin"], abs=0.01)
    assert by_name["phase margin"].after == pytest.approx(after["phase margin"], abs=0.01)
    assert by_name["gain margin"].after == pytest.approx(after["gain margin"], abs=0.01)


def test_only_the_non_zero_gains_are_raised(effects) -> None:
    assert [(e.loop, e.gain, e.step) for e in effects] == [("y", "kp", 0.1), ("y", "ki", 0.1)]


def test_the_table_marks_the_direction(effects) -> None:
    context = gain_effects_context(effects)
    assert context is not None and context["step"] == "10"
    (loop,) = context["loops"]
    assert loop["metrics"][:2] == ["rise time [s]", "overshoot [%]"]
    rows = {row["gain"]: row["cells"] for row in loop["rows"]}
    before, after = reference(KP, KI), reference(KP * 1.1, KI)
    for metric in ("overshoot", "phase margin", "gain margin"):
        (cell,) = [c for c, name in zip(rows["kp"], loop["metrics"]) if name.startswith(metric)]
        assert cell["arrow"] == ("↑" if after[metric] > before[metric] else "↓")
    assert gain_effects_context(()) is None
