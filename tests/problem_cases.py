"""Small problems shared by the synthesis and start-search tests."""

from __future__ import annotations

from pidsynth.plant.lti import Plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario, SolverOptions

FOPDT = Plant.from_tf([1.0], [1.0, 1.0], delay=1.0)  # AMIGO test batch G1 with T = 1


def fopdt_siso(requirements, structure="pi", rules=("amigo", "chr-setpoint-0")) -> Problem:
    """One sampled loop (0.05 s) on FOPDT, a unit reference step, 20 s horizon, IAE."""
    return Problem(
        plant=FOPDT,
        loops=(LoopConfig("y", 0, 0, structure),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=requirements,
        objective=Objective(),
        horizon=20.0,
        dt=0.05,
        solver=SolverOptions(start_rules=rules),
    )
