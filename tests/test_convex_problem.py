"""The convex design on a spec's problem: as the NLP's start, and verified like the NLP's optimum.

The verified Ms is checked against python-control's ZOH discretization and the
exported recurrence on a dense grid.
"""

from __future__ import annotations

import numpy as np
import pytest

from pidsynth.constraints.frequency_domain import (
    ComplementarySensitivityPeak,
    SensitivityPeak,
)
from pidsynth.controller.discretize import discretize_pid
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    Problem,
    Scenario,
    SolverOptions,
    VerificationOptions,
)
from pidsynth.synthesis.convex.design import convex_pid_design
from pidsynth.synthesis.convex.problem import convex_start, synthesize_convex

FOPDT = Plant.from_tf([1.0], [1.0, 1.0], delay=1.0)
TWO_BY_TWO = Plant(A=-np.eye(2), B=np.eye(2), C=np.eye(2), D=np.zeros((2, 2)))


def peak_s(p: np.ndarray, c: np.ndarray) -> float:
    return float(np.max(np.abs(1.0 / (1.0 + p * c))))


MS_14 = (SensitivityPeak(1.4),)


def _problem(plant=FOPDT, requirements=MS_14, loops=None, dt=0.05):
    return Problem(
        plant=plant,
        loops=loops or (LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("load", "load_step", 1.0, input=0),),
        requirements=requirements,
        objective=Objective("max_integral_gain"),
        horizon=30.0,
        dt=dt,
        solver=SolverOptions(start_rules=("amigo",)),
        verification=VerificationOptions(oversample=2),
    )


def test_convex_start_is_the_convex_design():
    start = convex_start(_problem())
    assert start is not None and start.name == "convex" and "Hast" in start.source
    design = convex_pid_design(FOPDT, ms=1.4, dt=0.05)
    assert start.gains[0].ki == pytest.approx(design.gains.ki, rel=1e-9)


@pytest.mark.parametrize(
    "problem",
    [
        _problem(requirements=(ComplementarySensitivityPeak(1.3),)),  # no ms requirement
        _problem(loops=(LoopConfig("y", 0, 0, "pd"),)),
        _problem(plant=TWO_BY_TWO, loops=(LoopConfig("a", 0, 0, "pi"), LoopConfig("b", 1, 1, "pi"))),
        _problem(loops=(LoopConfig("y", 0, 0, "pi", fixed={"kp": 0.3}),)),
    ],
    ids=["no-ms", "pd", "two-loops", "fixed-gain"],
)
def test_convex_start_does_not_apply(problem):
    assert convex_start(problem) is None
    with pytest.raises(NotApplicableError):
        synthesize_convex(problem)


def test_synthesize_convex_is_verified_like_the_nlp():
    import control

    result = synthesize_convex(_problem())
    assert result.status == "met" and result.solver.start_point == "convex"
    assert result.solver.iterations > 0 and result.baselines
    g = result.gains[0]
    ms_row = next(r for r in result.verdict.requirements if r.name == "ms")
    # the verifier's Ms against python-control's ZOH plant and the exported recurrence
    dt = 0.05
    plant_z = control.sample_system(control.tf([1.0], [1.0, 1.0]), dt, "zoh") * control.tf([1], [1] + [0] * 20, dt)
    rec = discretize_pid(g, dt)
    w = np.linspace(1e-4, np.pi / dt * (1 - 1e-9), 100_001)
    z = np.exp(1j * w * dt)
    ms = peak_s(np.squeeze(plant_z(z)), np.squeeze(control.tf(list(rec.by), list(rec.a), dt)(z)))
    assert ms_row.measured == pytest.approx(ms, rel=1e-4) and ms <= 1.4 * (1 + 1e-5)
    # the verified objective of max_integral_gain is -log(ki)
    assert result.verdict.objective == pytest.approx(-np.log(g.ki), rel=1e-12)
