"""Decentralized (multi-loop) PID closed loops around a MIMO plant.

This module is the independent reference the verifier uses: it builds the
closed loop from first principles (state-space realisations and an explicit
interconnection) with numpy and scipy only, and knows nothing of how the
gains were found.

Interconnection
---------------
Loop ``i`` measures plant output ``pairing[i][0]`` and drives plant input
``pairing[i][1]``; inputs that no loop drives are held at 0. Its controller
has a setpoint path and a feedback path (2-DOF), ``u_i = C_r r_i - C_y y``.
A load disturbance ``d`` is added at every plant input, so the plant sees
``u + d`` where ``u`` is the vector of controller outputs (the actuator
commands). With ``E`` the input selector and ``S`` the output selector::

    u = E (Cc xc + Dcr r + Dcy S y),    y = Cp xp + Dp (u + d)

A plant with direct feedthrough ``Dp`` and a controller with a direct term
makes this an algebraic loop; it is solved once with ``M = I - E Dcy S Dp``
(``I + D_c D_p`` in the usual sign convention), and a singular ``M`` (an
ill-posed loop) raises :class:`~pidsynth.errors.PlantError`.

Loop at a time
--------------
:func:`loop_at_a_time` gives each loop's gain with all the other loops
closed, broken at loop ``i``'s plant input, from the identity
``[(I + K G)^{-1}]_ii = 1/(1 + L_i)`` (``K`` the ``m×p`` controller matrix).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy

from pidsynth.analysis.margins import (
    LoopResponse,
    zoh_response,
)
from pidsynth.controller.discretize import Recurrence, discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.lti import DiscretePlant, Plant

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "ClosedLoopResponse",
    "ClosedLoopSystem",
    "ControllerRealization",
    "SensitivityResponse",
    "continuous_closed_loop",
    "discrete_closed_loop",
    "input_sensitivity",
    "loop_at_a_time",
    "loop_response_with_others_closed",
    "output_sensitivity",
    "pid_realization",
    "recurrence_realization",
    "sampled_closed_loop",
]

# M = I - E Dcy S Dp is treated as singular beyond this condition number.
_ILL_POSED_COND = 1e12


@dataclass(frozen=True, eq=False)
class ControllerRealization:
    """State-space form of one loop's controller with inputs ``(r, y)``.

    ``x+ (or dx/dt) = A x + B [r; y]``, ``u = C x + D [r; y]``; the minus sign
    of the feedback is inside ``B[:, 1]`` and ``D[0, 1]``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def recurrence_realization(rec: Recurrence) -> ControllerRealization:
    """Observable canonical form of ``u_k = sum br_j r_{k-j} - sum by_j y_{k-j} - sum a_i u_{k-i}``.

    The state ``x_1`` carries ``u_k - b_0 v_k`` (``v = [r, -y]``) and
    ``x_{i+1}`` the rest of the delayed terms, so ``br != by`` (setpoint
    weights) needs no extra states.
    """
    a = np.asarray(rec.a, dtype=float)
    if a.size == 0 or a[0] == 0:
        raise ValueError(f"a recurrence needs a[0] = 1 (it multiplies u_k), found a = {rec.a!r}")
    length = max(a.size, len(rec.br), len(rec.by))

    def padded(coefficients: tuple[float, ...]) -> np.ndarray:
        values = np.asarray(coefficients, dtype=float)
        return np.concatenate([values, np.zeros(length - values.size)]) / a[0]

    br, by, a = padded(rec.br), padded(rec.by), padded(rec.a)
    n = length - 1
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    if n:
        A[:, 0] = -a[1:]
        A[:-1, 1:] = np.eye(n - 1)
        B[:, 0] = br[1:] - a[1:] * br[0]
        B[:, 1] = -(by[1:] - a[1:] * by[0])
    C = np.zeros((1, n))
    if n:
        C[0, 0] = 1.0
    D = np.array([[br[0], -by[0]]])
    return ControllerRealization(A, B, C, D)


