"""Classical PID tuning rules as rows of data, each with its source.

Every rule is a :class:`TuningRule`: an id, the published variant it
implements, a full citation, what it needs from the plant (an FOPDT model,
the ultimate point, or the plant itself), where it applies, and a formula per
controller structure giving the ideal-form ``(Kp, Ti, Td)`` (and setpoint
weights). :data:`RULES` maps each id to its variants, the default first.

:func:`tune` applies a rule to a :class:`~pidsynth.plant.lti.Plant`
(identifying the FOPDT model or finding the ultimate point as needed),
:func:`tune_fopdt` to an FOPDT model, and :func:`applicable_rules` lists the
rules that apply to a plant.

Notation: ``K``, ``T``, ``L`` are the FOPDT gain, time constant and dead
time, ``a = K*L/T`` and ``tau = L/(L+T)``; ``Ku``, ``Tu`` the ultimate gain
and period. The controller is ``Kp*(1 + 1/(Ti*s) + Td*s)`` with the derivative
filtered by ``Tf = Td/N`` (``filter_ratio`` N) when the gains are built.
"""

from __future__ import annotations

import difflib
import math
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.fopdt import FOPDT
from pidsynth.plant.identify import METHODS, identify_plant_fopdt
from pidsynth.plant.identify import Method as IdentificationMethod
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.classical.formulas import (
    CohenCoonRow,
    FopdtCoefficients,
    Formula,
    RootLocusFormula,
    Setting,
    UltimateCoefficients,
    ZNFrequencyFormula,
    amigo_pi,
    amigo_pid,
    imc_pi,
    imc_pid,
    simc_pi,
)
from pidsynth.synthesis.classical.ultimate import UltimatePoint, ultimate_point

__all__ = [
    "Applicability",
    "RuleOption",
    "Setting",
    "TuningRule",
    "TuningResult",
    "RULES",
    "rule_ids",
    "get_rule",
    "tune",
    "tune_fopdt",
    "applicable_rules",
]

Needs = Literal["fopdt", "ultimate", "plant"]
P, PI, PD, PID = Structure.P, Structure.PI, Structure.PD, Structure.PID


# ---------------------------------------------------------------------- the data types
@dataclass(frozen=True)
class Applicability:
    """A validity range of a normalised FOPDT quantity.

    Attributes
    ----------
    quantity
        ``"L/T"``, ``"tau"`` (= L/(L+T)) or ``"L"``.
    low, high
        Bounds (None for none).
    strict
        Bounds exclusive (``L > 0``) rather than inclusive.
    severity
        ``"warning"`` (the rule is applied and the result says so) or
        ``"error"`` (the rule refuses: its formula breaks down).
    reason
        Why, and what to do instead.
    """

    quantity: Literal["L/T", "tau", "L"]
    low: float | None = None
    high: float | None = None
    strict: bool = False
    severity: Literal["warning", "error"] = "warning"
    reason: str = ""

    def describe(self) -> str:
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            return f"{lo:g}..{hi:g}"
        if lo is not None:
            return f"{self.quantity} {'>' if self.strict else '>='} {lo:g}"
        return f"{self.quantity} {'<' if self.strict else '<='} {hi:g}"

    def check(self, rule_id: str, model: FOPDT) -> str | None:
        """None when the model is inside the range, else the message."""
        value = {"L/T": model.L / model.T, "tau": model.tau, "L": model.L}[self.quantity]
        if self.strict:
            inside = (self.low is None or value > self.low) and (self.high is None or value < self.high)
        else:
            inside = (self.low is None or value >= self.low) and (self.high is None or value <= self.high)
        if inside:
            return None
        message = f"{self.quantity} = {value:.3g} outside the {rule_id} range {self.describe()}"
        return f"{message}: {self.reason}" if self.reason else message


@dataclass(frozen=True)
class RuleOption:
    """A tuning parameter a rule accepts as a keyword of :func:`tune`."""

    name: str
    description: str
    default: str


