"""Discrete PID recurrences: what runs on the target.

A PID loop (see :class:`~pidsynth.controller.gains.PIDGains`) becomes the
difference equation::

    u_k = sum_j br_j r_{k-j} - sum_j by_j y_{k-j} - sum_{i>=1} a_i u_{k-i}

(``a_0 = 1``). For the 1-DOF controller (b = c = 1) ``br == by`` and it is
``u_k = sum_j b_j e_{k-j} - sum_i a_i u_{k-i}`` with ``e = r - y``.

Each term is discretized on its own by the chosen method (matched maps the
whole controller's poles and zeros), then put over the common denominator.
The coefficient formulas use only ``+ - * /`` (and ``exp``/``tan`` through
the ``math_ops`` argument), so the very same function gives floats for
export and CasADi expressions for the optimizer.

Methods
-------
``tustin``
    s = k (z-1)/(z+1), k = 2/T, or ``omega/tan(omega*T/2)`` with pre-warp at omega.
``backward``
    s = (z-1)/(T z)   (backward Euler).
``forward``
    s = (z-1)/T       (forward Euler; the derivative filter needs T < 2 tf).
``zoh``
    step-invariant: each term's step response matched at the samples.
``matched``
    poles and zeros mapped by z = exp(s T), gain matched at DC (or the
    integrator's residue).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from pidsynth.controller.gains import PIDGains


class Method(StrEnum):
    """Discretization methods for the controller."""

    TUSTIN = "tustin"
    BACKWARD = "backward"
    FORWARD = "forward"
    ZOH = "zoh"
    MATCHED = "matched"


class _FloatOps:
    exp = staticmethod(math.exp)
    tan = staticmethod(math.tan)
    sqrt = staticmethod(math.sqrt)


# --------------------------------------------------------------------- polynomials in z^-1
# A polynomial is a list of coefficients of z^0, z^-1, z^-2, ... (entries may be CasADi SX).
def _pmul(p: list, q: list) -> list:
    out: list = [0.0] * (len(p) + len(q) - 1)
    for i, pi in enumerate(p):
        for j, qj in enumerate(q):
            out[i + j] = out[i + j] + pi * qj
    return out


def _padd(p: list, q: list) -> list:
    n = max(len(p), len(q))
    return [(p[i] if i < len(p) else 0.0) + (q[i] if i < len(q) else 0.0) for i in range(n)]


def _pscale(p: list, k: Any) -> list:
    return [k * c for c in p]


@dataclass(frozen=True)
class TermFilters:
    """Each term's transfer function in z^-1: (numerator, denominator) pairs."""

    integral: tuple[list, list]
    derivative: tuple[list, list]


def _integrator(method: Method, T: Any, ops: Any, prewarp: float | None) -> tuple[list, list]:
    """1/s discretized: numerator and denominator in z^-1."""
    if method is Method.TUSTIN:
        k = 2.0 / T if prewarp is None else prewarp / ops.tan(prewarp * T / 2.0)
        return [1.0 / k, 1.0 / k], [1.0, -1.0]
    if method is Method.BACKWARD:
        return [T], [1.0, -1.0]
    # forward Euler and step-invariant agree for 1/s: T z^-1 / (1 - z^-1)
    return [0.0, T], [1.0, -1.0]


def _derivative(method: Method, T: Any, tf: Any, ops: Any, prewarp: float | None) -> tuple[list, list]:
    """s/(tf s + 1) discretized."""
    if method is Method.TUSTIN:
        k = 2.0 / T if prewarp is None else prewarp / ops.tan(prewarp * T / 2.0)
        # k(1 - z^-1) / ((tf k + 1) + (1 - tf k) z^-1)
        d0 = tf * k + 1.0
        return [k / d0, -k / d0], [1.0, (1.0 - tf * k) / d0]
    if method is Method.BACKWARD:
        # (1 - z^-1) / ((tf + T) - tf z^-1)
        d0 = tf + T
        return [1.0 / d0, -1.0 / d0], [1.0, -tf / d0]
    if method is Method.FORWARD:
        # (z - 1)/(tf z + T - tf) = (z^-1 ... ) -> (1 - z^-1)/(tf + (T - tf) z^-1)
        return [1.0 / tf, -1.0 / tf], [1.0, (T - tf) / tf]
    # ZOH / step invariant: (1/tf)(1 - z^-1)/(1 - p z^-1), p = exp(-T/tf)
    p = ops.exp(-T / tf)
    return [1.0 / tf, -1.0 / tf], [1.0, -p]


