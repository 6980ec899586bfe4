"""CasADi building blocks of the NLP that the symbolic loop and the trajectories share.

* the controller coefficients from the very function that produces the
  exported ones (:func:`~pidsynth.controller.discretize.recurrence_coefficients`),
  and one sample of every loop's recurrence (:func:`controller_sample`);
* SX functions with their Jacobians, and numeric matrices as sparse CasADi constants.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy

from pidsynth.controller.discretize import Method, recurrence_coefficients
from pidsynth.problem import Problem

__all__ = ["controller_coefficients", "controller_sample", "sparse_dm", "sx_function"]


class _CasadiOps:
    """The elementary functions of :func:`recurrence_coefficients` on CasADi expressions."""

    @staticmethod
    def exp(x: Any) -> Any:
        import casadi as ca

        return ca.exp(x)

    @staticmethod
    def tan(x: Any) -> Any:
        import casadi as ca

        return ca.tan(x)

    sqrt = staticmethod(math.sqrt)


# ---------------------------------------------------------------------- the symbolic closed loop
def controller_coefficients(problem: Problem, gains: list[dict[str, Any]]) -> list[tuple[list, list, list]]:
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
        out.append(
            recurrence_coefficients(
                kp, ki, kd, tf, lp.b, lp.c, problem.step, method, prewarp=problem.prewarp, ops=_CasadiOps
            )
        )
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
        w_next.append(
            [br[j] * r[i] - by[j] * yi - a[j] * ui + (w[i][j] if j < order else 0.0) for j in range(1, order + 1)]
        )
        u[lp.input] = ui
    return u, w_next


def sx_function(name: str, x: Any, expr: Any, jacobian: Any = None) -> Any:
    """An SX function whose Jacobian, called from an MX graph, is its own symbolic SX Jacobian.

    CasADi's MX differentiation would otherwise assemble it from directional
    derivatives, about twice as slow for the tall, narrow Jacobians here.
    ``jacobian`` is that Jacobian's expression if already at hand.
    """
    import casadi as ca

    out = ca.SX.sym("out", expr.shape[0], expr.shape[1])
    jac = ca.Function(f"jac_{name}", [x, out], [ca.jacobian(expr, x) if jacobian is None else jacobian])
    return ca.Function(name, [x], [expr], {"custom_jacobian": jac, "jac_penalty": 0})


def sparse_dm(matrix: np.ndarray) -> Any:
    cleaned = np.where(np.abs(matrix) > 1e-300, matrix, 0.0)
    return scipy.sparse.csc_matrix(cleaned)
