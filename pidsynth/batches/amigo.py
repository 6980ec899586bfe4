"""The AMIGO batch: the minimum-IAE load-disturbance design against the AMIGO rule on the test batch.

For every plant of :func:`pidsynth.plant.batches.amigo_test_batch` it runs
:func:`pidsynth.synthesis.load_disturbance.tune_load_disturbance` (minimize the
IAE of a unit load step at the plant input subject to Ms ≤ M) and evaluates the
AMIGO rule's controller with the same verifier on the same problem (same
horizon, same derivative filter). AMIGO is an approximation fitted to the
batch: its Ms may exceed the limit. Where AMIGO meets Ms ≤ M the optimum must
be no worse (IAE within a small tolerance); where it does not, both are reported
and the table says so.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.plant.batches import BatchPlant, amigo_test_batch
from pidsynth.plant.lti import Plant
from pidsynth.problem import Problem
from pidsynth.synthesis.classical.rules import tune
from pidsynth.synthesis.load_disturbance import (
    amigo_integrating,
    load_disturbance_problem,
    tune_load_disturbance,
)
from pidsynth.verification.robust import verify_gains

__all__ = ["AmigoRow", "amigo_gains", "format_amigo_table", "rows_csv", "rows_json", "run_amigo_batch"]

#: relative IAE tolerance of "the optimum is no worse than AMIGO"
IAE_TOLERANCE = 0.01


@dataclass(frozen=True)
class AmigoRow:
    """One plant of the batch: the optimum and AMIGO, both verified.

    Attributes
    ----------
    plant
        The batch member's label, e.g. ``"G1 T=0.1"``.
    family
        ``"G1"`` … ``"G9"``.
    structure
        ``"pi"`` or ``"pid"``.
    gains, iae, ms, met
        The optimum: gains, verified IAE, Ms, every requirement met.
    amigo_gains, amigo_iae, amigo_ms
        The AMIGO controller and its verified IAE and Ms.
    amigo_meets_ms
        AMIGO's verified Ms is within the limit.
    no_worse
        Where AMIGO meets Ms: the optimum's IAE ≤ AMIGO's (1 + tolerance); None where it does not.
    solve_time_s
        Wall time of the optimum's design (verification included).
    start
        The start of the winning local search.
    amigo_model
        The model AMIGO used (FOPDT ``K, T, L`` or integrating ``Kv, L``).
    """

    plant: str
    family: str
    structure: str
    gains: PIDGains
    iae: float
    ms: float
    met: bool
    amigo_gains: PIDGains
    amigo_iae: float
    amigo_ms: float
    amigo_meets_ms: bool
    no_worse: bool | None
    solve_time_s: float
    start: str
    amigo_model: str

    def as_dict(self) -> dict[str, object]:
        """A JSON-friendly mapping (gains as ``{kp, ki, kd, tf}``)."""

        def gains(g: PIDGains) -> dict[str, float]:
            return {"kp": g.kp, "ki": g.ki, "kd": g.kd, "tf": g.tf}

        return {
            "plant": self.plant,
            "family": self.family,
            "structure": self.structure,
            "gains": gains(self.gains),
            "iae": _finite(self.iae),
            "ms": _finite(self.ms),
            "met": self.met,
            "amigo": {
                "gains": gains(self.amigo_gains),
                "iae": _finite(self.amigo_iae),
                "ms": _finite(self.amigo_ms),
                "meets_ms": self.amigo_meets_ms,
                "model": self.amigo_model,
            },
            "no_worse_than_amigo": self.no_worse,
            "solve_time_s": self.solve_time_s,
            "start": self.start,
        }


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def amigo_gains(
    plant: Plant,
    structure: str | Structure,
    *,
    filter_ratio: float | None = None,
    filter_time_constant: float | None = None,
) -> tuple[PIDGains, str]:
    """The AMIGO controller of a batch plant and the model it used.

    Stable plants: the rule ``amigo`` of :mod:`pidsynth.synthesis.classical.rules` on the FOPDT model it
    identifies. Integrating plants (no FOPDT model): the integrating form of the AMIGO rules,
    PI ``kp = 0.35/(Kv L)``, ``Ti = 13.4 L``; PID ``kp = 0.45/(Kv L)``, ``Ti = 8 L``, ``Td = 0.5 L``
    (Åström and Hägglund 2004, J. Process Control 14, 635–650; these are the limits of the FOPDT
    formulas for ``T → ∞`` with ``K/T = Kv``), with ``Kv`` and ``L`` from the ramp asymptote.
    """
    structure = Structure(structure)
    ratio = filter_ratio if filter_ratio is not None else 10.0
    poles = plant.poles()
    if np.any(np.abs(poles) < 1e-12):
        gains, kv, lag = amigo_integrating(plant, structure, filter_ratio=ratio)
        model = f"integrating Kv={kv:.4g}, L={lag:.4g}"
    else:
        result = tune(plant, "amigo", structure=structure, filter_ratio=ratio)
        gains = result.gains
        m = result.model
        model = f"FOPDT K={m['K']:.4g}, T={m['T']:.4g}, L={m['L']:.4g}"
    if structure is Structure.PID:
        tf = filter_time_constant if filter_time_constant is not None else (gains.kd / (gains.kp * ratio))
        gains = PIDGains(gains.kp, gains.ki, gains.kd, tf)
    else:
        gains = PIDGains(gains.kp, gains.ki)
    return gains, model


def _evaluate_amigo(problem: Problem, gains: PIDGains) -> tuple[float, float]:
    verdict, _ = verify_gains(problem, [gains])
    ms = next((r.measured for r in verdict.requirements if r.name == "ms"), math.nan)
    return verdict.objective, ms


def run_amigo_batch(
    *,
    structure: str = "pi",
    ms: float = 1.4,
    subset: bool = False,
    plants: Sequence[BatchPlant] | None = None,
    grid: int = 9,
    progress: Callable[[str], None] | None = None,
) -> tuple[AmigoRow, ...]:
    """Run the optimum and AMIGO on the batch (or its subset, or the given ``plants``).

    Parameters
    ----------
    structure
        ``"pi"`` or ``"pid"`` (PID: derivative filter ratio N = 10 for both).
    ms
        The sensitivity-peak limit.
    subset
        The representative subset of :func:`amigo_test_batch`.
    plants
        An explicit list of batch members (overrides ``subset``).
    grid
        Points per gain axis of the log grid of starts.
    progress
        Optional callable receiving one line per plant.
    """
    say = progress or (lambda _msg: None)
    members = tuple(plants) if plants is not None else amigo_test_batch(subset=subset)
    rows = []
    for k, member in enumerate(members):
        t0 = time.perf_counter()
        problem = load_disturbance_problem(member.plant, structure=structure, ms=ms, name=member.label)
        design = tune_load_disturbance(problem, grid=grid, baselines=())
        elapsed = time.perf_counter() - t0
        loop = design.result.problem.loops[0]
        a_gains, a_model = amigo_gains(member.plant, structure, filter_ratio=loop.filter_ratio)
        a_iae, a_ms = _evaluate_amigo(design.result.problem, a_gains)
        meets = bool(math.isfinite(a_ms) and a_ms <= ms * (1 + 1e-6) and math.isfinite(a_iae))
        no_worse = bool(design.iae <= a_iae * (1 + IAE_TOLERANCE)) if meets else None
        rows.append(
            AmigoRow(
                member.label,
                member.family,
                Structure(structure).value,
                design.gains,
                design.iae,
                design.ms,
                design.met,
                a_gains,
                a_iae,
                a_ms,
                meets,
                no_worse,
                elapsed,
                design.start,
                a_model,
            )
        )
        say(
            f"[{k + 1}/{len(members)}] {member.label}: IAE {design.iae:.4g} (Ms {design.ms:.3f}), "
            f"AMIGO {a_iae:.4g} (Ms {a_ms:.3f}), {elapsed:.1f} s"
        )
    return tuple(rows)


def format_amigo_table(rows: Sequence[AmigoRow]) -> str:
    """A plain-text table, one plant per line, and a summary line.

    The last column says how the optimum compares: ``ok`` (no worse than AMIGO, which meets Ms),
    ``WORSE`` (should not happen), or ``AMIGO Ms>M`` where AMIGO violates the limit
    (both reported, not comparable).
    """
    head = (
        f"{'plant':<13} {'ctrl':<4} {'kp':>9} {'ki':>9} {'kd':>9} {'IAE':>9} {'Ms':>6} "
        f"{'AMIGO kp':>9} {'AMIGO ki':>9} {'AMIGO kd':>9} {'AMIGO IAE':>9} {'AMIGO Ms':>8} {'time s':>7}  verdict"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        if r.amigo_meets_ms:
            verdict = "ok" if r.no_worse else "WORSE"
        else:
            verdict = "AMIGO Ms>limit"
        if not r.met:
            verdict += ", optimum NOT MET"
        lines.append(
            f"{r.plant:<13} {r.structure:<4} {r.gains.kp:9.4g} {r.gains.ki:9.4g} {r.gains.kd:9.4g} {r.iae:9.4g} "
            f"{r.ms:6.3f} {r.amigo_gains.kp:9.4g} {r.amigo_gains.ki:9.4g} {r.amigo_gains.kd:9.4g} "
            f"{r.amigo_iae:9.4g} {r.amigo_ms:8.3f} {r.solve_time_s:7.1f}  {verdict}"
        )
    met = sum(r.met for r in rows)
    comparable = [r for r in rows if r.amigo_meets_ms]
    better = [r for r in comparable if r.no_worse]
    ratios = [r.iae / r.amigo_iae for r in comparable if r.amigo_iae > 0]
    lines.append("")
    lines.append(
        f"{len(rows)} plants: optimum meets Ms on {met}; AMIGO meets Ms on {len(comparable)}, "
        f"the optimum is no worse on {len(better)} of those"
        + (f" (IAE ratio optimum/AMIGO median {np.median(ratios):.3f}, min {min(ratios):.3f})" if ratios else "")
        + f"; AMIGO exceeds Ms on {len(rows) - len(comparable)}; total time {sum(r.solve_time_s for r in rows):.1f} s"
    )
    return "\n".join(lines) + "\n"


def rows_csv(rows: Sequence[AmigoRow]) -> str:
    """The rows as CSV text (a header line, then one line per plant)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(
        [
            "plant",
            "family",
            "structure",
            "kp",
            "ki",
            "kd",
            "tf",
            "iae",
            "ms",
            "met",
            "amigo_kp",
            "amigo_ki",
            "amigo_kd",
            "amigo_tf",
            "amigo_iae",
            "amigo_ms",
            "amigo_meets_ms",
            "no_worse_than_amigo",
            "solve_time_s",
            "start",
            "amigo_model",
        ]
    )
    for r in rows:
        writer.writerow(
            [
                r.plant,
                r.family,
                r.structure,
                repr(r.gains.kp),
                repr(r.gains.ki),
                repr(r.gains.kd),
                repr(r.gains.tf),
                repr(r.iae),
                repr(r.ms),
                r.met,
                repr(r.amigo_gains.kp),
                repr(r.amigo_gains.ki),
                repr(r.amigo_gains.kd),
                repr(r.amigo_gains.tf),
                repr(r.amigo_iae),
                repr(r.amigo_ms),
                r.amigo_meets_ms,
                "" if r.no_worse is None else r.no_worse,
                f"{r.solve_time_s:.3f}",
                r.start,
                r.amigo_model,
            ]
        )
    return buf.getvalue()


def rows_json(rows: Sequence[AmigoRow], *, ms: float) -> str:
    """The rows as a JSON document ``{"schema": 1, "batch": "amigo", "ms": ..., "rows": [...]}``."""
    doc = {"schema": 1, "batch": "amigo", "ms": ms, "tolerance": IAE_TOLERANCE, "rows": [r.as_dict() for r in rows]}
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"