@dataclass(frozen=True)
class Recurrence:
    """A discrete PID loop as a difference equation.

    Attributes
    ----------
    br, by
        Coefficients of r_{k-j} and y_{k-j} (j = 0, 1, 2, ...).
    a
        Denominator ``[1, a_1, a_2, ...]``: ``u_k = ... - a_1 u_{k-1} - a_2 u_{k-2}``.
    dt
        Sample time in seconds.
    method
        The discretization method's name.
    """

    br: tuple[float, ...]
    by: tuple[float, ...]
    a: tuple[float, ...]
    dt: float
    method: str

    @property
    def is_one_dof(self) -> bool:
        return np.allclose(self.br, self.by, rtol=1e-14, atol=0.0)

    @property
    def b(self) -> tuple[float, ...]:
        """Error coefficients of the 1-DOF form (raises for a 2-DOF loop)."""
        if not self.is_one_dof:
            raise ValueError("this loop has setpoint weights (2-DOF); use br and by")
        return self.by

    def frequency_response(self, omega: npt.ArrayLike, *, path: str = "y") -> np.ndarray:
        """Frequency response at ``z = exp(j omega dt)``.

        The one definition that analysis, verification and reports use.

        Parameters
        ----------
        omega
            Frequencies in rad/s.
        path
            ``"y"`` for the feedback path ``sum by_j z^-j / sum a_i z^-i`` (the one in
            the loop gain; for a 1-DOF loop it is the error path), ``"r"`` for the
            setpoint path with ``br``.

        Returns
        -------
        numpy.ndarray
            Complex values, one per frequency.
        """
        if path not in ("y", "r"):
            raise ValueError(f"path must be 'y' (feedback) or 'r' (setpoint), found {path!r}")
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        zinv = np.exp(-1j * w * self.dt)
        coeffs = self.by if path == "y" else self.br
        num = sum(c * zinv**j for j, c in enumerate(coeffs))
        den = sum(c * zinv**j for j, c in enumerate(self.a))
        return np.asarray(num / den)

    def simulate(self, r: npt.ArrayLike, y: npt.ArrayLike) -> np.ndarray:
        """Controller output for sequences r and y (zero initial state)."""
        r_arr = np.asarray(r, dtype=float)
        y_arr = np.asarray(y, dtype=float)
        n = r_arr.size
        u = np.zeros(n)
        for k in range(n):
            acc = 0.0
            for j, c in enumerate(self.br):
                if k - j >= 0:
                    acc += c * r_arr[k - j]
            for j, c in enumerate(self.by):
                if k - j >= 0:
                    acc -= c * y_arr[k - j]
            for i in range(1, len(self.a)):
                if k - i >= 0:
                    acc -= self.a[i] * u[k - i]
            u[k] = acc
        return u

    def incremental(self) -> IncrementalRecurrence:
        """The velocity form: ``du_k = sum dr_j r_{k-j} - sum dy_j y_{k-j} - sum g_i du_{k-i}``.

        Needs an integrator (a pole at z = 1) in the controller.
        """
        a = np.asarray(self.a)
        if abs(np.sum(a)) > 1e-9 * np.sum(np.abs(a)):
            raise ValueError("the velocity form needs integral action (a pole at z = 1)")
        # a(z^-1) = (1 - z^-1) g(z^-1); synthetic division by (1 - z^-1)
        g = np.zeros(a.size - 1)
        acc = 0.0
        for i in range(a.size - 1):
            acc += a[i]
            g[i] = acc
        return IncrementalRecurrence(tuple(self.br), tuple(self.by), tuple(g), self.dt, self.method)

    def as_dict(self) -> dict[str, object]:
        return {"br": list(self.br), "by": list(self.by), "a": list(self.a), "dt": self.dt, "method": self.method}


