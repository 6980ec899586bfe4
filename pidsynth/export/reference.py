"""The reference semantics of an exported controller, in plain Python.

Every emitted form (C, Structured Text, the Python class) implements exactly
the step of :mod:`pidsynth.controller.runtime`, operation for operation, so
the tests can compare them sample by sample. The step is defined there, one
layer below the export, so that the nonlinear verification
(:mod:`pidsynth.verification.nonlinear`) runs the same code in closed loop;
its module docstring states the semantics (velocity form, output limits, rate
limit, anti-windup by clamping or back-calculation, bumpless manual/auto
transfer, reset). This module re-exports every name, so
``from pidsynth.export.reference import ExportLoop`` keeps working.
"""

from __future__ import annotations

from pidsynth.controller.runtime import (
    AntiWindup,
    ControllerState,
    ExportLoop,
    StepResult,
    simulate_controller,
    step_controller,
    with_limits,
)

__all__ = [
    "AntiWindup",
    "ControllerState",
    "ExportLoop",
    "StepResult",
    "simulate_controller",
    "step_controller",
    "with_limits",
]
