"""Sampled-data plants: the exact ZOH model of a plant with dead time, and its frequency response.

:class:`DiscretePlant` is what :meth:`pidsynth.plant.lti.Plant.discretize`
returns. :func:`sample_state_space` is the computation: each input delay
``L = d*dt + tau`` becomes a shift register of ``d`` samples plus the
fractional part ``tau`` by the modified z-transform (two ZOH integrals split at
``tau``), so the sampled model is exact at the sampling instants for any
delay, not only whole multiples of the sample time. Whole-sample output
delays become shift registers on the outputs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import scipy

from pidsynth.errors import PlantError

if TYPE_CHECKING:
    import control
    from numpy.typing import ArrayLike

__all__ = [
    "DELAY_TOLERANCE",
    "DiscretePlant",
    "SampledStateSpace",
    "Resolvent",
    "resolvent_response",
    "sample_state_space",
    "zoh_pieces",
]

#: relative tolerance (of the sample time) below which a fractional delay is taken as zero
DELAY_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class DiscretePlant:
    """A delay-free discrete-time state-space model ``x+ = A x + B u, y = C x + D u``.

    Attributes
    ----------
    dt
        Sample time in seconds.
    delay_method
        How the continuous dead time was represented (e.g. ``"exact: shift register + modified z-transform"``).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_units: tuple[str, ...]
    name: str
    delay_method: str

    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        return self.D.shape[1]

    @property
    def noutputs(self) -> int:
        return self.D.shape[0]

    def subsystem(self, output: int, input: int) -> DiscretePlant:
        """The SISO channel ``output <- input`` (all states kept)."""
        return DiscretePlant(
            self.A,
            self.B[:, [input]],
            self.C[[output], :],
            self.D[[output], [input]].reshape(1, 1),
            self.dt,
            (self.input_names[input],),
            (self.output_names[output],),
            (self.input_units[input],),
            (self.output_units[output],),
            f"{self.name}[{self.output_names[output]}<-{self.input_names[input]}]",
            self.delay_method,
        )

    @cached_property
    def resolvent(self) -> Resolvent:
        """``z -> C (zI - A)^-1 B + D``, with the Hessenberg form of ``A`` computed once."""
        return Resolvent.of(self.A, self.B, self.C, self.D)

    def frequency_response(self, omega: ArrayLike) -> np.ndarray:
        """``G(exp(j*omega*dt))``, shape ``(p, m, len(omega))``."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        z = np.exp(1j * w * self.dt)
        n = self.nstates
        out = np.empty((self.noutputs, self.ninputs, w.size), dtype=complex)
        if n == 0:
            out[:] = self.D[:, :, None]
            return out
        out[:] = self.resolvent(z)
        return out

    def simulate(self, u: ArrayLike, x0: ArrayLike | None = None) -> np.ndarray:
        """Outputs for an input sequence ``u`` of shape ``(m, N)``; returns ``(p, N)``."""
        u_arr = np.atleast_2d(np.asarray(u, dtype=float))
        x = np.zeros(self.nstates) if x0 is None else np.asarray(x0, dtype=float)
        y = np.empty((self.noutputs, u_arr.shape[1]))
        for k in range(u_arr.shape[1]):
            y[:, k] = self.C @ x + self.D @ u_arr[:, k]
            x = self.A @ x + self.B @ u_arr[:, k]
        return y

    def to_control(self) -> control.StateSpace:
        """As a python-control discrete ``StateSpace``."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, self.dt)

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.nstates else np.zeros(0, dtype=complex)


# ---------------------------------------------------------------------- helpers
_RESOLVENT_CHUNK = 256  # points per stacked solve at most: (chunk, n, n) complex matrices at a time
_RESOLVENT_ENTRIES = 2**20  # ... and at most this many matrix entries per chunk (16 MB, whatever n)