@dataclass(frozen=True)
class TuningRule:
    """One published tuning rule (one variant of it).

    Attributes
    ----------
    id
        The rule id (``zn-step``, ``amigo``, ...).
    name
        Human-readable name.
    source
        Full citation of the table implemented.
    variant
        The variant's name (``--variant NAME``); the first of :data:`RULES` is the default.
    needs
        ``"fopdt"``, ``"ultimate"`` or ``"plant"``.
    formulas
        Per structure, ``formula(model, options) -> Setting``.
    applicability
        Validity ranges of the model.
    options
        Tuning parameters accepted.
    notes
        What the rule aims at, and caveats.
    structures
        The structures it has formulas for.
    """

    id: str
    name: str
    source: str
    variant: str
    needs: Needs
    formulas: Mapping[Structure, Formula]
    applicability: tuple[Applicability, ...] = ()
    options: tuple[RuleOption, ...] = ()
    notes: str = ""
    structures: frozenset[Structure] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "formulas", MappingProxyType(dict(self.formulas)))
        object.__setattr__(self, "structures", frozenset(self.formulas))


@dataclass(frozen=True)
class TuningResult:
    """A rule applied to a plant.

    Attributes
    ----------
    gains
        Parallel-form gains, derivative filter ``tf = Td/N``, setpoint weights.
    rule, variant, source, name
        Which rule, which variant, its citation and name.
    structure
        P, PI, PD or PID.
    model
        What the rule used: ``{"K", "T", "L", "method"}`` (FOPDT rules),
        ``{"ku", "tu", "wu"}`` (ultimate rules) or the design data (plant rules).
    warnings
        Applicability and design remarks.
    """

    gains: PIDGains
    rule: str
    variant: str
    source: str
    structure: Structure
    model: dict[str, Any]
    warnings: tuple[str, ...] = ()
    name: str = ""

    @property
    def kp(self) -> float:
        return self.gains.kp

    @property
    def ki(self) -> float:
        return self.gains.ki

    @property
    def kd(self) -> float:
        return self.gains.kd

    @property
    def ti(self) -> float | None:
        return self.gains.ti

    @property
    def td(self) -> float | None:
        return self.gains.td

    def as_dict(self) -> dict[str, Any]:
        return {
            "rule": self.rule,
            "variant": self.variant,
            "name": self.name,
            "source": self.source,
            "structure": self.structure.value,
            "gains": self.gains.as_dict(),
            "model": dict(self.model),
            "warnings": list(self.warnings),
        }


# ---------------------------------------------------------------------- the table
_ZN1942 = (
    'J. G. Ziegler and N. B. Nichols, "Optimum settings for automatic controllers", Trans. ASME 64, 759–768 (1942)'
)
_THESIS = "the thesis chapter on the X–Y–θ flexure stage"
_TEXTBOOK = "the discrete-time control textbook chapter after E. K. Boukas"
_CHR = (
    'K. L. Chien, J. A. Hrones and J. B. Reswick, "On the automatic control of generalized passive '
    'systems", Trans. ASME 74, 175–185 (1952); the values as commonly cited, e.g. K. J. Åström and '
    "T. Hägglund, PID Controllers: Theory, Design and Tuning, 2nd ed., ISA (1995)"
)
_NEEDS_DEAD_TIME = Applicability(
    "L",
    low=0.0,
    strict=True,
    severity="error",
    reason="the formulas divide by the dead time (a = K L/T = 0 gives an infinite gain); "
    "use simc or imc with tau_c, or zn-frequency",
)
_ZN_STEP_RANGE = Applicability(
    "L/T",
    low=0.15,
    high=0.6,
    reason=(
        "Ziegler–Nichols step-response settings are meant for 0.15 <= L/T <= 0.6 (the textbook chapter, Remark 5.3.1)"
    ),
)

_ZN_STEP_NOTES = (
    "Quarter-decay-ratio response to load disturbances; expect 10–60 % overshoot to setpoint steps "
    "(the textbook chapter, Remark 5.3.2). The model comes from the tangent at the inflection point."
)


