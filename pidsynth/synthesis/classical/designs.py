"""Classical designs that need the plant model itself (the textbook chapter, §5.3–5.4).

* :func:`design_zn_frequency`: the frequency-domain Ziegler–Nichols method of
  the textbook chapter's Table 5.3 for plants ``k/prod(tau_i s + 1)``: the controller zeros
  cancel the slowest lags and the loop gain is set for a phase margin and/or a
  gain margin, solved exactly on the analytic phase of the loop.
* :func:`design_p_damping`: a proportional gain that puts a closed-loop pole
  pair on the line of damping ratio ``zeta`` (root locus, the textbook chapter, §5.4).
* :func:`design_pi_root_locus`: a PI controller whose zero satisfies the angle
  condition at the dominant pole ``s_d`` given by an overshoot and a settling
  time, with the gain from the magnitude condition (the textbook chapter, §5.4, after
  Boukas).

Root-locus designs place two poles; the rest of the closed loop (and the PI
zero) change the response, so each design is simulated exactly and the
result warns when the simulated step misses what was asked.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np
import scipy

from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant, siso_channel

__all__ = [
    "FrequencyDesign",
    "RootLocusDesign",
    "design_zn_frequency",
    "design_p_damping",
    "design_pi_root_locus",
    "damping_from_overshoot",
]

# Settling-time constants c in t_s = c/(zeta*wn) (the usual 4 for 2 % and 3 for 5 %).
_SETTLING_CONSTANT = {2.0: 4.0, 5.0: 3.0}
# The gain margin the frequency-domain Ziegler–Nichols method asks for (the textbook chapter, §5.3).
_ZN_FREQUENCY_MIN_GM_DB = 8.0


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class FrequencyDesign:
    """A frequency-domain Ziegler–Nichols design.

    Attributes
    ----------
    gains
        The controller (ideal form, derivative filter from the caller).
    structure
        P, PI or PID.
    static_gain
        The plant's ``k``.
    time_constants
        The plant's lags, largest first (s).
    delay
        The plant's dead time (s), kept exact in the phase.
    loop_gain
        ``K`` of the compensated loop ``K * L0(s)`` (``K = k*Kp`` for P,
        ``k*Kp/Ti`` for PI and PID).
    crossover_frequency
        Gain-crossover frequency in rad/s (nan when ``|K L0| < 1`` everywhere).
    phase_margin
        Achieved phase margin in degrees (inf without a gain crossover).
    gain_margin
        Achieved gain margin in dB (inf when the phase never reaches -180°).
    phase_crossover_frequency
        Frequency where the phase is -180° (None if never).
    binding
        Which target fixed ``K``: ``"phase_margin"`` or ``"gain_margin"``.
    warnings
        Remarks on the design.
    """

    gains: PIDGains
    structure: Structure
    static_gain: float
    time_constants: tuple[float, ...]
    delay: float
    loop_gain: float
    crossover_frequency: float
    phase_margin: float
    gain_margin: float
    phase_crossover_frequency: float | None
    binding: str
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, object]:
        return {
            "k": self.static_gain,
            "time_constants": list(self.time_constants),
            "delay": self.delay,
            "K": self.loop_gain,
            "wc": self.crossover_frequency,
            "phase_margin": self.phase_margin,
            "gain_margin_db": self.gain_margin,
            "w180": self.phase_crossover_frequency,
            "binding": self.binding,
        }


@dataclass(frozen=True)
class RootLocusDesign:
    """A root-locus design of a P or PI controller.

    Attributes
    ----------
    gains
        The controller.
    structure
        P or PI.
    zeta, natural_frequency
        Damping ratio and natural frequency (rad/s) of the designed pole pair.
    dominant_pole
        The designed closed-loop pole ``s_d`` with positive imaginary part.
    locus_gain
        Root-locus gain ``K = k*Kp`` of the monic plant.
    plant_gain
        The plant's ``k`` (ratio of the leading coefficients).
    controller_zero
        PI zero location (``s = -Ki/Kp``), None for P.
    closed_loop_poles
        All closed-loop poles.
    predicted_overshoot, predicted_settling_time
        Second-order values for ``zeta`` and ``natural_frequency`` (percent, s).
    overshoot, settling_time
        The exact closed-loop step response's overshoot (percent) and settling
        time into the ``band`` (s).
    band
        Settling band in percent.
    warnings
        Where the simulated response misses the specification, and why.
    """

    gains: PIDGains
    structure: Structure
    zeta: float
    natural_frequency: float
    dominant_pole: complex
    locus_gain: float
    plant_gain: float
    controller_zero: float | None
    closed_loop_poles: tuple[complex, ...]
    predicted_overshoot: float
    predicted_settling_time: float
    overshoot: float
    settling_time: float
    band: float
    warnings: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, object]:
        return {
            "zeta": self.zeta,
            "wn": self.natural_frequency,
            "dominant_pole": [self.dominant_pole.real, self.dominant_pole.imag],
            "K": self.locus_gain,
            "k": self.plant_gain,
            "zero": self.controller_zero,
            "closed_loop_poles": [[p.real, p.imag] for p in self.closed_loop_poles],
            "predicted_overshoot": self.predicted_overshoot,
            "predicted_settling_time": self.predicted_settling_time,
            "overshoot": self.overshoot,
            "settling_time": self.settling_time,
            "band": self.band,
        }


# ---------------------------------------------------------------------- helpers
def _trimmed_tf(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and monic denominator with negligible leading terms and cancelling pole–zero pairs removed.

    A channel of a MIMO plant keeps the other channels' states; they show up
    as (numerically) cancelling pairs that are not part of the channel's dynamics.
    """
    num, den = (np.asarray(v, dtype=float) for v in plant.tf())
    num = num[np.flatnonzero(np.abs(num) > 1e-12 * np.max(np.abs(num)))[0] :] if np.any(num) else np.zeros(1)
    den = den[np.flatnonzero(np.abs(den) > 1e-12 * np.max(np.abs(den)))[0] :]
    num, den = num / den[0], den / den[0]
    if num.size > 1 and den.size > 1:
        zeros, poles = list(np.roots(num)), list(np.roots(den))
        scale = max([1.0] + [abs(p) for p in poles])
        cancelled = False
        for zero in list(zeros):
            close = [p for p in poles if abs(p - zero) <= 1e-7 * scale]
            if close:
                poles.remove(min(close, key=lambda p: abs(p - zero)))
                zeros.remove(zero)
                cancelled = True
        if cancelled:
            num = num[0] * np.real(np.poly(zeros)) if zeros else num[:1].copy()
            den = np.real(np.poly(poles)) if poles else np.ones(1)
    return num, den


