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
from pidsynth.constraints.mimo import DiskMargin, MimoSensitivityPeak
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
from pidsynth.sweep import load_sweep, run_sweep
from pidsynth.synthesis.convex import ConvexDesign, convex_pid_design
from pidsynth.synthesis.discretize import Recurrence, discretize_pid
from pidsynth.synthesis.load_disturbance import LoadDisturbanceDesign, load_disturbance_problem, tune_load_disturbance
from pidsynth.synthesis.pid import PIDGains, Structure
from pidsynth.synthesis.problem import LoopConfig, Objective, Problem, Scenario, SolverOptions
from pidsynth.synthesis.rules import tune
from pidsynth.synthesis.synthesize import SynthesisResult, synthesize

__version__ = "0.1.0"

__all__ = [
    "BatchPlant", "ComplementarySensitivityPeak", "ConvexDesign", "Coupling", "DiskMargin", "ExpressionError",
    "FOPDT", "GainMargin", "LoadDisturbanceDesign", "LoopConfig", "MimoSensitivityPeak", "NotApplicableError",
    "Objective", "Overshoot", "PIDGains", "PeakControl", "PhaseMargin", "PidsynthError", "Plant",
    "PlantError", "Problem", "Recurrence", "RiseTime", "Scenario", "SensitivityPeak", "SettlingTime",
    "SolverError", "SolverOptions", "SpecError", "Stability", "SteadyStateError", "Structure",
    "SynthesisResult", "VerificationError", "XYThetaParameters", "amigo_test_batch", "convex_pid_design",
    "discretize_pid", "load_disturbance_problem", "load_spec", "load_sweep", "parse_plant", "parse_spec",
    "problem_from_spec", "run_spec", "run_sweep", "synthesize", "tune", "tune_load_disturbance",
    "xytheta_plant", "__version__",
]