@dataclass(frozen=True)
class IncrementalRecurrence:
    """Velocity (incremental) form of a loop with integral action.

    ``u_k = u_{k-1} + du_k`` with
    ``du_k = sum br_j r_{k-j} - sum by_j y_{k-j} - sum_{i>=1} g_i du_{k-i}``.
    """

    br: tuple[float, ...]
    by: tuple[float, ...]
    g: tuple[float, ...]
    dt: float
    method: str

    def simulate(self, r: npt.ArrayLike, y: npt.ArrayLike) -> np.ndarray:
        r_arr = np.asarray(r, dtype=float)
        y_arr = np.asarray(y, dtype=float)
        n = r_arr.size
        du = np.zeros(n)
        u = np.zeros(n)
        for k in range(n):
            acc = 0.0
            for j, c in enumerate(self.br):
                if k - j >= 0:
                    acc += c * r_arr[k - j]
            for j, c in enumerate(self.by):
                if k - j >= 0:
                    acc -= c * y_arr[k - j]
            for i in range(1, len(self.g)):
                if k - i >= 0:
                    acc -= self.g[i] * du[k - i]
            du[k] = acc
            u[k] = (u[k - 1] if k else 0.0) + acc
        return u


def recurrence_coefficients(
    kp: Any,
    ki: Any,
    kd: Any,
    tf: Any,
    b: Any,
    c: Any,
    dt: float,
    method: Method | str = Method.TUSTIN,
    *,
    prewarp: float | None = None,
    ops: Any = None,
) -> tuple[list, list, list]:
    """The coefficient lists ``(br, by, a)`` for symbolic or numeric gains.

    Terms whose gain is the Python number 0 are left out, so the order of the
    recurrence matches the structure (PI: first order; PID with filter: second).
    """
    method = Method(method)
    ops = ops or _FloatOps
    T = dt
    has_i = not (isinstance(ki, (int, float)) and ki == 0)
    has_d = not (isinstance(kd, (int, float)) and kd == 0)
    if method is Method.MATCHED:
        return _matched(kp, ki, kd, tf, b, c, T, ops, has_i, has_d)
    if has_d and isinstance(tf, (int, float)):
        if tf == 0 and method is not Method.BACKWARD:
            raise ValueError(
                f"a derivative term without filter (tf = 0) cannot be discretized by {method.value}; "
                "give a filter time constant tf > 0 (e.g. td/10) or use method 'backward'"
            )
        if method is Method.FORWARD and not 2 * tf > T:
            raise ValueError(
                f"forward Euler makes the derivative filter unstable unless dt < 2*tf "
                f"(dt = {T}, tf = {tf}); use tustin or backward, or a larger tf"
            )
    # Common denominator: product of the term denominators.
    int_num, int_den = _integrator(method, T, ops, prewarp) if has_i else ([0.0], [1.0])
    der_num, der_den = _derivative(method, T, tf, ops, prewarp) if has_d else ([0.0], [1.0])
    den = _pmul(int_den, der_den)
    p_part = _pmul(int_den, der_den)  # kp * den
    i_part = _pmul(int_num, der_den)
    d_part = _pmul(der_num, int_den)
    by = _padd(
        _padd(_pscale(p_part, kp), _pscale(i_part, ki) if has_i else [0.0]), _pscale(d_part, kd) if has_d else [0.0]
    )
    br = _padd(
        _padd(_pscale(p_part, kp * b), _pscale(i_part, ki) if has_i else [0.0]),
        _pscale(d_part, kd * c) if has_d else [0.0],
    )
    length = len(den)
    by = (by + [0.0] * length)[:length]
    br = (br + [0.0] * length)[:length]
    return br, by, den


