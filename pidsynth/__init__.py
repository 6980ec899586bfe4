"""pidsynth: optimization-based PID synthesis for coupled multi-loop plants.

The public API, re-exported explicitly::

    from pidsynth import load_spec, run_spec, synthesize, Plant, PIDGains, discretize_pid, tune
"""

from __future__ import annotations

from pidsynth.constraints.frequency_domain import (
    ComplementarySensitivityPeak,
    GainMargin,
    PhaseMargin,
    SensitivityPeak,
    Stability,
)
from pidsynth.constraints.mimo import DiskMargin, MimoSensitivityPeak
from pidsynth.constraints.time_domain import (
    Coupling,
    Overshoot,
    PeakControl,
    RiseTime,
    SettlingTime,
    SteadyStateError,
)
from pidsynth.controller.discretize import Recurrence, discretize_pid
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.controller.transfer import LoopController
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
from pidsynth.plant import FOPDT, Plant, XYThetaParameters, parse_plant, xytheta_plant
from pidsynth.plant.batches import BatchPlant, amigo_test_batch
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario, SolverOptions
from pidsynth.spec import load_spec, parse_spec
from pidsynth.sweep import load_sweep, run_sweep
from pidsynth.synthesis.classical.rules import tune
from pidsynth.synthesis.convex.design import ConvexDesign, convex_pid_design
from pidsynth.synthesis.load_disturbance import (
    LoadDisturbanceDesign,
    load_disturbance_problem,
    tune_load_disturbance,
)
from pidsynth.synthesis.result import SynthesisResult
from pidsynth.synthesis.synthesize import synthesize
from pidsynth.version import __version__

__all__ = [
    "BatchPlant",
    "ComplementarySensitivityPeak",
    "ConvexDesign",
    "Coupling",
    "DiskMargin",
    "ExpressionError",
    "FOPDT",
    "GainMargin",
    "LoadDisturbanceDesign",
    "LoopConfig",
    "LoopController",
    "MimoSensitivityPeak",
    "NotApplicableError",
    "Objective",
    "Overshoot",
    "PIDGains",
    "PeakControl",
    "PhaseMargin",
    "PidsynthError",
    "Plant",
    "PlantError",
    "Problem",
    "Recurrence",
    "RiseTime",
    "Scenario",
    "SensitivityPeak",
    "SettlingTime",
    "SolverError",
    "SolverOptions",
    "SpecError",
    "Stability",
    "SteadyStateError",
    "Structure",
    "SynthesisResult",
    "VerificationError",
    "XYThetaParameters",
    "amigo_test_batch",
    "convex_pid_design",
    "discretize_pid",
    "load_disturbance_problem",
    "load_spec",
    "load_sweep",
    "parse_plant",
    "parse_spec",
    "problem_from_spec",
    "run_spec",
    "run_sweep",
    "synthesize",
    "tune",
    "tune_load_disturbance",
    "xytheta_plant",
    "__version__",
]