# Short names keep the coefficient tables readable, one row per line.
_row = FopdtCoefficients
_ult = UltimateCoefficients


def _zn_step(variant: str, source: str, pi_ti: float, notes: str) -> TuningRule:
    return TuningRule(
        id="zn-step",
        name="Ziegler–Nichols step response",
        source=source,
        variant=variant,
        needs="fopdt",
        formulas={P: _row(1.0), PI: _row(0.9, (pi_ti, "L")), PID: _row(1.2, (2.0, "L"), (0.5, "L"))},
        applicability=(_NEEDS_DEAD_TIME, _ZN_STEP_RANGE),
        notes=notes,
    )


def _zn_ultimate(
    variant: str, source: str, pi: tuple[float, float], pid: tuple[float, float, float], notes: str
) -> TuningRule:
    return TuningRule(
        id="zn-ultimate",
        name="Ziegler–Nichols ultimate gain",
        source=source,
        variant=variant,
        needs="ultimate",
        formulas={P: _ult(0.5), PI: _ult(*pi), PID: _ult(*pid)},
        notes=notes,
    )


def _chr(
    rule_id: str, name: str, variant: str, source: str, rows: Mapping[Structure, FopdtCoefficients], notes: str
) -> TuningRule:
    return TuningRule(
        id=rule_id,
        name=name,
        source=source,
        variant=variant,
        needs="fopdt",
        formulas=rows,
        applicability=(_NEEDS_DEAD_TIME,),
        notes=notes,
    )


# Chien–Hrones–Reswick, the commonly cited table (the corrected form of the thesis chapter's tables).
_CHR_ROWS: dict[str, tuple[str, dict[Structure, FopdtCoefficients]]] = {
    "chr-setpoint-0": (
        "set-point response, 0 % overshoot",
        {P: _row(0.3), PI: _row(0.35, (1.2, "T")), PID: _row(0.6, (1.0, "T"), (0.5, "L"))},
    ),
    "chr-setpoint-20": (
        "set-point response, 20 % overshoot",
        {P: _row(0.7), PI: _row(0.6, (1.0, "T")), PID: _row(0.95, (1.4, "T"), (0.47, "L"))},
    ),
    "chr-load-0": (
        "load-disturbance response, 0 % overshoot",
        {P: _row(0.3), PI: _row(0.6, (4.0, "L")), PID: _row(0.95, (2.4, "L"), (0.42, "L"))},
    ),
    "chr-load-20": (
        "load-disturbance response, 20 % overshoot",
        {P: _row(0.7), PI: _row(0.7, (2.3, "L")), PID: _row(1.2, (2.0, "L"), (0.42, "L"))},
    ),
}
# What the thesis chapter's Tables 4-3 and 4-4 print, misprints included.
_CHR_THESIS_ROWS: dict[str, dict[Structure, FopdtCoefficients]] = {
    "chr-setpoint-0": {P: _row(0.3), PI: _row(0.35, (1.2, "T")), PID: _row(0.6, (1.0, "T"), (0.42, "L"))},
    "chr-setpoint-20": {P: _row(0.7), PI: _row(0.6, (1.0, "T")), PID: _row(0.95, (1.4, "T"), (0.47, "T"))},
    "chr-load-0": {P: _row(0.3), PI: _row(0.6, (4.0, "T")), PID: _row(0.95, (2.4, "T"), (0.42, "L"))},
    "chr-load-20": {P: _row(0.7), PI: _row(0.7, (2.3, "T")), PID: _row(1.2, (2.0, "T"), (0.42, "T"))},
}


