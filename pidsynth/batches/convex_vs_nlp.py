"""The convex–concave design against the NLP on the same problems.

For each plant, the problem "maximize the integral gain subject to Ms ≤ M" (one
PI or PID loop, continuous time, a unit load step at the plant input as its
scenario) is solved twice:

* by :func:`pidsynth.synthesis.convex.design.convex_pid_design` (one LP per iteration), and
* by :func:`pidsynth.synthesis.synthesize.synthesize` (the CasADi/IPOPT NLP from
  the classical starts, objective ``max_integral_gain``).

Both designs are then measured by the same independent verifier: Ms on its dense
grid and the IAE of the unit load step (r = 0) from its fine-step simulation.
PID loops use the derivative filter ratio N = 10 in both.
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

from pidsynth.constraints.frequency_domain import SensitivityPeak
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.batches import BatchPlant
from pidsynth.plant.lti import Plant
from pidsynth.problem import (
    LoopConfig,
    Objective,
    ObjectiveKind,
    Problem,
    Scenario,
    ScenarioKind,
    SolverOptions,
    VerificationOptions,
)
from pidsynth.synthesis.classical.ultimate import ultimate_point
from pidsynth.synthesis.convex.design import convex_pid_design
from pidsynth.synthesis.synthesize import synthesize
from pidsynth.verification.robust import verify_gains

__all__ = [
    "ComparisonRow",
    "compare_convex_nlp",
    "comparison_csv",
    "comparison_json",
    "comparison_problem",
    "format_comparison_table",
]

#: classical rules the NLP starts from (its usual process-control set)
NLP_START_RULES = ("amigo", "simc", "imc", "chr-load-0", "zn-step", "zn-ultimate")
FILTER_RATIO = 10.0
#: the verifier's settings for the batch: Ms on 2000 log points with local refinement, the load response
#: at twice the NLP's step (horizon/4000); the defaults (4000 points, 8 times) cost minutes per plant
#: on long dead times and change none of the table's digits that matter (Ms to 1e-4, IAE to ~1e-3)
VERIFICATION_POINTS, VERIFICATION_OVERSAMPLE = 2000, 2
LOAD = "load"


@dataclass(frozen=True)
class ComparisonRow:
    """One plant: the convex design and the NLP, both verified.

    Attributes
    ----------
    plant, structure
        The plant's label and ``"pi"``/``"pid"``.
    convex_gains, convex_iterations, convex_time_s, convex_ms, convex_iae, convex_met
        The convex design: gains, convex programs solved, wall time of the design (s), verified Ms,
        verified IAE of the unit load step, every requirement verified met.
    nlp_gains, nlp_iterations, nlp_solve_s, nlp_wall_s, nlp_ms, nlp_iae, nlp_met, nlp_start
        The NLP: gains, IPOPT iterations over all its solves, IPOPT time (s), wall time of
        ``synthesize`` (starts, solves and verification, s), verified Ms and IAE, met, winning start.
    """

    plant: str
    structure: str
    convex_gains: PIDGains
    convex_iterations: int
    convex_time_s: float
    convex_ms: float
    convex_iae: float
    convex_met: bool
    nlp_gains: PIDGains
    nlp_iterations: int
    nlp_solve_s: float
    nlp_wall_s: float
    nlp_ms: float
    nlp_iae: float
    nlp_met: bool
    nlp_start: str

    @property
    def convex_on_ratio(self) -> bool:
        """The convex PID's filter is ``kd/(kp N)`` within 1 % (where the design could not move it
        there, it kept a filter its Ms holds for, and the two designs are not the same structure)."""
        g = self.convex_gains
        if not g.kd or not g.kp:
            return True
        return abs(g.tf - abs(g.kd / (g.kp * FILTER_RATIO))) <= 0.01 * g.tf

    @property
    def ki_ratio(self) -> float:
        """Convex ki over NLP ki (1: the same optimum)."""
        return self.convex_gains.ki / self.nlp_gains.ki if self.nlp_gains.ki else math.inf

    def as_dict(self) -> dict[str, object]:
        def num(value: float) -> float | None:
            return float(value) if math.isfinite(value) else None

        def gains(g: PIDGains) -> dict[str, float]:
            return {"kp": g.kp, "ki": g.ki, "kd": g.kd, "tf": g.tf}

        return {
            "plant": self.plant,
            "structure": self.structure,
            "ki_ratio": num(self.ki_ratio),
            "convex_filter_on_ratio": self.convex_on_ratio,
            "convex": {
                "gains": gains(self.convex_gains),
                "iterations": self.convex_iterations,
                "time_s": self.convex_time_s,
                "ms": num(self.convex_ms),
                "iae": num(self.convex_iae),
                "met": self.convex_met,
            },
            "nlp": {
                "gains": gains(self.nlp_gains),
                "iterations": self.nlp_iterations,
                "solve_s": self.nlp_solve_s,
                "wall_s": self.nlp_wall_s,
                "ms": num(self.nlp_ms),
                "iae": num(self.nlp_iae),
                "met": self.nlp_met,
                "start": self.nlp_start,
            },
        }


def _verification() -> VerificationOptions:
    return VerificationOptions(frequency_points=VERIFICATION_POINTS, oversample=VERIFICATION_OVERSAMPLE)


def _horizon(plant: Plant) -> float:
    """Twenty-five ultimate periods (or 25 times the lags and dead time without a phase crossover)."""
    try:
        return 25.0 * ultimate_point(plant).tu
    except (NotApplicableError, PlantError, ValueError):
        scale = sum(1.0 / abs(p) for p in plant.poles() if abs(p) > 1e-12) + plant.total_delay()
        return 25.0 * (scale if scale > 0 else 1.0)


def comparison_problem(
    plant: Plant, *, structure: str | Structure = "pi", ms: float = 1.4, name: str = "convex-vs-nlp"
) -> Problem:
    """The shared problem: one loop, max ki, ``SensitivityPeak(ms)``, a unit load step at the input."""
    loop = LoopConfig("loop", 0, 0, Structure(structure), filter_ratio=FILTER_RATIO)
    return Problem(
        plant=plant,
        loops=(loop,),
        scenarios=(Scenario(LOAD, ScenarioKind.LOAD, 1.0, input=0),),
        requirements=(SensitivityPeak(float(ms)),),
        objective=Objective(ObjectiveKind.MAX_INTEGRAL_GAIN),
        horizon=_horizon(plant),
        solver=SolverOptions(start_rules=NLP_START_RULES),
        verification=_verification(),
        name=name,
    )


def _measured(problem: Problem, gains: PIDGains) -> tuple[float, float, bool]:
    """Verified Ms, IAE of the load step and the met flag of one controller."""
    verdict, ev = verify_gains(problem, [gains])
    ms = next((r.measured for r in verdict.requirements if r.name == "ms"), math.nan)
    resp = ev.responses[LOAD]
    iae = float(np.trapezoid(np.abs(resp.y[0]), resp.t)) if verdict.stable else math.inf
    return float(ms), iae, verdict.met


def compare_convex_nlp(
    plants: Sequence[BatchPlant | Plant],
    *,
    structure: str | Structure = "pi",
    ms: float = 1.4,
    progress: Callable[[str], None] | None = None,
) -> tuple[ComparisonRow, ...]:
    """Solve every plant's problem by the convex design and by the NLP, and verify both.

    Parameters
    ----------
    plants
        :class:`~pidsynth.plant.batches.BatchPlant` members (their ``label`` names the row) or plain
        SISO :class:`~pidsynth.plant.lti.Plant` objects (their ``name``).
    structure
        ``"pi"`` or ``"pid"`` (filter ratio N = 10).
    ms
        The sensitivity-peak limit.
    progress
        Optional callable receiving one line per plant.
    """
    struct = Structure(structure)
    say = progress or (lambda _msg: None)
    rows = []
    for k, member in enumerate(plants):
        if isinstance(member, BatchPlant):
            plant, label = member.plant, member.label or member.plant.name
        else:
            plant, label = member, member.name
        problem = comparison_problem(plant, structure=struct, ms=ms, name=label)
        filter_ratio = FILTER_RATIO if struct is Structure.PID else None
        design = convex_pid_design(plant, structure=struct, ms=ms, filter_ratio=filter_ratio)
        c_ms, c_iae, c_met = _measured(problem, design.gains)
        t0 = time.perf_counter()
        result = synthesize(problem)
        wall = time.perf_counter() - t0
        n_gains = result.gains[0]
        n_ms, n_iae, n_met = _measured(problem, n_gains)
        row = ComparisonRow(
            label,
            struct.value,
            design.gains,
            design.iterations,
            design.solve_time_s,
            c_ms,
            c_iae,
            c_met,
            n_gains,
            result.solver.iterations,
            result.solver.solve_time_s,
            wall,
            n_ms,
            n_iae,
            n_met,
            result.solver.start_point,
        )
        rows.append(row)
        say(
            f"[{k + 1}/{len(plants)}] {label}: convex ki {design.gains.ki:.4g} ({design.iterations} it, "
            f"{design.solve_time_s:.2f} s), NLP ki {n_gains.ki:.4g} ({result.solver.iterations} it, {wall:.1f} s)"
        )
    return tuple(rows)


def format_comparison_table(rows: Sequence[ComparisonRow]) -> str:
    """A plain-text table, one plant per line, and a summary line."""
    head = (
        f"{'plant':<13} {'ctrl':<4} {'cvx ki':>9} {'cvx it':>6} {'cvx s':>6} {'cvx Ms':>6} {'cvx IAE':>8} "
        f"{'NLP ki':>9} {'NLP it':>6} {'NLP s':>6} {'wall s':>6} {'NLP Ms':>6} {'NLP IAE':>8} {'ki c/n':>7}  verdict"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        verdict = (
            ", ".join(
                part for part, bad in (("convex NOT MET", not r.convex_met), ("NLP NOT MET", not r.nlp_met)) if bad
            )
            or "both met"
        )
        if not r.convex_on_ratio:
            verdict += f", convex tf {r.convex_gains.tf:.3g} s is not kd/(kp N)"
        lines.append(
            f"{r.plant:<13} {r.structure:<4} {r.convex_gains.ki:9.4g} {r.convex_iterations:6d} {r.convex_time_s:6.2f} "
            f"{r.convex_ms:6.3f} {r.convex_iae:8.4g} {r.nlp_gains.ki:9.4g} {r.nlp_iterations:6d} {r.nlp_solve_s:6.2f} "
            f"{r.nlp_wall_s:6.1f} {r.nlp_ms:6.3f} {r.nlp_iae:8.4g} {r.ki_ratio:7.4f}  {verdict}"
        )
    ratios = [r.ki_ratio for r in rows if math.isfinite(r.ki_ratio)]
    lines.append("")
    if rows:
        lines.append(
            f"{len(rows)} plants: convex meets Ms on {sum(r.convex_met for r in rows)}, NLP on "
            f"{sum(r.nlp_met for r in rows)}; ki convex/NLP median {np.median(ratios):.4f} "
            f"(min {min(ratios):.4f}, max {max(ratios):.4f}); time convex {sum(r.convex_time_s for r in rows):.1f} s, "
            f"NLP {sum(r.nlp_solve_s for r in rows):.1f} s in IPOPT ({sum(r.nlp_wall_s for r in rows):.1f} s wall)"
        )
    return "\n".join(lines) + "\n"


def comparison_csv(rows: Sequence[ComparisonRow]) -> str:
    """The rows as CSV text (a header line, then one line per plant)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(
        [
            "plant",
            "structure",
            "convex_kp",
            "convex_ki",
            "convex_kd",
            "convex_tf",
            "convex_iterations",
            "convex_time_s",
            "convex_ms",
            "convex_iae",
            "convex_met",
            "nlp_kp",
            "nlp_ki",
            "nlp_kd",
            "nlp_tf",
            "nlp_iterations",
            "nlp_solve_s",
            "nlp_wall_s",
            "nlp_ms",
            "nlp_iae",
            "nlp_met",
            "nlp_start",
            "ki_ratio",
        ]
    )
    for r in rows:
        c, n = r.convex_gains, r.nlp_gains
        writer.writerow(
            [
                r.plant,
                r.structure,
                repr(c.kp),
                repr(c.ki),
                repr(c.kd),
                repr(c.tf),
                r.convex_iterations,
                f"{r.convex_time_s:.4f}",
                repr(r.convex_ms),
                repr(r.convex_iae),
                r.convex_met,
                repr(n.kp),
                repr(n.ki),
                repr(n.kd),
                repr(n.tf),
                r.nlp_iterations,
                f"{r.nlp_solve_s:.4f}",
                f"{r.nlp_wall_s:.4f}",
                repr(r.nlp_ms),
                repr(r.nlp_iae),
                r.nlp_met,
                r.nlp_start,
                repr(r.ki_ratio),
            ]
        )
    return buf.getvalue()


def comparison_json(rows: Sequence[ComparisonRow], *, ms: float) -> str:
    """The rows as ``{"schema": 1, "batch": "convex", "ms": ..., "rows": [...]}``."""
    doc = {"schema": 1, "batch": "convex", "ms": ms, "rows": [r.as_dict() for r in rows]}
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"
