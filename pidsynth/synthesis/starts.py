"""Starting points for the NLP: the classical rules, and an analytic fallback.

Every applicable rule is applied per loop to that loop's diagonal channel
``output_i <- input_i`` (the coupling is left to the optimizer). For a
sampled-data design the channel gets the ZOH's equivalent dead time ``dt/2``
so that ultimate-gain rules see the phase lag of sampling.

Where no rule applies to a loop (a lightly damped mass–spring–damper axis has
no finite ultimate gain and an oscillatory step that FOPDT fits poorly), the
documented fallback is **pole placement** on a second-order model of the
channel (:func:`pole_placement_gains`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.lti import Plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario, ScenarioKind
from pidsynth.synthesis.classical.blt import blt_tuning
from pidsynth.synthesis.classical.rules import rule_ids, tune
from pidsynth.verification.simulate import (
    closed_loop_poles,
    controller_responses,
    plant_response,
    verification_grid,
)

POLE_PLACEMENT = "pole-placement"
#: Luyben's biggest-log-modulus tuning: one rule for all loops together (two loops or more)
BLT = "blt"
#: rules that tune the loops together rather than one at a time
MULTILOOP_RULES = (BLT,)
#: rules that need extra design targets and are not used as automatic starts
_TARGETED_RULES = ("rootlocus",)
#: the sensitivity peak a pole-placement start may have on its own channel (see pole_placement_gains)
PLACEMENT_MS = 2.0


@dataclass(frozen=True)
class StartPoint:
    """Gains for every loop from one method.

    Attributes
    ----------
    name
        The rule id (or ``"pole-placement"``).
    gains
        One :class:`PIDGains` per loop, cut to the loop's structure.
    notes
        Per-loop remarks, e.g. where a loop fell back to pole placement.
    source
        Citation of the rule.
    """

    name: str
    gains: tuple[PIDGains, ...]
    notes: tuple[str, ...] = ()
    source: str = ""
    variant: str | None = None


def loop_channel(problem: Problem, loop: LoopConfig) -> Plant:
    """The diagonal channel of a loop, with the ZOH's dt/2 dead time when sampled."""
    channel = problem.plant.subsystem(loop.output, loop.input)
    if problem.dt is not None:
        channel = channel.with_delay(input_delay=problem.dt / 2)
    return channel


def _second_order_model(channel: Plant) -> tuple[float, float, float]:
    """(b0, a1, a0) of ``b0 / (s^2 + a1 s + a0)`` matching the channel's two slowest poles and DC gain."""
    poles = channel.poles()
    if poles.size == 0:
        raise PlantError("the channel has no dynamics")
    order = np.argsort(np.abs(poles))
    if poles.size == 1:
        p1 = poles[order[0]]
        # first-order: treat as s^2 + a1 s + a0 with a far pole
        p2 = 10 * (p1 if p1 != 0 else -1.0)
        dominant = np.array([p1, p2])
    else:
        dominant = poles[order[:2]]
        if abs(dominant[0].imag) > 0 and abs(dominant[1] - np.conj(dominant[0])) > 1e-9 * abs(dominant[0]):
            dominant = np.array([dominant[0], np.conj(dominant[0])])
    den = np.real(np.poly(dominant))
    a1, a0 = float(den[1]), float(den[2])
    dc = channel.dc_gain()[0, 0]
    if np.isfinite(dc) and a0 != 0:
        b0 = float(dc * a0)
    else:
        # integrating: match the high-frequency asymptote |G| ~ b0 / w^2 at a mid frequency
        w = 10 * max(abs(p) for p in dominant if abs(p) > 0) if np.any(np.abs(dominant) > 0) else 1.0
        g = channel.frequency_response([w])[0, 0, 0]
        b0 = float(abs(g) * abs(-(w**2) + 1j * a1 * w + a0)) * (1.0 if g.real * -1 >= 0 else -1.0)
    return b0, a1, a0


