"""The closed loop as CasADi expressions of the gain variables, for the NLP's rows.

* the controller coefficients from the very function that produces the
  exported ones (:func:`~pidsynth.synthesis.discretize.recurrence_coefficients`),
  and one sample of every loop's recurrence (:func:`controller_sample`);
* the responses of every scenario as slices of one symbol of the simulated
  trajectories, whose value comes from :mod:`pidsynth.synthesis.trajectories`;
* the loop-at-a-time sensitivities ``S_ii = cof_ii / det(I + K G)`` on a
  frequency grid, with complex numbers as (re, im) pairs of expressions;
* the closed-loop free-response matrix, balanced, for the stability row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from pidsynth.errors import PlantError
from pidsynth.synthesis.discretize import Method, recurrence_coefficients
from pidsynth.synthesis.problem import Problem
from pidsynth.synthesis.trajectories import Trajectories, build_trajectories

if TYPE_CHECKING:
    from pidsynth.synthesis.scaling import GainScaling

class _CasadiOps:
    @staticmethod
    def exp(x: Any) -> Any:
        import casadi as ca

        return ca.exp(x)

    @staticmethod
    def tan(x: Any) -> Any:
        import casadi as ca

        return ca.tan(x)

    sqrt = staticmethod(math.sqrt)


# ---------------------------------------------------------------------- complex pairs
class _C:
    """A complex number as a pair of (symbolic) reals."""

    __slots__ = ("re", "im")

    def __init__(self, re: Any, im: Any = 0.0) -> None:
        self.re, self.im = re, im

    def __add__(self, o: _C) -> _C:
        return _C(self.re + o.re, self.im + o.im)

    def __sub__(self, o: _C) -> _C:
        return _C(self.re - o.re, self.im - o.im)

    def __mul__(self, o: _C) -> _C:
        return _C(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)

    def __truediv__(self, o: _C) -> _C:
        d = o.re * o.re + o.im * o.im
        return _C((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)

    def is_zero(self) -> bool:
        return isinstance(self.re, float) and isinstance(self.im, float) and self.re == 0.0 and self.im == 0.0


def _det(m: list[list[_C]]) -> _C:
    """Determinant by cofactor expansion (n <= 3) or elimination without pivoting."""
    n = len(m)
    if n == 1:
        return m[0][0]
    if n == 2:
        return m[0][0] * m[1][1] - m[0][1] * m[1][0]
    if n == 3:
        a = m
        return (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
                - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
                + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
    # I + K G is the identity plus a perturbation; elimination without pivoting
    # is well defined on the stable set where every leading minor is non-zero.
    a = [row[:] for row in m]
    det = _C(1.0)
    for k in range(n):
        det = det * a[k][k]
        for i in range(k + 1, n):
            if a[i][k].is_zero():
                continue
            f = a[i][k] / a[k][k]
            for j in range(k + 1, n):
                if not a[k][j].is_zero():
                    a[i][j] = a[i][j] - f * a[k][j]
    return det


def _minor(m: list[list[_C]], i: int) -> list[list[_C]]:
    return [[m[r][c] for c in range(len(m)) if c != i] for r in range(len(m)) if r != i]


# ---------------------------------------------------------------------- the symbolic closed loop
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


def _controller_coefficients(problem: Problem, gains: list[dict[str, Any]]) -> list[tuple[list, list, list]]:
    import casadi as ca

    out = []
    method = problem.method if problem.dt is not None else Method.TUSTIN
    for i, lp in enumerate(problem.loops):
        g = gains[i]
        kp = g["kp"]
        ki = g["ki"] if lp.structure.has_integral else 0
        kd = g["kd"] if lp.structure.has_derivative else 0
        tf = lp.derivative_filter(kp, kd, g.get("n")) if lp.structure.has_derivative else 0.0
        if not isinstance(tf, float):
            tf = ca.fabs(tf)
        out.append(recurrence_coefficients(kp, ki, kd, tf, lp.b, lp.c, problem.step, method,
                                           prewarp=problem.prewarp, ops=_CasadiOps))
    return out


def controller_sample(problem: Problem, coeffs: list, y: Any, r: Any, w: list[list]) -> tuple[list, list[list]]:
    """One sample of every loop's recurrence (transposed direct form II).

    ``y`` holds the plant outputs, ``r`` each loop's reference and ``w[i]`` loop
    ``i``'s delay states. Returns the plant inputs (0.0 where no loop drives one)
    and the next delay states.
    """
    u: list = [0.0] * problem.plant.ninputs
    w_next = []
    for i, lp in enumerate(problem.loops):
        br, by, a = coeffs[i]
        yi = y[lp.output]
        ui = br[0] * r[i] - by[0] * yi + (w[i][0] if w[i] else 0.0)
        order = len(a) - 1
        w_next.append([br[j] * r[i] - by[j] * yi - a[j] * ui + (w[i][j] if j < order else 0.0)
                       for j in range(1, order + 1)])
        u[lp.input] = ui
    return u, w_next


def build_symbolic_loop(problem: Problem, scaling: GainScaling, omega: np.ndarray, theta: Any = None,
                        trajectories: Trajectories | None = None) -> SymbolicLoop:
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
    coeffs = _controller_coefficients(problem, gains)
    N = problem.samples
    trajectory = ca.SX.sym("trajectory", trajectories.size)
    ys: dict[str, Any] = {}
    us: dict[str, Any] = {}
    targets: dict[str, np.ndarray] = {}
    for sc in problem.scenarios:
        targets[sc.name] = problem.scenario_signals(sc).target
        offset, ny, nu = trajectories.layout[sc.name]
        block = ca.reshape(trajectory[offset: offset + (ny + nu) * N], ny + nu, N)
        ys[sc.name] = block[:ny, :]
        us[sc.name] = block[ny:, :]

    s_re, s_im, ctrl, plant_loop = _symbolic_sensitivities(problem, gains, coeffs, plant_d, omega)
    a_cl = _balanced(_closed_loop_matrix(problem, coeffs, plant_d), theta)
    return SymbolicLoop(problem, theta, ys, us, targets, s_re, s_im, omega, problem.step, N, gains, a_cl,
                        ctrl, plant_loop, trajectory, trajectories)


def _balanced(a_cl: Any, theta: Any) -> Any:
    """``D^-1 A D`` with D balancing A at the reference gains (theta = 0).

    States in m, A and A/s differ by orders of magnitude; balanced, the norm
    of a matrix power measures decay, not units.
    """
    import casadi as ca
    import scipy.linalg

    a0 = np.asarray(ca.Function("a0", [theta], [a_cl])(np.zeros(theta.shape[0])), dtype=float)
    if not np.all(np.isfinite(a0)):
        return a_cl
    _, (scale, _perm) = scipy.linalg.matrix_balance(a0, permute=False, separate=True)
    d = ca.DM(scale)
    return ca.diag(1.0 / d) @ a_cl @ ca.diag(d)


def _closed_loop_matrix(problem: Problem, coeffs: list, plant_d: Any) -> Any:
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


def _sx_function(name: str, x: Any, expr: Any, jacobian: Any = None) -> Any:
    """An SX function whose Jacobian, called from an MX graph, is its own symbolic SX Jacobian.

    CasADi's MX differentiation would otherwise assemble it from directional
    derivatives, about twice as slow for the tall, narrow Jacobians here.
    ``jacobian`` is that Jacobian's expression if already at hand.
    """
    import casadi as ca

    out = ca.SX.sym("out", expr.shape[0], expr.shape[1])
    jac = ca.Function(f"jac_{name}", [x, out], [ca.jacobian(expr, x) if jacobian is None else jacobian])
    return ca.Function(name, [x], [expr], {"custom_jacobian": jac, "jac_penalty": 0})


def _sparse(matrix: np.ndarray) -> Any:
    import scipy.sparse

    cleaned = np.where(np.abs(matrix) > 1e-300, matrix, 0.0)
    return scipy.sparse.csc_matrix(cleaned)


def _symbolic_sensitivities(problem, gains, coeffs, plant_d, omega):
    import casadi as ca

    nl = len(problem.loops)
    if problem.dt is not None:
        G = plant_d.frequency_response(omega)
    else:
        G = problem.plant.frequency_response(omega)
    s_re, s_im = [[] for _ in range(nl)], [[] for _ in range(nl)]
    controllers = []
    plant_loop = np.array([[G[li.output, lj.input, :] for lj in problem.loops] for li in problem.loops])
    for k, wk in enumerate(omega):
        ctrl = []
        for i, lp in enumerate(problem.loops):
            if problem.dt is not None:
                _, by, a = coeffs[i]
                zinv = [complex(math.cos(wk * problem.dt * j), -math.sin(wk * problem.dt * j)) for j in range(len(a))]
                num = _C(sum(by[j] * zinv[j].real for j in range(len(by))), sum(by[j] * zinv[j].imag for j in range(len(by))))
                den = _C(sum(a[j] * zinv[j].real for j in range(len(a))), sum(a[j] * zinv[j].imag for j in range(len(a))))
                ctrl.append(num / den)
            else:
                g = gains[i]
                kd = g["kd"] if lp.structure.has_derivative else 0.0
                tf = lp.derivative_filter(g["kp"], kd, g.get("n")) if lp.structure.has_derivative else 0.0
                c = _C(g["kp"], 0.0)
                if lp.structure.has_integral:
                    c = c + _C(0.0, -g["ki"] / wk)
                if lp.structure.has_derivative:
                    c = c + _C(0.0, kd * wk) / _C(1.0, tf * wk)
                ctrl.append(c)
        controllers.append(ctrl)
        # M = I + diag(C) Gl, Gl[i][j] = G[out_i, in_j]
        M = []
        for i, li in enumerate(problem.loops):
            row = []
            for j, lj in enumerate(problem.loops):
                g = G[li.output, lj.input, k]
                entry = ctrl[i] * _C(float(g.real), float(g.imag)) if g != 0 else _C(0.0, 0.0)
                if i == j:
                    entry = entry + _C(1.0, 0.0)
                row.append(entry)
            M.append(row)
        det = _det(M)
        for i in range(nl):
            cof = _det(_minor(M, i)) if nl > 1 else _C(1.0, 0.0)
            s = cof / det
            s_re[i].append(s.re)
            s_im[i].append(s.im)
    return [ca.vertcat(*v) for v in s_re], [ca.vertcat(*v) for v in s_im], controllers, plant_loop
