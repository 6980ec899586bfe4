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
import threading
import weakref
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy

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
from pidsynth.problem import Problem, VerificationOptions
from pidsynth.verification.blas import single_blas_thread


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
    """Closed-loop responses of every scenario on a fine grid (intersample included).

    The plant runs on the fine grid with the controller outputs held between
    the controller's samples; the controllers are the exported direct-form
    recurrences. The loop is stepped at the controller's rate, as one linear
    map of the plant state and the recurrences' buffers (the plant's fine
    steps within a sample composed exactly), and the fine-grid outputs are
    read from each sample's state.
    """
    return simulate_designs(problem, [gains], oversample=oversample)[0]


def simulate_designs(
    problem: Problem, designs: Sequence[Sequence[PIDGains]], *, oversample: int
) -> list[dict[str, Response]]:
    """:func:`simulate_scenarios` of several designs of one problem.

    Where long dead times make each loop's step a large sparse matrix, the
    designs' loops are stepped together, as one block-diagonal matrix: one
    product per sample for all of them (the cost of a sample is then the
    Python call, not the arithmetic).
    """
    if problem.dt is not None:
        ctrl_dt = problem.dt
        fine = oversample
    else:
        # continuous design: the controller itself runs on the fine grid
        ctrl_dt = problem.step / oversample
        fine = 1
    h = ctrl_dt / fine
    plant_h = problem.plant.discretize(h)
    if np.any(plant_h.D != 0):
        raise PlantError("plants with direct feedthrough (D != 0) are not supported in closed-loop verification")
    loops = [
        _sampled_loop(plant_h.A, plant_h.B, plant_h.C, problem, design_recurrences(problem, list(g), ctrl_dt), fine)
        for g in designs
    ]
    n_ctrl = math.ceil(problem.horizon / ctrl_dt) + 1
    n_fine = (n_ctrl - 1) * fine + 1
    t = np.arange(n_fine) * h
    out: list[dict[str, Response]] = [{} for _ in loops]
    # long dead times are shift registers: the step is then mostly a permutation, and a sparse product
    # costs what the plant's own states cost instead of the square of the registers
    large = [k for k, lp in enumerate(loops) if lp.step.shape[0] > _SPARSE_STEP]
    groups = [[k] for k in range(len(loops)) if k not in large] + ([large] if large else [])
    for group in groups:
        if len(group) == 1 and group[0] not in large:
            step: Any = loops[group[0]].step
        else:
            step = scipy.sparse.block_diag([scipy.sparse.csr_matrix(loops[k].step) for k in group], format="csr")
        sizes = [loops[k].step.shape[0] for k in group]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        for sc in problem.scenarios:
            signals = problem.scenario_signals(sc)
            # the constant inputs (references per loop, disturbances per input) ride along as states
            z = np.concatenate(
                [np.concatenate([np.zeros(n - loops[k].inputs), signals.r, signals.d]) for k, n in zip(group, sizes)]
            )
            y = [np.empty((loops[k].y_of_state.shape[1], n_ctrl * fine)) for k in group]
            u = [np.empty((loops[k].u_of_state.shape[0], n_ctrl)) for k in group]
            states = np.empty((z.size, min(_BLOCK, n_ctrl)))
            with np.errstate(over="ignore", invalid="ignore"):
                for start in range(0, n_ctrl, _BLOCK):
                    count = min(_BLOCK, n_ctrl - start)
                    for j in range(count):
                        states[:, j] = z
                        z = step @ z
                    for pos, (k, lo, hi) in enumerate(zip(group, offsets[:-1], offsets[1:])):
                        block = states[lo:hi, :count]
                        u[pos][:, start : start + count] = loops[k].u_of_state @ block
                        # y at the fine steps j = 0 .. fine-1 after each controller sample
                        y[pos][:, start * fine : (start + count) * fine] = np.einsum(
                            "jpz,zk->pkj", loops[k].y_of_state, block
                        ).reshape(-1, count * fine)
            for pos, k in enumerate(group):
                out[k][sc.name] = Response(
                    sc, t, y[pos][:, :n_fine], np.repeat(u[pos], fine, axis=1)[:, :n_fine], signals.target
                )
    return out


_SPARSE_STEP = 96  # states of the lifted loop above which its step is a sparse matrix
_BLOCK = 512  # controller samples whose states are kept at a time


@dataclass(frozen=True)
class _SampledLoop:
    """The closed loop at the controller's rate, on the state ``z = (x, buffers, r, d)``."""

    step: np.ndarray  # z_{k+1} = step @ z_k
    u_of_state: np.ndarray  # u_k = u_of_state @ z_k (inputs x states)
    y_of_state: np.ndarray  # y at fine step j of sample k = y_of_state[j] @ z_k (fine x outputs x states)
    inputs: int  # the trailing entries of z that are the constant r and d