def pole_placement_gains(problem: Problem, loop: LoopConfig) -> tuple[PIDGains, str]:
    """Analytic PID start by pole placement on a second-order model of the channel.

    With ``G = b0/(s^2 + a1 s + a0)`` and the ideal PID, the closed loop is
    ``s^3 + (a1 + b0 kd) s^2 + (a0 + b0 kp) s + b0 ki``; it is placed at
    ``(s + w)(s^2 + 2 zeta w s + w^2)`` with ``zeta = 0.7``. The bandwidth ``w``
    is three times the channel's natural frequency, capped at a twentieth of
    the sampling frequency and at ``0.5/L`` for a dead time ``L``.

    The model leaves out the channel's faster dynamics (lags, delays, the
    ZOH), so the placed poles can be far from the real ones. The loop is
    therefore judged on the full channel, the other loops open: its closed
    loop (the exported recurrence on the ZOH plant) must be stable, and its
    sensitivity peak (the ZOH as a ``dt/2`` delay) at most ``PLACEMENT_MS``.
    Otherwise ``w`` is lowered by factors of 0.8, down to ``10/horizon``; the
    first ``w`` that passes is used, else the stable one with the lowest
    peak, else the first. The note says which.
    """
    channel = problem.plant.subsystem(loop.output, loop.input)
    b0, a1, a0 = _second_order_model(channel)
    wn = math.sqrt(abs(a0)) if a0 else abs(a1) or 1.0
    w = 3.0 * wn
    caps = []
    if problem.dt is not None:
        caps.append(2 * math.pi / problem.dt / 20)
    delay = channel.input_delay[0]
    if delay > 0:
        caps.append(0.5 / delay)
    caps.append(200.0 / problem.horizon)  # settle well inside the horizon
    w = min([w, *caps]) if caps else w
    floor = 10.0 / problem.horizon
    placed = max(w, floor)
    bandwidths = [placed]
    while bandwidths[-1] * 0.8 >= floor:
        bandwidths.append(bandwidths[-1] * 0.8)
    judge = _ChannelLoop(problem, loop, math.pi / problem.dt if problem.dt is not None else 1e3 * placed)
    tried = []  # (w, gains, stable, ms)
    for w in bandwidths:
        gains = _placed_gains(loop, b0, a1, a0, w)
        stable, ms = judge(gains)
        tried.append((w, gains, stable, ms))
        if stable and ms <= PLACEMENT_MS:
            break
    passed = [t for t in tried if t[2] and t[3] <= PLACEMENT_MS]
    stable_tries = [t for t in tried if t[2]]
    w, gains, stable, ms = (
        passed[0] if passed else (min(stable_tries, key=lambda t: t[3]) if stable_tries else tried[0])
    )
    note = f"pole placement at {w:.4g} rad/s (zeta 0.7) on a second-order model"
    if passed and w < placed:
        note += f", lowered from {placed:.4g} rad/s for Ms <= {PLACEMENT_MS:g} on the full channel"
    elif not passed and stable:
        note += (
            f" (from {placed:.4g} rad/s down to {floor:.4g}, none reached Ms <= {PLACEMENT_MS:g} on the full channel; "
            f"this one has the lowest, {ms:.3g})"
        )
    elif not passed:
        note += (
            " (the loop on the full channel is unstable at every bandwidth"
            f" from {placed:.4g} down to {floor:.4g} rad/s)"
        )
    return gains, note


class _ChannelLoop:
    """Stability and sensitivity peak of one loop on its own diagonal channel, the other loops open."""

    def __init__(self, problem: Problem, loop: LoopConfig, top: float) -> None:
        channel = problem.plant.subsystem(loop.output, loop.input)
        self.problem = Problem(
            plant=channel,
            loops=(replace(loop, output=0, input=0),),
            scenarios=(Scenario("step", ScenarioKind.REFERENCE, 1.0, loop=0),),
            requirements=(),
            objective=Objective(),
            horizon=problem.horizon,
            dt=problem.dt,
            method=problem.method,
            prewarp=problem.prewarp,
        )
        full = loop_channel(problem, loop)
        self.omega = np.logspace(math.log10(1.0 / problem.horizon), math.log10(top), 800)
        self.response = full.frequency_response(self.omega)[0, 0]

    def __call__(self, gains: PIDGains) -> tuple[bool, float]:
        with np.errstate(all="ignore"):
            ms = float(np.max(1.0 / np.abs(1.0 + self.response * gains.frequency_response(self.omega))))
        return instability(self.problem, [gains]) < 0, ms if math.isfinite(ms) else math.inf


def _placed_gains(loop: LoopConfig, b0: float, a1: float, a0: float, w: float) -> PIDGains:
    zeta = 0.7
    c2, c1, c0 = (2 * zeta + 1) * w, (2 * zeta + 1) * w**2, w**3
    kd = (c2 - a1) / b0
    kp = (c1 - a0) / b0
    ki = c0 / b0
    sign = 1.0 if b0 > 0 else -1.0
    if kp * sign <= 0:
        kp = sign * abs(c1 / b0)
    if kd * sign <= 0:
        kd = sign * abs(c2 / b0) * 0.1
    return loop.gains(kp=kp, ki=ki, kd=kd)