def _build_rules() -> dict[str, tuple[TuningRule, ...]]:
    rules: dict[str, tuple[TuningRule, ...]] = {}
    rules["zn-step"] = (
        _zn_step("zn1942", f"{_ZN1942}: PI Ti = L/0.3 (3.33 L)", 1.0 / 0.3, _ZN_STEP_NOTES),
        _zn_step("textbook", f"{_TEXTBOOK}, Table 5.1 (PI Ti = 3.3 L)", 3.3, _ZN_STEP_NOTES),
        _zn_step("thesis", f"{_THESIS}, Table 4-2, step-response columns (PI Ti = 3 L)", 3.0, _ZN_STEP_NOTES),
    )
    ultimate_notes = (
        "Quarter-decay-ratio tuning from the stability limit of the P loop: fast but little robustness margin."
    )
    rules["zn-ultimate"] = (
        _zn_ultimate(
            "classic",
            f"{_ZN1942} (PI Ti = Tu/1.2, PID Ti = Tu/2, Td = Tu/8)",
            (0.45, 1.0 / 1.2),
            (0.6, 0.5, 0.125),
            ultimate_notes,
        ),
        _zn_ultimate(
            "textbook",
            f"{_TEXTBOOK}, Table 5.2 (PI Ti = 0.83 Tu)",
            (0.45, 0.83),
            (0.6, 0.5, 0.125),
            ultimate_notes,
        ),
        _zn_ultimate(
            "thesis",
            f"{_THESIS}, Table 4-2, frequency-response columns",
            (0.4, 0.8),
            (0.6, 0.5, 0.12),
            ultimate_notes,
        ),
    )
    for rule_id, (case, rows) in _CHR_ROWS.items():
        notes = f"Chien–Hrones–Reswick for the {case}."
        rules[rule_id] = (
            _chr(rule_id, f"Chien–Hrones–Reswick, {case}", "chr1952", _CHR, rows, notes),
            _chr(
                rule_id,
                f"Chien–Hrones–Reswick, {case} (the thesis chapter as printed)",
                "thesis-printed",
                f"{_THESIS}, Tables 4-3 and 4-4 AS PRINTED, with their misprints",
                _CHR_THESIS_ROWS[rule_id],
                notes + " MISPRINTED variant, kept only to reproduce the thesis chapter: its Td of the 20 % set-point "
                "PID and the load-disturbance Ti/Td are multiples of T where the literature has L.",
            ),
        )
    rules["cohen-coon"] = (
        TuningRule(
            id="cohen-coon",
            name="Cohen–Coon",
            variant="cc1953",
            source=(
                'G. H. Cohen and G. A. Coon, "Theoretical consideration of retarded control", Trans. ASME 75, '
                f"827–834 (1953); the table in terms of a and tau as in {_THESIS}, Table 4-5"
            ),
            needs="fopdt",
            formulas={
                P: CohenCoonRow((1.0, 0.35)),
                PI: CohenCoonRow((0.9, 0.92), ti=(3.3, -3.0, 1.0, 1.2)),
                PD: CohenCoonRow((1.24, 0.13), td=(0.27, -0.36, 1.0, -0.87)),
                PID: CohenCoonRow((1.35, 0.18), ti=(2.5, -2.0, 1.0, -0.39), td=(0.37, -0.37, 1.0, -0.81)),
            },
            applicability=(_NEEDS_DEAD_TIME,),
            notes=(
                "Quarter-decay-ratio design for FOPDT; aggressive for small tau. "
                "The PD Td turns negative for tau > 0.75."
            ),
        ),
    )
    rules["amigo"] = (
        TuningRule(
            id="amigo",
            name="AMIGO (Åström–Hägglund)",
            variant="ah2004",
            source=(
                'K. J. Åström and T. Hägglund, "Revisiting the Ziegler–Nichols step response method for PID '
                'control", J. Process Control 14, 635–650 (2004); Advanced PID Control, ISA (2006), ch. 7'
            ),
            needs="fopdt",
            formulas={PI: amigo_pi, PID: amigo_pid},
            applicability=(_NEEDS_DEAD_TIME,),
            options=(
                RuleOption(
                    "setpoint_weighting", "use the recommended setpoint weights (b, c) rather than b = c = 1", "True"
                ),
            ),
            notes=(
                "Robust (Ms about 1.4) FOPDT rules fitted to a test batch. Setpoint weights as the authors "
                "recommend: b = 0 for tau <= 0.5, b = 1 for tau > 0.5, and c = 0 for PID (derivative on the "
                "measurement). Pass setpoint_weighting=False for b = c = 1."
            ),
        ),
    )
    rules["simc"] = (
        TuningRule(
            id="simc",
            name="SIMC (Skogestad)",
            variant="skogestad2003",
            source=(
                'S. Skogestad, "Simple analytic rules for model reduction and PID controller tuning", '
                "J. Process Control 13, 291–309 (2003)"
            ),
            needs="fopdt",
            formulas={PI: simc_pi},
            options=(
                RuleOption(
                    "tau_c",
                    "desired closed-loop time constant (s)",
                    "L (Skogestad's recommendation for tight, robust control)",
                ),
            ),
            notes=(
                "Kp = T/(K (tau_c + L)), Ti = min(T, 4 (tau_c + L)); the min keeps load-disturbance rejection "
                "for lag-dominant plants."
            ),
        ),
    )
    rules["imc"] = (
        TuningRule(
            id="imc",
            name="IMC-PID (Rivera–Morari–Skogestad)",
            variant="rivera1986",
            source=(
                'D. E. Rivera, M. Morari and S. Skogestad, "Internal model control. 4. PID controller design", '
                "Ind. Eng. Chem. Process Des. Dev. 25, 252–265 (1986); FOPDT settings as tabulated by "
                'I.-L. Chien and P. S. Fruehauf, "Consider IMC tuning to improve controller performance", '
                "Chem. Eng. Prog. 86(10), 33–41 (1990)"
            ),
            needs="fopdt",
            formulas={PI: imc_pi, PID: imc_pid},
            options=(RuleOption("tau_c", "IMC filter time constant lambda (s)", "max(0.8 L, 0.1 T)"),),
            notes=(
                "IMC with filter 1/(lambda s + 1). PI from the first-order Taylor approximation "
                "exp(-L s) ~ 1 - L s: Kp = T/(K (lambda + L)), Ti = T. PID from the 1/1 Padé approximation: "
                "Kp = (2T + L)/(K (2 lambda + L)), Ti = T + L/2, Td = T L/(2T + L). The default lambda is the "
                "smallest Rivera et al. recommend (lambda > 0.8 L) and at least 0.1 T."
            ),
        ),
    )
    rules["tyreus-luyben"] = (
        TuningRule(
            id="tyreus-luyben",
            name="Tyreus–Luyben",
            variant="tl1992",
            source=(
                'B. D. Tyreus and W. L. Luyben, "Tuning PI controllers for integrator/dead time processes", '
                "Ind. Eng. Chem. Res. 31, 2625–2628 (1992)"
            ),
            needs="ultimate",
            formulas={PI: _ult(1.0 / 3.2, 2.2), PID: _ult(1.0 / 2.2, 2.2, 1.0 / 6.3)},
            notes="A detuned ultimate-gain rule: less oscillatory and more robust than Ziegler–Nichols.",
        ),
    )
    rules["zn-frequency"] = (
        TuningRule(
            id="zn-frequency",
            name="Ziegler–Nichols frequency domain",
            variant="textbook",
            source=f"{_TEXTBOOK}, §5.3, Table 5.3",
            needs="plant",
            formulas={s: ZNFrequencyFormula(s) for s in (P, PI, PID)},
            options=(
                RuleOption("phase_margin", "target phase margin (degrees); None to use only gain_margin", "45"),
                RuleOption("gain_margin", "target gain margin (dB)", "none; a warning below 8 dB"),
            ),
            notes=(
                "For plants k/prod(tau_i s + 1): the PI/PID zeros cancel the slowest lags, then the loop gain "
                "is solved exactly for the target margins (the textbook chapter aims at 45–50° and more than 8 dB)."
            ),
        ),
    )
    rules["rootlocus"] = (
        TuningRule(
            id="rootlocus",
            name="Root-locus design",
            variant="textbook",
            source=f"{_TEXTBOOK}, §5.4",
            needs="plant",
            formulas={s: RootLocusFormula(s) for s in (P, PI)},
            options=(
                RuleOption("zeta", "damping ratio of the P design", "1/sqrt(2)"),
                RuleOption("overshoot", "overshoot in percent (PI; P if zeta is not given)", "required for PI"),
                RuleOption("settling_time", "settling time in seconds (PI)", "required for PI"),
                RuleOption("band", "settling band in percent", "2"),
                RuleOption("dominant_pole", "place the PI pair here instead (complex)", "from the specification"),
            ),
            notes=(
                "P: the gain where the locus crosses the zeta line. PI: zero from the angle condition at the "
                "dominant pole, gain from the magnitude condition. Approximate: the result is simulated and warns."
            ),
        ),
    )
    return rules