def _sampled_loop(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, problem: Problem, recs: tuple[Recurrence, ...], fine: int
) -> _SampledLoop:
    n, m = B.shape
    loops = problem.loops
    # state layout: x, then per loop its past references, past outputs and past controller outputs
    sizes = [(len(rec.br) - 1, len(rec.by) - 1, len(rec.a) - 1) for rec in recs]
    offsets = []
    pos = n
    for nr, ny, nu in sizes:
        offsets.append((pos, pos + nr, pos + nr + ny))
        pos += nr + ny + nu
    r0, d0 = pos, pos + len(loops)
    size = d0 + m
    # each loop's output u_k as a row on z (the newest sample enters through r and y = C x)
    ctrl = np.zeros((len(loops), size))
    for i, (lp, rec, (o_r, o_y, o_u), (nr, ny, nu)) in enumerate(zip(loops, recs, offsets, sizes)):
        ctrl[i, r0 + i] = rec.br[0]
        ctrl[i, o_r : o_r + nr] = rec.br[1:]
        ctrl[i, :n] = -rec.by[0] * C[lp.output]
        ctrl[i, o_y : o_y + ny] = -np.asarray(rec.by[1:])
        ctrl[i, o_u : o_u + nu] = -np.asarray(rec.a[1:])
    u_of_state = np.zeros((m, size))
    for i, lp in enumerate(loops):
        u_of_state[lp.input] = ctrl[i]  # one loop per input (a later loop on the same input wins)
    drive = u_of_state.copy()
    drive[:, d0:] += np.eye(m)  # the plant's input is u + d
    # the plant over one controller sample: x_{k,j} = A^j x_k + (sum_{i<j} A^i) B (u_k + d); only
    # C A^j and the sums times B are formed (A is large when long delays are shift registers)
    y_of_state = np.zeros((fine, C.shape[0], size))
    c_power, power_b, sum_b = C, B, np.zeros((n, m))
    for j in range(fine):
        y_of_state[j] = C @ sum_b @ drive
        y_of_state[j, :, :n] += c_power
        c_power, sum_b, power_b = c_power @ A, sum_b + power_b, A @ power_b
    step = np.zeros((size, size))
    step[:n] = sum_b @ drive
    step[:n, :n] += np.linalg.matrix_power(A, fine)
    for i, (lp, (o_r, o_y, o_u), (nr, ny, nu)) in enumerate(zip(loops, offsets, sizes)):
        # the buffers shift: the newest reference, output and controller output enter at the front
        if nr:
            step[o_r, r0 + i] = 1.0
            step[o_r + 1 : o_r + nr, o_r : o_r + nr - 1] = np.eye(nr - 1)
        if ny:
            step[o_y, :n] = C[lp.output]
            step[o_y + 1 : o_y + ny, o_y : o_y + ny - 1] = np.eye(ny - 1)
        if nu:
            step[o_u] = ctrl[i]
            step[o_u + 1 : o_u + nu, o_u : o_u + nu - 1] = np.eye(nu - 1)
    step[r0:, r0:] = np.eye(size - r0)  # r and d are constant
    return _SampledLoop(step, u_of_state, y_of_state, size - r0)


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


# A synthesis asks for the poles of the same gains more than once (a start's stability check and its
# baseline's verification, the optimum's claim and its verdict); a continuous design with dead time
# holds the delay as hundreds of states, so each repeat was a 0.05 s eigenvalue problem.
_POLES_KEPT = 64
_poles_cache: OrderedDict[tuple, tuple[weakref.ref, np.ndarray, float | None]] = OrderedDict()
_poles_lock = threading.Lock()


#: the fine steps per step of a continuous design's poles with dead time, unless given: the verifier's default
POLES_OVERSAMPLE = VerificationOptions().oversample


def closed_loop_poles(
    problem: Problem, gains: list[PIDGains], *, oversample: int = POLES_OVERSAMPLE
) -> tuple[np.ndarray, float | None]:
    """Poles of the full MIMO closed loop and the sample time they belong to (None: s-plane).

    The result is remembered for the last few (problem, gains) pairs of the process, keyed on the
    problem object itself (a different but equal problem computes again); the array is read-only.
    """
    key = (id(problem), tuple(gains), oversample)
    with _poles_lock:
        hit = _poles_cache.get(key)
        if hit is not None and hit[0]() is problem:
            _poles_cache.move_to_end(key)
            return hit[1], hit[2]
    poles, dt = _closed_loop_poles(problem, gains, oversample)
    remember_poles(problem, gains, poles, dt, oversample=oversample)
    return poles, dt


