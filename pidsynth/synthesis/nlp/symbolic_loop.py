"""The closed loop as CasADi expressions of the gain variables, for the NLP's rows.

* the controller coefficients from the very function that produces the
  exported ones (:func:`~pidsynth.controller.discretize.recurrence_coefficients`),
  and one sample of every loop's recurrence (:func:`controller_sample`);
* the responses of every scenario as slices of one symbol of the simulated
  trajectories, whose value comes from :mod:`pidsynth.synthesis.nlp.trajectories`;
* the loop-at-a-time sensitivities ``S_ii = cof_ii / det(I + K G)`` on a
  frequency grid, with complex numbers as (re, im) pairs of expressions;
* the closed-loop free-response matrix, balanced, for the stability row.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy

from pidsynth.constraints.symbolic import ComplexPair, determinant, principal_minor
from pidsynth.errors import PlantError
from pidsynth.plant.lti import DiscretePlant
from pidsynth.problem import Problem
from pidsynth.synthesis.nlp.scaling import GainScaling
from pidsynth.synthesis.nlp.symbols import controller_coefficients
from pidsynth.synthesis.nlp.trajectories import Trajectories, build_trajectories


@dataclass
class SymbolicLoop:
    """The closed loop as CasADi expressions of the variables (attributes read by requirements)."""

    problem: Problem
    theta: Any
    y: dict[str, Any]
    u: dict[str, Any]
    target: dict[str, np.ndarray]
    s_re: list[Any]
    s_im: list[Any]
    omega: np.ndarray
    step: float
    samples: int
    gains: list[dict[str, Any]] = field(default_factory=list)
    a_cl: Any = None  # closed-loop state matrix (free response), for the stability constraint
    #: per grid frequency: the loops' controller responses C_i (complex CasADi pairs) and the paired plant
    #: G_l[i][j] = G[out_i, in_j] (numeric), for MIMO requirements (:mod:`pidsynth.constraints.mimo`)
    controller: list = field(default_factory=list)
    plant_loop: np.ndarray | None = None
    #: the SX symbol that ``y`` and ``u`` are slices of, and the :class:`Trajectories` that give its value
    trajectory: Any = None
    trajectories: Trajectories | None = None


def build_symbolic_loop(
    problem: Problem,
    scaling: GainScaling,
    omega: np.ndarray,
    theta: Any = None,
    trajectories: Trajectories | None = None,
) -> SymbolicLoop:
    """The closed loop's requirement inputs as CasADi expressions.

    The responses ``y`` and ``u`` of every scenario are slices of one SX
    symbol, :attr:`SymbolicLoop.trajectory`, whose value is
    ``trajectories.function(theta)`` (built here per ``problem.solver.compile``
    when None); the sensitivities and the closed-loop matrix are expressions
    of ``theta`` (new symbols when None; the models of a robust problem share
    one).
    """
    import casadi as ca

    if theta is None:
        theta = ca.SX.sym("theta", scaling.size)
    plant_d = problem.plant.discretize(problem.step)
    if np.any(plant_d.D != 0):
        raise PlantError(
            "the plant has direct feedthrough (D != 0), which makes an algebraic loop with the "
            "controller; add a small lag or computation delay to the plant model"
        )
    if trajectories is None:
        trajectories = build_trajectories(problem, scaling, problem.solver.compile)
    gains = scaling.gains_symbolic(theta, problem)
    coeffs = controller_coefficients(problem, gains)
    N = problem.samples
    trajectory = ca.SX.sym("trajectory", trajectories.size)
    ys: dict[str, Any] = {}
    us: dict[str, Any] = {}
    targets: dict[str, np.ndarray] = {}
    for sc in problem.scenarios:
        targets[sc.name] = problem.scenario_signals(sc).target
        offset, ny, nu = trajectories.layout[sc.name]
        block = ca.reshape(trajectory[offset : offset + (ny + nu) * N], ny + nu, N)
        ys[sc.name] = block[:ny, :]
        us[sc.name] = block[ny:, :]

    s_re, s_im, ctrl, plant_loop = _symbolic_sensitivities(problem, gains, coeffs, plant_d, omega)
    a_cl = _balanced(_closed_loop_matrix(problem, coeffs, plant_d), theta)
    return SymbolicLoop(
        problem,
        theta,
        ys,
        us,
        targets,
        s_re,
        s_im,
        omega,
        problem.step,
        N,
        gains,
        a_cl,
        ctrl,
        plant_loop,
        trajectory,
        trajectories,
    )


def _balanced(a_cl: Any, theta: Any) -> Any:
    """``D^-1 A D`` with D balancing A at the reference gains (theta = 0).

    States in m, A and A/s differ by orders of magnitude; balanced, the norm
    of a matrix power measures decay, not units.
    """
    import casadi as ca

    a0 = np.asarray(ca.Function("a0", [theta], [a_cl])(np.zeros(theta.shape[0])), dtype=float)
    if not np.all(np.isfinite(a0)):
        return a_cl
    _, (scale, _perm) = scipy.linalg.matrix_balance(a0, permute=False, separate=True)
    d = ca.DM(scale)
    return ca.diag(1.0 / d) @ a_cl @ ca.diag(d)


def _closed_loop_matrix(problem: Problem, coeffs: list, plant_d: DiscretePlant) -> Any:
    """The free-response matrix of plant + recurrences (transposed direct form II states)."""
    import casadi as ca

    n = plant_d.nstates
    orders = [len(c[2]) - 1 for c in coeffs]
    offsets = np.cumsum([n, *orders])
    N = int(offsets[-1])
    A = ca.SX.zeros(N, N)
    Ad = plant_d.A
    for r in range(n):
        for c in range(n):
            if Ad[r, c] != 0:
                A[r, c] = Ad[r, c]
    for i, lp in enumerate(problem.loops):
        _, by, a = coeffs[i]
        crow = plant_d.C[lp.output]
        w0 = int(offsets[i])
        # u_i = -by0 C_o x + w_i0
        u_x = [-by[0] * crow[c] if crow[c] != 0 else 0.0 for c in range(n)]
        bcol = plant_d.B[:, lp.input]
        for r in range(n):
            if bcol[r] == 0:
                continue
            for c in range(n):
                if not (isinstance(u_x[c], float) and u_x[c] == 0.0):
                    A[r, c] += bcol[r] * u_x[c]
            if orders[i]:
                A[r, w0] += bcol[r]
        # w_{j-1}+ = -by_j y - a_j u + w_j
        for j in range(1, orders[i] + 1):
            row = w0 + j - 1
            for c in range(n):
                if crow[c] != 0:
                    A[row, c] += -by[j] * crow[c] - a[j] * (-by[0] * crow[c])
            A[row, w0] += -a[j]
            if j < orders[i]:
                A[row, w0 + j] += 1.0
    return A


def _symbolic_sensitivities(
    problem: Problem,
    gains: list[dict[str, Any]],
    coeffs: list[tuple[list, list, list]],
    plant_d: DiscretePlant,
    omega: np.ndarray,
) -> tuple[list[Any], list[Any], list[list[ComplexPair]], np.ndarray]:
    """``S_ii`` of every loop on the grid (re and im parts as SX columns), the controllers and the paired plant.

    The complex arithmetic runs on columns over the whole grid at once (CasADi's
    elementwise operations), the same scalar operations as one frequency at a
    time but without a Python call per frequency.
    """
    import casadi as ca

    def column(values: np.ndarray) -> Any:
        return ca.DM(np.asarray(values, dtype=float).reshape(-1, 1))

    if problem.dt is not None:
        G = plant_d.frequency_response(omega)
    else:
        G = problem.plant.frequency_response(omega)
    plant_loop = np.array([[G[li.output, lj.input, :] for lj in problem.loops] for li in problem.loops])
    blocks = interacting_blocks(plant_loop)
    ctrl: list[ComplexPair] = []  # each loop's controller response, as columns over the grid
    for i, lp in enumerate(problem.loops):
        if problem.dt is not None:
            _, by, a = coeffs[i]
            phase = omega * problem.dt
            cos = [column(np.cos(phase * j)) for j in range(len(a))]
            sin = [column(-np.sin(phase * j)) for j in range(len(a))]
            num = ComplexPair(sum(by[j] * cos[j] for j in range(len(by))), sum(by[j] * sin[j] for j in range(len(by))))
            den = ComplexPair(sum(a[j] * cos[j] for j in range(len(a))), sum(a[j] * sin[j] for j in range(len(a))))
            ctrl.append(num / den)
        else:
            g = gains[i]
            kd = g["kd"] if lp.structure.has_derivative else 0.0
            tf = lp.derivative_filter(g["kp"], kd, g.get("n")) if lp.structure.has_derivative else 0.0
            c = ComplexPair(g["kp"] * column(np.ones(omega.size)), 0.0)
            if lp.structure.has_integral:
                c = c + ComplexPair(0.0, -g["ki"] / column(omega))
            if lp.structure.has_derivative:
                c = c + ComplexPair(0.0, kd * column(omega)) / ComplexPair(1.0, tf * column(omega))
            ctrl.append(c)
    # M = I + diag(C) Gl, Gl[i][j] = G[out_i, in_j]; an entry whose plant channel is zero stays a zero
    M = []
    for i in range(len(problem.loops)):
        row = []
        for j in range(len(problem.loops)):
            g = plant_loop[i, j]
            entry = ctrl[i] * ComplexPair(column(g.real), column(g.imag)) if np.any(g != 0) else ComplexPair(0.0, 0.0)
            if i == j:
                entry = entry + ComplexPair(1.0, 0.0)
            row.append(entry)
        M.append(row)
    s_re: list[Any] = [None] * len(problem.loops)
    s_im: list[Any] = [None] * len(problem.loops)
    for block in blocks:
        # loops that do not interact: det(I + K G) is the product of the blocks' determinants, and
        # S_ii = cof_ii / det needs only i's block, so the rows grow with the block size, not the loops
        Mb = [[M[r][c] for c in block] for r in block]
        det = determinant(Mb)
        for pos, i in enumerate(block):
            cof = determinant(principal_minor(Mb, pos)) if len(block) > 1 else ComplexPair(1.0, 0.0)
            s = cof / det
            s_re[i], s_im[i] = s.re, s.im
    # the controllers at each grid frequency, for the MIMO requirements
    controllers = [[ComplexPair(_at(c.re, k), _at(c.im, k)) for c in ctrl] for k in range(omega.size)]
    return s_re, s_im, controllers, plant_loop


def _at(value: Any, k: int) -> Any:
    """Entry ``k`` of a column over the grid (a plain number is the same at every frequency)."""
    return value if isinstance(value, float) else value[k]


def interacting_blocks(plant_loop: np.ndarray) -> list[list[int]]:
    """The loops in groups that interact through the plant: the connected components of the loops'
    coupling graph (loop ``i`` and loop ``j`` are joined where ``G[out_i, in_j]`` or ``G[out_j, in_i]``
    is not zero at some grid frequency), each sorted, in the order of their first loop."""
    n = plant_loop.shape[0]
    coupled = np.any(plant_loop != 0, axis=2)
    coupled = coupled | coupled.T
    blocks: list[list[int]] = []
    seen: set[int] = set()
    for first in range(n):
        if first in seen:
            continue
        block, todo = set(), [first]
        while todo:
            i = todo.pop()
            if i in block:
                continue
            block.add(i)
            todo.extend(int(j) for j in np.flatnonzero(coupled[i]) if j not in block)
        seen |= block
        blocks.append(sorted(block))
    return blocks