def _matched(kp, ki, kd, tf, b, c, T, ops, has_i, has_d):
    """Matched pole-zero mapping of the 1-DOF controller; 2-DOF by term-wise gains."""
    if has_d and isinstance(tf, (int, float)) and tf <= 0:
        raise ValueError("the matched method needs a derivative filter tf > 0")
    if not all(isinstance(v, (int, float)) for v in (kp, ki, kd, tf, b, c)):
        raise ValueError("the matched method is available for numeric gains only")

    # Continuous numerator/denominator of each input path (r-path and y-path).
    def path(p_gain: float, d_gain: float) -> tuple[np.ndarray, np.ndarray]:
        den = np.array([1.0])
        num = np.array([p_gain])
        if has_i:
            num, den = np.polyadd(np.polymul(num, [1.0, 0.0]), [ki]), np.polymul(den, [1.0, 0.0])
        if has_d:
            num = np.polyadd(np.polymul(num, [tf, 1.0]), np.polymul([d_gain, 0.0], den))
            den = np.polymul(den, [tf, 1.0])
        return num, den

    def map_path(num: np.ndarray, den: np.ndarray) -> tuple[list, list]:
        zeros = np.roots(num) if np.count_nonzero(num) > 1 else np.zeros(0)
        poles = np.roots(den)
        zd = np.exp(zeros * T)
        pd = np.exp(poles * T)
        # pad missing zeros (relative degree > 0) at z = -1
        extra = len(pd) - len(zd)
        zd = np.concatenate([zd, -np.ones(max(extra, 0))])
        numz = np.real(np.poly(zd)) if zd.size else np.array([1.0])
        denz = np.real(np.poly(pd)) if pd.size else np.array([1.0])
        if has_i:
            # match the integrator residue: lim s C(s) = lim (z-1)/T C(z)
            res_c = np.polyval(num, 0.0) / np.polyval(np.polydiv(den, [1.0, 0.0])[0], 0.0)
            den_red = np.polydiv(denz, [1.0, -1.0])[0]
            res_d = np.polyval(numz, 1.0) / np.polyval(den_red, 1.0) / T
            gain = res_c / res_d
        else:
            gain = (np.polyval(num, 0.0) / np.polyval(den, 0.0)) / (np.polyval(numz, 1.0) / np.polyval(denz, 1.0))
        numz = gain * numz
        # as polynomials in z^-1 with den leading 1 (same degrees)
        numz = np.concatenate([np.zeros(len(denz) - len(numz)), numz])
        return list(numz / denz[0]), list(denz / denz[0])

    num_y, den_y = path(kp, kd)
    by, den = map_path(num_y, den_y)
    if b == 1.0 and c == 1.0:
        return list(by), list(by), den
    num_r, _ = path(kp * b, kd * c)
    # same poles; r-path numerator by the same mapping of its own zeros
    br, _ = map_path(num_r, den_y)
    return br, by, den


def discretize_pid(
    gains: PIDGains,
    dt: float,
    method: Method | str = Method.TUSTIN,
    *,
    prewarp: float | None = None,
) -> Recurrence:
    """The recurrence of a PID loop at sample time ``dt`` (seconds).

    Parameters
    ----------
    gains
        The continuous-time gains.
    dt
        Sample time in seconds.
    method
        One of ``tustin``, ``backward``, ``forward``, ``zoh``, ``matched``.
    prewarp
        Tustin only: frequency in rad/s where the discrete response matches exactly.

    Examples
    --------
    The textbook chapter's PI recurrence ``u_k = u_{k-1} + a e_k + b e_{k-1}``:

    >>> r = discretize_pid(PIDGains(kp=2.0, ki=10.0), 0.01)
    >>> [round(v, 6) for v in r.b], r.a
    ([2.05, -1.95], (1.0, -1.0))
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"the sample time must be a positive number of seconds, found {dt!r}")
    if prewarp is not None and Method(method) is not Method.TUSTIN:
        raise ValueError("pre-warping applies to the tustin method only")
    if prewarp is not None and not (0 < prewarp < math.pi / dt):
        raise ValueError(
            f"the pre-warp frequency must lie in (0, pi/dt) = (0, {math.pi / dt:.6g}) rad/s, found {prewarp}"
        )
    br, by, a = recurrence_coefficients(
        gains.kp,
        gains.ki if gains.ki else 0,
        gains.kd if gains.kd else 0,
        gains.tf,
        gains.b,
        gains.c,
        float(dt),
        method,
        prewarp=prewarp,
    )
    return Recurrence(
        tuple(float(v) for v in br),
        tuple(float(v) for v in by),
        tuple(float(v) for v in a),
        float(dt),
        Method(method).value,
    )
