"""Every requirement type, by the name a spec gives it: the one registry.

The NLP, the verifier, the spec, reports and the pytest checks look
requirement types up here; a new requirement class is added to
:data:`REQUIREMENT_TYPES` and nowhere else.
"""

from __future__ import annotations

from types import MappingProxyType

from pidsynth.constraints.base import Requirement
from pidsynth.constraints.frequency_domain import (
    ComplementarySensitivityPeak,
    GainMargin,
    PhaseMargin,
    SensitivityPeak,
    Stability,
)
from pidsynth.constraints.log_modulus import BiggestLogModulus
from pidsynth.constraints.mimo import DiskMargin, MimoSensitivityPeak
from pidsynth.constraints.time_domain import (
    Coupling,
    Overshoot,
    PeakControl,
    RiseTime,
    SettlingTime,
    SteadyStateError,
)
from pidsynth.errors import did_you_mean

__all__ = ["REQUIREMENT_TYPES", "requirement_type"]

#: requirement name (``Requirement.kind``) -> class, read-only; time domain, frequency domain, MIMO, stability
REQUIREMENT_TYPES: MappingProxyType[str, type[Requirement]] = MappingProxyType(
    {
        cls.kind: cls
        for cls in (
            Overshoot,
            RiseTime,
            SettlingTime,
            SteadyStateError,
            PeakControl,
            Coupling,
            GainMargin,
            PhaseMargin,
            SensitivityPeak,
            ComplementarySensitivityPeak,
            MimoSensitivityPeak,
            DiskMargin,
            BiggestLogModulus,
            Stability,
        )
    }
)


def requirement_type(kind: str) -> type[Requirement]:
    """The requirement class named ``kind``.

    Raises
    ------
    KeyError
        For an unknown name, with the known names and the nearest one.
    """
    try:
        return REQUIREMENT_TYPES[kind]
    except KeyError:
        raise KeyError(
            f"unknown requirement {kind!r}{did_you_mean(kind, tuple(REQUIREMENT_TYPES))}; "
            f"expected one of {', '.join(REQUIREMENT_TYPES)}"
        ) from None