RULES: Mapping[str, tuple[TuningRule, ...]] = MappingProxyType(_build_rules())


# ---------------------------------------------------------------------- look-up
def rule_ids() -> list[str]:
    """All rule ids, in table order."""
    return list(RULES)


def get_rule(rule_id: str, variant: str | None = None) -> TuningRule:
    """A rule by id and variant (default: the rule's default variant).

    Raises
    ------
    NotApplicableError
        For an unknown id (with close matches) or variant (with the known ones).
    """
    key = str(rule_id).strip().lower()
    if key not in RULES:
        close = difflib.get_close_matches(key, RULES.keys(), n=3, cutoff=0.5)
        hint = f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
        raise NotApplicableError(f"unknown tuning rule {rule_id!r}.{hint} Known rules: {', '.join(RULES)}")
    variants = RULES[key]
    if variant is None:
        return variants[0]
    for rule in variants:
        if rule.variant == variant:
            return rule
    raise NotApplicableError(
        f"rule {key!r} has no variant {variant!r}; its variants are {', '.join(r.variant for r in variants)} "
        f"(default {variants[0].variant})"
    )


# ---------------------------------------------------------------------- applying a rule
# Below this damping ratio a step response oscillates visibly (over 37 % overshoot for a pair).
_LIGHT_DAMPING = 0.3


