"""MIMO robustness of the full coupled loop: sensitivity peak and disk margins.

Loop-at-a-time margins (:mod:`pidsynth.constraints.requirements`) break one
loop with the others closed; they can all look healthy while a simultaneous
perturbation in several channels destabilizes the loop. The requirements here
measure the full loop:

* :class:`MimoSensitivityPeak` -- ``max_w sigma_max(S(jw))`` at the plant output
  (``S = (I + G K)^-1``) or input (``S = (I + K G)^-1``), ``G`` the paired plant
  and ``K = diag(C_i)``.
* :class:`DiskMargin` -- the symmetric (skew 0) disk margin ``alpha``: the loop
  stays stable for every simultaneous, independent perturbation of the channels
  by factors ``f_i = (1 + d_i/2) / (1 - d_i/2)`` with complex ``|d_i| < alpha``.
  ``alpha = 1 / max_w mu(S - I/2)`` with ``mu`` the structured singular value
  for diagonal complex ``d`` (Blight, Dailey, Gangsaas 1994; Seiler, Packard,
  Gahinet, "An introduction to disk margins", IEEE CSM 2020). It covers gain
  variations by ``[(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)]`` and phase
  variations by ``+-2 atan(alpha/2)`` in every channel at once. ``mu`` is
  computed as its D-scaled upper bound ``min_D sigma_max(D X D^-1)``, which
  equals ``mu`` for up to three loops (three complex scalar blocks, Doyle 1982)
  and is a safe (conservative) bound beyond. With ``simultaneous=False`` it is
  the loop-at-a-time disk margin ``1 / max_w |S_ii - 1/2|``.

Both are verified on the dense grid with refinement around the peak; in the
NLP they are smooth pointwise conditions: ``m^2 I - X^H X`` positive definite
(Sylvester: every leading principal minor positive) at each grid frequency,
with the disk margin's D scaling fixed at the start gains (any fixed D gives a
sufficient condition).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import scipy

from pidsynth.constraints.base import (
    BACKOFF_FREQUENCY,
    Evaluation,
    Instance,
    Measurement,
    Requirement,
)
from pidsynth.constraints.symbolic import ComplexPair, determinant
from pidsynth.constraints.time_domain import input_scales
from pidsynth.problem import Problem

_SIDES = ("input", "output")
_REFINE_POINTS = 41


# ---------------------------------------------------------------------- numbers
def sensitivity_matrices(paired: np.ndarray, controllers: np.ndarray, at: str = "output") -> np.ndarray:
    """``S(jw)`` of the full loop, shape (len(omega), loops, loops).

    Parameters
    ----------
    paired
        ``G_l[i, j, k] = G[out_i, in_j](j w_k)``, shape (loops, loops, N).
    controllers
        ``C_i(j w_k)``, shape (loops, N).
    at
        ``"output"``: ``(I + G_l K)^-1``; ``"input"``: ``(I + K G_l)^-1``.
    """
    if at not in _SIDES:
        raise ValueError(f"expected the loop-breaking point 'input' or 'output', found {at!r}")
    g = np.moveaxis(np.asarray(paired, dtype=complex), -1, 0)  # (N, n, n)
    c = np.asarray(controllers, dtype=complex).T  # (N, n)
    n = g.shape[-1]
    loop = g * c[:, None, :] if at == "output" else c[:, :, None] * g
    with np.errstate(all="ignore"):
        return np.linalg.inv(np.eye(n)[None] + loop)


def max_singular_values(x: np.ndarray) -> np.ndarray:
    """``sigma_max`` of each matrix of a stack (N, n, n); inf where not finite."""
    out = np.full(x.shape[0], np.inf)
    finite = np.all(np.isfinite(x), axis=(1, 2))
    if np.any(finite):
        out[finite] = np.linalg.svd(x[finite], compute_uv=False)[:, 0]
    return out


def optimal_scaling(x: np.ndarray) -> tuple[float, np.ndarray]:
    """``min_D sigma_max(D x D^-1)`` over positive diagonal D, and the log-scaling that attains it.

    ``log sigma_max(e^L x e^-L)`` is convex in the diagonal ``L`` (the scaled
    norm's logarithm is convex along each line), so a local minimum is global;
    ``L_0 = 0`` is fixed since a common factor does not change the value.
    """
    n = x.shape[0]
    if n == 1 or not np.all(np.isfinite(x)):
        return float(np.abs(x[0, 0])) if n == 1 else math.inf, np.zeros(n)

    def value(free: np.ndarray) -> float:
        d = np.exp(np.concatenate([[0.0], free]))
        return float(np.log(np.linalg.svd(d[:, None] * x / d[None, :], compute_uv=False)[0] + 1e-300))

    # Osborne-style start: balance row and column norms of |x|
    a = np.abs(x) + 1e-300
    logd = np.zeros(n)
    for _ in range(20):
        da = np.exp(logd)[:, None] * a / np.exp(logd)[None, :]
        np.fill_diagonal(da, 0.0)
        rows, cols = da.sum(axis=1) + 1e-300, da.sum(axis=0) + 1e-300
        logd = logd + 0.5 * np.log(cols / rows)
    start = logd[1:] - logd[0]
    res = scipy.optimize.minimize(
        value,
        start,
        method="Nelder-Mead",
        options={"xatol": 1e-7, "fatol": 1e-10, "maxiter": 400 * n, "maxfev": 800 * n},
    )
    best = res.x if res.fun <= value(start) else start
    return float(math.exp(min(res.fun, value(start)))), np.concatenate([[0.0], best])


def structured_peak(x: np.ndarray) -> tuple[float, int]:
    """``max_k mu(x_k)`` (D-scaled upper bound) over a stack (N, n, n) and its index.

    ``mu <= sigma_max``: frequencies whose unscaled norm is below the best value
    found so far cannot hold the peak and are skipped.
    """
    sigma = max_singular_values(x)
    order = np.argsort(-sigma)
    best, where = -math.inf, int(order[0]) if order.size else 0
    for k in order:
        if sigma[k] <= best:
            break
        mu, _ = optimal_scaling(x[k])
        if mu > best:
            best, where = mu, int(k)
    return best, where


def disk_gain(alpha: float) -> float:
    """Disk gain margin ``(2 + alpha)/(2 - alpha)`` of a symmetric disk margin alpha (inf for alpha >= 2)."""
    return math.inf if alpha >= 2 else (2.0 + alpha) / (2.0 - alpha)


def disk_alpha(gain: float) -> float:
    """The symmetric disk margin alpha whose disk gain margin is ``gain`` (> 1)."""
    return 2.0 * (gain - 1.0) / (gain + 1.0) if math.isfinite(gain) else 2.0


def disk_phase(alpha: float) -> float:
    """Disk phase margin ``2 atan(alpha/2)`` in rad."""
    return 2.0 * math.atan(alpha / 2.0)


# ---------------------------------------------------------------------- symbolic helpers
def complex_matrix(sym: Any, k: int, at: str) -> list[list[Any]]:
    """``I + G_l K`` (output) or ``I + K G_l`` (input) at grid point k, entries as complex CasADi pairs.

    Parameters
    ----------
    sym : SymbolicLoop
        The NLP's symbolic closed loop (``controller`` and ``plant_loop`` set).
    k : int
        The index of the NLP grid frequency.
    at : str
        ``"output"`` or ``"input"``: where the loop is broken.

    Returns
    -------
    list of list of ComplexPair
        The loops x loops matrix.
    """

    ctrl = sym.controller[k]
    g = sym.plant_loop[:, :, k]
    n = g.shape[0]
    m = []
    for i in range(n):
        row = []
        for j in range(n):
            gij = complex(g[i, j])
            entry = (
                (ComplexPair(gij.real, gij.imag) * (ctrl[j] if at == "output" else ctrl[i]))
                if gij != 0
                else ComplexPair(0.0, 0.0)
            )
            if i == j:
                entry = entry + ComplexPair(1.0, 0.0)
            row.append(entry)
        m.append(row)
    return m


def _inverse(m: list[list[Any]]) -> list[list[Any]]:
    """``m^-1 = adj(m) / det(m)`` by cofactors (loops are few)."""

    n = len(m)
    if n == 1:
        return [[ComplexPair(1.0, 0.0) / m[0][0]]]
    det = determinant(m)
    inv = [[ComplexPair(0.0, 0.0) for _ in range(n)] for _ in range(n)]  # (placeholders: every entry is set below)
    for i in range(n):
        for j in range(n):
            minor = [[m[r][c] for c in range(n) if c != j] for r in range(n) if r != i]
            cof = determinant(minor)
            if (i + j) % 2:
                cof = ComplexPair(0.0, 0.0) - cof
            inv[j][i] = cof / det
    return inv


def _conj(z: Any) -> Any:

    return ComplexPair(z.re, 0.0 - z.im)


def _norm_rows(x: list[list[Any]], bound: float) -> list[Any]:
    """Rows ``<= 0`` iff ``bound^2 I - x^H x`` is positive definite: minus its leading minors, normalized."""

    n = len(x)
    p = [[ComplexPair(0.0, 0.0) for _ in range(n)] for _ in range(n)]  # (placeholders: every entry is set below)
    for i in range(n):
        for j in range(n):
            acc = ComplexPair(bound**2 if i == j else 0.0, 0.0)
            for r in range(n):
                acc = acc - _conj(x[r][i]) * x[r][j]
            p[i][j] = acc
    rows = []
    for k in range(1, n + 1):
        minor = determinant([row[:k] for row in p[:k]])
        rows.append(-minor.re / bound ** (2 * k))
    return rows


# ---------------------------------------------------------------------- requirements
@dataclass(frozen=True)
class MimoSensitivityPeak(Requirement):
    """``max_w sigma_max(S(jw)) <= limit`` of the full MIMO loop (not loop at a time).

    ``S`` is made dimensionless by :func:`signal_scales` (``W^-1 S W``): at the
    output each signal is divided by its loop's reference step, at the input by
    its peak-control limit, so axes in m and rad weigh alike.

    Parameters
    ----------
    at
        ``"output"`` (default): ``S = (I + G K)^-1``; ``"input"``: ``(I + K G)^-1``.
    """

    at: str = "output"
    kind: ClassVar[str] = "mimo_ms"
    unit: ClassVar[str] = ""
    needs_mimo: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.at not in _SIDES:
            raise ValueError(f"mimo_ms: expected at = 'input' or 'output', found {self.at!r}")
        if not self.limit >= 1:
            raise ValueError(f"mimo_ms: the limit is a peak singular value >= 1, found {self.limit:g}")

    def instances(self, problem: Problem) -> list[Instance]:
        """One instance: the full loop."""
        return [Instance(None, None)]

    def _scaled(self, ev: Evaluation, omega: np.ndarray) -> np.ndarray:
        if ev.mimo is None:
            raise ValueError("mimo_ms needs the MIMO frequency response of the loop (Evaluation.mimo)")
        paired, controllers = ev.mimo(omega)
        w = signal_scales(ev.problem, self.at)
        return sensitivity_matrices(paired, controllers, at=self.at) * (w[None, None, :] / w[None, :, None])

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Peak over frequency of the largest singular value of the scaled ``S``."""
        if ev.mimo is None:
            return Measurement(math.nan, "no MIMO frequency response")
        sigma = max_singular_values(self._scaled(ev, ev.omega))
        k = int(np.argmax(sigma))
        w = refined_grid(ev.omega, k)
        fine = max_singular_values(self._scaled(ev, w))
        j = int(np.argmax(fine))
        value, where = (float(fine[j]), float(w[j])) if fine[j] > sigma[k] else (float(sigma[k]), float(ev.omega[k]))
        return Measurement(value, f"at the plant {self.at}, {where:.4g} rad/s", where)

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """The scaled ``S`` has its largest singular value below the limit at every grid frequency."""
        import casadi as ca

        if sym.plant_loop is None or not sym.controller:
            return None

        bound = self.limit * (1 - BACKOFF_FREQUENCY)
        w = signal_scales(sym.problem, self.at)
        n = w.size
        rows = []
        for k in range(len(sym.omega)):
            s = _inverse(complex_matrix(sym, k, self.at))
            x = [[s[i][j] * ComplexPair(float(w[j] / w[i]), 0.0) for j in range(n)] for i in range(n)]
            rows += _norm_rows(x, bound)
        return ca.vertcat(*rows)

    def describe_limit(self) -> str:
        """The limit and where ``S`` is taken (plant input or output)."""
        return f"<= {self.limit:.4g} (sigma_max of S at the plant {self.at})"


@dataclass(frozen=True)
class DiskMargin(Requirement):
    """Symmetric disk margin of the full loop (simultaneous) or of each loop (loop at a time).

    The limit and the measured value are disk *gain* margins ``(2 + alpha)/(2 - alpha)``
    (absolute; displayed in dB); the detail gives alpha and the disk phase margin.

    Parameters
    ----------
    at
        Where the channels are perturbed: ``"input"`` (default, the actuators) or ``"output"``.
    simultaneous
        True (default): all channels at once (``mu``); False: each loop with the others closed.
    """

    at: str = "input"
    simultaneous: bool = True
    kind: ClassVar[str] = "disk_margin"
    unit: ClassVar[str] = "dB"
    upper: ClassVar[bool] = False
    needs_mimo: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.at not in _SIDES:
            raise ValueError(f"disk_margin: expected at = 'input' or 'output', found {self.at!r}")
        if not self.limit > 1:
            raise ValueError(f"disk_margin: the limit is a disk gain margin > 1 (> 0 dB), found {self.limit:g}")

    @property
    def alpha(self) -> float:
        """The disk size alpha the limit asks for."""
        return disk_alpha(self.limit)

    def instances(self, problem: Problem) -> list[Instance]:
        """One instance for the full loop (simultaneous), or one per loop (loop at a time)."""
        if self.simultaneous:
            return [Instance(None, None)]
        return [Instance(i, None) for i in self.loop_indices(problem)]

    def to_display(self, value: float | None) -> float | None:
        """The disk margin as the gain margin it guarantees, in dB."""
        if value is None:
            return None
        if not math.isfinite(value):
            return value
        return 20 * math.log10(value) if value > 0 else -math.inf

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """Smallest disk margin over frequency, and where it occurs."""
        if inst.loop is not None:
            x = ev.sensitivity[inst.loop] - 0.5
            k = int(np.argmax(np.abs(x)))
            peak = float(np.abs(x[k]))
            if ev.loop_gain is not None:
                w = refined_grid(ev.omega, k)
                fine = np.abs(1.0 / (1.0 + ev.loop_gain(inst.loop, w)) - 0.5)
                peak = max(peak, float(np.max(fine)))
            where = f"loop at a time, peak at {ev.omega[k]:.4g} rad/s"
        else:
            if ev.mimo is None:
                return Measurement(math.nan, "no MIMO frequency response")
            n = len(ev.problem.loops)
            x = sensitivity_matrices(*ev.mimo(ev.omega), at=self.at) - 0.5 * np.eye(n)[None]
            peak, k = structured_peak(x)
            w = refined_grid(ev.omega, k)
            xf = sensitivity_matrices(*ev.mimo(w), at=self.at) - 0.5 * np.eye(n)[None]
            peak = max(peak, structured_peak(xf)[0])
            where = f"all channels at the plant {self.at} at once, peak at {ev.omega[k]:.4g} rad/s"
        alpha = 1.0 / peak if peak > 0 else math.inf
        detail = f"{where}; alpha = {alpha:.4g}, disk phase margin {math.degrees(disk_phase(alpha)):.3g} deg"
        return Measurement(disk_gain(alpha), detail, float(ev.omega[k]))

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """The scaled ``S - I/2`` stays below ``1/alpha`` in norm at every grid frequency."""
        import casadi as ca

        bound = 1.0 / (self.alpha * (1 + BACKOFF_FREQUENCY))
        if inst.loop is not None:
            a, b = sym.s_re[inst.loop], sym.s_im[inst.loop]
            return ((a - 0.5) ** 2 + b**2) / bound**2 - 1.0
        if sym.plant_loop is None or not sym.controller:
            return None

        n = sym.plant_loop.shape[0]
        scalings = self._reference_scalings(sym)
        rows = []
        for k in range(len(sym.omega)):
            s = _inverse(complex_matrix(sym, k, self.at))
            d = np.exp(scalings[k])
            x = [
                [
                    (s[i][j] - ComplexPair(0.5 if i == j else 0.0, 0.0)) * ComplexPair(float(d[i] / d[j]), 0.0)
                    for j in range(n)
                ]
                for i in range(n)
            ]
            rows += _norm_rows(x, bound)
        return ca.vertcat(*rows)

    def _reference_scalings(self, sym: Any) -> list[np.ndarray]:
        """The optimal D of ``S - I/2`` at the reference gains (theta = 0), per grid frequency."""
        import casadi as ca

        n = sym.plant_loop.shape[0]
        parts = [ca.vertcat(c.re, c.im) for ctrl in sym.controller for c in ctrl]
        values = np.asarray(
            ca.Function("ctrl0", [sym.theta], [ca.vertcat(*parts)])(np.zeros(sym.theta.shape[0])), dtype=float
        ).ravel()
        pairs = values.reshape(len(sym.omega), n, 2)
        controllers = (pairs[..., 0] + 1j * pairs[..., 1]).T
        x = sensitivity_matrices(sym.plant_loop, controllers, at=self.at) - 0.5 * np.eye(n)[None]
        sigma = max_singular_values(x)
        out = []
        for k in range(x.shape[0]):
            # only frequencies near the peak profit from an optimized D; elsewhere D = I is enough
            if np.isfinite(sigma[k]) and sigma[k] > 0.5 / self.alpha:
                out.append(optimal_scaling(x[k])[1])
            else:
                out.append(np.zeros(n))
        return out

    def describe_limit(self) -> str:
        """The limit as the gain margin it guarantees (dB), and its scope."""
        scope = f"all channels at the plant {self.at}" if self.simultaneous else "loop at a time"
        return f">= {self.to_display(self.limit):.4g} dB ({scope})"


def signal_scales(problem: Problem, at: str) -> np.ndarray:
    """Per-loop scales that make ``S`` dimensionless: outputs by their loop's reference step, inputs by their
    peak-control limit (1 where none is given)."""
    if at == "output":
        return np.array([problem.reference_size(i) for i in range(len(problem.loops))], dtype=float)
    return input_scales(problem)[[lp.input for lp in problem.loops]]


def refined_grid(omega: np.ndarray, k: int) -> np.ndarray:
    """A fine logarithmic grid between the neighbours of ``omega[k]``, to refine a peak found on the grid.

    Parameters
    ----------
    omega : numpy.ndarray
        The increasing frequency grid (rad/s).
    k : int
        The index of the grid point with the peak.

    Returns
    -------
    numpy.ndarray
        A fixed number of log-spaced frequencies from ``omega[k - 1]`` to ``omega[k + 1]`` (clipped at the
        ends of the grid), or ``omega[k]`` alone when the grid has one point.
    """
    lo = omega[max(k - 1, 0)]
    hi = omega[min(k + 1, omega.size - 1)]
    return np.geomspace(lo, hi, _REFINE_POINTS) if hi > lo else np.array([omega[k]])


__all__ = [
    "DiskMargin",
    "MimoSensitivityPeak",
    "complex_matrix",
    "disk_alpha",
    "disk_gain",
    "disk_phase",
    "max_singular_values",
    "optimal_scaling",
    "refined_grid",
    "sensitivity_matrices",
    "signal_scales",
    "structured_peak",
]