def pid_realization(gains: PIDGains) -> ControllerRealization:
    """State-space form of the continuous 2-DOF PID.

    ``u = kp (b r - y) + ki/s (r - y) + kd s/(tf s + 1) (c r - y)``, with an
    integrator state (if ``ki != 0``) and a derivative-filter state (if
    ``kd != 0``; needs ``tf > 0``).
    """
    if gains.kd != 0 and gains.tf <= 0:
        raise NotApplicableError(
            f"the derivative term kd = {gains.kd:g} has no filter (tf = 0), so the controller is improper "
            "and has no state-space form; give a filter time constant tf > 0 (e.g. td/10)"
        )
    rows_a, rows_b, cols_c = [], [], []
    d_r = gains.kp * gains.b
    d_y = -gains.kp
    if gains.ki != 0:
        rows_a.append(0.0)
        rows_b.append([1.0, -1.0])
        cols_c.append(gains.ki)
    if gains.kd != 0:
        rows_a.append(-1.0 / gains.tf)
        rows_b.append([gains.c / gains.tf, -1.0 / gains.tf])
        cols_c.append(-gains.kd / gains.tf)
        d_r += gains.kd * gains.c / gains.tf
        d_y -= gains.kd / gains.tf
    n = len(rows_a)
    return ControllerRealization(
        np.diag(rows_a) if n else np.zeros((0, 0)),
        np.array(rows_b, dtype=float).reshape(n, 2),
        np.array(cols_c, dtype=float).reshape(1, n),
        np.array([[d_r, d_y]]),
    )


@dataclass(frozen=True)
class ClosedLoopResponse:
    """A simulated closed loop: ``t`` (N,), plant outputs ``y`` (p, N), actuator commands ``u`` (m, N)."""

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray


@dataclass(frozen=True, eq=False)
class ClosedLoopSystem:
    """The interconnected closed loop ``x+ = A x + B_r r + B_d d`` (or ``dx/dt = ...``).

    Attributes
    ----------
    A
        Closed-loop state matrix; the first ``plant_states`` states are the
        plant's, the rest the controllers'.
    B_r, B_d
        Inputs: one reference per loop (columns in loop order), one load
        disturbance per plant input.
    C_y, D_yr, D_yd
        All plant outputs ``y = C_y x + D_yr r + D_yd d``.
    C_u, D_ur, D_ud
        All actuator commands (controller outputs at their plant inputs, 0 on
        inputs without a loop; the disturbance is not included).
    dt
        Sample time in seconds, or None for a continuous loop.
    pairing
        ``(output, input)`` of every loop.
    plant_states
        Number of plant states.
    """

    A: np.ndarray
    B_r: np.ndarray
    B_d: np.ndarray
    C_y: np.ndarray
    D_yr: np.ndarray
    D_yd: np.ndarray
    C_u: np.ndarray
    D_ur: np.ndarray
    D_ud: np.ndarray
    dt: float | None
    pairing: tuple[tuple[int, int], ...]
    plant_states: int

    @property
    def nloops(self) -> int:
        return len(self.pairing)

    @property
    def noutputs(self) -> int:
        return int(self.C_y.shape[0])

    @property
    def ninputs(self) -> int:
        return int(self.C_u.shape[0])

    def poles(self) -> np.ndarray:
        """Closed-loop poles (z-plane if discrete, s-plane if continuous)."""
        return np.linalg.eigvals(self.A) if self.A.size else np.zeros(0, dtype=complex)

    def spectral_radius(self) -> float:
        """Largest pole magnitude (the discrete stability measure; < 1 is stable)."""
        p = self.poles()
        return float(np.max(np.abs(p))) if p.size else 0.0

    def spectral_abscissa(self) -> float:
        """Largest pole real part (the continuous stability measure; < 0 is stable)."""
        p = self.poles()
        return float(np.max(p.real)) if p.size else -math.inf

    def is_stable(self, margin: float = 0.0) -> bool:
        """Asymptotic stability: every pole with ``|z| < 1 - margin`` (discrete) or ``Re s < -margin``."""
        if self.dt is None:
            return self.spectral_abscissa() < -margin
        return self.spectral_radius() < 1.0 - margin

    def _inputs(self, r: ArrayLike, d: ArrayLike | None, n: int | None) -> tuple[np.ndarray, np.ndarray]:
        r_arr = np.asarray(r, dtype=float)
        if r_arr.ndim == 1:
            if self.nloops != 1:
                raise ValueError(f"r must have shape (nloops = {self.nloops}, N), found a 1-D array")
            r_arr = r_arr[None, :]
        if r_arr.ndim != 2 or r_arr.shape[0] != self.nloops:
            raise ValueError(f"r must have shape (nloops = {self.nloops}, N), found {r_arr.shape}")
        steps = r_arr.shape[1] if n is None else n
        if r_arr.shape[1] != steps:
            raise ValueError(f"r has {r_arr.shape[1]} samples but the time grid has {steps}")
        if d is None:
            d_arr = np.zeros((self.ninputs, steps))
        else:
            d_arr = np.asarray(d, dtype=float)
            if d_arr.ndim == 1 and self.ninputs == 1:
                d_arr = d_arr[None, :]
            if d_arr.shape != (self.ninputs, steps):
                raise ValueError(f"d must have shape (ninputs = {self.ninputs}, {steps}), found {d_arr.shape}")
        return r_arr, d_arr

    def simulate(self, r: ArrayLike, d: ArrayLike | None = None, *, t: ArrayLike | None = None) -> ClosedLoopResponse:
        """Response to reference and disturbance sequences from a zero initial state.

        Parameters
        ----------
        r
            References, shape ``(nloops, N)``.
        d
            Load disturbances at the plant inputs, shape ``(ninputs, N)``
            (default zero).
        t
            Continuous loops only: a uniform time grid of N points. The
            inputs are held constant between samples (exact for steps).
            Discrete loops use ``t = k dt``.
        """
        if self.dt is None:
            if t is None:
                raise ValueError("a continuous closed loop needs the time grid t (uniform, N points)")
            t_arr = np.asarray(t, dtype=float)
            steps = np.diff(t_arr)
            if t_arr.ndim != 1 or t_arr.size < 2 or np.any(steps <= 0) or np.ptp(steps) > 1e-9 * steps.mean():
                raise ValueError("t must be a uniform, increasing 1-D grid of at least two points")
            r_arr, d_arr = self._inputs(r, d, t_arr.size)
            Ad, Bd = _zoh(self.A, np.hstack([self.B_r, self.B_d]), float(steps.mean()))
        else:
            r_arr, d_arr = self._inputs(r, d, None)
            t_arr = np.arange(r_arr.shape[1]) * self.dt
            Ad, Bd = self.A, np.hstack([self.B_r, self.B_d])
        inputs = np.vstack([r_arr, d_arr])
        x = np.zeros(self.A.shape[0])
        states = np.empty((self.A.shape[0], inputs.shape[1]))
        for k in range(inputs.shape[1]):
            states[:, k] = x
            x = Ad @ x + Bd @ inputs[:, k]
        y = self.C_y @ states + self.D_yr @ r_arr + self.D_yd @ d_arr
        u = self.C_u @ states + self.D_ur @ r_arr + self.D_ud @ d_arr
        return ClosedLoopResponse(t_arr, y, u)

    def dc_gain(self) -> np.ndarray:
        """Static gain from references to plant outputs, shape ``(p, nloops)``."""
        n = self.A.shape[0]
        M = (np.eye(n) - self.A) if self.dt is not None else -self.A
        try:
            return self.C_y @ np.linalg.solve(M, self.B_r) + self.D_yr
        except np.linalg.LinAlgError as exc:
            where = "z = 1" if self.dt is not None else "s = 0"
            raise PlantError(f"the closed loop has a pole at {where}, so its static gain is undefined") from exc


def _zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    n, k = A.shape[0], B.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n] = A
    M[:n, n:] = B
    E = scipy.linalg.expm(M * h)
    return E[:n, :n], E[:n, n:]


def _check_pairing(pairing: Sequence[tuple[int, int]], p: int, m: int, count: int) -> tuple[tuple[int, int], ...]:
    pairs = tuple((int(o), int(i)) for o, i in pairing)
    if len(pairs) != count:
        raise ValueError(f"expected one (output, input) pair per controller: {count} controllers, {len(pairs)} pairs")
    for o, i in pairs:
        if not (0 <= o < p and 0 <= i < m):
            raise PlantError(
                f"pair (output {o}, input {i}) does not exist; the plant has {p} outputs and {m} inputs "
                "(indices start at 0)"
            )
    inputs = [i for _, i in pairs]
    if len(set(inputs)) != len(inputs):
        raise PlantError(f"two loops drive the same plant input in pairing {list(pairs)}; give each loop its own input")
    return pairs