def remember_poles(
    problem: Problem, gains: list[PIDGains], poles: np.ndarray, dt: float | None, *, oversample: int = POLES_OVERSAMPLE
) -> None:
    """Keep poles found elsewhere (e.g. in a worker process) as :func:`closed_loop_poles` would keep its own.

    ``poles`` and ``dt`` must be what :func:`closed_loop_poles` returns for the same arguments; the
    array is made read-only.
    """
    poles = np.asarray(poles)
    poles.setflags(write=False)
    with _poles_lock:
        _poles_cache[(id(problem), tuple(gains), oversample)] = (weakref.ref(problem), poles, dt)
        while len(_poles_cache) > _POLES_KEPT:
            _poles_cache.popitem(last=False)


def _closed_loop_poles(problem: Problem, gains: list[PIDGains], oversample: int) -> tuple[np.ndarray, float | None]:
    if problem.dt is not None:
        plant_d = problem.plant.discretize(problem.dt)
        cl = discrete_closed_loop(plant_d, design_recurrences(problem, gains), problem.pairing)
        return np.array(cl.poles()), problem.dt
    if not problem.plant.has_delay and all(g.kd == 0 or g.tf > 0 for g in gains):
        cl = continuous_closed_loop(problem.plant, gains, problem.pairing)
        return np.array(cl.poles()), None
    # continuous design with dead time: poles of the fine-grid sampled loop mapped to the s-plane
    h = problem.step / oversample
    plant_h = problem.plant.discretize(h)
    cl = discrete_closed_loop(plant_h, design_recurrences(problem, gains, h), problem.pairing)
    z = np.asarray(cl.poles())
    z = z[np.abs(z) > 1e-12]
    return np.log(z) / h, None


def evaluate_design(
    problem: Problem, gains: list[PIDGains], responses: dict[str, Response] | None = None
) -> Evaluation:
    """The independent evaluation of one set of gains (see the module docstring).

    ``responses``: the design's responses from :func:`simulate_designs` when
    several designs were simulated together (None: simulated here).
    """
    with single_blas_thread():
        return _evaluate_design(problem, gains, responses)


def _evaluate_design(problem: Problem, gains: list[PIDGains], responses: dict[str, Response] | None) -> Evaluation:
    opts = problem.verification
    if responses is None:
        responses = simulate_scenarios(problem, gains, oversample=opts.oversample)
    omega = verification_grid(problem, opts.frequency_points)
    plant_fr = plant_response(problem)
    controller_fr = controller_response(problem, gains)
    L = loop_gains(problem, gains, omega, plant_fr, controller_fr)
    with np.errstate(divide="ignore", invalid="ignore"):
        S = 1.0 / (1.0 + L)
    poles, pole_dt = closed_loop_poles(problem, gains, oversample=opts.oversample)
    at = _DesignResponses(problem, gains, plant_fr, controller_fr)
    return Evaluation(
        problem=problem,
        responses=responses,
        omega=omega,
        sensitivity=S,
        loop_gain=at.loop_gain,
        poles=poles,
        dt=pole_dt,
        mimo=at.mimo,
        loop_gain_grid=L,
        loop_gains_at=at.loop_gains_at,
    )


class _DesignResponses:
    """A design's loop gains and paired plant and controller responses at any frequency.

    (Bound methods of this object are the evaluation's callables: unlike closures they pickle, so an
    evaluation made in a worker process comes back whole; the responses are made again after.)
    """

    def __init__(
        self,
        problem: Problem,
        gains: list[PIDGains],
        plant_fr: Callable[[np.ndarray], np.ndarray] | None = None,
        controller_fr: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        self.problem, self.gains = problem, list(gains)
        self._plant_fr, self._controller_fr = plant_fr, controller_fr

    def __getstate__(self) -> dict[str, Any]:
        return {"problem": self.problem, "gains": self.gains}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.problem, self.gains = state["problem"], state["gains"]
        self._plant_fr = self._controller_fr = None

    def _responses(self) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
        if self._plant_fr is None or self._controller_fr is None:
            self._plant_fr = plant_response(self.problem)
            self._controller_fr = controller_response(self.problem, self.gains)
        return self._plant_fr, self._controller_fr

    def loop_gains_at(self, w: np.ndarray) -> np.ndarray:
        plant_fr, controller_fr = self._responses()
        return loop_gains(self.problem, self.gains, w, plant_fr, controller_fr)

    def loop_gain(self, i: int, w: np.ndarray) -> np.ndarray:
        return self.loop_gains_at(w)[i]

    def mimo(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        plant_fr, controller_fr = self._responses()
        w = np.atleast_1d(np.asarray(w, dtype=float))
        G = plant_fr(w)
        loops = self.problem.loops
        paired = np.array([[G[lo.output, li.input] for li in loops] for lo in loops])
        return paired, controller_fr(w)
