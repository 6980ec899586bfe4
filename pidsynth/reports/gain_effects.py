"""How each gain moves the verified metrics: the thesis chapter's Table 4-1, measured on the user's plant.

The table in the thesis chapter on the stage gives the textbook's arrows (raising Kp shortens the rise
time and raises the overshoot, ...). Here every gain of every loop is raised by a step (10 % by
default) around the optimum, the design is re-verified by the independent verifier
(:func:`pidsynth.verification.simulate.evaluate_design`), and each metric is measured by the same
requirement classes the verdict uses, so the numbers are the verifier's, not a rule of thumb. The
other gains, and the derivative filter's time constant, are left as they are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pidsynth.constraints.base import Evaluation, Instance, Requirement
from pidsynth.constraints.frequency_domain import GainMargin, PhaseMargin, SensitivityPeak
from pidsynth.constraints.time_domain import Overshoot, RiseTime, SettlingTime, SteadyStateError
from pidsynth.controller.gains import PIDGains
from pidsynth.problem import Problem, ScenarioKind
from pidsynth.reports.formatting import format_number
from pidsynth.verification.simulate import evaluate_design

__all__ = ["METRICS", "GainEffect", "MetricChange", "gain_effects", "gain_effects_context", "loop_metrics"]

#: the metrics of the table, each measured by its requirement class (the limits are not used)
METRICS: tuple[tuple[str, Requirement], ...] = (
    ("rise time", RiseTime(limit=math.inf)),
    ("overshoot", Overshoot(limit=math.inf)),
    ("settling time (2 %)", SettlingTime(limit=math.inf, band=0.02)),
    ("steady-state error", SteadyStateError(limit=math.inf)),
    ("gain margin", GainMargin(limit=1.0)),
    ("phase margin", PhaseMargin(limit=0.0)),
    ("Ms", SensitivityPeak(limit=math.inf)),
)
#: a change smaller than this (relative) is shown as "no change"
_SMALL = 0.005


@dataclass(frozen=True)
class MetricChange:
    """One metric of one loop before and after a gain step (display units)."""

    name: str
    unit: str
    before: float
    after: float

    @property
    def relative(self) -> float:
        """``after / before - 1`` (NaN where it is undefined)."""
        if not (math.isfinite(self.before) and math.isfinite(self.after)) or self.before == 0:
            return math.nan
        return self.after / self.before - 1.0


@dataclass(frozen=True)
class GainEffect:
    """The metrics of one loop when one of its gains is raised by ``step``."""

    loop: str
    gain: str
    step: float
    changes: tuple[MetricChange, ...]


def _instances(problem: Problem, loop: int) -> dict[str, Instance]:
    """Where each metric of ``loop`` is measured: its first reference step, and its own loop gain."""
    reference = next(
        (sc.name for sc in problem.scenarios if sc.kind is ScenarioKind.REFERENCE and sc.loop == loop), None
    )
    out = {}
    for name, requirement in METRICS:
        if isinstance(requirement, (GainMargin, PhaseMargin, SensitivityPeak)):
            out[name] = Instance(loop, None)
        elif reference is not None:
            out[name] = Instance(loop, reference)
    return out


def loop_metrics(problem: Problem, ev: Evaluation, loop: int) -> dict[str, float]:
    """The :data:`METRICS` of one loop on a verified evaluation, in display units (by metric name).

    Time-domain metrics are measured on the loop's first reference step and left out when it has
    none; the margins and Ms on its loop gain with the other loops closed.
    """
    values = {}
    for name, requirement in METRICS:
        inst = _instances(problem, loop).get(name)
        if inst is None:
            continue
        with np.errstate(all="ignore"):
            value = requirement.to_display(requirement.measure(ev, inst).value)
        values[name] = math.nan if value is None else float(value)
    return values


def gain_effects(
    problem: Problem, gains: tuple[PIDGains, ...], evaluation: Evaluation, *, step: float = 0.10
) -> tuple[GainEffect, ...]:
    """Each loop's metrics when each of its non-zero gains (kp, ki, kd) is raised by ``step``.

    Parameters
    ----------
    problem
        The problem the design was verified on.
    gains
        The design, one :class:`PIDGains` per loop.
    evaluation
        The design's verified evaluation (the "before" values).
    step
        The relative raise of each gain (0.10: +10 %).

    Returns
    -------
    tuple of GainEffect
        Loop by loop, gain by gain; metrics that do not apply (no reference step on the loop) are left out.
    """
    out = []
    for i, lp in enumerate(problem.loops):
        before = loop_metrics(problem, evaluation, i)
        for name in ("kp", "ki", "kd"):
            value = getattr(gains[i], name)
            if value == 0:
                continue
            changed = list(gains)
            changed[i] = replace(gains[i], **{name: value * (1.0 + step)})
            try:
                with np.errstate(all="ignore"):
                    after = loop_metrics(problem, evaluate_design(problem, changed), i)
            except (ValueError, RuntimeError, np.linalg.LinAlgError):
                after = dict.fromkeys(before, math.nan)
            units = {n: r.unit for n, r in METRICS}
            changes = tuple(MetricChange(n, units[n], before[n], after.get(n, math.nan)) for n in before)
            out.append(GainEffect(lp.name, name, step, changes))
    return tuple(out)


def _cell(change: MetricChange) -> dict[str, str]:
    rel = change.relative
    if math.isnan(rel):
        if change.after == change.before or (math.isinf(change.after) and math.isinf(change.before)):
            return {"arrow": "=", "text": format_number(change.after, 4), "kind": "same"}
        arrow = "↑" if change.after > change.before else "↓" if change.after < change.before else "?"
        return {"arrow": arrow, "text": format_number(change.after, 4), "kind": "up" if arrow == "↑" else "down"}
    if abs(rel) < _SMALL:
        return {"arrow": "≈", "text": format_number(change.after, 4), "kind": "same"}
    arrow = "↑" if rel > 0 else "↓"
    return {
        "arrow": arrow,
        "text": f"{format_number(change.after, 4)} ({rel * 100:+.1f} %)",
        "kind": "up" if rel > 0 else "down",
    }


def gain_effects_context(effects: tuple[GainEffect, ...]) -> dict[str, Any] | None:
    """The template's view: one table per loop, rows the gains, columns the metrics (None if empty)."""
    if not effects:
        return None
    loops: dict[str, dict[str, Any]] = {}
    for effect in effects:
        entry = loops.setdefault(
            effect.loop,
            {
                "name": effect.loop,
                "metrics": [f"{c.name} [{c.unit}]" if c.unit else c.name for c in effect.changes],
                "before": [format_number(c.before, 4) for c in effect.changes],
                "rows": [],
            },
        )
        entry["rows"].append({"gain": effect.gain, "cells": [_cell(c) for c in effect.changes]})
    return {"step": format_number(effects[0].step * 100, 3), "loops": list(loops.values())}