def _rule_gains(problem: Problem, loop: LoopConfig, rule: str) -> tuple[PIDGains, str, str | None]:
    channel = loop_channel(problem, loop)
    structure = loop.structure
    try:
        result = tune(channel, rule, structure=structure, filter_ratio=loop.filter_ratio or 10.0)
        note = ""
    except NotApplicableError as exc:
        if structure is Structure.PD and "structure" in str(exc).lower():
            result = tune(channel, rule, structure=Structure.PID, filter_ratio=loop.filter_ratio or 10.0)
            note = "PID rule used without its integral term"
        else:
            raise
    gains = loop.conform(result.gains)
    if result.warnings:
        note = "; ".join([note, *result.warnings]).strip("; ")
    return gains, note, getattr(result, "source", "")


def classical_starts(problem: Problem) -> list[StartPoint]:
    """Every applicable rule as a start (per loop, on the diagonal channel), plus pole placement.

    A rule that applies to no loop is skipped; a loop it does not apply to
    uses pole placement, noted in :attr:`StartPoint.notes`.
    """
    rules = problem.solver.start_rules
    wanted = [
        r for r in (rules if rules is not None else rule_ids()) if r != POLE_PLACEMENT and r not in _TARGETED_RULES
    ]
    fallback = [pole_placement_gains(problem, lp) for lp in problem.loops]
    starts = []
    for rule in wanted:
        gains, notes, source = [], [], ""
        applied = 0
        for i, lp in enumerate(problem.loops):
            try:
                g, note, src = _rule_gains(problem, lp, rule)
                if not all(math.isfinite(v) for v in (g.kp, g.ki, g.kd, g.tf)) or g.kp == 0:
                    raise NotApplicableError(f"rule {rule} gave non-finite or zero gains")
                gains.append(g)
                notes.append(f"{lp.name}: {note}" if note else "")
                source = src or source
                applied += 1
            except (NotApplicableError, PlantError, ValueError) as exc:
                gains.append(fallback[i][0])
                notes.append(f"{lp.name}: not applicable ({_first_line(exc)}); pole placement used")
        if applied:
            starts.append(StartPoint(rule, tuple(gains), tuple(n for n in notes if n), source))
    if rules is None or BLT in rules:
        blt = blt_start(problem)
        if blt is not None:
            starts.append(blt)
    if rules is None or POLE_PLACEMENT in rules or not starts:
        starts.append(
            StartPoint(
                POLE_PLACEMENT,
                tuple(g for g, _ in fallback),
                tuple(f"{lp.name}: {note}" for lp, (_, note) in zip(problem.loops, fallback)),
                "analytic pole placement (pidsynth)",
            )
        )
    return starts


def blt_start(problem: Problem) -> StartPoint | None:
    """Luyben's BLT for all loops at once, or None where it does not apply.

    It applies to two loops or more, all PI or all PID, each with an ultimate
    point on its own channel (with ``dt/2`` for the ZOH when sampled, as for
    the single-loop rules). ``F`` is found on the loop the verifier measures:
    the paired plant with every element's exact dead time (exact ZOH when
    sampled) and the loops' own controllers (their recurrences when sampled,
    with the derivative filter), on the verification grid. The factor and the
    biggest log modulus reached are in the notes.
    """
    loops = problem.loops
    structures = {lp.structure for lp in loops}
    if len(loops) < 2 or len(structures) != 1 or structures - {Structure.PI, Structure.PID}:
        return None
    outputs = [lp.output for lp in loops]
    inputs = [lp.input for lp in loops]
    plant = plant_response(problem)

    def paired(omega: np.ndarray) -> np.ndarray:
        return plant(omega)[np.ix_(outputs, inputs)]

    def controllers(gains: Sequence[PIDGains], omega: np.ndarray) -> np.ndarray:
        return controller_responses(problem, [lp.conform(g) for lp, g in zip(loops, gains)], omega)

    omega = verification_grid(problem, problem.verification.frequency_points)
    try:
        design = blt_tuning(
            [loop_channel(problem, lp) for lp in loops],
            paired,
            structure=next(iter(structures)),
            omega=omega,
            controller_response=controllers,
        )
    except (NotApplicableError, PlantError, ValueError):
        return None
    gains = tuple(lp.conform(g) for lp, g in zip(loops, design.gains))
    note = (
        f"all loops: Ziegler-Nichols detuned by F = {design.factor:.4g}, "
        f"biggest log modulus {design.biggest_log_modulus_db:.3g} dB at {design.peak_frequency:.4g} rad/s"
    )
    return StartPoint(
        BLT,
        gains,
        (note,),
        "W. L. Luyben, Ind. Eng. Chem. Process Des. Dev. 25(3), 654-660 (1986)",
    )


