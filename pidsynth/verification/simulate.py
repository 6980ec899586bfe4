"""Independent verification of a design: the numbers that reports and exit codes use.

Nothing here touches CasADi or the NLP. For the gains of a design (the
optimum or a classical baseline) it re-measures the closed loop with its own
code path:

* time responses: the exported recurrences (``discretize_pid``) in feedback
  with the plant discretized exactly at ``dt / oversample``, the controller
  output held between samples, so intersample behaviour is seen;
* frequency responses: a dense log grid up to Nyquist with local refinement
  (``stability_margins``), loop at a time with the other loops closed;
* the poles of the full MIMO closed loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pidsynth.analysis.closedloop import (
    continuous_closed_loop,
    discrete_closed_loop,
    loop_at_a_time,
)
from pidsynth.analysis.margins import zoh_response
from pidsynth.constraints.base import Evaluation, Response
from pidsynth.controller.discretize import Method, Recurrence, discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import PlantError
from pidsynth.problem import Problem


@dataclass(frozen=True)
class DesignRecurrences:
    """The deployed form of a design: one recurrence per loop (None for continuous designs)."""

    recurrences: tuple[Recurrence, ...] | None
    simulation_step: float


def design_recurrences(problem: Problem, gains: list[PIDGains], step: float | None = None) -> tuple[Recurrence, ...]:
    """The recurrences of each loop at the problem's sample time (or ``step`` for continuous designs)."""
    dt = problem.dt if problem.dt is not None else step
    if dt is None:
        raise ValueError("the recurrences of a continuous design need the simulation step: pass step=")
    method = problem.method if problem.dt is not None else Method.TUSTIN
    prewarp = problem.prewarp if problem.dt is not None else None
    return tuple(discretize_pid(g, dt, method, prewarp=prewarp) for g in gains)


def simulate_scenarios(problem: Problem, gains: list[PIDGains], *, oversample: int) -> dict[str, Response]:
    """Closed-loop responses of every scenario on a fine grid (intersample included)."""
    if problem.dt is not None:
        ctrl_dt = problem.dt
        fine = oversample
    else:
        # continuous design: the controller itself runs on the fine grid
        ctrl_dt = problem.step / oversample
        fine = 1
    recs = design_recurrences(problem, gains, ctrl_dt)
    h = ctrl_dt / fine
    plant_h = problem.plant.discretize(h)
    if np.any(plant_h.D != 0):
        raise PlantError("plants with direct feedthrough (D != 0) are not supported in closed-loop verification")
    A, B, C = plant_h.A, plant_h.B, plant_h.C
    m, p = plant_h.ninputs, plant_h.noutputs
    n_ctrl = math.ceil(problem.horizon / ctrl_dt) + 1
    n_fine = (n_ctrl - 1) * fine + 1
    t = np.arange(n_fine) * h
    out: dict[str, Response] = {}
    for sc in problem.scenarios:
        signals = problem.scenario_signals(sc)
        r, d, target = signals.r, signals.d, signals.target
        x = np.zeros(plant_h.nstates)
        # direct-form buffers of past r, y, u per loop (newest first)
        hist = [(np.zeros(len(rec.br)), np.zeros(len(rec.by)), np.zeros(max(len(rec.a) - 1, 0))) for rec in recs]
        y_log = np.empty((p, n_fine))
        u_log = np.zeros((m, n_fine))
        u = np.zeros(m)
        for k in range(n_fine):
            y = C @ x
            if k % fine == 0:
                for i, (lp, rec) in enumerate(zip(problem.loops, recs)):
                    rb, yb, ub = hist[i]
                    rb[1:] = rb[:-1]
                    rb[0] = r[i]
                    yb[1:] = yb[:-1]
                    yb[0] = y[lp.output]
                    value = float(np.dot(rec.br, rb) - np.dot(rec.by, yb) - np.dot(rec.a[1:], ub))
                    if ub.size:
                        ub[1:] = ub[:-1]
                        ub[0] = value
                    u[lp.input] = value
            y_log[:, k] = y
            u_log[:, k] = u
            x = A @ x + B @ (u + d)
        out[sc.name] = Response(sc, t, y_log, u_log, target)
    return out


def controller_response(problem: Problem, gains: list[PIDGains]) -> Callable[[np.ndarray], np.ndarray]:
    """``omega -> C_y`` of every loop (loops x len(omega)), with the recurrences built once: the
    exported recurrence at ``z = e^{jωT}`` for a sampled design, ``C(jω)`` for a continuous one."""
    if problem.dt is None:
        return lambda omega: np.array([g.frequency_response(omega) for g in gains])
    recs = design_recurrences(problem, gains)
    return lambda omega: np.array([rec.frequency_response(omega) for rec in recs])


