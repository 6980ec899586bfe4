"""Requirements: one definition shared by the NLP, the verifier, reports and tests.

Each requirement class holds its limit and knows

* :meth:`Requirement.instances` — the (loop, scenario) pairs it applies to;
* :meth:`Requirement.measure` — the numeric value from an :class:`Evaluation`
  (dense, fine-step data for verification; the NLP's own samples for the
  solver's claim);
* :meth:`Requirement.violation` — how far the measured value is beyond the
  limit (> 0 violated, <= 0 met with that margin), in the requirement's unit;
* :meth:`Requirement.constraints` — the smooth, pointwise symbolic form for the
  NLP (every entry must be <= 0; no max() inside the NLP);
* :meth:`Requirement.claim` — the solver's claim from the NLP's own evaluation.

The requirement types themselves are in :mod:`~pidsynth.constraints.time_domain`,
:mod:`~pidsynth.constraints.frequency_domain`, :mod:`~pidsynth.constraints.mimo` and
:mod:`~pidsynth.constraints.log_modulus`; :mod:`~pidsynth.constraints.registry` names them all.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from pidsynth.problem import Problem, Scenario, ScenarioKind

__all__ = [
    "BACKOFF",
    "BACKOFF_FREQUENCY",
    "CROSSOVER_BAND",
    "CROSSOVER_FADE",
    "Evaluation",
    "Instance",
    "Measurement",
    "Requirement",
    "RequirementResult",
    "Response",
    "evaluate_requirements",
]

#: Time-domain limits are tightened by this fraction in the NLP: it sees the
#: samples only, the verifier also the intersample response (and the report
#: shows both), so a constraint active at the samples still holds in between.
BACKOFF = 0.02
#: Frequency-domain disks are widened by this fraction: the NLP sees its grid,
#: the verifier a dense grid with refinement between its points.
BACKOFF_FREQUENCY = 1e-3
#: Phase-margin rows hold the phase condition in full where CROSSOVER_BAND[0] <= |L| <= CROSSOVER_BAND[1],
#: around the gain crossover (the condition is exact at |L| = 1). The band reaches below 1 so that the
#: grid point just past the crossover is in it however far |L| falls between two grid points (up to
#: 10 %); further below 1 the condition would be stricter than the phase margin itself.
CROSSOVER_BAND = (0.9, 1.3)
#: ... and fade out over these widths below and above it (no restriction beyond |L| <= 0.7 or >= 1.8).
CROSSOVER_FADE = (0.2, 0.5)


# ---------------------------------------------------------------------- evaluation data
@dataclass(frozen=True)
class Response:
    """One scenario's closed-loop response.

    ``y`` has shape (outputs, N) in output units, ``u`` (inputs, N) the
    controller outputs (actuator commands), ``target`` the reference per output.
    """

    scenario: Scenario
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    target: np.ndarray


@dataclass(frozen=True)
class Evaluation:
    """Everything a requirement may measure, for one set of gains.

    Attributes
    ----------
    responses
        Scenario name -> :class:`Response`.
    omega
        Frequency grid (rad/s) of ``sensitivity``.
    sensitivity
        ``S_ii`` of each loop with the other loops closed, shape (loops, len(omega)).
    loop_gain
        Optional callable ``(loop, omega) -> L_i(j omega)`` for exact margin
        refinement; ``None`` means measure on the grid only.
    loop_gain_grid
        ``L_i`` on ``omega`` (loops x len(omega)) when it was evaluated (the
        margin refinement starts from it), else None.
    loop_gains_at
        Optional callable ``omega -> L`` of every loop (loops x len(omega)):
        the margin refinements of all loops then share their evaluations.
    poles
        Closed-loop poles of the full MIMO loop (z-plane if ``dt`` else s-plane).
    dt
        Sample time of the poles (None: continuous).
    mimo
        Optional callable ``omega -> (G_l, C)``: the paired plant ``G_l[i, j] = G[out_i, in_j]``
        (loops x loops x len(omega)) and the controllers ``C_i`` (loops x len(omega)) as the loop
        sees them (sampled: exact ZOH), for MIMO requirements; ``None`` when not available.
    """

    problem: Problem
    responses: dict[str, Response]
    omega: np.ndarray
    sensitivity: np.ndarray
    loop_gain: Callable[[int, np.ndarray], np.ndarray] | None = None
    poles: np.ndarray | None = None
    dt: float | None = None
    mimo: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None
    loop_gain_grid: np.ndarray | None = None
    loop_gains_at: Callable[[np.ndarray], np.ndarray] | None = None
    cache: dict = field(default_factory=dict, repr=False, compare=False)


@dataclass(frozen=True)
class Measurement:
    """A measured value with a short explanation (which output, which time).

    ``frequency`` is where a frequency-domain value was found (rad/s), when the
    requirement knows it: synthesis adds grid points there when the dense grid
    finds a violation that the NLP's grid missed.
    """

    value: float
    detail: str = ""
    frequency: float | None = None


@dataclass(frozen=True)
class Instance:
    """Where a requirement applies: a loop (or None for all) and a scenario (or None)."""

    loop: int | None
    scenario: str | None

    def loop_index(self) -> int:
        """The loop of a per-loop instance; ValueError for an instance of the whole loop (``loop`` None)."""
        if self.loop is None:
            raise ValueError("this requirement instance applies to the whole closed loop, not to one loop")
        return self.loop

    def scenario_name(self) -> str:
        """The scenario of a time-domain instance; ValueError for an instance without one (``scenario`` None)."""
        if self.scenario is None:
            raise ValueError("this requirement instance is not measured on a scenario")
        return self.scenario


# ---------------------------------------------------------------------- base class
@dataclass(frozen=True)
class Requirement(ABC):
    """A limit on one property of the closed loop.

    Parameters
    ----------
    limit
        In the requirement's SI unit (fractions for percentages, rad for angles).
    loops
        Loop indices it applies to (None: all loops).
    scenarios
        Scenario names it applies to (None: the natural ones).
    hard
        Hard constraint (True) or weighted soft term.
    weight
        Weight of the soft term.
    """

    limit: float
    loops: tuple[int, ...] | None = None
    scenarios: tuple[str, ...] | None = None
    hard: bool = True
    weight: float = 1.0

    kind: ClassVar[str] = ""
    unit: ClassVar[str] = ""
    display_scale: ClassVar[float] = 1.0  # SI -> display unit
    upper: ClassVar[bool] = True  # measured <= limit (True) or measured >= limit
    needs_mimo: ClassVar[bool] = False  # measured from Evaluation.mimo (the NLP's claim has none)
    relaxable: ClassVar[bool] = False  # has relaxed_constraints: the compromise may move its limit

    def __post_init__(self) -> None:
        if not isinstance(self.limit, (int, float)) or math.isnan(self.limit):
            raise ValueError(f"{self.kind}: the limit must be a number, found {self.limit!r}")

    # -- where it applies
    def loop_indices(self, problem: Problem) -> tuple[int, ...]:
        return self.loops if self.loops is not None else tuple(range(len(problem.loops)))

    def _scenario_ok(self, sc: Scenario) -> bool:
        return self.scenarios is None or sc.name in self.scenarios

    def instances(self, problem: Problem) -> list[Instance]:
        """Reference scenarios of each loop (time-domain default)."""
        out = []
        for i in self.loop_indices(problem):
            for sc in problem.scenarios:
                if sc.kind is ScenarioKind.REFERENCE and sc.loop == i and self._scenario_ok(sc):
                    out.append(Instance(i, sc.name))
        return out

    # -- numbers
    @abstractmethod
    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """The measured value (SI) at an instance."""

    def violation(self, measured: float) -> float:
        """> 0: violated by that much; <= 0: met with that margin (SI units)."""
        if math.isnan(measured):
            return math.inf
        return measured - self.limit if self.upper else self.limit - measured

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """Symbolic entries that must all be <= 0 (CasADi SX column); None if verified only."""
        return None

    def relaxed_constraints(self, sym: Any, inst: Instance, limit: Any) -> Any:
        """The rows of :meth:`constraints` with ``limit`` (a CasADi expression) in place of :attr:`limit`.

        The compromise of an infeasible spec makes the limit of such a
        requirement a decision variable (:attr:`relaxable`) and minimizes how
        far it moves, in the requirement's own unit. At ``limit == self.limit``
        the rows are those of :meth:`constraints`; every row is non-increasing
        in a looser limit. None: the requirement has no such form (its rows
        take a slack in their own units instead).
        """
        return None

    def relaxation_scale(self, problem: Problem) -> float:
        """The unit a relaxed limit's move is counted in: the limit itself, or a floor where it is near zero (SI).

        So that a settling time 1 ms late and an overshoot 1 % point over
        compare as fractions of what was asked (times :attr:`weight`).
        """
        return max(abs(self.limit), self.relaxation_floor(problem))

    def relaxation_floor(self, problem: Problem) -> float:
        """The smallest :meth:`relaxation_scale` (SI); 1 unit unless a requirement knows better."""
        return 1.0

    def relaxation_bound(self, problem: Problem) -> float:
        """The loosest limit the compromise may move to (SI)."""
        return abs(self.limit) * 100.0 + self.relaxation_floor(problem)

    def claim(self, claimed: Evaluation, inst: Instance) -> float | None:
        """The solver's claim: the value measured on the NLP's own evaluation (None where it has none)."""
        if self.needs_mimo and claimed.mimo is None:
            return None
        return self.measure(claimed, inst).value

    # -- display
    def to_display(self, value: float | None) -> float | None:
        if value is None:
            return None
        return value * self.display_scale

    @property
    def label(self) -> str:
        return self.kind

    def describe_limit(self) -> str:
        op = "<=" if self.upper else ">="
        return f"{op} {self.to_display(self.limit):.4g} {self.unit}".strip()

    def describe_miss(self, measured: float) -> str:
        """By how much a measured value misses the limit, in the display unit (``""`` if it is met).

        E.g. ``misses by 2.3 ms``, ``by 1.5 % points``; ``never reaches it``
        for an infinite value (a response that does not settle).
        """
        excess = self.violation(measured)
        if not excess > 0:
            return ""
        if not math.isfinite(excess):
            return "misses it by more than the horizon shows (not reached within it)"
        return f"misses it by {_display_amount(excess, self.unit, self.display_scale)}"


def _display_amount(amount: float, unit: str, scale: float) -> str:
    """A difference of two values in a display unit: seconds below 1 s in ms or us, percentages in % points."""
    if unit == "s" and scale == 1.0 and amount < 1.0:
        return f"{amount * 1e3:.3g} ms" if amount >= 1e-3 else f"{amount * 1e6:.3g} us"
    if unit == "%":
        return f"{amount * scale:.3g} % points"
    return f"{amount * scale:.4g} {unit}".strip()


@dataclass(frozen=True)
class RequirementResult:
    """One requirement at one instance: limit, verified value, claim, verdict."""

    requirement: Requirement = field(repr=False)
    name: str
    loop: str | None
    scenario: str | None
    limit: float
    measured: float
    claimed: float | None
    met: bool
    margin: float
    detail: str = ""
    hard: bool = True
    frequency: float | None = None


def evaluate_requirements(
    requirements: tuple[Requirement, ...] | list[Requirement],
    verified: Evaluation,
    claimed: Evaluation | None = None,
    *,
    tolerance: float = 1e-9,
) -> list[RequirementResult]:
    """Measure every requirement at every instance.

    ``tolerance`` is relative to the limit (numerical noise at an active constraint).
    """
    problem = verified.problem
    results = []
    for req in requirements:
        for inst in req.instances(problem):
            m = req.measure(verified, inst)
            claim = req.claim(claimed, inst) if claimed is not None else None
            v = req.violation(m.value)
            tol = tolerance * max(1.0, abs(req.limit))
            results.append(
                RequirementResult(
                    requirement=req,
                    name=req.kind,
                    loop=problem.loops[inst.loop].name if inst.loop is not None else None,
                    scenario=inst.scenario,
                    limit=req.limit,
                    measured=m.value,
                    claimed=claim,
                    met=bool(v <= tol),
                    margin=-v,
                    detail=m.detail,
                    hard=req.hard,
                    frequency=m.frequency,
                )
            )
    return results