def _interconnect(
    Ap: np.ndarray,
    Bp: np.ndarray,
    Cp: np.ndarray,
    Dp: np.ndarray,
    controllers: Sequence[ControllerRealization],
    pairs: tuple[tuple[int, int], ...],
    dt: float | None,
) -> ClosedLoopSystem:
    p, m = Dp.shape
    n_p = Ap.shape[0]
    nl = len(pairs)
    Ac = scipy.linalg.block_diag(*[c.A for c in controllers]) if controllers else np.zeros((0, 0))
    sizes = [c.A.shape[0] for c in controllers]
    nc = int(sum(sizes))
    Ac = np.asarray(Ac, dtype=float).reshape(nc, nc)
    Bcr = np.zeros((nc, nl))
    Bcy = np.zeros((nc, nl))
    Cc = np.zeros((nl, nc))
    Dcr = np.zeros((nl, nl))
    Dcy = np.zeros((nl, nl))
    offset = 0
    for i, c in enumerate(controllers):
        k = sizes[i]
        Bcr[offset : offset + k, i] = c.B[:, 0]
        Bcy[offset : offset + k, i] = c.B[:, 1]
        Cc[i, offset : offset + k] = c.C[0]
        Dcr[i, i] = c.D[0, 0]
        Dcy[i, i] = c.D[0, 1]
        offset += k
    E = np.zeros((m, nl))
    S = np.zeros((nl, p))
    for i, (o, j) in enumerate(pairs):
        E[j, i] = 1.0
        S[i, o] = 1.0

    M = np.eye(m) - E @ Dcy @ S @ Dp
    if np.linalg.cond(M) > _ILL_POSED_COND:
        raise PlantError(
            "the feedback loop is ill-posed: the plant's direct feedthrough D and the controllers' direct "
            "terms make I + D_c D_p singular, so u cannot be solved for; change the gains (e.g. the "
            "proportional gain) or add a delay / filter so one of the direct terms vanishes"
        )
    Minv = np.linalg.inv(M)
    Ux = Minv @ np.hstack([E @ Dcy @ S @ Cp, E @ Cc])
    Ur = Minv @ E @ Dcr
    Ud = Minv
    Cy = np.hstack([Cp, np.zeros((p, nc))]) + Dp @ Ux
    Dyr = Dp @ Ur
    Dyd = Dp @ Ud
    A0 = scipy.linalg.block_diag(Ap, Ac) if n_p + nc else np.zeros((0, 0))
    A0 = np.asarray(A0, dtype=float).reshape(n_p + nc, n_p + nc)
    Bu = np.vstack([Bp, np.zeros((nc, m))])
    Bys = np.vstack([np.zeros((n_p, p)), Bcy @ S])
    Br0 = np.vstack([np.zeros((n_p, nl)), Bcr])
    A = A0 + Bu @ Ux + Bys @ Cy
    B_r = Br0 + Bu @ Ur + Bys @ Dyr
    B_d = Bu @ Ud + Bys @ Dyd
    return ClosedLoopSystem(
        A=A,
        B_r=B_r,
        B_d=B_d,
        C_y=Cy,
        D_yr=Dyr,
        D_yd=Dyd,
        C_u=Ux,
        D_ur=Ur,
        D_ud=Ud - np.eye(m),
        dt=dt,
        pairing=pairs,
        plant_states=n_p,
    )


def discrete_closed_loop(
    plant: DiscretePlant,
    recurrences: Sequence[Recurrence],
    pairing: Sequence[tuple[int, int]],
) -> ClosedLoopSystem:
    """The sampled closed loop of a discrete plant and one recurrence per loop.

    Parameters
    ----------
    plant
        The discrete plant (e.g. the exact ZOH model ``Plant.discretize(dt)``).
    recurrences
        Each loop's controller recurrence (1-DOF or 2-DOF), at the plant's sample time.
    pairing
        ``pairing[i] = (output_index, input_index)`` of loop ``i``.
    """
    if not isinstance(plant, DiscretePlant):
        raise PlantError(
            "discrete_closed_loop needs a DiscretePlant; use plant.discretize(dt) or continuous_closed_loop"
        )
    pairs = _check_pairing(pairing, plant.noutputs, plant.ninputs, len(recurrences))
    for i, rec in enumerate(recurrences):
        if not math.isclose(rec.dt, plant.dt, rel_tol=1e-9):
            raise PlantError(
                f"loop {i}'s recurrence runs at dt = {rec.dt} s but the plant is sampled at {plant.dt} s; "
                "discretize both at the same sample time"
            )
    controllers = [recurrence_realization(rec) for rec in recurrences]
    return _interconnect(plant.A, plant.B, plant.C, plant.D, controllers, pairs, float(plant.dt))