def controller_responses(problem: Problem, gains: list[PIDGains], omega: np.ndarray) -> np.ndarray:
    """Each loop's feedback path ``C_y`` at ``omega`` (loops x len(omega)); see :func:`controller_response`."""
    return controller_response(problem, gains)(omega)


def plant_response(problem: Problem) -> Callable[[np.ndarray], np.ndarray]:
    """``omega -> G`` of the plant as the controller sees it (exact ZOH when sampled), built once."""
    if problem.dt is not None:
        return zoh_response(problem.plant, problem.dt)
    return problem.plant.frequency_response


def loop_gains(
    problem: Problem,
    gains: list[PIDGains],
    omega: np.ndarray,
    plant_fr: Callable[[np.ndarray], np.ndarray] | None = None,
    controller_fr: Callable[[np.ndarray], np.ndarray] | None = None,
) -> np.ndarray:
    """``L_i(j omega)`` of every loop with the other loops closed, shape (loops, len(omega)).

    ``plant_fr`` and ``controller_fr`` (from :func:`plant_response` and
    :func:`controller_response`) save rebuilding them when called many times.
    """
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    G = (plant_fr or plant_response(problem))(w)
    C = (controller_fr or controller_response(problem, gains))(w)
    return loop_at_a_time(G, C, problem.pairing)


def verification_grid(problem: Problem, points: int) -> np.ndarray:
    """Dense log grid (rad/s): from well below the horizon's frequency to Nyquist (or far above)."""
    w_lo = 2 * math.pi / (problem.horizon * 100)
    if problem.dt is not None:
        w_hi = math.pi / problem.dt * (1 - 1e-9)
    else:
        w_hi = 100 * math.pi / problem.step
    return np.logspace(math.log10(w_lo), math.log10(w_hi), points)


def closed_loop_poles(
    problem: Problem, gains: list[PIDGains], *, oversample: int = 8
) -> tuple[np.ndarray, float | None]:
    """Poles of the full MIMO closed loop and the sample time they belong to (None: s-plane)."""
    if problem.dt is not None:
        plant_d = problem.plant.discretize(problem.dt)
        cl = discrete_closed_loop(plant_d, design_recurrences(problem, gains), problem.pairing)
        return np.asarray(cl.poles()), problem.dt
    if not problem.plant.has_delay and all(g.kd == 0 or g.tf > 0 for g in gains):
        cl = continuous_closed_loop(problem.plant, gains, problem.pairing)
        return np.asarray(cl.poles()), None
    # continuous design with dead time: poles of the fine-grid sampled loop mapped to the s-plane
    h = problem.step / oversample
    plant_h = problem.plant.discretize(h)
    cl = discrete_closed_loop(plant_h, design_recurrences(problem, gains, h), problem.pairing)
    z = np.asarray(cl.poles())
    z = z[np.abs(z) > 1e-12]
    return np.log(z) / h, None


def evaluate_design(problem: Problem, gains: list[PIDGains]) -> Evaluation:
    """The independent evaluation of one set of gains (see the module docstring)."""
    opts = problem.verification
    responses = simulate_scenarios(problem, gains, oversample=opts.oversample)
    omega = verification_grid(problem, opts.frequency_points)
    plant_fr = plant_response(problem)
    controller_fr = controller_response(problem, gains)
    L = loop_gains(problem, gains, omega, plant_fr, controller_fr)
    with np.errstate(divide="ignore", invalid="ignore"):
        S = 1.0 / (1.0 + L)
    poles, pole_dt = closed_loop_poles(problem, gains, oversample=opts.oversample)

    def loop_gain(i: int, w: np.ndarray) -> np.ndarray:
        return loop_gains(problem, gains, w, plant_fr, controller_fr)[i]

    def mimo(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        w = np.atleast_1d(np.asarray(w, dtype=float))
        G = plant_fr(w)
        paired = np.array([[G[lo.output, li.input] for li in problem.loops] for lo in problem.loops])
        return paired, controller_fr(w)

    return Evaluation(
        problem=problem,
        responses=responses,
        omega=omega,
        sensitivity=S,
        loop_gain=loop_gain,
        poles=poles,
        dt=pole_dt,
        mimo=mimo,
        loop_gain_grid=L,
    )