# Identified FOPDT models and ultimate points, by plant: the classical starts apply some ten rules to each
# loop's channel, and each rule used to identify the same model again (on the stage, 24 identifications
# and 6 ultimate points took 2.9 s of the demo's 3.3 s of starting points). The values are frozen, and a
# key holds every number the computations read.
_CACHE_SIZE = 64
_model_cache: OrderedDict[tuple, Any] = OrderedDict()
_cache_lock = threading.Lock()


def _plant_key(plant: Plant) -> tuple:
    arrays = [plant.A, plant.B, plant.C, plant.D, *(plant.tf_data or ())]
    return (
        tuple((a.dtype.str, a.shape, a.tobytes()) for a in map(np.asarray, arrays)),
        tuple(plant.input_delay),
        tuple(plant.output_delay),
        plant.input_map,
        plant.delay_model,
    )


def _cached(key: tuple, make: Callable[[], Any]) -> Any:
    with _cache_lock:
        if key in _model_cache:
            _model_cache.move_to_end(key)
            return _model_cache[key]
    value = make()  # (outside the lock: it may take a while; a failure is not cached)
    with _cache_lock:
        _model_cache[key] = value
        while len(_model_cache) > _CACHE_SIZE:
            _model_cache.popitem(last=False)
    return value


class _Models:
    """The models a rule may need, computed once and on demand (and shared across rules, by plant)."""

    def __init__(self, plant: Plant | None, fopdt: FOPDT | None, identification: IdentificationMethod) -> None:
        self._plant = plant
        self._fopdt = fopdt
        self._ultimate: UltimatePoint | None = None
        self._identification = identification

    def plant(self) -> Plant:
        if self._plant is None:
            if self._fopdt is None:
                raise PlantError("a tuning rule needs a plant or an FOPDT model, and neither was given")
            self._plant = self._fopdt.plant()
        return self._plant

    def fopdt(self) -> FOPDT:
        if self._fopdt is None:
            plant, method = self.plant(), self._identification
            self._fopdt = _cached(
                ("fopdt", _plant_key(plant), method), lambda: identify_plant_fopdt(plant, method=method)
            )
        return self._fopdt

    def ultimate(self) -> UltimatePoint:
        if self._ultimate is None:
            plant = self.plant()
            self._ultimate = _cached(("ultimate", _plant_key(plant)), lambda: ultimate_point(plant))
        return self._ultimate

    def fopdt_caveats(self) -> list[str]:
        """Why an identified FOPDT model may describe the plant poorly."""
        model = self.fopdt()
        if model.method in ("exact", "given"):
            return []
        poles = self.plant().poles()
        damping = [-p.real / abs(p) for p in poles if abs(p.imag) > 1e-9 * abs(p)]
        if damping and min(damping) < _LIGHT_DAMPING:
            return [
                f"the plant has lightly damped poles (damping ratio {min(damping):.3g}): its step response "
                f"oscillates and the {model.method} FOPDT model (K = {model.K:.4g}, T = {model.T:.4g} s, "
                f"L = {model.L:.4g} s) describes it poorly, so the rule gives only a rough starting point"
            ]
        return []


