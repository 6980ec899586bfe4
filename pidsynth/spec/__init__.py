"""The YAML spec: schema, loader and positioned errors.

A spec file says which plant to control, how the loops are paired, which
experiments (scenarios) to simulate, which requirements must hold and what to
minimize. :func:`load_spec` reads it into a frozen :class:`Spec`; any mistake
raises :class:`~pidsynth.errors.SpecError` whose one-line form is
``FILE:LINE:COL: field.path: what was expected, what was found``.

Times are in seconds, frequencies in rad/s, angles in rad, ratios as fractions
unless a unit is written (``"20 ms"``, ``"50 Hz"``, ``"45 deg"``, ``"5 %"``);
the exceptions are phase-margin limits (a bare number is in degrees) and step
sizes / current limits (a bare number is in the signal's own unit).

:func:`build_plant` turns the ``plant`` section into a
:class:`~pidsynth.plant.lti.Plant` and :func:`resolve` checks every name
against it (loops, scenarios, requirements), giving a :class:`ResolvedSpec`
with plant indices. Later stages raise errors at the right line with
:func:`spec_error`.

Example::

    plant:
      expression: "2*exp(-0.2*s)/(s+1)"
    sample_time: 10 ms
    requirements:
      - {type: overshoot, limit: 5 %}
      - {type: phase_margin, limit: 45 deg}
"""

from __future__ import annotations

from pidsynth.errors import did_you_mean
from pidsynth.spec.loader import (
    load_spec,
    packaged_spec_path,
    packaged_specs,
    parse_spec,
)
from pidsynth.spec.plant import (
    PLANT_KINDS,
    FopdtSpec,
    PlantSpec,
    StateSpaceSpec,
    TransferFunctionSpec,
    XYThetaLagsSpec,
    XYThetaStageSpec,
    build_plant,
)
from pidsynth.spec.reader import (
    Position,
    YamlDocument,
    format_path,
    parse_path,
    spec_error,
)
from pidsynth.spec.resolution import (
    ResolvedLoop,
    ResolvedRequirement,
    ResolvedScenario,
    ResolvedSpec,
    resolve,
)
from pidsynth.spec.schema import (
    EXPORT_FORMATS,
    FREQUENCY_DOMAIN_REQUIREMENTS,
    REQUIREMENT_TYPES,
    TIME_DOMAIN_REQUIREMENTS,
    ControllerSpec,
    DerivativeFilterSpec,
    FixedGainsSpec,
    GainBoundsSpec,
    LoopSpec,
    ObjectiveSpec,
    OutputsSpec,
    RequirementSpec,
    ScenarioSpec,
    SetpointWeightsSpec,
    SolverSpec,
    Spec,
    StartSpec,
    StoredGainsSpec,
    VerificationSpec,
)

__all__ = [
    "Spec",
    "PlantSpec",
    "TransferFunctionSpec",
    "FopdtSpec",
    "StateSpaceSpec",
    "XYThetaStageSpec",
    "XYThetaLagsSpec",
    "ControllerSpec",
    "LoopSpec",
    "DerivativeFilterSpec",
    "SetpointWeightsSpec",
    "GainBoundsSpec",
    "FixedGainsSpec",
    "StoredGainsSpec",
    "ScenarioSpec",
    "RequirementSpec",
    "ObjectiveSpec",
    "StartSpec",
    "SolverSpec",
    "VerificationSpec",
    "OutputsSpec",
    "Position",
    "YamlDocument",
    "load_spec",
    "parse_spec",
    "spec_error",
    "packaged_spec_path",
    "packaged_specs",
    "build_plant",
    "resolve",
    "ResolvedSpec",
    "ResolvedLoop",
    "ResolvedScenario",
    "ResolvedRequirement",
    "format_path",
    "parse_path",
    "did_you_mean",
    "PLANT_KINDS",
    "REQUIREMENT_TYPES",
    "TIME_DOMAIN_REQUIREMENTS",
    "FREQUENCY_DOMAIN_REQUIREMENTS",
    "EXPORT_FORMATS",
]
