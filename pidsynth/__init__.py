"""pidsynth: optimization-based PID synthesis for coupled multi-loop plants.

The public API, re-exported explicitly::

    from pidsynth import load_spec, run_spec, synthesize, Plant, PIDGains, discretize_pid, tune
"""

from __future__ import annotations

from pidsynth.constraints.requirements import (
    ComplementarySensitivityPeak,
    Coupling,
    GainMargin,
    Overshoot,
    PeakControl,
    PhaseMargin,
    RiseTime,
    SensitivityPeak,
    SettlingTime,
    Stability,
    SteadyStateError,
)
from pidsynth.errors import (
    ExpressionError,
    NotApplicableError,
    PidsynthError,
    PlantError,
    SolverError,
    SpecError,
    VerificationError,
)
from pidsynth.pipeline import problem_from_spec, run_spec
from pidsynth.plant import FOPDT, Plant, parse_plant, xytheta_plant, XYThetaParameters
from pidsynth.plant.test_batch import BatchPlant, amigo_test_batch
from pidsynth.spec import load_spec, parse_spec
from pidsynth.synthesis.discretize import Recurrence, discretize_pid
from pidsynth.synthesis.load_disturbance import LoadDisturbanceDesign, load_disturbance_problem, tune_load_disturbance
from pidsynth.synthesis.pid import PIDGains, Structure
from pidsynth.synthesis.problem import LoopConfig, Objective, Problem, Scenario, SolverOptions
from pidsynth.synthesis.rules import tune
from pidsynth.synthesis.synthesize import SynthesisResult, synthesize

__version__ = "0.1.0"

__all__ = [
    "BatchPlant", "ComplementarySensitivityPeak", "Coupling", "ExpressionError", "FOPDT", "GainMargin", "LoadDisturbanceDesign", "LoopConfig",
    "NotApplicableError", "Objective", "Overshoot", "PIDGains", "PeakControl", "PhaseMargin", "PidsynthError",
    "Plant", "PlantError", "Problem", "Recurrence", "RiseTime", "Scenario", "SensitivityPeak", "SettlingTime",
    "SolverError", "SolverOptions", "SpecError", "Stability", "SteadyStateError", "Structure", "SynthesisResult",
    "VerificationError", "XYThetaParameters", "__version__", "amigo_test_batch", "discretize_pid", "load_disturbance_problem", "load_spec", "parse_plant",
    "parse_spec", "problem_from_spec", "run_spec", "synthesize", "tune", "tune_load_disturbance", "xytheta_plant",
]