def _check_options(rule: TuningRule, options: Mapping[str, Any]) -> None:
    known = [option.name for option in rule.options]
    for name in options:
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1, cutoff=0.5)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            accepted = ", ".join(known) if known else "none"
            raise NotApplicableError(f"rule {rule.id!r} has no option {name!r}.{hint} Its options: {accepted}")


def _apply(
    models: _Models,
    rule: TuningRule,
    structure: Structure,
    filter_ratio: float | None,
    options: Mapping[str, Any],
) -> TuningResult:
    if structure not in rule.structures:
        supported = ", ".join(s.value for s in Structure if s in rule.structures)
        raise NotApplicableError(
            f"rule {rule.id!r} has no {structure.value.upper()} formula (structure {structure.value!r}); "
            f"the structures it supports are {supported}"
        )
    _check_options(rule, options)
    warnings: list[str] = []
    if rule.needs == "fopdt":
        model_obj: Any = models.fopdt()
        for condition in rule.applicability:
            message = condition.check(rule.id, model_obj)
            if message is None:
                continue
            if condition.severity == "error":
                raise NotApplicableError(
                    f"{message} (model K = {model_obj.K:.4g}, T = {model_obj.T:.4g} s, L = {model_obj.L:.4g} s)"
                )
            warnings.append(message)
        warnings.extend(models.fopdt_caveats())
        model_data: dict[str, Any] = dict(model_obj.as_dict())
    elif rule.needs == "ultimate":
        model_obj = models.ultimate()
        model_data = model_obj.as_dict()
    else:
        model_obj = models.plant()
        model_data = {}
    setting = rule.formulas[structure](model_obj, options)
    if setting.design:
        model_data.update(setting.design)
    warnings.extend(setting.warnings)
    _check_setting(rule, structure, setting)
    gains = PIDGains.from_ideal(
        setting.kp,
        setting.ti if structure.has_integral else None,
        setting.td if structure.has_derivative else None,
        filter_ratio=filter_ratio,
        b=setting.b,
        c=setting.c,
    )
    return TuningResult(
        gains=gains,
        rule=rule.id,
        variant=rule.variant,
        source=rule.source,
        structure=structure,
        model=model_data,
        warnings=tuple(warnings),
        name=rule.name,
    )


def _check_setting(rule: TuningRule, structure: Structure, setting: Setting) -> None:
    problems = []
    if not (math.isfinite(setting.kp) and setting.kp != 0):
        problems.append(f"Kp = {setting.kp}")
    if structure.has_integral and not (setting.ti is not None and math.isfinite(setting.ti) and setting.ti > 0):
        problems.append(f"Ti = {setting.ti}")
    if structure.has_derivative and not (setting.td is not None and math.isfinite(setting.td) and setting.td > 0):
        problems.append(f"Td = {setting.td}")
    if problems:
        raise NotApplicableError(
            f"rule {rule.id!r} ({rule.variant}) gives {', '.join(problems)} for this plant: outside the "
            "range its formulas were made for. Use another rule or structure"
        )