def _first_line(exc: Exception) -> str:
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def instability(problem: Problem, gains: list[PIDGains]) -> float:
    """Distance from stability (<= 0 stable): log spectral radius, or max Re(s) in continuous time.

    On a robust problem, the largest over every optimization model.
    """
    if problem.robust is not None:
        return max(instability(problem.for_model(plant), gains) for plant in problem.models)
    try:
        poles, dt = closed_loop_poles(problem, gains)
    except (ValueError, np.linalg.LinAlgError):
        return math.inf
    if poles.size == 0:
        return -math.inf
    if dt is not None:
        rho = float(np.max(np.abs(poles)))
        return math.log(rho) / dt if rho > 0 else -math.inf
    return float(np.max(poles.real))


def stabilize_start(problem: Problem, start: StartPoint, *, max_halvings: int = 24) -> StartPoint | None:
    """A start whose full MIMO closed loop is stable, by detuning loops if needed.

    Per-loop rules ignore the coupling, so their gains can destabilize the
    coupled loop. Greedy detuning: halve all gains of the one loop whose
    halving reduces the instability most, or quarter only its integral gain
    (a longer integral time: on an integrating plant, halving every gain keeps
    Ti, and with Ti below the plant's lag no gain is stable), until the loop
    is stable (the derivative filter follows the loop's own rule). Returns
    None when that fails.

    The gains are first clipped into the loops' search bounds, and every
    detuning move stays within them: the NLP starts from the clipped gains,
    so they are the ones that must be stable.
    """
    inside = [lp.within_bounds(g) for lp, g in zip(problem.loops, start.gains)]
    if any(g is None for g in inside):
        return None  # a bound excludes the sign of the start's gains
    gains: list[PIDGains] = [g for g in inside if g is not None]
    clipped = [
        f"{lp.name} {', '.join(names)}" for lp, g in zip(problem.loops, start.gains) if (names := lp.outside_bounds(g))
    ]
    if clipped:
        start = StartPoint(
            start.name,
            tuple(gains),
            (*start.notes, f"clipped into the gain bounds: {'; '.join(clipped)}"),
            start.source,
            start.variant,
        )
    elif gains != list(start.gains):
        start = replace(start, gains=tuple(gains))  # (the conformed gains are the ones checked, and solved from)
    level = instability(problem, gains)
    if level < 0:
        return start
    initial = list(gains)
    for _ in range(max_halvings):
        best = None
        for i in range(len(gains)):
            g = gains[i]
            moves = [(0.5, 0.5, 0.5)] + ([(1.0, 0.25, 1.0)] if g.ki else [])
            for move in moves:
                trial = list(gains)
                # kp and kd scale together, so tf = kd/(kp N) keeps an optimized loop's N
                moved = problem.loops[i].within_bounds(
                    replace(g, kp=g.kp * move[0], ki=g.ki * move[1], kd=g.kd * move[2])
                )
                if moved is None:
                    continue
                trial[i] = moved
                value = instability(problem, trial)
                if best is None or value < best[0]:
                    best = (value, trial)
        if best is None:
            return None
        level, gains = best
        if level < 0:
            detuned = ", ".join(_detuning(lp.name, a, b) for lp, a, b in zip(problem.loops, initial, gains) if a != b)
            return StartPoint(
                start.name,
                tuple(gains),
                (*start.notes, f"detuned for MIMO stability: {detuned}"),
                start.source,
                start.variant,
            )
    return None


def _detuning(name: str, before: PIDGains, after: PIDGains) -> str:
    """'theta x0.5 (ki x0.25)': the factor on kp, and ki's further factor (from the gains: a bound's clip shows)."""
    f = after.kp / before.kp if before.kp else 1.0
    k = (after.ki / before.ki) / f if before.ki and f else 1.0
    return f"{name} x{f:.3g}" + (f" (ki x{k:.3g})" if abs(k - 1.0) > 1e-9 else "")