def _positive(value: object, name: str, *, unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise NotApplicableError(f"{name} must be a positive number{unit}, found {value!r}")
    return float(value)


def damping_from_overshoot(overshoot: float) -> float:
    """Damping ratio of a second-order system with ``overshoot`` percent overshoot.

    ``zeta = -ln(d)/sqrt(pi**2 + ln(d)**2)`` with ``d = overshoot/100``.
    """
    if not (isinstance(overshoot, (int, float)) and 0 < overshoot < 100):
        raise NotApplicableError(f"overshoot must be a percentage in (0, 100), found {overshoot!r}")
    log_d = math.log(overshoot / 100.0)
    return -log_d / math.sqrt(math.pi**2 + log_d**2)


def _settling_constant(band: float) -> float:
    """``c`` in ``t_s = c/(zeta*wn)``: 4 for 2 %, 3 for 5 %, ``-ln(band)`` otherwise."""
    if not (isinstance(band, (int, float)) and 0 < band < 100):
        raise NotApplicableError(f"the settling band must be a percentage in (0, 100), found {band!r}")
    return _SETTLING_CONSTANT.get(float(band), -math.log(band / 100.0))


# ---------------------------------------------------------------------- frequency-domain Ziegler–Nichols
def _lags(plant: Plant) -> tuple[float, tuple[float, ...], float]:
    """``(k, time constants largest first, delay)`` of a plant ``k exp(-Ls)/prod(tau s + 1)``."""
    num, den = _trimmed_tf(plant)
    form = "k/prod(tau_i*s + 1) (real stable poles, no zeros)"
    if num.size != 1:
        raise NotApplicableError(
            f"the frequency-domain Ziegler–Nichols table needs a plant {form}; this one has "
            f"zeros at {np.roots(num).round(6).tolist()}. Use 'zn-ultimate', an FOPDT rule or the optimizer"
        )
    poles = np.roots(den)
    if poles.size == 0:
        raise NotApplicableError(f"the plant is a static gain; the frequency-domain table needs a plant {form}")
    scale = float(np.max(np.abs(poles)))
    if np.any(np.abs(poles.imag) > 1e-7 * scale):
        raise NotApplicableError(
            f"the frequency-domain Ziegler–Nichols table needs a plant {form}; this one has complex "
            f"poles {poles[np.abs(poles.imag) > 1e-7 * scale].round(6).tolist()}"
        )
    real = poles.real
    if np.any(real >= -1e-12 * scale):
        raise NotApplicableError(
            f"the frequency-domain Ziegler–Nichols table needs a plant {form}; this one has poles "
            f"{real[real >= -1e-12 * scale].tolist()} at or right of the origin"
        )
    taus = tuple(sorted((float(-1.0 / p) for p in real), reverse=True))
    k = float(num[0] / np.prod(-real))
    return k, taus, plant.total_delay(0, 0)


@dataclass(frozen=True)
class _Loop:
    """``L0(jw) = exp(-jwL) / ((jw)^integrators * prod(1 + j w tau))``, analytic phase."""

    taus: tuple[float, ...]
    integrators: int
    delay: float

    def phase(self, w: float) -> float:
        return -0.5 * math.pi * self.integrators - sum(math.atan(tau * w) for tau in self.taus) - w * self.delay

    def magnitude(self, w: float) -> float:
        return 1.0 / (w**self.integrators * math.prod(math.hypot(1.0, tau * w) for tau in self.taus))

    def final_phase(self) -> float:
        return -math.inf if self.delay > 0 else -0.5 * math.pi * (self.integrators + len(self.taus))

    def solve_phase(self, target: float) -> float | None:
        """The frequency where the (monotone) phase equals ``target``, None if never."""
        start = self.phase(0.0) if self.integrators == 0 else -0.5 * math.pi * self.integrators
        if not (self.final_phase() < target < start):
            return None
        lo = 1e-12
        hi = 1.0
        while self.phase(hi) > target:
            hi *= 2.0
        while self.phase(lo) < target:
            lo *= 0.5
        return scipy.optimize.brentq(lambda w: self.phase(w) - target, lo, hi, xtol=1e-15, rtol=1e-14, maxiter=500)

    def crossover(self, gain: float) -> float | None:
        """The frequency where ``gain*|L0| = 1`` (the magnitude is decreasing)."""
        f = lambda w: math.log(gain * self.magnitude(w))  # noqa: E731
        if self.integrators == 0 and gain <= 1.0:
            return None
        lo, hi = 1e-9, 1.0
        while f(hi) > 0:
            hi *= 2.0
        while f(lo) < 0:
            lo *= 0.5
        return scipy.optimize.brentq(f, lo, hi, xtol=1e-15, rtol=1e-14, maxiter=500)


def design_zn_frequency(
    plant: Plant,
    structure: Structure | str = "pid",
    *,
    phase_margin: float | None = 45.0,
    gain_margin: float | None = None,
    output: int = 0,
    input: int = 0,
) -> FrequencyDesign:
    """Frequency-domain Ziegler–Nichols design (the textbook chapter, §5.3, Table 5.3).

    For a plant ``k exp(-L s)/prod(tau_i s + 1)`` with ``tau1 >= tau2 >= ...``:
    PI takes ``Ti = tau1``; PID takes ``Ti = tau1 + tau2``,
    ``Td = tau1*tau2/Ti`` so that ``Ti*Td*s**2 + Ti*s + 1 = (tau1 s+1)(tau2 s+1)``
    cancels the two slowest lags. The loop is then ``K*L0(s)`` and ``K`` is set
    exactly for the target margins: ``K_pm = 1/|L0(j wc)|`` where
    ``arg L0(j wc) = -180° + phase_margin``, and ``K_gm = 10**(-gain_margin/20)/|L0(j w180)|``.
    With both targets the smaller ``K`` is used, so both margins are at least
    what was asked and the binding one is met exactly. Finally ``Kp = K/k``
    (P) or ``Kp = K*Ti/k`` (PI, PID). The dead time, if any, is kept exact in
    the phase (an extension of the textbook chapter's delay-free table).

    Parameters
    ----------
    plant
        The plant (a SISO channel of it).
    structure
        ``"p"``, ``"pi"`` or ``"pid"``.
    phase_margin
        Target phase margin in degrees (0, 180); None to use only the gain margin.
    gain_margin
        Target gain margin in dB (> 0); None for none.

    Raises
    ------
    NotApplicableError
        For plants not of the form ``k/prod(tau s + 1)``, structures other than
        P/PI/PID, too few lags for the structure, or a phase target the loop
        cannot reach.
    """
    kind = Structure.parse(structure)
    if kind is Structure.PD:
        raise NotApplicableError("the frequency-domain Ziegler–Nichols table has P, PI and PID rows, not PD")
    if phase_margin is None and gain_margin is None:
        raise NotApplicableError("give a phase_margin (degrees) and/or a gain_margin (dB) to set the loop gain")
    if phase_margin is not None:
        phase_margin = _positive(phase_margin, "phase_margin", unit=" of degrees")
        if phase_margin >= 180:
            raise NotApplicableError(f"phase_margin must be below 180 degrees, found {phase_margin}")
    if gain_margin is not None:
        gain_margin = _positive(gain_margin, "gain_margin", unit=" of dB")
    siso = siso_channel(plant, output, input)
    k, taus, delay = _lags(siso)

    if kind is Structure.P:
        ti = td = None
        loop = _Loop(taus, 0, delay)
    elif kind is Structure.PI:
        ti, td = taus[0], None
        loop = _Loop(taus[1:], 1, delay)
    else:
        if len(taus) < 2:
            raise NotApplicableError(
                "the PID row cancels the two slowest lags; this plant has only one. Use structure='pi'"
            )
        ti = taus[0] + taus[1]
        td = taus[0] * taus[1] / ti
        loop = _Loop(taus[2:], 1, delay)

    candidates: list[tuple[float, str]] = []
    if phase_margin is not None:
        target = math.radians(-180.0 + phase_margin)
        wc = loop.solve_phase(target)
        if wc is None:
            raise NotApplicableError(
                f"after the {kind.value.upper()} zeros cancel the slowest lags the loop phase never reaches "
                f"{-180 + phase_margin:.1f}°, so no gain gives a {phase_margin:g}° phase margin "
                f"(the phase stays above {math.degrees(loop.final_phase()):.0f}°). Ask for a larger margin, "
                "a simpler structure, or use another rule"
            )
        candidates.append((1.0 / loop.magnitude(wc), "phase_margin"))
    w180 = loop.solve_phase(-math.pi)
    if gain_margin is not None and w180 is not None:
        candidates.append((10 ** (-gain_margin / 20.0) / loop.magnitude(w180), "gain_margin"))
    if not candidates:
        raise NotApplicableError(
            "the loop phase never reaches -180°, so the gain margin is infinite for every gain and "
            "cannot fix it; give a phase_margin as well"
        )
    gain, binding = min(candidates)

    wc_final = loop.crossover(gain)
    pm = math.inf if wc_final is None else 180.0 + math.degrees(loop.phase(wc_final))
    gm = math.inf if w180 is None else -20.0 * math.log10(gain * loop.magnitude(w180))
    kp = gain / k if ti is None else gain * ti / k  # (ti is None for the P row only)
    warnings: list[str] = []
    if gain_margin is None and gm < _ZN_FREQUENCY_MIN_GM_DB:
        warnings.append(
            f"gain margin {gm:.1f} dB is below the {_ZN_FREQUENCY_MIN_GM_DB:g} dB the method asks for "
            "(the textbook chapter, §5.3); pass gain_margin=8 to enforce it"
        )
    gains = PIDGains.from_ideal(kp, ti, td)
    return FrequencyDesign(
        gains=gains,
        structure=kind,
        static_gain=k,
        time_constants=taus,
        delay=delay,
        loop_gain=float(gain),
        crossover_frequency=math.nan if wc_final is None else float(wc_final),
        phase_margin=float(pm),
        gain_margin=float(gm),
        phase_crossover_frequency=None if w180 is None else float(w180),
        binding=binding,
        warnings=tuple(warnings),
    )


# ---------------------------------------------------------------------- root locus
@dataclass(frozen=True)
class _Rational:
    num: np.ndarray  # monic-denominator numerator
    den: np.ndarray  # monic
    k: float  # leading-coefficient ratio

    def monic(self, s: complex) -> complex:
        """``G(s)/k``: the plant with unit leading coefficients."""
        return complex(np.polyval(self.num, s) / np.polyval(self.den, s)) / self.k


def _rational(plant: Plant, output: int, input: int) -> _Rational:
    siso = siso_channel(plant, output, input)
    if siso.has_delay:
        raise NotApplicableError(
            "root-locus design needs a rational plant; this one has a dead time of "
            f"{siso.total_delay(0, 0):g} s. Apply it to plant.pade(order) (an approximation) or use an FOPDT rule"
        )
    num, den = _trimmed_tf(siso)
    if not np.any(num):
        raise NotApplicableError("the plant's transfer function is zero")
    return _Rational(num, den, float(num[0]))


def _step_metrics(num: np.ndarray, den: np.ndarray, band: float) -> tuple[float, float]:
    """Overshoot (percent) and settling time into ``band`` percent of an exact closed-loop step."""
    poles = np.roots(den)
    zeros = np.roots(num) if num.size > 1 else np.zeros(0)
    scale = float(np.max(np.abs(poles))) if poles.size else 1.0
    # A pole cancelled by a zero does not show in the response; it must not set the horizon.
    visible = [p for p in poles if not np.any(np.abs(zeros - p) <= 1e-8 * max(scale, 1.0))]
    slowest = float(np.min(-np.real(visible))) if visible else 1.0
    end = 12.0 / slowest
    t = np.linspace(0.0, end, 20001)
    y = Plant.from_tf(num, den).step_response(t)[0]
    final = float(np.polyval(num, 0.0) / np.polyval(den, 0.0))
    overshoot = max(0.0, (float(np.max(y * np.sign(final))) - abs(final)) / abs(final) * 100.0)
    outside = np.flatnonzero(np.abs(y - final) > band / 100.0 * abs(final))
    settling = 0.0 if outside.size == 0 else float(t[min(outside[-1] + 1, t.size - 1)])
    return overshoot, settling


def _closed_loop_checks(poles: np.ndarray, dominant: complex, name: str) -> list[str]:
    if np.any(poles.real >= 0):
        raise NotApplicableError(
            f"the {name} gain that places poles at {dominant:.4g} leaves the closed loop unstable "
            f"(poles {np.round(poles, 4).tolist()}); the specification cannot be met this way"
        )
    tol = 1e-6 * abs(dominant)
    slower = [
        p
        for p in poles
        if p.real > dominant.real * (1 - 1e-6) and abs(p - dominant) > tol and abs(p - dominant.conjugate()) > tol
    ]
    if slower:
        return [
            f"closed-loop pole(s) {np.round(slower, 4).tolist()} are slower than the designed pair "
            f"{dominant:.4g}; the pair is not dominant and the second-order predictions do not hold"
        ]
    return []


def design_p_damping(
    plant: Plant,
    zeta: float = math.sqrt(0.5),
    *,
    band: float = 2.0,
    output: int = 0,
    input: int = 0,
) -> RootLocusDesign:
    """A proportional gain that gives a closed-loop pole pair of damping ratio ``zeta``.

    The root locus of ``1 + Kp*G(s)`` is intersected with the ray
    ``s = r*(-zeta + j*sqrt(1 - zeta**2))``, ``r > 0``: where ``G(s)`` is real
    the angle condition holds and ``Kp = -1/G(s)``. As in the textbook chapter's
    procedure the locus runs over ``K = k*Kp > 0`` (negative feedback). Of the
    intersections that give a stable loop, the one with the smallest ``|Kp|`` is used
    (the textbook chapter, §5.4, example 5.4.1: ``5/(s(s+1))``, ``zeta = 0.707`` gives
    ``s_d = -0.5 + 0.5j`` and ``Kp = 0.1``).

    Raises
    ------
    NotApplicableError
        For ``zeta`` outside (0, 1), a delayed plant, or when the locus never
        crosses the ray at a stabilising gain.
    """
    if not (isinstance(zeta, (int, float)) and 0 < zeta < 1):
        raise NotApplicableError(f"zeta must be a damping ratio in (0, 1), found {zeta!r}")
    model = _rational(plant, output, input)
    direction = complex(-zeta, math.sqrt(1.0 - zeta**2))
    marks = np.abs(np.concatenate([np.roots(model.den), np.roots(model.num)]))
    marks = marks[marks > 0]
    lo = float(marks.min()) if marks.size else 1.0
    hi = float(marks.max()) if marks.size else 1.0
    radii = np.geomspace(1e-4 * lo, 1e4 * hi, 20000)
    values = np.polyval(model.num, radii * direction) / np.polyval(model.den, radii * direction)
    rel = values.imag / np.maximum(np.abs(values), 1e-300)

    def imag_at(r: float) -> float:
        value = complex(np.polyval(model.num, r * direction) / np.polyval(model.den, r * direction))
        return value.imag / max(abs(value), 1e-300)

    options: list[tuple[float, complex, np.ndarray]] = []
    for i in np.flatnonzero(rel[:-1] * rel[1:] < 0):
        r = scipy.optimize.brentq(imag_at, radii[i], radii[i + 1], xtol=1e-15 * radii[i + 1], rtol=1e-14, maxiter=300)
        s = r * direction
        g = complex(np.polyval(model.num, s) / np.polyval(model.den, s))
        if not (math.isfinite(abs(g)) and abs(g.imag) <= 1e-6 * abs(g) and g != 0):
            continue  # a pole of G, not a point of the locus
        kp = -1.0 / g.real
        if kp * model.k <= 0:
            continue  # the locus of the textbook chapter's procedure runs over K = k*Kp from 0 to +inf
        poles = np.roots(np.polyadd(model.den, kp * model.num))
        if np.all(poles.real < 0):
            options.append((kp, s, poles))
    if not options:
        raise NotApplicableError(
            f"the root locus of this plant under proportional control never crosses the "
            f"zeta = {zeta:g} line at a stabilising gain; a P controller cannot give that damping. "
            "Use a PI/PID design or another rule"
        )
    kp, s_d, poles = min(options, key=lambda item: abs(item[0]))
    warnings = _closed_loop_checks(poles, s_d, "proportional")
    wn = abs(s_d)
    num_cl = kp * model.num
    den_cl = np.polyadd(model.den, num_cl)
    overshoot, settling = _step_metrics(num_cl, den_cl, band)
    predicted_os = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    predicted_ts = _settling_constant(band) / (zeta * wn)
    return RootLocusDesign(
        gains=PIDGains(kp=float(kp)),
        structure=Structure.P,
        zeta=float(zeta),
        natural_frequency=float(wn),
        dominant_pole=complex(s_d),
        locus_gain=float(kp * model.k),
        plant_gain=model.k,
        controller_zero=None,
        closed_loop_poles=tuple(complex(p) for p in poles),
        predicted_overshoot=predicted_os,
        predicted_settling_time=predicted_ts,
        overshoot=overshoot,
        settling_time=settling,
        band=float(band),
        warnings=tuple(warnings),
    )


def design_pi_root_locus(
    plant: Plant,
    overshoot: float,
    settling_time: float,
    band: float = 2.0,
    *,
    dominant_pole: complex | None = None,
    output: int = 0,
    input: int = 0,
) -> RootLocusDesign:
    """A PI controller ``Kp*(s + z)/s`` placing the dominant closed-loop poles (the textbook chapter, §5.4).

    1. ``zeta = -ln(d)/sqrt(pi**2 + ln(d)**2)`` for ``d = overshoot/100``;
       ``wn = c/(zeta*settling_time)`` with ``c = 4`` for a 2 % band, 3 for
       5 % (``-ln(band/100)`` otherwise); ``s_d = -zeta*wn + j*wn*sqrt(1 - zeta**2)``.
    2. Angle condition: the zero must contribute
       ``alpha = -180° + arg(s_d) - arg(G(s_d)/k)`` (the integrator and the
       plant's poles and zeros), so ``z = -Re(s_d) + Im(s_d)/tan(alpha)``.
    3. Magnitude condition: ``K = |s_d| / (|s_d + z| * |G(s_d)/k|)``;
       ``Kp = K/k``, ``Ki = z*Kp``.

    The two poles land exactly at ``s_d``; the PI zero (and any other pole)
    then adds overshoot, which the simulated step shows and a warning reports
    (example 5.4.2: ``5/(s+1)``, 5 %, 1 s, 5 % band gives about 15 % overshoot).

    Parameters
    ----------
    overshoot
        Largest overshoot in percent.
    settling_time
        Settling time into ``band`` in seconds.
    band
        Settling band in percent (2 or 5 usually).
    dominant_pole
        Place the pair here instead of the ``s_d`` computed from the
        specification (e.g. the rounded ``-3 + 3j`` of the textbook chapter's example).

    Raises
    ------
    NotApplicableError
        For bad specifications, a delayed plant, or when no real, positive PI
        zero satisfies the angle condition or the loop is unstable.
    """
    zeta = damping_from_overshoot(overshoot)
    settling_time = _positive(settling_time, "settling_time", unit=" of seconds")
    constant = _settling_constant(band)
    model = _rational(plant, output, input)
    if dominant_pole is None:
        wn = constant / (zeta * settling_time)
        s_d = complex(-zeta * wn, wn * math.sqrt(1.0 - zeta**2))
    else:
        s_d = complex(dominant_pole)
        if not (s_d.real < 0 and s_d.imag > 0):
            raise NotApplicableError(
                f"the dominant pole must lie in the open left half-plane with a positive imaginary part, found {s_d}"
            )
        wn = abs(s_d)
        zeta = -s_d.real / wn
    g_monic = model.monic(s_d)
    alpha = -math.pi + cmath.phase(s_d) - cmath.phase(g_monic)
    alpha = math.remainder(alpha, 2.0 * math.pi)
    if not (0.0 < alpha < math.pi):
        raise NotApplicableError(
            f"no real PI zero meets the angle condition at s_d = {s_d:.4g}: the zero would have to "
            f"contribute {math.degrees(alpha):.1f}°, outside (0°, 180°). Ask for a slower or more damped "
            "response, or use a controller with more phase lead (PID, lead)"
        )
    zero = -s_d.real + s_d.imag / math.tan(alpha)
    if abs(zero) <= 1e-9 * abs(s_d):
        raise NotApplicableError(
            f"the angle condition puts the PI zero at the origin, cancelling the integrator: a "
            f"proportional gain alone places the poles at s_d = {s_d:.4g}. Use structure='p' "
            "(design_p_damping) or ask for a different settling time"
        )
    if not zero > 0:
        raise NotApplicableError(
            f"the angle condition puts the PI zero at s = {-zero:.4g}, not in the left half-plane, "
            "so the integral gain would be negative. Ask for a slower response"
        )
    locus_gain = abs(s_d) / (abs(s_d + zero) * abs(g_monic))
    kp = locus_gain / model.k
    ki = zero * kp
    num_cl = kp * np.polymul(model.num, [1.0, zero])
    den_cl = np.polyadd(np.polymul(model.den, [1.0, 0.0]), num_cl)
    poles = np.roots(den_cl)
    warnings = _closed_loop_checks(poles, s_d, "PI")
    sim_os, sim_ts = _step_metrics(num_cl, den_cl, band)
    predicted_os = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    predicted_ts = constant / (zeta * wn)
    note = (
        f"the PI zero at s = {-zero:.4g} and the other closed-loop poles are not in the second-order "
        "formulas: the classic root-locus method is approximate; check the response and adjust, "
        "or use the optimizer"
    )
    if sim_os > overshoot * 1.001:
        warnings.append(f"the simulated overshoot {sim_os:.1f} % exceeds the {overshoot:g} % asked; {note}")
    if sim_ts > settling_time * 1.001:
        warnings.append(
            f"the simulated {band:g} % settling time {sim_ts:.3g} s exceeds the {settling_time:g} s asked; {note}"
        )
    return RootLocusDesign(
        gains=PIDGains(kp=float(kp), ki=float(ki)),
        structure=Structure.PI,
        zeta=float(zeta),
        natural_frequency=float(wn),
        dominant_pole=s_d,
        locus_gain=float(locus_gain),
        plant_gain=model.k,
        controller_zero=float(-zero),
        closed_loop_poles=tuple(complex(p) for p in poles),
        predicted_overshoot=predicted_os,
        predicted_settling_time=predicted_ts,
        overshoot=sim_os,
        settling_time=sim_ts,
        band=float(band),
        warnings=tuple(warnings),
    )
