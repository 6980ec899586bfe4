"""Hard plants: each is solved and verified, or refused with a reason. The table records which.

Every case is a small SISO problem (PI or PID, an Ms limit and sometimes one
time-domain requirement) run through :func:`synthesize`. The expected outcome
is part of the table and asserted:

* ``met`` / ``not_met``: the loop must be stable and the verifier's Ms must
  agree with an independent computation (python-control's ZOH discretization,
  the exported recurrence as a discrete transfer function, |1/(1+L)| on its own
  logarithmic grid five times denser than the verifier's, closed-loop poles from
  ``control.feedback``); a ``met`` design must keep Ms within its limit there too.
* ``refused``: a pidsynth error whose message says why.

Outcomes observed (the reason is the column ``why``) are documented where the
tool falls short, so that a change in behaviour shows up here.
Set ``PIDSYNTH_SLOW_TESTS=1`` to include the long-delay case (minutes on a loaded machine).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import pytest

from pidsynth.constraints.frequency_domain import SensitivityPeak
from pidsynth.constraints.time_domain import Overshoot, SettlingTime
from pidsynth.controller.discretize import discretize_pid
from pidsynth.errors import PidsynthError
from pidsynth.plant.expression import parse_plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    Problem,
    Scenario,
    SolverOptions,
    VerificationOptions,
)
from pidsynth.synthesis.synthesize import synthesize

SLOW = os.environ.get("PIDSYNTH_SLOW_TESTS") == "1"


@dataclass(frozen=True)
class Case:
    name: str
    expression: str
    structure: str
    dt: float
    horizon: float
    requirements: tuple
    outcome: str  # met | not_met | refused
    why: str = ""
    slow: bool = False


CASES = [
    Case("open-loop unstable", "1/((s-1)*(0.1*s+1))", "pid", 0.02, 8.0, (SensitivityPeak(2.5),), "met"),
    Case(
        "integrating",
        "1/(s*(s+1))",
        "pi",
        0.05,
        30.0,
        (SensitivityPeak(1.8),),
        "met",
        "only the pole-placement start applies; its bandwidth is lowered until Ms <= 2 on the channel",
    ),
    Case("double integrator", "1/s^2", "pid", 0.05, 20.0, (SensitivityPeak(2.0),), "met"),
    Case("non-minimum phase", "(1-s)/(s+1)^2", "pi", 0.05, 20.0, (SensitivityPeak(1.6), Overshoot(0.2)), "met"),
    Case("lightly damped resonance", "1/((s^2+0.1*s+1)*(0.1*s+1))", "pid", 0.05, 30.0, (SensitivityPeak(2.0),), "met"),
    Case(
        "long delay L/T = 10",
        "exp(-10*s)/(s+1)",
        "pi",
        0.5,
        100.0,
        (SensitivityPeak(1.6),),
        "met",
        "solved, but slowly (about 90 s on a loaded 2-core machine)",
        slow=True,
    ),
    Case(
        "stiff (1e-6 s and 1e3 s)",
        "1/((1e-6*s+1)*(1000*s+1))",
        "pi",
        5.0,
        2000.0,
        (SensitivityPeak(1.6), SettlingTime(600.0)),
        "not_met",
        "the start's gains are tiny (kp about 3e-4) and the NLP stays near them: the loop never settles; "
        "reported as not met with settling time inf",
    ),
    Case("gain 1e6", "1e6/(s+1)", "pi", 0.05, 10.0, (SensitivityPeak(1.6),), "met"),
    Case("gain 1e-6", "1e-6/(s+1)", "pi", 0.05, 10.0, (SensitivityPeak(1.6),), "met"),
    Case(
        "PI on an unstable double pole",
        "1/(s-1)^2",
        "pi",
        0.02,
        8.0,
        (SensitivityPeak(2.0),),
        "refused",
        "no starting point gives a stable closed loop",
    ),
]

VERIFY_POINTS = 500


def _problem(case: Case) -> Problem:
    return Problem(
        plant=parse_plant(case.expression),
        loops=(LoopConfig("y", 0, 0, case.structure),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=case.requirements,
        objective=Objective(),
        horizon=case.horizon,
        dt=case.dt,
        solver=SolverOptions(start_rules=("amigo", "simc"), time_limit=30.0, frequency_points=60),
        verification=VerificationOptions(frequency_points=VERIFY_POINTS, oversample=2),
    )


def _independent_loop(case: Case, gains) -> tuple[bool, float]:
    """Stability and Ms of the sampled loop from python-control, the plant written out by hand."""
    import control

    plant = parse_plant(case.expression)
    num, den = (np.ravel(v) for v in plant.tf()[:2])
    delay = plant.input_delay[0] + plant.output_delay[0]
    steps = round(delay / case.dt)
    assert abs(steps * case.dt - delay) < 1e-12, "the table uses delays that are whole samples"
    g = control.sample_system(control.tf(num, den), case.dt, "zoh")
    if steps:
        g = g * control.tf([1.0], [1.0] + [0.0] * steps, case.dt)
    rec = discretize_pid(gains, case.dt)
    c = control.tf(list(rec.by), list(rec.a), case.dt)
    loop = g * c
    poles = control.poles(control.feedback(loop, 1))
    w = np.geomspace(1e-6 / case.dt, math.pi / case.dt, 5 * VERIFY_POINTS)
    z = np.exp(1j * w * case.dt)
    ms = float(np.max(np.abs(1.0 / (1.0 + np.squeeze(loop(z))))))
    return bool(np.all(np.abs(poles) < 1.0)), ms


@pytest.mark.parametrize(
    "case",
    [
        pytest.param(c, id=c.name, marks=pytest.mark.skipif(c.slow and not SLOW, reason="slow; PIDSYNTH_SLOW_TESTS=1"))
        for c in CASES
    ],
)
def test_hard_plant(case):
    problem = _problem(case)
    if case.outcome == "refused":
        with pytest.raises(PidsynthError, match=case.why):
            synthesize(problem)
        return
    result = synthesize(problem)
    assert result.status == case.outcome, (result.status, [(r.name, r.measured) for r in result.verdict.requirements])
    assert result.verdict.stable
    stable, ms = _independent_loop(case, result.gains[0])
    assert stable, "python-control finds the verified loop unstable"
    verified = next(r.measured for r in result.verdict.requirements if r.name == "ms")
    # two different grids over the same loop: the peaks agree to well within 0.1 %
    assert ms == pytest.approx(verified, rel=1e-3)
    if case.outcome == "met":
        limit = next(r.limit for r in result.verdict.requirements if r.name == "ms")
        assert ms <= limit * (1 + 1e-3)
    else:
        assert not all(r.met for r in result.verdict.requirements)


def test_the_table_covers_the_issue():
    """Open-loop unstable, integrating, NMP, lightly damped, long delay, stiff and badly scaled are all here."""
    words = " ".join(c.name for c in CASES)
    for kind in (
        "unstable",
        "integrating",
        "double integrator",
        "non-minimum phase",
        "resonance",
        "long delay",
        "stiff",
        "gain 1e6",
        "gain 1e-6",
    ):
        assert kind in words
