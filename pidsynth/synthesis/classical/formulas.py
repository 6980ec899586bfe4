"""The formulas of the classical tuning rules, one small callable per table row.

Each formula maps the model a rule needs (an :class:`~pidsynth.plant.fopdt.FOPDT`,
an :class:`~pidsynth.synthesis.classical.ultimate.UltimatePoint` or a
:class:`~pidsynth.plant.lti.Plant`) and the rule's options to a
:class:`Setting` in ideal form. Coefficient tables are frozen dataclasses
(rows of data); the table itself, with the sources, is in
:mod:`pidsynth.synthesis.classical.rules`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from pidsynth.controller.gains import Structure
from pidsynth.errors import NotApplicableError
from pidsynth.plant.fopdt import FOPDT
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.classical.designs import (
    damping_from_overshoot,
    design_p_damping,
    design_pi_root_locus,
    design_zn_frequency,
)
from pidsynth.synthesis.classical.ultimate import UltimatePoint

__all__ = [
    "Formula",
    "Setting",
    "FopdtCoefficients",
    "UltimateCoefficients",
    "CohenCoonRow",
    "amigo_pi",
    "amigo_pid",
    "simc_pi",
    "imc_pi",
    "imc_pid",
    "ZNFrequencyFormula",
    "RootLocusFormula",
]


@dataclass(frozen=True)
class Setting:
    """What a rule's formula gives: ideal-form settings plus design remarks.

    ``ti=None`` means no integral action, ``td=None`` no derivative action.
    """

    kp: float
    ti: float | None = None
    td: float | None = None
    b: float = 1.0
    c: float = 1.0
    design: Mapping[str, Any] | None = None
    warnings: tuple[str, ...] = ()


Formula = Callable[[Any, Mapping[str, Any]], Setting]


def _scaled(model: FOPDT, spec: tuple[float, str] | None) -> float | None:
    if spec is None:
        return None
    coefficient, base = spec
    return coefficient * (model.L if base == "L" else model.T)


@dataclass(frozen=True)
class FopdtCoefficients:
    """``Kp = kp/a``, ``Ti = coefficient*(L or T)``, ``Td = coefficient*(L or T)``."""

    kp: float
    ti: tuple[float, str] | None = None
    td: tuple[float, str] | None = None

    def __call__(self, model: FOPDT, options: Mapping[str, Any]) -> Setting:
        return Setting(kp=self.kp / model.a, ti=_scaled(model, self.ti), td=_scaled(model, self.td))


@dataclass(frozen=True)
class UltimateCoefficients:
    """``Kp = kp*Ku``, ``Ti = ti*Tu``, ``Td = td*Tu``."""

    kp: float
    ti: float | None = None
    td: float | None = None

    def __call__(self, point: UltimatePoint, options: Mapping[str, Any]) -> Setting:
        return Setting(
            kp=self.kp * point.ku,
            ti=None if self.ti is None else self.ti * point.tu,
            td=None if self.td is None else self.td * point.tu,
        )


@dataclass(frozen=True)
class CohenCoonRow:
    """``Kp = (k0/a)(1 + k1*tau/(1 - tau))``; ``Ti, Td = (n0 + n1*tau)/(d0 + d1*tau) * L``."""

    kp: tuple[float, float]
    ti: tuple[float, float, float, float] | None = None
    td: tuple[float, float, float, float] | None = None

    def __call__(self, model: FOPDT, options: Mapping[str, Any]) -> Setting:
        tau = model.tau

        def ratio(c: tuple[float, float, float, float] | None) -> float | None:
            return None if c is None else (c[0] + c[1] * tau) / (c[2] + c[3] * tau) * model.L

        k0, k1 = self.kp
        return Setting(kp=k0 / model.a * (1.0 + k1 * tau / (1.0 - tau)), ti=ratio(self.ti), td=ratio(self.td))


def _amigo_weights(model: FOPDT, options: Mapping[str, Any], derivative: bool) -> tuple[float, float]:
    if not options.get("setpoint_weighting", True):
        return 1.0, 1.0
    b = 0.0 if model.tau <= 0.5 else 1.0
    return b, (0.0 if derivative else 1.0)


def amigo_pi(model: FOPDT, options: Mapping[str, Any]) -> Setting:
    K, T, L = model.K, model.T, model.L
    kp = 0.15 / K + (0.35 - L * T / (L + T) ** 2) * T / (K * L)
    ti = 0.35 * L + 13.0 * L * T**2 / (T**2 + 12.0 * L * T + 7.0 * L**2)
    b, c = _amigo_weights(model, options, derivative=False)
    return Setting(kp=kp, ti=ti, b=b, c=c)


def amigo_pid(model: FOPDT, options: Mapping[str, Any]) -> Setting:
    K, T, L = model.K, model.T, model.L
    kp = (0.2 + 0.45 * T / L) / K
    ti = (0.4 * L + 0.8 * T) / (L + 0.1 * T) * L
    td = 0.5 * L * T / (0.3 * L + T)
    b, c = _amigo_weights(model, options, derivative=True)
    return Setting(kp=kp, ti=ti, td=td, b=b, c=c)


def _closed_loop_time(options: Mapping[str, Any], default: float, rule: str, hint: str) -> float:
    value = options.get("tau_c")
    if value is None:
        if not default > 0:
            raise NotApplicableError(
                f"{rule}: the default closed-loop time constant {hint} is 0 for this model; pass tau_c (s)"
            )
        return default
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise NotApplicableError(f"{rule}: tau_c must be a positive time in seconds, found {value!r}")
    return float(value)


def simc_pi(model: FOPDT, options: Mapping[str, Any]) -> Setting:
    tau_c = _closed_loop_time(options, model.L, "simc", "(tau_c = L, Skogestad's recommendation)")
    kp = model.T / (model.K * (tau_c + model.L))
    ti = min(model.T, 4.0 * (tau_c + model.L))
    return Setting(kp=kp, ti=ti, design={"tau_c": tau_c})


def _imc_lambda(model: FOPDT, options: Mapping[str, Any]) -> float:
    return _closed_loop_time(options, max(0.8 * model.L, 0.1 * model.T), "imc", "max(0.8 L, 0.1 T)")


def imc_pi(model: FOPDT, options: Mapping[str, Any]) -> Setting:
    lam = _imc_lambda(model, options)
    return Setting(kp=model.T / (model.K * (lam + model.L)), ti=model.T, design={"tau_c": lam})


def imc_pid(model: FOPDT, options: Mapping[str, Any]) -> Setting:
    lam = _imc_lambda(model, options)
    T, L = model.T, model.L
    return Setting(
        kp=(2.0 * T + L) / (model.K * (2.0 * lam + L)),
        ti=T + 0.5 * L,
        td=T * L / (2.0 * T + L),
        design={"tau_c": lam},
    )


@dataclass(frozen=True)
class ZNFrequencyFormula:
    structure: Structure

    def __call__(self, plant: Plant, options: Mapping[str, Any]) -> Setting:
        design = design_zn_frequency(
            plant,
            self.structure,
            phase_margin=options.get("phase_margin", 45.0),
            gain_margin=options.get("gain_margin"),
        )
        return Setting(
            kp=design.gains.kp,
            ti=design.gains.ti,
            td=design.gains.td,
            design=design.as_dict(),
            warnings=design.warnings,
        )


@dataclass(frozen=True)
class RootLocusFormula:
    structure: Structure

    def __call__(self, plant: Plant, options: Mapping[str, Any]) -> Setting:
        band = options.get("band", 2.0)
        if self.structure is Structure.P:
            if "zeta" in options:
                zeta = options["zeta"]
            elif "overshoot" in options:
                zeta = damping_from_overshoot(options["overshoot"])
            else:
                zeta = math.sqrt(0.5)
            design = design_p_damping(plant, zeta, band=band)
        else:
            missing = [name for name in ("overshoot", "settling_time") if name not in options]
            if missing:
                raise NotApplicableError(
                    "the PI root-locus design needs overshoot= (percent) and settling_time= (s); "
                    f"missing {', '.join(missing)}"
                )
            design = design_pi_root_locus(
                plant,
                options["overshoot"],
                options["settling_time"],
                band,
                dominant_pole=options.get("dominant_pole"),
            )
        return Setting(kp=design.gains.kp, ti=design.gains.ti, design=design.as_dict(), warnings=design.warnings)
