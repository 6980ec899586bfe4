"""What a result warns about beside its verdict (pidsynth.results.warnings)."""

from __future__ import annotations

from pidsynth.pipeline import run_spec
from pidsynth.results import result_dict, summary_text, warnings
from pidsynth.spec import parse_spec

# dx/dt = x + v: the equilibrium x = 2 at v = -2 is unstable (eigenvalue +1); the stored PI, 3 + 2/s,
# gives s^2 + 2 s + 2 in closed loop
UNSTABLE = """
schema: 1
name: unstable-equilibrium
plant:
  model:
    states: {x: {guess: 1}}
    inputs: {v: {limits: [-10, 10]}}
    outputs: {y: {expression: x}}
    equations: {x: "x + v"}
    operating_point: {inputs: {v: -2}}
sample_time: 0.05 s
controller:
  loops:
    - {output: y, input: v, structure: pi, gains: {kp: 3, ki: 2}}
scenarios:
  - {name: step, size: 0.1}
horizon: 10 s
requirements:
  - {type: stability, min_decay_rate: 0}
  - {type: ms, limit: 2}
"""


def test_an_unstable_equilibrium_is_a_warning_of_the_result() -> None:
    result = run_spec(parse_spec(UNSTABLE, source="unstable.yaml"))
    assert result.met
    (note,) = warnings(result)
    assert note.startswith("operating point: ") and "unstable" in note
    assert f"warning: {note}" in summary_text(result)
    assert result_dict(result)["warnings"] == [note]