def continuous_closed_loop(
    plant: Plant,
    gains: Sequence[PIDGains],
    pairing: Sequence[tuple[int, int]],
) -> ClosedLoopSystem:
    """The continuous closed loop of a delay-free plant and one PID per loop.

    Raises
    ------
    PlantError
        If the plant has dead time (a rational closed loop cannot hold it).
    NotApplicableError
        If a derivative has no filter (``tf = 0``).
    """
    if not isinstance(plant, Plant):
        raise PlantError(
            "continuous_closed_loop needs a continuous Plant; for a DiscretePlant use discrete_closed_loop"
        )
    if plant.has_delay:
        raise PlantError(
            f"plant {plant.name!r} has dead time, which a continuous state-space closed loop cannot hold; "
            "use plant.pade(order) for a rational approximation, or plant.discretize(dt) with "
            "discrete_closed_loop / sampled_closed_loop for the exact sampled-data loop"
        )
    pairs = _check_pairing(pairing, plant.noutputs, plant.ninputs, len(gains))
    controllers = [pid_realization(g) for g in gains]
    return _interconnect(plant.A, plant.B, plant.C, plant.D, controllers, pairs, None)


def sampled_closed_loop(
    plant: Plant,
    gains: Sequence[PIDGains],
    pairing: Sequence[tuple[int, int]],
    dt: float,
    method: str = "tustin",
) -> ClosedLoopSystem:
    """The sampled-data loop: exact ZOH plant (delays included) and each PID's recurrence."""
    recurrences = [discretize_pid(g, dt, method) for g in gains]
    return discrete_closed_loop(plant.discretize(dt), recurrences, pairing)


# ---------------------------------------------------------------------- frequency domain
def _responses(
    plant_frequency_response: ArrayLike,
    controller_frequency_response: ArrayLike,
    pairing: Sequence[tuple[int, int]],
) -> tuple[np.ndarray, np.ndarray, tuple[tuple[int, int], ...]]:
    G = np.asarray(plant_frequency_response, dtype=complex)
    if G.ndim != 3:
        raise ValueError(f"the plant frequency response must have shape (p, m, N), found {G.shape}")
    p, m, N = G.shape
    Cf = np.asarray(controller_frequency_response, dtype=complex)
    if Cf.ndim == 1:
        Cf = Cf[None, :]
    if Cf.shape[1] != N:
        raise ValueError(f"controller responses must have shape (nloops, {N}), found {Cf.shape}")
    pairs = _check_pairing(pairing, p, m, Cf.shape[0])
    K = np.zeros((N, m, p), dtype=complex)
    for i, (o, j) in enumerate(pairs):
        K[:, j, o] = Cf[i]
    return np.moveaxis(G, 2, 0), K, pairs


