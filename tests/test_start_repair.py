"""No start left behind: starts that miss a requirement are detuned until they meet it, then ranked.

The member G2 of the Åström–Hägglund test batch, e^{-s}/(0.1 s + 1)^2 with a PID (filter 0.1 s), least
IAE of a unit load step with Ms <= 1.4: the AMIGO rule's design misses Ms slightly, pole placement
meets it with a poor IAE. The detuned AMIGO start must lead the NLP to the optimum that the dedicated
load-disturbance design (a different algorithm: a grid of starts and local searches on the verified
IAE) finds.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from pidsynth.pipeline import run_spec
from pidsynth.plant.expression import parse_plant
from pidsynth.results import result_dict, summary_text, worse_than_baseline
from pidsynth.spec import load_spec, parse_spec
from pidsynth.synthesis.load_disturbance import tune_load_disturbance

SPEC = """
schema: 1
name: amigo-g2
plant:
  expression: "exp(-s)/(0.1*s+1)^2"
controller:
  loops:
    - {output: 0, structure: pid, derivative_filter: {time_constant: 0.1 s}}
scenarios:
  - {name: load, type: load_step, input: 0, size: 1}
horizon: 40 s
requirements:
  - {type: ms, limit: 1.4}
objective: {type: iae}
start: {rules: [amigo, pole-placement]}
outputs: {export: []}
"""


@pytest.fixture(scope="module")
def result():
    return run_spec(parse_spec(SPEC, source="g2.yaml"))


def test_a_slightly_infeasible_good_start_beats_a_feasible_poor_one(result) -> None:
    baselines = {b.rule: b for b in result.baselines}
    assert not baselines["amigo"].verdict.met and baselines["pole-placement"].verdict.met
    assert result.met
    assert "amigo (detuned)" in result.solver.starts_tried
    dedicated = tune_load_disturbance(
        parse_plant("exp(-s)/(0.1*s+1)^2"), structure="pid", ms=1.4, filter_time_constant=0.1, horizon=40.0
    )
    assert result.verdict.objective <= 1.01 * dedicated.iae
    assert worse_than_baseline(result) is None


def test_an_optimum_worse_than_a_feasible_baseline_says_so(result) -> None:
    (placement,) = [b for b in result.baselines if b.rule == "pole-placement"]
    better = replace(placement, verdict=replace(placement.verdict, objective=0.5 * result.verdict.objective))
    flagged = replace(result, baselines=(better,))
    message = worse_than_baseline(flagged)
    assert message is not None and "100 % worse than the classical baseline pole-placement" in message
    assert f"warning: {message}" in summary_text(flagged)
    assert result_dict(flagged)["warnings"] == [message]


def test_stored_gains_are_compared_as_a_baseline() -> None:
    spec = load_spec(Path(__file__).resolve().parents[1] / "examples" / "delay_process.pidsynth.yaml")
    result = run_spec(spec)
    (stored,) = [b for b in result.baselines if b.rule == "stored"]
    assert (stored.gains[0].kp, stored.gains[0].ki) == pytest.approx((1.25, 1.25))
    assert stored.verdict.met  # the file's comment: the SIMC design meets every requirement
    assert result.verdict.objective <= stored.verdict.objective * (1 + 1e-6)


def test_a_single_loop_also_starts_from_a_coarse_grid() -> None:
    # pole placement alone: a feasible but poor start (IAE about 38); the grid around it finds a far better one
    result = run_spec(parse_spec(SPEC.replace("[amigo, pole-placement]", "[pole-placement]"), source="g2.yaml"))
    (placement,) = result.baselines
    assert result.solver.starts_tried[0] == "grid"
    assert result.met and result.verdict.objective < 0.1 * placement.verdict.objective
