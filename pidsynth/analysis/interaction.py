"""Interaction analysis of a square MIMO plant: RGA, Niederlinski index, condition number, pairings.

Which input should control which output, and is decentralized (one PID per loop) control a sensible
choice at all? The classical measures answer on the plant alone, before any tuning:

* the relative gain array ``Λ(G) = G ∘ (G⁻¹)ᵀ`` (Bristol 1966), at steady state and at the loops'
  crossover frequencies. Its element ``λ_ij`` is the gain from ``u_j`` to ``y_i`` with every other
  loop open, divided by the same gain with every other loop under tight control; ``λ_ij < 0`` at
  steady state means the loop's gain changes sign when the others close (Skogestad and Postlethwaite,
  *Multivariable Feedback Control*, 2nd ed., §3.4 and §10.6);
* the RGA number ``Σ |Λ − P|`` of a pairing ``P`` (small is good: the pairing's RGA is near the
  identity);
* the Niederlinski index ``NI = det G(0) / Π g_{i p(i)}(0)`` of a pairing (Niederlinski 1971; Grosdidier,
  Morari and Holt 1985): for a stable plant, ``NI < 0`` means that integral action in every loop, each with
  the sign of its own steady-state gain, makes the closed loop unstable, however the loops are detuned;
* the condition number ``σ_max / σ_min`` of ``G(0)`` (it depends on the units of the signals; large RGA
  elements do not);
* once the loops are tuned, Luyben's log modulus ``20 log10 |W/(1 + W)|``, ``W = −1 + det(I + G C)``, whose
  peak over frequency (the biggest log modulus) measures the robustness of the coupled loops (Luyben 1986).

A pairing is written as the input of each output: ``pairing[i] = j`` pairs output ``i`` with input ``j``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from pidsynth.errors import NotApplicableError
from pidsynth.json_numbers import encode_float
from pidsynth.plant.lti import Plant

__all__ = [
    "EXHAUSTIVE_PAIRINGS_UP_TO",
    "LARGE_RGA_ELEMENT",
    "FrequencyRGA",
    "InteractionAnalysis",
    "PairingAssessment",
    "biggest_log_modulus",
    "interaction_analysis",
    "niederlinski_index",
    "relative_gain_array",
    "rga_number",
]

#: every pairing is assessed up to this many loops (5! = 120 pairings); above, only the given one
EXHAUSTIVE_PAIRINGS_UP_TO = 5
#: RGA elements above this magnitude mean a plant sensitive to input uncertainty in every pairing
#: (Skogestad and Postlethwaite, §3.4: "large RGA elements, larger than 5 to 10")
LARGE_RGA_ELEMENT = 10.0
#: frequency (rad/s) that stands in for zero when the plant integrates
LOW_FREQUENCY = 1e-6
#: a gain matrix with a larger condition number is treated as singular
SINGULAR_CONDITION = 1e12


def _square(gain: npt.ArrayLike) -> np.ndarray:
    g = np.asarray(gain)
    if g.ndim != 2 or g.shape[0] != g.shape[1] or g.shape[0] == 0:
        raise NotApplicableError(
            f"interaction measures need a square gain matrix (as many inputs as outputs), found shape {g.shape}; "
            "choose the inputs and outputs that the loops pair"
        )
    if not np.all(np.isfinite(g)):
        raise NotApplicableError("the gain matrix has infinite or undefined entries (an integrating channel?)")
    return g


def _check_pairing(pairing: Sequence[int], n: int) -> tuple[int, ...]:
    p = tuple(int(j) for j in pairing)
    if sorted(p) != list(range(n)):
        raise ValueError(
            f"a pairing gives each of the {n} outputs a different input (a permutation of 0..{n - 1}), found {p}"
        )
    return p


def relative_gain_array(gain: npt.ArrayLike) -> np.ndarray:
    """The relative gain array ``Λ = G ∘ (G⁻¹)ᵀ`` of a square gain matrix (real or complex).

    Parameters
    ----------
    gain : array_like
        Square matrix ``G`` (outputs × inputs), e.g. the steady-state gain or ``G(jω)``.

    Returns
    -------
    numpy.ndarray
        ``Λ``, same shape and type as ``G``; every row and column sums to 1. NaN where ``G`` is singular.
    """
    g = _square(gain)
    if np.linalg.cond(g) > SINGULAR_CONDITION:
        return np.full(g.shape, np.nan, dtype=g.dtype if np.iscomplexobj(g) else float)
    result: np.ndarray = g * np.linalg.inv(g).T
    return result


def rga_number(rga: npt.ArrayLike, pairing: Sequence[int]) -> float:
    """``Σ |Λ − P|`` over all elements, ``P`` the permutation matrix of ``pairing`` (0 for no interaction).

    Parameters
    ----------
    rga : array_like
        A relative gain array.
    pairing : sequence of int
        The input of each output.

    Returns
    -------
    float
        The RGA number of the pairing.
    """
    lam = np.asarray(rga)
    p = _check_pairing(pairing, lam.shape[0])
    target = np.zeros(lam.shape)
    target[np.arange(len(p)), p] = 1.0
    return float(np.sum(np.abs(lam - target)))


def niederlinski_index(gain: npt.ArrayLike, pairing: Sequence[int] | None = None) -> float:
    """``det G / Π g_{i p(i)}``: negative means integral control of the pairing is unstable (stable plants).

    Parameters
    ----------
    gain : array_like
        Real steady-state gain matrix.
    pairing : sequence of int, optional
        The input of each output (default: output i with input i).

    Returns
    -------
    float
        The index; ``inf`` with the sign of ``det G`` where a paired gain is zero.
    """
    g = _square(gain).real
    n = g.shape[0]
    p = _check_pairing(range(n) if pairing is None else pairing, n)
    paired = g[:, list(p)]  # the paired inputs on the diagonal
    diagonal = float(np.prod(np.diag(paired)))
    det = float(np.linalg.det(paired))
    if diagonal == 0.0:
        return math.copysign(math.inf, det) if det != 0 else math.nan
    return det / diagonal


def biggest_log_modulus(response: np.ndarray, controller: np.ndarray) -> np.ndarray:
    """Luyben's log modulus ``20 log10 |W/(1 + W)|``, ``W = −1 + det(I + G C)``, at each frequency (dB).

    W. L. Luyben, "Simple method for tuning SISO controllers in multivariable systems", Ind. Eng. Chem.
    Process Des. Dev. 25(3), 654–660 (1986). By the multivariable Nyquist criterion the encirclements of
    the origin by ``det(I + G C)`` decide the stability of the loops with the diagonal controller ``C``;
    Luyben reads ``W`` as the loop gain of one equivalent loop and ``W/(1 + W)`` as its complementary
    sensitivity. The maximum over frequency is the biggest log modulus ``L_cm``; for a single loop
    ``W = G C`` and ``L_cm`` is the peak of ``|T|`` in dB.

    Parameters
    ----------
    response : numpy.ndarray
        ``G(jω)``, shape ``(n, n, k)`` (outputs × inputs × frequencies), with the loops' inputs
        ordered as their outputs (the pairing on the diagonal).
    controller : numpy.ndarray
        ``C_i(jω)`` of the diagonal controller, shape ``(n, k)``.

    Returns
    -------
    numpy.ndarray
        The log modulus at each frequency, shape ``(k,)``; ``-inf`` where ``W = 0``.
    """
    g = np.moveaxis(np.asarray(response), -1, 0)  # (k, n, n)
    n = g.shape[1]
    loop = g * np.asarray(controller).T[:, None, :]  # G C: column j scaled by C_j
    w = np.linalg.det(np.eye(n)[None] + loop) - 1.0
    with np.errstate(divide="ignore"):
        result: np.ndarray = 20.0 * np.log10(np.abs(w / (1.0 + w)))
    return result


@dataclass(frozen=True)
class PairingAssessment:
    """One pairing of outputs with inputs and what the measures say about it."""

    #: the input of each output
    pairing: tuple[int, ...]
    #: steady-state RGA elements on the pairing, ``λ_{i p(i)}``
    rga_elements: tuple[float, ...]
    #: ``Σ |Λ(0) − P|``
    rga_number: float
    #: RGA number at each crossover frequency of the analysis (same order)
    rga_number_at_crossover: tuple[float, ...]
    #: Niederlinski index (None where it does not apply: an integrating or unstable plant, one loop)
    niederlinski: float | None
    #: why the pairing is ruled out (empty: viable)
    reasons: tuple[str, ...]

    @property
    def viable(self) -> bool:
        """Whether no measure rules the pairing out."""
        return not self.reasons

    def describe(self, outputs: tuple[str, ...], inputs: tuple[str, ...]) -> str:
        """The pairing in signal names, e.g. ``x <- ux, y <- uy``."""
        return ", ".join(f"{outputs[i]} <- {inputs[j]}" for i, j in enumerate(self.pairing))


@dataclass(frozen=True)
class FrequencyRGA:
    """The RGA at one frequency (complex) and its magnitude."""

    #: rad/s
    omega: float
    #: complex RGA ``Λ(G(jω))``
    rga: np.ndarray

    @property
    def magnitude(self) -> np.ndarray:
        """``|Λ(G(jω))|`` element by element."""
        result: np.ndarray = np.abs(self.rga)
        return result


@dataclass(frozen=True)
class InteractionAnalysis:
    """Interaction measures of a square plant and every pairing, ranked (see :func:`interaction_analysis`)."""

    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    #: the gain the steady-state measures use (``G(0)``, or ``G(j·LOW_FREQUENCY)`` for an integrating plant)
    gain: np.ndarray
    #: frequency of ``gain`` (0 unless the plant integrates), rad/s
    gain_frequency: float
    #: steady-state RGA (real)
    rga: np.ndarray
    #: ``σ_max / σ_min`` of ``gain`` (depends on the signals' units)
    condition_number: float
    #: the RGA at each crossover frequency asked for
    at_crossover: tuple[FrequencyRGA, ...]
    #: every pairing assessed, best first (viable ones first, then by RGA number)
    pairings: tuple[PairingAssessment, ...]
    #: the pairing the caller uses (e.g. the spec's loops), assessed; None if none was given
    chosen: PairingAssessment | None
    #: plain-language cautions (ruled-out chosen pairing, large RGA elements, no viable pairing, ...)
    warnings: tuple[str, ...] = field(default=())
    #: what was left out and why (e.g. not every pairing of a large plant)
    notes: tuple[str, ...] = field(default=())

    @property
    def best(self) -> PairingAssessment | None:
        """The best-ranked viable pairing, or None if every pairing is ruled out."""
        return next((p for p in self.pairings if p.viable), None)

    def to_dict(self) -> dict[str, object]:
        """Plain JSON data (complex RGAs as magnitude and phase in degrees; infinities as in result.json)."""

        def pairing_dict(a: PairingAssessment) -> dict[str, object]:
            return {
                "pairing": {self.output_names[i]: self.input_names[j] for i, j in enumerate(a.pairing)},
                "viable": a.viable,
                "rga_elements": [encode_float(v) for v in a.rga_elements],
                "rga_number": encode_float(a.rga_number),
                "rga_number_at_crossover": [encode_float(v) for v in a.rga_number_at_crossover],
                "niederlinski_index": None if a.niederlinski is None else encode_float(a.niederlinski),
                "reasons": list(a.reasons),
            }

        return {
            "outputs": list(self.output_names),
            "inputs": list(self.input_names),
            "gain_frequency_rad_s": self.gain_frequency,
            "steady_state_gain": [[encode_float(float(v.real)) for v in row] for row in self.gain],
            "rga": [[encode_float(float(v)) for v in row] for row in self.rga],
            "condition_number": encode_float(self.condition_number),
            "at_crossover": [
                {
                    "omega_rad_s": f.omega,
                    "rga_magnitude": [[encode_float(float(v)) for v in row] for row in f.magnitude],
                    "rga_phase_deg": [[encode_float(float(v)) for v in row] for row in np.degrees(np.angle(f.rga))],
                }
                for f in self.at_crossover
            ],
            "chosen": None if self.chosen is None else pairing_dict(self.chosen),
            "pairings": [pairing_dict(a) for a in self.pairings],
            "warnings": list(self.warnings),
            "notes": list(self.notes),
        }


def _assess(
    gain: np.ndarray,
    rga: np.ndarray,
    at_crossover: tuple[FrequencyRGA, ...],
    pairing: tuple[int, ...],
    names: tuple[tuple[str, ...], tuple[str, ...]],
    niederlinski_applies: bool,
) -> PairingAssessment:
    outputs, inputs = names
    n = gain.shape[0]
    rows = np.arange(n)
    elements = tuple(float(v) for v in rga[rows, list(pairing)])
    reasons: list[str] = []
    for i, j in enumerate(pairing):
        if gain[i, j] == 0:
            reasons.append(f"no steady-state gain from {inputs[j]} to {outputs[i]}")
        elif elements[i] < 0:
            reasons.append(
                f"negative RGA element λ({outputs[i]}, {inputs[j]}) = {elements[i]:.3g}: "
                "the loop's gain changes sign when the other loops close"
            )
    ni = niederlinski_index(gain.real, pairing) if niederlinski_applies and n > 1 else None
    if ni is not None and ni < 0:
        reasons.append(
            f"negative Niederlinski index {ni:.3g}: with integral action in every loop, each acting with the sign "
            "of its own steady-state gain, the closed loop is unstable, however the loops are detuned"
        )
    return PairingAssessment(
        pairing=pairing,
        rga_elements=elements,
        rga_number=rga_number(rga, pairing) if np.all(np.isfinite(rga)) else math.inf,
        rga_number_at_crossover=tuple(rga_number(f.rga, pairing) for f in at_crossover),
        niederlinski=ni,
        reasons=tuple(reasons),
    )


def interaction_analysis(
    plant: Plant,
    pairing: Sequence[int] | None = None,
    crossover: Sequence[float] = (),
) -> InteractionAnalysis:
    """RGA, Niederlinski index, condition number and every pairing ranked, for a square plant.

    Parameters
    ----------
    plant : Plant
        A square continuous plant (as many inputs as outputs), delays included (they do not change the
        steady-state measures; at a crossover frequency they do).
    pairing : sequence of int, optional
        The pairing in use (``pairing[i]``: the input of output ``i``), e.g. the spec's loops; it is
        assessed and compared with the best one.
    crossover : sequence of float, optional
        Frequencies (rad/s) at which the RGA is also computed, e.g. the loops' gain crossovers.

    Returns
    -------
    InteractionAnalysis
        The measures; pairings ranked viable first, then by the RGA number at the crossover frequencies
        (their mean) when given, else at steady state.

    Raises
    ------
    NotApplicableError
        For a non-square plant, or a steady-state gain that is singular.
    """
    n, m = plant.noutputs, plant.ninputs
    if n != m:
        raise NotApplicableError(
            f"interaction measures need as many inputs as outputs; the plant has {m} inputs and {n} outputs"
        )
    notes: list[str] = []
    gain_frequency = 0.0
    gain = plant.dc_gain().astype(float)
    integrating = not np.all(np.isfinite(gain))
    if integrating:
        gain_frequency = LOW_FREQUENCY
        response = plant.frequency_response([LOW_FREQUENCY])[:, :, 0]
        # an integrator's gain grows as 1/ω; the RGA keeps a finite limit, taken at a low frequency
        gain = response.real if np.allclose(response.imag, 0, atol=1e-9 * np.abs(response).max()) else response
        notes.append(
            f"the plant integrates: the steady-state RGA is taken at {LOW_FREQUENCY:g} rad/s, and the "
            "Niederlinski index does not apply"
        )
    condition = float(np.linalg.cond(gain))
    if not math.isfinite(condition) or condition > SINGULAR_CONDITION:
        raise NotApplicableError(
            "the steady-state gain matrix is singular: some combination of the outputs cannot be held at a "
            "set-point, so no pairing with integral action can work; check the plant or the choice of signals"
        )
    rga = relative_gain_array(gain)
    if np.iscomplexobj(rga):
        rga = rga.real
    at = tuple(
        FrequencyRGA(float(w), relative_gain_array(plant.frequency_response([float(w)])[:, :, 0]))
        for w in crossover
        if math.isfinite(w) and w > 0
    )
    names = (plant.output_names, plant.input_names)
    stable = plant.is_stable()
    applies = stable and not integrating
    if not stable and not integrating:
        notes.append("the plant is unstable: the Niederlinski index does not apply")
    chosen_pairing = None if pairing is None else _check_pairing(pairing, n)
    if n <= EXHAUSTIVE_PAIRINGS_UP_TO:
        candidates = list(itertools.permutations(range(n)))
    else:
        candidates = [chosen_pairing or tuple(range(n))]
        notes.append(
            f"{n} loops: only the {'given' if chosen_pairing else 'diagonal'} pairing is assessed "
            f"(every pairing up to {EXHAUSTIVE_PAIRINGS_UP_TO} loops)"
        )
    assessed = [_assess(gain, rga, at, tuple(p), names, applies) for p in candidates]

    def rank(a: PairingAssessment) -> tuple[bool, float, float]:
        at_crossover = float(np.mean(a.rga_number_at_crossover)) if a.rga_number_at_crossover else a.rga_number
        return (not a.viable, at_crossover, a.rga_number)

    assessed.sort(key=rank)
    chosen = None
    if chosen_pairing is not None:
        chosen = next(a for a in assessed if a.pairing == chosen_pairing)

    warnings: list[str] = []
    largest = float(np.max(np.abs(rga)))
    if largest > LARGE_RGA_ELEMENT:
        warnings.append(
            f"RGA elements up to {largest:.3g}: the plant is ill-conditioned whatever the pairing, and "
            "decentralized control is sensitive to input uncertainty; consider a decoupler"
        )
    viable = [a for a in assessed if a.viable]
    if not viable:
        warnings.append(
            "every pairing is ruled out: decentralized PID control is ill-advised for this plant; "
            "consider a decoupler or a multivariable controller"
        )
    if chosen is not None and not chosen.viable:
        better = f"; the best viable pairing is {viable[0].describe(*names)}" if viable else ""
        warnings.append(f"the chosen pairing {chosen.describe(*names)} is ruled out: {chosen.reasons[0]}{better}")
    elif chosen is not None and viable and chosen.pairing != viable[0].pairing:
        notes.append(
            f"the pairing {viable[0].describe(*names)} has a lower RGA number than the chosen one "
            f"({rank(viable[0])[1]:.3g} against {rank(chosen)[1]:.3g})"
        )
    return InteractionAnalysis(
        output_names=plant.output_names,
        input_names=plant.input_names,
        gain=gain,
        gain_frequency=gain_frequency,
        rga=rga,
        condition_number=condition,
        at_crossover=at,
        pairings=tuple(assessed),
        chosen=chosen,
        warnings=tuple(warnings),
        notes=tuple(notes),
    )