def loop_at_a_time(
    plant_frequency_response: ArrayLike,
    controller_frequency_response: ArrayLike,
    pairing: Sequence[tuple[int, int]],
) -> np.ndarray:
    """Each loop's loop gain with all the other loops closed.

    Parameters
    ----------
    plant_frequency_response
        ``G`` at N frequencies, shape ``(p, m, N)``.
    controller_frequency_response
        Each loop's feedback controller at the same frequencies, ``(nloops, N)``.
    pairing
        ``(output, input)`` of every loop.

    Returns
    -------
    numpy.ndarray
        ``L[i, k]``, shape ``(nloops, N)``: the loop broken at loop ``i``'s
        plant input, from ``[(I + K G)^{-1}]_ii = 1/(1 + L_i)``.
    """
    Gk, K, pairs = _responses(plant_frequency_response, controller_frequency_response, pairing)
    m = K.shape[1]
    Si = np.linalg.inv(np.eye(m)[None] + K @ Gk)
    out = np.empty((len(pairs), Gk.shape[0]), dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        for i, (_, j) in enumerate(pairs):
            out[i] = 1.0 / Si[:, j, j] - 1.0
    return out


@dataclass(frozen=True)
class SensitivityResponse:
    """A matrix sensitivity at N frequencies: ``matrix`` (k, k, N) and its largest singular value (N,)."""

    matrix: np.ndarray
    sigma_max: np.ndarray

    @property
    def peak(self) -> float:
        """Largest singular value over the frequencies given."""
        return float(np.max(self.sigma_max))


def input_sensitivity(
    plant_frequency_response: ArrayLike,
    controller_frequency_response: ArrayLike,
    pairing: Sequence[tuple[int, int]],
) -> SensitivityResponse:
    """``S_I = (I + K G)^{-1}`` (m×m): plant-input disturbance to plant input."""
    Gk, K, _ = _responses(plant_frequency_response, controller_frequency_response, pairing)
    m = K.shape[1]
    Si = np.linalg.inv(np.eye(m)[None] + K @ Gk)
    return SensitivityResponse(np.moveaxis(Si, 0, 2), np.linalg.svd(Si, compute_uv=False)[:, 0])


def output_sensitivity(
    plant_frequency_response: ArrayLike,
    controller_frequency_response: ArrayLike,
    pairing: Sequence[tuple[int, int]],
) -> SensitivityResponse:
    """``S_O = (I + G K)^{-1}`` (p×p): output disturbance to plant output."""
    Gk, K, _ = _responses(plant_frequency_response, controller_frequency_response, pairing)
    p = Gk.shape[1]
    So = np.linalg.inv(np.eye(p)[None] + Gk @ K)
    return SensitivityResponse(np.moveaxis(So, 0, 2), np.linalg.svd(So, compute_uv=False)[:, 0])


def loop_response_with_others_closed(
    plant: Plant,
    gains: Sequence[PIDGains],
    pairing: Sequence[tuple[int, int]],
    loop: int,
    *,
    dt: float | None = None,
    method: str = "tustin",
) -> LoopResponse:
    """Loop ``loop``'s gain with the other loops closed, as a :class:`LoopResponse` for margins.

    Continuous (``dt=None``, delays exact) or sampled-data (exact ZOH plant and
    the recurrences from ``discretize_pid``).
    """
    pairs = _check_pairing(pairing, plant.noutputs, plant.ninputs, len(gains))
    if not 0 <= loop < len(pairs):
        raise ValueError(f"loop must be an index in 0..{len(pairs) - 1}, found {loop}")
    freqs = [abs(x) for x in plant.poles() if abs(x) > 0]
    freqs += [1.0 / L for L in (*plant.input_delay, *plant.output_delay) if L > 0]
    for g in gains:
        if g.ki and g.kp:
            freqs.append(abs(g.ki / g.kp))
        if g.kd and g.kp:
            freqs.append(abs(g.kp / g.kd))
        if g.tf > 0:
            freqs.append(1.0 / g.tf)
    freqs = [f for f in freqs if np.isfinite(f) and f > 1e-12] or [1.0]
    band = (10.0 ** (math.floor(math.log10(min(freqs))) - 2), 10.0 ** (math.ceil(math.log10(max(freqs))) + 2))
    if dt is None:

        def evaluate(w: np.ndarray) -> np.ndarray:
            flat = np.atleast_1d(w).ravel()
            G = plant.frequency_response(flat)
            Cf = np.array([g.frequency_response(flat) for g in gains])
            return loop_at_a_time(G, Cf, pairs)[loop].reshape(np.shape(w))

        return LoopResponse(evaluate, None, band)
    sampled = zoh_response(plant, float(dt))
    recs = [discretize_pid(g, dt, method) for g in gains]

    def evaluate_sampled(w: np.ndarray) -> np.ndarray:
        flat = np.atleast_1d(w).ravel()
        G = sampled(flat)
        Cf = np.array([r.frequency_response(flat) for r in recs])
        return loop_at_a_time(G, Cf, pairs)[loop].reshape(np.shape(w))

    return LoopResponse(evaluate_sampled, float(dt), band)