def _filter(filter_ratio: float | None) -> float | None:
    if filter_ratio is None:
        return None
    if isinstance(filter_ratio, bool) or not isinstance(filter_ratio, (int, float)) or not filter_ratio > 0:
        raise NotApplicableError(
            f"filter_ratio (N, Tf = Td/N) must be a positive number or None, found {filter_ratio!r}"
        )
    return None if math.isinf(filter_ratio) else float(filter_ratio)


def tune(
    plant: Plant,
    rule: str,
    *,
    structure: Structure | str = "pid",
    variant: str | None = None,
    filter_ratio: float | None = 10.0,
    identification: str = "tangent",
    **options: Any,
) -> TuningResult:
    """Apply a classical tuning rule to a plant.

    Parameters
    ----------
    plant
        A SISO :class:`Plant` (exact delays).
    rule
        A rule id (see :func:`rule_ids`).
    structure
        ``"p"``, ``"pi"``, ``"pd"`` or ``"pid"``.
    variant
        A published variant (default: the rule's default).
    filter_ratio
        N of the derivative filter ``Tf = Td/N`` (None: ideal derivative).
    identification
        How FOPDT rules get their model from a plant that is not exactly FOPDT
        (``"tangent"``, ``"tangent-63"``, ``"two-point"``, ``"least-squares"``).
    **options
        Rule parameters, e.g. ``tau_c`` (simc, imc), ``phase_margin`` and
        ``gain_margin`` (zn-frequency), ``zeta``, ``overshoot``,
        ``settling_time``, ``band`` (rootlocus, percent inputs).

    Raises
    ------
    NotApplicableError
        Unknown rule/variant/structure/option, a structure the rule lacks, or a
        plant the rule does not apply to (the message says why).
    """
    if not isinstance(plant, Plant):
        raise PlantError(f"expected a Plant, found {type(plant).__name__}; for an FOPDT model use tune_fopdt")
    if not plant.is_siso:
        raise PlantError(
            f"classical rules tune one loop; this plant is {plant.noutputs}x{plant.ninputs}. "
            "Pass plant.subsystem(output, input)"
        )
    method = _identification_method(identification)
    chosen = get_rule(rule, variant)
    return _apply(_Models(plant, None, method), chosen, Structure.parse(structure), _filter(filter_ratio), options)


def _identification_method(name: str) -> IdentificationMethod:
    for method in METHODS:
        if name == method:
            return method
    raise NotApplicableError(f"unknown identification method {name!r}; expected one of {', '.join(METHODS)}")


def tune_fopdt(
    model: FOPDT,
    rule: str,
    *,
    structure: Structure | str = "pid",
    variant: str | None = None,
    filter_ratio: float | None = 10.0,
    **options: Any,
) -> TuningResult:
    """Apply a classical tuning rule to an FOPDT model ``K exp(-L s)/(T s + 1)``.

    Ultimate-point and plant rules use the model as an exact delayed plant.
    Parameters as in :func:`tune`.
    """
    if not isinstance(model, FOPDT):
        raise PlantError(f"expected an FOPDT model, found {type(model).__name__}")
    chosen = get_rule(rule, variant)
    return _apply(_Models(None, model, "tangent"), chosen, Structure.parse(structure), _filter(filter_ratio), options)


def applicable_rules(plant: Plant | FOPDT, structure: Structure | str = "pid") -> list[str]:
    """Ids of the rules (default variants and options) that can tune ``plant`` with ``structure``."""
    kind = Structure.parse(structure)
    models = _Models(plant, None, "tangent") if isinstance(plant, Plant) else _Models(None, plant, "tangent")
    found = []
    for rule_id in RULES:
        rule = RULES[rule_id][0]
        if kind not in rule.structures:
            continue
        try:
            _apply(models, rule, kind, 10.0, {})
        except (NotApplicableError, PlantError):
            continue
        found.append(rule_id)
    return found