@dataclass(frozen=True, eq=False)
class Resolvent:
    """``C (p I - A)^-1 B + D`` at any complex points, with ``A``'s Hessenberg form computed once.

    In Hessenberg form (accurate), with the solves stacked: one LAPACK call per
    chunk of points instead of one numpy call per point (the verifier's
    margin refinement asks for a few frequencies at a time, many times).
    """

    H: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @classmethod
    def of(cls, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> Resolvent:
        """The resolvent of the state-space model ``(A, B, C, D)``."""
        H, Q = scipy.linalg.hessenberg(A, calc_q=True)
        return cls(H, Q.T @ B, C @ Q, D)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """The response at each point, shape ``(outputs, inputs, len(points))``."""
        n = self.H.shape[0]
        eye = np.eye(n)
        out = np.empty((self.C.shape[0], self.B.shape[1], points.size), dtype=complex)
        size = max(1, min(_RESOLVENT_CHUNK, _RESOLVENT_ENTRIES // max(n * n, 1)))
        for start in range(0, points.size, size):
            chunk = points[start : start + size]
            X = np.linalg.solve(
                chunk[:, None, None] * eye - self.H, np.broadcast_to(self.B, (chunk.size, *self.B.shape))
            )
            out[:, :, start : start + chunk.size] = np.moveaxis(self.C @ X + self.D, 0, -1)
        return out


def resolvent_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``C (p I - A)^-1 B + D`` at each complex point ``p``, shape ``(outputs, inputs, len(points))``."""
    return Resolvent.of(A, B, C, D)(points)


def zoh_pieces(A: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(exp(A h), integral_0^h exp(A s) ds b) from one augmented matrix exponential."""
    n = A.shape[0]
    k = b.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n] = A
    M[:n, n:] = b
    E = scipy.linalg.expm(M * h)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True, eq=False)
class SampledStateSpace:
    """The matrices of an exact ZOH sampled model and how its dead time was represented."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    #: e.g. ``"exact: shift register + modified z-transform"``
    delay_method: str


def sample_state_space(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    D: np.ndarray,
    input_delay: ArrayLike,
    output_delay: ArrayLike,
    dt: float,
) -> SampledStateSpace:
    """The exact ZOH sampled model of ``(A, B, C, D)`` with a dead time on each input and output.

    Parameters
    ----------
    A, B, C, D
        The continuous delay-free part (n×n, n×m, p×n, p×m).
    input_delay, output_delay
        Dead time in seconds per input (m) and per output (p). Input delays
        may be any length; output delays must be whole samples unless the
        model has one output (then its delay moves to the inputs, exactly).
    dt
        Sample time in seconds.

    Raises
    ------
    PlantError
        For a non-positive sample time or fractional output delays of a MIMO model.
    """
    if not np.isfinite(dt) or dt <= 0:
        raise PlantError(f"the sample time must be positive and finite, found {dt!r}")
    in_delay = np.asarray(input_delay, dtype=float)
    out_delay = np.asarray(output_delay, dtype=float)
    if out_delay.size == 1 and out_delay[0] > 0:
        # one output: its dead time is exact on every input instead (fractional parts included)
        in_delay = in_delay + out_delay[0]
        out_delay = np.zeros(1)
    out_samples = out_delay / dt
    if np.any(np.abs(out_samples - np.round(out_samples)) > 1e-6 * np.maximum(1.0, out_samples)):
        raise PlantError(
            f"output delays {out_delay.tolist()} s are not whole multiples of the sample time "
            f"{dt} s; for a MIMO plant put the dead time on the inputs, or choose a sample time "
            "that divides the output delays"
        )
    out_shift = np.round(out_samples).astype(int)

    n, m, p = A.shape[0], D.shape[1], D.shape[0]
    Phi, _ = zoh_pieces(A, np.zeros((n, 0)), dt)
    # Per input j: L = d*dt + tau, 0 <= tau < dt.
    blocks_now = np.zeros((n, m))  # multiplies u_{k-d}
    blocks_prev = np.zeros((n, m))  # multiplies u_{k-d-1}
    d_int = np.zeros(m, dtype=int)
    frac = np.zeros(m)
    for j in range(m):
        ratio = in_delay[j] / dt
        d = int(np.floor(ratio + DELAY_TOLERANCE))
        tau = in_delay[j] - d * dt
        if tau < DELAY_TOLERANCE * dt:
            tau = 0.0
        d_int[j], frac[j] = d, tau
        bj = B[:, [j]]
        _, gamma_now = zoh_pieces(A, bj, dt - tau)
        blocks_now[:, j] = gamma_now[:, 0]
        if tau > 0:
            _, gamma_tau = zoh_pieces(A, bj, tau)
            E_rest, _ = zoh_pieces(A, np.zeros((n, 0)), dt - tau)
            blocks_prev[:, j] = (E_rest @ gamma_tau)[:, 0]

    # Shift register per input holds u_{k-1}, ..., u_{k-r_j}, r_j = d_j (+1 when tau>0).
    reg_len = [int(d_int[j] + (1 if frac[j] > 0 else 0)) for j in range(m)]
    offsets = np.cumsum([0] + reg_len)
    nreg = int(offsets[-1])
    N = n + nreg
    Ad = np.zeros((N, N))
    Bd = np.zeros((N, m))
    Cd = np.zeros((p, N))
    Dd = np.zeros((p, m))
    Ad[:n, :n] = Phi
    Cd[:, :n] = C

    def register_index(j: int, lag: int) -> int:
        """State index holding u_{k-lag} of input j (lag >= 1)."""
        return n + int(offsets[j]) + lag - 1

    for j in range(m):
        r = reg_len[j]
        for lag in range(1, r + 1):
            row = register_index(j, lag)
            if lag == 1:
                Bd[row, j] = 1.0
            else:
                Ad[row, register_index(j, lag - 1)] = 1.0
        # x_{k+1} += blocks_now u_{k-d} + blocks_prev u_{k-d-1}
        d = d_int[j]
        if d == 0:
            Bd[:n, j] += blocks_now[:, j]
        else:
            Ad[:n, register_index(j, d)] += blocks_now[:, j]
        if frac[j] > 0:
            Ad[:n, register_index(j, d + 1)] += blocks_prev[:, j]
        # y_k = C x_k + D u(kT - L): u_{k-d} if tau == 0 else u_{k-d-1}
        lag_y = d + (1 if frac[j] > 0 else 0)
        if lag_y == 0:
            Dd[:, j] += D[:, j]
        else:
            Cd[:, register_index(j, lag_y)] += D[:, j]

    # Whole-sample output delays: shift registers on the outputs.
    if np.any(out_shift > 0):
        Ad, Bd, Cd, Dd = _add_output_shifts(Ad, Bd, Cd, Dd, out_shift)

    has_delay = np.any(in_delay > 0) or np.any(out_shift > 0)
    method = "exact: shift register + modified z-transform" if has_delay else "exact ZOH (no delay)"
    return SampledStateSpace(Ad, Bd, Cd, Dd, method)


def _add_output_shifts(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, shifts: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    p = C.shape[0]
    N = A.shape[0]
    rows_extra = int(np.sum(shifts))
    A2 = np.zeros((N + rows_extra, N + rows_extra))
    A2[:N, :N] = A
    B2 = np.vstack([B, np.zeros((rows_extra, B.shape[1]))])
    C2 = np.zeros((p, N + rows_extra))
    D2 = np.zeros_like(D)
    pos = N
    for i in range(p):
        s = int(shifts[i])
        if s == 0:
            C2[i, :N] = C[i]
            D2[i] = D[i]
            continue
        # first register holds y_{k-1}: w1+ = C x + D u
        A2[pos, :N] = C[i]
        B2[pos] = D[i]
        for lag in range(2, s + 1):
            A2[pos + lag - 1, pos + lag - 2] = 1.0
        C2[i, pos + s - 1] = 1.0
        pos += s
    return A2, B2, C2, D2
