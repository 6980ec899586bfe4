"""Luyben's biggest log modulus as a requirement (pidsynth.constraints.log_modulus).

References are independent numpy computations written here: the paired plant ``G(jw)`` from its
transfer functions ``K_ij e^{-L_j s} / (T_ij s + 1)``, the controllers ``C_i(jw)``, the 2x2 determinant
written out, and the maximum of ``20 log10 |W/(1 + W)|``, ``W = det(I + G C) - 1``, over a fine grid
(Luyben, "Simple method for tuning SISO controllers in multivariable systems", Ind. Eng. Chem. Process
Des. Dev. 25, 654-660, 1986). For one loop the value is the peak of ``|T| = |GC/(1 + GC)|`` in dB.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from pidsynth.constraints.base import Instance
from pidsynth.constraints.log_modulus import BiggestLogModulus, log_modulus_row
from pidsynth.constraints.registry import requirement_type
from pidsynth.constraints.symbolic import ComplexPair
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import SpecError
from pidsynth.plant.lti import Plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario, SolverOptions
from pidsynth.spec import parse_spec
from pidsynth.synthesis.synthesize import synthesize
from pidsynth.verification.robust import verify_gains

# a coupled 2x2 plant of first-order elements, G_ij = K_ij / (T_ij s + 1), dead time L_j on input j
K = np.array([[1.0, 0.6], [0.6, 1.0]])
T = np.array([[1.0, 0.5], [0.7, 1.2]])
FINE = np.geomspace(1e-3, 1e3, 600_001)  # ratio 1.00005 between points: the peak to far below 1e-3 dB


def _plant(delay: tuple[float, float]) -> Plant:
    # one state per element: x_ij' = (K_ij u_j - x_ij) / T_ij, y_i = x_i1 + x_i2
    a = np.diag([-1 / T[0, 0], -1 / T[0, 1], -1 / T[1, 0], -1 / T[1, 1]])
    b = np.array([[K[0, 0] / T[0, 0], 0], [0, K[0, 1] / T[0, 1]], [K[1, 0] / T[1, 0], 0], [0, K[1, 1] / T[1, 1]]])
    c = np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0]])
    return Plant(a, b, c, np.zeros((2, 2)), input_delay=delay)


def _independent_lcm(delay: tuple[float, float], gains: tuple[PIDGains, PIDGains]) -> float:
    s = 1j * FINE
    g = K[:, :, None] * np.exp(-np.asarray(delay)[None, :, None] * s) / (T[:, :, None] * s + 1.0)
    c1, c2 = (gn.kp + gn.ki / s + gn.kd * s / (gn.tf * s + 1.0) for gn in gains)
    det = (1 + g[0, 0] * c1) * (1 + g[1, 1] * c2) - g[0, 1] * c2 * g[1, 0] * c1
    w = det - 1.0
    return float(np.max(20 * np.log10(np.abs(w / (1.0 + w)))))


def _continuous_problem(plant: Plant, loops: tuple[LoopConfig, ...], requirements=()) -> Problem:
    return Problem(
        plant=plant,
        loops=loops,
        scenarios=tuple(Scenario(f"step-{lp.name}", "reference_step", 1.0, loop=i) for i, lp in enumerate(loops)),
        requirements=tuple(requirements),
        objective=Objective(),
        horizon=20.0,
        dt=None,
    )


def _measured(problem: Problem, gains) -> float:
    verdict, _ = verify_gains(replace(problem, requirements=(BiggestLogModulus(1e-9),)), list(gains))
    (row,) = [r for r in verdict.requirements if r.name == "biggest_log_modulus"]
    return row.measured


# ---------------------------------------------------------------------- measurement
@pytest.mark.parametrize(
    "delay, gains",
    [
        ((0.0, 0.0), (PIDGains(kp=4.0, ki=3.0, kd=0.2, tf=0.02), PIDGains(kp=2.5, ki=2.0, kd=0.1, tf=0.02))),
        ((0.3, 0.5), (PIDGains(kp=1.5, ki=1.2), PIDGains(kp=1.0, ki=0.8))),
        ((0.3, 0.5), (PIDGains(kp=0.6, ki=0.4), PIDGains(kp=0.5, ki=0.3))),
    ],
)
def test_measured_lcm_equals_the_independent_maximum(delay, gains):
    loops = (
        LoopConfig("a", 0, 0, structure="pid" if gains[0].kd else "pi", filter_ratio=10.0),
        LoopConfig("b", 1, 1, structure="pid" if gains[1].kd else "pi", filter_ratio=10.0),
    )
    problem = _continuous_problem(_plant(delay), loops)
    assert _measured(problem, gains) == pytest.approx(_independent_lcm(delay, gains), abs=1e-3)


@pytest.mark.parametrize("kp, ki, delay", [(1.0, 0.5, 0.2), (2.0, 1.5, 0.2), (0.8, 0.3, 0.0)])
def test_single_loop_lcm_is_the_complementary_sensitivity_peak_in_db(kp, ki, delay):
    # G = e^{-L s} / (s + 1)^2 with a PI controller: W = G C, so L_cm = max 20 log10 |T|
    plant = Plant.from_tf([1.0], [1.0, 2.0, 1.0], delay=delay)
    problem = _continuous_problem(plant, (LoopConfig("y", 0, 0, structure="pi"),))
    s = 1j * FINE
    loop = np.exp(-delay * s) / (s + 1.0) ** 2 * (kp + ki / s)
    peak_db = float(np.max(20 * np.log10(np.abs(loop / (1 + loop)))))
    assert _measured(problem, [PIDGains(kp=kp, ki=ki)]) == pytest.approx(peak_db, abs=1e-3)


@pytest.mark.parametrize(
    "det, bound",
    [(complex(1.2, -0.4), 1.1), (complex(0.6, 0.2), 1.5), (complex(-0.3, 0.05), 1.3), (complex(50.0, -3.0), 1.01)],
)
def test_nlp_row_has_the_sign_of_the_log_modulus_condition(det, bound):
    row = log_modulus_row(ComplexPair(det.real, det.imag), bound)
    ratio = abs((det - 1) / det)  # |W/(1 + W)|
    assert (row <= 0) == (ratio <= bound)
    # where |det| is large the row is |W/(1 + W)|^2 / b^2 - 1 up to a relative 1/(b^2 |det|^2)
    expected = ratio**2 / bound**2 - 1
    assert row == pytest.approx(expected, abs=(abs(expected) + 1) / (bound**2 * abs(det) ** 2) + 1e-12)


def test_one_instance_for_the_whole_loop_and_the_registry_knows_it():
    req = BiggestLogModulus(4.0)
    problem = _continuous_problem(_plant((0.0, 0.0)), (LoopConfig("a", 0, 0), LoopConfig("b", 1, 1)))
    assert req.instances(problem) == [Instance(None, None)]
    assert requirement_type("biggest_log_modulus") is BiggestLogModulus
    assert req.bound == pytest.approx(10 ** (4.0 / 20))
    assert (req.unit, req.upper, req.to_display(4.0)) == ("dB", True, 4.0)


@pytest.mark.parametrize(
    "limit, message",
    [
        (0.0, "finite limit in dB > 0"),
        (-2.0, "finite limit in dB > 0"),
        (math.inf, "finite limit in dB > 0"),
        (math.nan, "must be a number"),
    ],
)
def test_bad_limits_of_the_class(limit, message):
    with pytest.raises(ValueError, match=message):
        BiggestLogModulus(limit)


# ---------------------------------------------------------------------- synthesis
def _sampled_problem(requirements) -> Problem:
    loops = (LoopConfig("a", 0, 0, structure="pi"), LoopConfig("b", 1, 1, structure="pi"))
    scenarios = (Scenario("step-a", "reference_step", 1.0, loop=0), Scenario("step-b", "reference_step", 1.0, loop=1))
    return Problem(
        plant=_plant((0.05, 0.05)),
        loops=loops,
        scenarios=scenarios,
        requirements=tuple(requirements),
        objective=Objective(),
        horizon=12.0,
        dt=0.05,
        solver=SolverOptions(start_rules=("amigo", "skogestad-simc"), max_iterations=300),
    )


@pytest.fixture(scope="module")
def unconstrained():
    return synthesize(_sampled_problem(()))


@pytest.mark.parametrize("limit_db", [2.0, 6.0])
def test_hard_lcm_holds_at_the_optimum_and_binds(unconstrained, limit_db):
    free = _measured(_sampled_problem(()), unconstrained.gains)
    assert free > limit_db + 1.0  # the unconstrained optimum violates the limit: the constraint must act
    result = synthesize(_sampled_problem((BiggestLogModulus(limit_db),)))
    assert result.status == "met"
    (row,) = [r for r in result.verdict.requirements if r.name == "biggest_log_modulus"]
    assert row.met and row.hard
    assert row.measured <= limit_db
    assert _measured(_sampled_problem(()), result.gains) == pytest.approx(row.measured, abs=1e-12)
    # active: the limit costs performance, and the design sits at it (within the NLP's back-off and grid)
    assert result.verdict.objective > unconstrained.verdict.objective
    assert row.measured == pytest.approx(limit_db, abs=0.05)


# ---------------------------------------------------------------------- spec
_STAGE = """
schema: 1
plant: {{expression: "1/(s+1)"}}
sample_time: 10 ms
controller: {{loops: [{{output: 0, structure: pi}}]}}
requirements:
  - {req}
