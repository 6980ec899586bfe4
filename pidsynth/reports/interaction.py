"""The interaction block of the report's plant section, and the pieces ``pidsynth analyze SPEC`` shares with it.

A decentralized PID design pairs each output with one input. The measures of
:mod:`pidsynth.analysis.interaction` say whether that pairing is sound: the relative gain array at steady
state and at the loops' crossover frequencies (Bristol 1966, "On a new measure of interaction for
multivariable process control", IEEE Trans. Automatic Control 11, 133-134), the RGA number, the
Niederlinski index (Niederlinski 1971, "A heuristic approach to the design of linear multivariable
interacting control systems", Automatica 7, 691-701) and the condition number, with every pairing ranked.

The crossover frequencies are the verifier's: the gain crossover of each loop with the other loops closed,
where its verified phase margin is measured.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pidsynth.analysis.interaction import InteractionAnalysis, PairingAssessment, interaction_analysis
from pidsynth.constraints.base import Evaluation
from pidsynth.constraints.frequency_domain import PhaseMargin
from pidsynth.errors import NotApplicableError
from pidsynth.problem import Problem
from pidsynth.reports.formatting import format_number

__all__ = ["REPORT_PAIRINGS", "complete_pairing", "interaction_context", "loop_crossovers", "pairing_rank"]

#: how many of the best pairings the report lists (the spec's own is added when it ranks lower)
REPORT_PAIRINGS = 3


def complete_pairing(pairs: Sequence[tuple[int, int]], noutputs: int, ninputs: int) -> tuple[int, ...] | None:
    """The loops' ``(output, input)`` pairs as the input of each output, when they pair the plant completely.

    Parameters
    ----------
    pairs : sequence of (int, int)
        One ``(output, input)`` per loop, plant indices.
    noutputs, ninputs : int
        The plant's size.

    Returns
    -------
    tuple of int or None
        ``pairing[i]``, the input of output ``i`` (the form :func:`~pidsynth.analysis.interaction.interaction_analysis`
        takes); None unless the plant is square and every output has one loop with an input of its own.
    """
    if noutputs != ninputs or len(pairs) != noutputs:
        return None
    by_output = dict(pairs)
    if sorted(by_output) != list(range(noutputs)) or sorted(by_output.values()) != list(range(ninputs)):
        return None
    return tuple(by_output[i] for i in range(noutputs))


def loop_crossovers(evaluation: Evaluation) -> tuple[float | None, ...]:
    """The gain-crossover frequency (rad/s) of each loop with the other loops closed, as verified.

    It is the frequency at which the verifier measures the loop's phase margin (the crossover of smallest
    ``|PM|``, see :mod:`pidsynth.analysis.margins`), on the same loop gain and grid.

    Parameters
    ----------
    evaluation : Evaluation
        A verified evaluation (:func:`pidsynth.verification.simulate.evaluate_design`).

    Returns
    -------
    tuple of float or None
        One per loop; None for a loop without gain crossover, or every loop when the evaluation has no
        loop gains.
    """
    # a phase-margin requirement only to ask where it is measured; its limit plays no part
    probe = PhaseMargin(limit=0.0)
    return tuple(probe.measured_frequency(evaluation, i) for i in range(len(evaluation.problem.loops)))


def pairing_rank(analysis: InteractionAnalysis, assessment: PairingAssessment | None = None) -> int | None:
    """The 1-based place of a pairing among all those assessed, best first.

    Parameters
    ----------
    analysis : InteractionAnalysis
        The ranked pairings.
    assessment : PairingAssessment, optional
        The pairing to place (default: ``analysis.chosen``).

    Returns
    -------
    int or None
        The rank; None when there is no such pairing (no chosen one, or it was not assessed).
    """
    target = analysis.chosen if assessment is None else assessment
    if target is None:
        return None
    return next((k + 1 for k, a in enumerate(analysis.pairings) if a.pairing == target.pairing), None)


def _mean_at_crossover(a: PairingAssessment) -> float | None:
    return float(np.mean(a.rga_number_at_crossover)) if a.rga_number_at_crossover else None


def _pairing_row(analysis: InteractionAnalysis, a: PairingAssessment) -> dict[str, Any]:
    names = (analysis.output_names, analysis.input_names)
    return {
        "rank": pairing_rank(analysis, a),
        "pairing": a.describe(*names).replace(" <- ", " ← "),
        "elements": ", ".join(format_number(v, 3) for v in a.rga_elements),
        "rga_number": format_number(a.rga_number, 3),
        "at_crossover": format_number(_mean_at_crossover(a), 3),
        "niederlinski": format_number(a.niederlinski, 3) if a.niederlinski is not None else "n/a",
        "viable": a.viable,
        "reasons": list(a.reasons),
        "chosen": analysis.chosen is not None and a.pairing == analysis.chosen.pairing,
    }


def _polar(value: complex) -> str:
    # a rounded phase: the RGA of a real-rational channel is real to rounding at many frequencies
    phase = round(float(np.degrees(np.angle(value))), 1) + 0.0
    return f"{format_number(abs(value), 3)} ∠ {format_number(phase, 4)}°"


def interaction_context(problem: Problem, evaluation: Evaluation | None) -> dict[str, Any] | None:
    """The template's view of the plant's interaction measures (None for a single-loop plant).

    Parameters
    ----------
    problem : Problem
        The problem: its plant and its loops (the pairing assessed).
    evaluation : Evaluation or None
        The optimum's verified evaluation; its loops' crossover frequencies are where the RGA is also shown.

    Returns
    -------
    dict or None
        Plain strings and lists; ``applies`` is False (with ``reason``) when the measures do not apply, e.g.
        to a plant with more outputs than inputs.
    """
    plant = problem.manipulated_plant()
    if plant.is_siso:
        return None
    crossovers = loop_crossovers(evaluation) if evaluation is not None else (None,) * len(problem.loops)
    measured = [(lp.name, w) for lp, w in zip(problem.loops, crossovers) if w is not None]
    pairing = complete_pairing(problem.manipulated_pairing, plant.noutputs, plant.ninputs)
    try:
        with np.errstate(all="ignore"):
            analysis = interaction_analysis(plant, pairing, [w for _, w in measured])
    except NotApplicableError as exc:
        return {"applies": False, "reason": str(exc)}
    shown = list(analysis.pairings[:REPORT_PAIRINGS])
    chosen = analysis.chosen
    rank = pairing_rank(analysis)
    if chosen is not None and rank is not None and rank > REPORT_PAIRINGS:
        shown.append(chosen)
    return {
        "applies": True,
        "reason": "",
        "inputs": list(analysis.input_names),
        "outputs": list(analysis.output_names),
        "integrating_at": format_number(analysis.gain_frequency) if analysis.gain_frequency > 0 else None,
        "rga": [
            [
                {
                    "text": format_number(float(v), 3),
                    "negative": bool(v < 0),
                    "paired": pairing is not None and pairing[i] == j,
                }
                for j, v in enumerate(row)
            ]
            for i, row in enumerate(analysis.rga)
        ],
        "at_crossover": [
            {"loop": name, "omega": format_number(f.omega), "rows": [[_polar(v) for v in row] for row in f.rga]}
            for (name, _), f in zip(measured, analysis.at_crossover)
        ],
        "without_crossover": [lp.name for lp, w in zip(problem.loops, crossovers) if w is None],
        "condition_number": format_number(analysis.condition_number),
        "chosen": None if chosen is None else {**_pairing_row(analysis, chosen), "count": len(analysis.pairings)},
        "pairings": [_pairing_row(analysis, a) for a in shown],
        "count": len(analysis.pairings),
        "warnings": list(analysis.warnings),
        "notes": list(analysis.notes),
    }