"""


@pytest.mark.parametrize(
    "req, message",
    [
        ("{type: biggest_log_modulus, limit: 0}", r"requirements\[0\]\.limit: expected a biggest log modulus > 0 dB"),
        ("{type: biggest_log_modulus, limit: -2 dB}", r"requirements\[0\]\.limit: .*> 0 dB.*found '-2 dB'"),
        (
            "{type: biggest_log_modulus, limit: 4 %}",
            r"requirements\[0\]\.limit: unit '%' is a ratio.*e\.g\. 4 or '4 dB'",
        ),
        ("{type: biggest_log_modulus, limit: four}", r"requirements\[0\]\.limit: expected a number with a decibel"),
        ("{type: biggest_log_modulus, limit: .inf}", r"requirements\[0\]\.limit: expected a finite decibel"),
        ("{type: biggest_log_modulus}", r"requirements\[0\]\.limit: required key 'limit' is missing"),
        ("{type: biggest_log_modulus, limit: 4, loops: [y]}", "biggest_log_modulus measures the full loop"),
        ("{type: biggest_log_modulus, limit: 4, at: input}", "'at' applies to mimo_ms and disk_margin only"),
        ("{type: biggest_log_modulus, limit: 4, scenarios: [s]}", "'scenarios' applies to time-domain"),
    ],
)
def test_bad_lcm_requirements_in_a_spec(req, message):
    with pytest.raises(SpecError, match=message) as info:
        parse_spec(_STAGE.format(req=req), source="stage.yaml")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("written, db", [("4", 4.0), ("'4 dB'", 4.0), ("2.5", 2.5)])
def test_lcm_requirement_from_a_spec(written, db):
    from pidsynth.pipeline import problem_from_spec

    spec = parse_spec(
        _STAGE.format(req=f"{{type: biggest_log_modulus, limit: {written}, hard: true}}"), source="s.yaml"
    )
    (req,) = [r for r in problem_from_spec(spec).requirements if isinstance(r, BiggestLogModulus)]
    assert req.limit == pytest.approx(db)
    assert req.describe_limit().startswith(f"<= {db:.4g} dB")
