"""LTI plants with exact input and output delays.

A :class:`Plant` is a continuous-time state-space model (A, B, C, D) plus a
dead time on each input and on each output. Delays are kept exact:

* frequency responses multiply by ``exp(-j*omega*L)``;
* :meth:`Plant.discretize` gives the exact ZOH sampled-data model, the integer
  part of each delay as a shift register and the fractional part by the
  modified z-transform;
* step responses are the delay-free responses shifted in time.

A rational approximation (Padé) is made only when asked for, by
:meth:`Plant.pade`, and the result records it in :attr:`Plant.delay_model`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, TypedDict, Unpack, overload

import numpy as np
import scipy.linalg

from pidsynth.errors import PlantError

if TYPE_CHECKING:
    import control
    from numpy.typing import ArrayLike

_DELAY_TOL = 1e-9


def _as_matrix(value: ArrayLike, name: str) -> np.ndarray:
    array = np.atleast_2d(np.asarray(value, dtype=float))
    if array.ndim != 2:
        raise PlantError(f"{name} must be a matrix, found an array of shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise PlantError(f"{name} must be finite, found NaN or inf")
    return array


def _names(given: tuple[str, ...] | list[str] | None, count: int, prefix: str) -> tuple[str, ...]:
    if given is None or len(given) == 0:
        return tuple(f"{prefix}{i}" for i in range(count)) if count > 1 else (prefix,)
    if len(given) != count:
        raise PlantError(f"expected {count} {prefix} names, found {len(given)}: {list(given)}")
    return tuple(str(g) for g in given)


def _delays(given: ArrayLike | None, count: int, what: str) -> tuple[float, ...]:
    if given is None:
        return (0.0,) * count
    array = np.atleast_1d(np.asarray(given, dtype=float)).ravel()
    if array.size == 1 and count > 1:
        array = np.repeat(array, count)
    if array.size != count:
        raise PlantError(f"expected {count} {what} delays, found {array.size}")
    if not np.all(np.isfinite(array)) or np.any(array < 0):
        raise PlantError(f"{what} delays must be finite and non-negative, found {array.tolist()}")
    return tuple(float(v) for v in array)


def _delay_values(given: ArrayLike | None) -> tuple[float, ...]:
    """Delays as given, as a flat tuple (``()`` for None); :class:`Plant` broadcasts and checks them."""
    if given is None:
        return ()
    return tuple(float(v) for v in np.atleast_1d(np.asarray(given, dtype=float)).ravel())


class PlantLabels(TypedDict, total=False):
    """The labels of a :class:`Plant` that its constructors pass on (see :class:`Plant` for each)."""

    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_units: tuple[str, ...]
    name: str
    delay_model: str


@dataclass(frozen=True, eq=False)
class Plant:
    """A continuous-time LTI plant with exact input and output delays.

    Parameters
    ----------
    A, B, C, D
        State-space matrices (n×n, n×m, p×n, p×m), SI units of the signals.
    input_delay, output_delay
        Dead time in seconds on each input / output (scalars broadcast).
    input_names, output_names, input_units, output_units
        Labels of the signals, e.g. ``("u_x", ...)`` and ``("A", ...)``.
    name
        A label for reports.
    delay_model
        ``"exact"`` when delays are kept exact, ``"pade-N"`` when this model
        is a Padé approximation of order N of a delayed plant.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    input_delay: tuple[float, ...] = ()
    output_delay: tuple[float, ...] = ()
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    input_units: tuple[str, ...] = ()
    output_units: tuple[str, ...] = ()
    name: str = "plant"
    delay_model: str = "exact"
    tf_data: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        A = _as_matrix(self.A, "A") if np.size(self.A) else np.zeros((0, 0))
        n = A.shape[0]
        if A.shape != (n, n):
            raise PlantError(f"A must be square, found shape {A.shape}")
        D = _as_matrix(self.D, "D")
        p, m = D.shape
        B = _as_matrix(self.B, "B") if n else np.zeros((0, m))
        C = _as_matrix(self.C, "C") if n else np.zeros((p, 0))
        if B.shape != (n, m):
            raise PlantError(f"B must be {n}x{m} to match A and D, found {B.shape}")
        if C.shape != (p, n):
            raise PlantError(f"C must be {p}x{n} to match A and D, found {C.shape}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)
        # np.size, not truthiness: delays may arrive as numpy arrays
        in_delay = self.input_delay if np.size(self.input_delay) else None
        out_delay = self.output_delay if np.size(self.output_delay) else None
        object.__setattr__(self, "input_delay", _delays(in_delay, m, "input"))
        object.__setattr__(self, "output_delay", _delays(out_delay, p, "output"))
        object.__setattr__(self, "input_names", _names(self.input_names, m, "u"))
        object.__setattr__(self, "output_names", _names(self.output_names, p, "y"))
        object.__setattr__(self, "input_units", _names(self.input_units, m, "") if self.input_units else ("",) * m)
        object.__setattr__(self, "output_units", _names(self.output_units, p, "") if self.output_units else ("",) * p)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_tf(
        cls,
        num: ArrayLike,
        den: ArrayLike,
        delay: float = 0.0,
        **labels: Unpack[PlantLabels],
    ) -> Plant:
        """A SISO plant ``num(s)/den(s) * exp(-delay*s)`` (coefficients highest power first)."""
        num_a = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
        den_a = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
        if den_a.size == 0:
            raise PlantError("the denominator is zero")
        if num_a.size == 0:
            num_a = np.zeros(1)
        if not (np.all(np.isfinite(num_a)) and np.all(np.isfinite(den_a))):
            raise PlantError("transfer-function coefficients must be finite")
        if num_a.size > den_a.size:
            raise PlantError(
                f"the transfer function is improper (numerator degree {num_a.size - 1} > "
                f"denominator degree {den_a.size - 1}); a physical plant needs a proper model"
            )
        num_a, den_a = num_a / den_a[0], den_a / den_a[0]
        A, B, C, D = _tf_to_ss(num_a, den_a)
        return cls(A, B, C, D, input_delay=(float(delay),), tf_data=(num_a, den_a), **labels)

    @classmethod
    def from_zpk(
        cls, zeros: ArrayLike, poles: ArrayLike, gain: float, delay: float = 0.0, **labels: Unpack[PlantLabels]
    ) -> Plant:
        """A SISO plant ``gain * prod(s - z) / prod(s - p) * exp(-delay*s)``."""
        num = np.real_if_close(np.poly(np.atleast_1d(zeros))) * gain if np.size(zeros) else np.array([gain])
        den = np.real_if_close(np.poly(np.atleast_1d(poles))) if np.size(poles) else np.array([1.0])
        return cls.from_tf(np.real(num), np.real(den), delay, **labels)

    @classmethod
    def from_control(
        cls,
        system: control.StateSpace | control.TransferFunction,
        input_delay: ArrayLike | None = None,
        output_delay: ArrayLike | None = None,
        **labels: Unpack[PlantLabels],
    ) -> Plant:
        """Wrap a continuous python-control ``StateSpace`` or ``TransferFunction``."""
        import control

        if getattr(system, "dt", 0) not in (0, None):
            raise PlantError("expected a continuous-time system (dt = 0), found a discrete one")
        ss = control.ss(system)
        return cls(
            ss.A,
            ss.B,
            ss.C,
            ss.D,
            input_delay=_delay_values(input_delay),
            output_delay=_delay_values(output_delay),
            **labels,
        )

    # ------------------------------------------------------------------ properties
    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        return self.D.shape[1]

    @property
    def noutputs(self) -> int:
        return self.D.shape[0]

    @property
    def is_siso(self) -> bool:
        return self.ninputs == 1 and self.noutputs == 1

    @property
    def has_delay(self) -> bool:
        return any(self.input_delay) or any(self.output_delay)

    def total_delay(self, output: int = 0, input: int = 0) -> float:
        """The dead time of the channel ``output <- input`` in seconds."""
        return self.output_delay[output] + self.input_delay[input]

    def poles(self) -> np.ndarray:
        """Open-loop poles (eigenvalues of A)."""
        return np.linalg.eigvals(self.A) if self.nstates else np.zeros(0, dtype=complex)

    def is_stable(self) -> bool:
        """True when every open-loop pole has a negative real part."""
        return bool(np.all(self.poles().real < 0))

    # ------------------------------------------------------------------ responses
    def frequency_response(self, omega: ArrayLike) -> np.ndarray:
        """Exact complex frequency response, shape ``(p, m, len(omega))``, delays included."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        n, p, m = self.nstates, self.noutputs, self.ninputs
        out = np.empty((p, m, w.size), dtype=complex)
        if self.tf_data is not None:
            num, den = self.tf_data
            s = 1j * w
            out[0, 0] = np.polyval(num, s) / np.polyval(den, s)
        elif n == 0:
            out[:] = self.D[:, :, None]
        else:
            out[:] = _resolvent_response(self.A, self.B, self.C, self.D, 1j * w)
        if self.has_delay:
            li = np.asarray(self.input_delay)[None, :, None]
            lo = np.asarray(self.output_delay)[:, None, None]
            out = out * np.exp(-1j * w[None, None, :] * (li + lo))
        return out

    def dc_gain(self) -> np.ndarray:
        """Static gain matrix (p×m); inf where the plant integrates."""
        if self.nstates == 0:
            return self.D.copy()
        try:
            return self.D - self.C @ np.linalg.solve(self.A, self.B)
        except np.linalg.LinAlgError:
            gain = self.frequency_response([1e-12])[:, :, 0]
            return np.where(np.abs(gain) > 1e9, np.inf, gain.real)

    def step_response(self, t: ArrayLike, input: int = 0) -> np.ndarray:
        """Exact response of every output to a unit step at ``input``, shape ``(p, len(t))``.

        The delay-free response is computed by the matrix exponential on the
        given grid and shifted by each channel's dead time.
        """
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim != 1 or t_arr.size < 2 or np.any(np.diff(t_arr) <= 0):
            raise PlantError("step_response needs an increasing 1-D time grid of at least two points")
        result = np.zeros((self.noutputs, t_arr.size))
        for out in range(self.noutputs):
            delay = self.total_delay(out, input)
            shifted = t_arr - delay
            mask = shifted >= 0
            if np.any(mask):
                result[out, mask] = _delay_free_step(self, out, input, shifted[mask])
        return result

    # ------------------------------------------------------------------ transformations
    def subsystem(self, output: int, input: int) -> Plant:
        """The SISO channel ``output <- input`` (uncontrollable/unobservable states kept)."""
        return Plant(
            self.A,
            self.B[:, [input]],
            self.C[[output], :],
            self.D[[output], [input]].reshape(1, 1),
            input_delay=(self.input_delay[input] + self.output_delay[output],),
            input_names=(self.input_names[input],),
            output_names=(self.output_names[output],),
            input_units=(self.input_units[input],),
            output_units=(self.output_units[output],),
            name=f"{self.name}[{self.output_names[output]}<-{self.input_names[input]}]",
            delay_model=self.delay_model,
        )

    def tf(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator (delay excluded) of a SISO plant."""
        if not self.is_siso:
            raise PlantError(f"tf() needs a SISO plant, this one is {self.noutputs}x{self.ninputs}")
        if self.tf_data is not None:
            return self.tf_data
        import control

        sys = control.ss2tf(control.ss(self.A, self.B, self.C, self.D))
        return np.asarray(sys.num[0][0], float), np.asarray(sys.den[0][0], float)

    def with_delay(self, input_delay: ArrayLike | None = None, output_delay: ArrayLike | None = None) -> Plant:
        """The same plant with the given delays added to the present ones."""
        add_in = np.asarray(_delays(input_delay, self.ninputs, "input"))
        add_out = np.asarray(_delays(output_delay, self.noutputs, "output"))
        return replace(
            self,
            input_delay=tuple(np.asarray(self.input_delay) + add_in),
            output_delay=tuple(np.asarray(self.output_delay) + add_out),
        )

    def pade(self, order: int = 3) -> Plant:
        """A delay-free rational approximation: each delay replaced by a Padé of ``order``.

        States are ordered input-delay approximants, plant, output-delay
        approximants. Each approximant is realised in the normalised variable
        ``L s`` and balanced, so it stays well conditioned for short delays and
        high orders (a companion form of ``control.pade`` loses digits there).
        """
        if not self.has_delay:
            return self
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
            raise PlantError(f"the Padé order must be an integer of at least 1, found {order!r}")
        inputs = _block_diag_ss([_pade_ss(L, int(order)) for L in self.input_delay])
        outputs = _block_diag_ss([_pade_ss(L, int(order)) for L in self.output_delay])
        A, B, C, D = _series_ss(_series_ss(inputs, (self.A, self.B, self.C, self.D)), outputs)
        return replace(
            self,
            A=A,
            B=B,
            C=C,
            D=D,
            input_delay=(0.0,) * self.ninputs,
            output_delay=(0.0,) * self.noutputs,
            delay_model=f"pade-{order}",
            tf_data=None,
        )

    def series_input_lag(self, time_constants: ArrayLike) -> Plant:
        """Put a first-order lag ``1/(tau*s+1)`` in front of each input (tau = 0: none)."""
        taus = np.asarray(_delays(time_constants, self.ninputs, "lag"))
        keep = taus > 0
        if not np.any(keep):
            return self
        n, m = self.nstates, self.ninputs
        k = int(np.sum(keep))
        idx = np.flatnonzero(keep)
        A = np.zeros((n + k, n + k))
        B = np.zeros((n + k, m))
        A[:n, :n] = self.A
        Bp = self.B.copy()
        for row, j in enumerate(idx):
            A[n + row, n + row] = -1.0 / taus[j]
            B[n + row, j] = 1.0 / taus[j]
            A[:n, n + row] = self.B[:, j]
            Bp[:, j] = 0.0
        B[:n] = Bp
        C = np.hstack([self.C, self.D[:, idx]])
        D = self.D.copy()
        D[:, idx] = 0.0
        return replace(self, A=A, B=B, C=C, D=D, tf_data=None)

    def series_output_lag(self, time_constants: ArrayLike) -> Plant:
        """Put a first-order lag ``1/(tau*s+1)`` after each output (a sensor lag)."""
        taus = np.asarray(_delays(time_constants, self.noutputs, "lag"))
        keep = taus > 0
        if not np.any(keep):
            return self
        n, m, p = self.nstates, self.ninputs, self.noutputs
        idx = np.flatnonzero(keep)
        k = idx.size
        A = np.zeros((n + k, n + k))
        A[:n, :n] = self.A
        B = np.vstack([self.B, np.zeros((k, m))])
        C = np.zeros((p, n + k))
        C[:, :n] = self.C
        D = self.D.copy()
        for row, i in enumerate(idx):
            A[n + row, :n] = self.C[i] / taus[i]
            A[n + row, n + row] = -1.0 / taus[i]
            B[n + row] = self.D[i] / taus[i]
            C[i] = 0.0
            C[i, n + row] = 1.0
            D[i] = 0.0
        return replace(self, A=A, B=B, C=C, D=D, tf_data=None)

    def to_control(self) -> control.StateSpace:
        """The delay-free part as a python-control ``StateSpace`` (raises if delays remain)."""
        import control

        if self.has_delay:
            raise PlantError(
                f"plant {self.name!r} has dead time; python-control models are rational. "
                "Use plant.pade(order) for an approximation, or discretize(dt) for the exact sampled model"
            )
        return control.ss(self.A, self.B, self.C, self.D)

    def discretize(self, dt: float) -> DiscretePlant:
        """The exact ZOH sampled-data model at sample time ``dt`` (seconds).

        Input delays are exact: ``L = d*dt + tau`` with the integer part ``d``
        as a shift register and the fraction ``tau`` by the modified
        z-transform. Output delays must be whole samples unless the plant is
        SISO (then they are moved to the input, which is exact).
        """
        return _discretize(self, float(dt))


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

    def frequency_response(self, omega: ArrayLike) -> np.ndarray:
        """``G(exp(j*omega*dt))``, shape ``(p, m, len(omega))``."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        z = np.exp(1j * w * self.dt)
        n = self.nstates
        out = np.empty((self.noutputs, self.ninputs, w.size), dtype=complex)
        if n == 0:
            out[:] = self.D[:, :, None]
            return out
        out[:] = _resolvent_response(self.A, self.B, self.C, self.D, z)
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


def _resolvent_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``C (p I - A)^-1 B + D`` at each complex point ``p``, shape ``(outputs, inputs, len(points))``.

    In Hessenberg form (accurate), with the solves stacked: one LAPACK call per
    chunk of points instead of one numpy call per point (the verifier's
    margin refinement asks for thousands of single frequencies).
    """
    n = A.shape[0]
    H, Q = scipy.linalg.hessenberg(A, calc_q=True)
    Bh, Ch = Q.T @ B, C @ Q
    eye = np.eye(n)
    out = np.empty((C.shape[0], B.shape[1], points.size), dtype=complex)
    size = max(1, min(_RESOLVENT_CHUNK, _RESOLVENT_ENTRIES // max(n * n, 1)))
    for start in range(0, points.size, size):
        chunk = points[start : start + size]
        X = np.linalg.solve(chunk[:, None, None] * eye - H, np.broadcast_to(Bh, (chunk.size, *Bh.shape)))
        out[:, :, start : start + chunk.size] = np.moveaxis(Ch @ X + D, 0, -1)
    return out


def _tf_to_ss(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, ...]:
    """Controllable canonical form of a proper SISO transfer function (den monic)."""
    n = den.size - 1
    num_full = np.concatenate([np.zeros(den.size - num.size), num])
    d = num_full[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[d]])
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = (num_full[1:] - d * den[1:]).reshape(1, n)
    return A, B, C, np.array([[d]])


def _delay_free_step(plant: Plant, output: int, input: int, t: np.ndarray) -> np.ndarray:
    n = plant.nstates
    b = plant.B[:, input]
    c = plant.C[output]
    d = plant.D[output, input]
    if n == 0:
        return np.full(t.shape, d)
    # x(t) = integral_0^t exp(A s) ds b, from the augmented exponential (exact for any A).
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = plant.A
    M[:n, n] = b
    values = np.empty(t.shape)
    # step along the grid, reusing exp(M*dt) when spacing is uniform
    diffs = np.diff(np.concatenate([[0.0], t]))
    z = np.zeros(n + 1)
    z[n] = 1.0
    cache: dict[float, np.ndarray] = {}
    for k, h in enumerate(diffs):
        key = round(h, 15)
        E = cache.get(key)
        if E is None:
            E = scipy.linalg.expm(M * h)
            cache[key] = E
        z = E @ z
        values[k] = c @ z[:n] + d
    return values


def _pade_ss(delay: float, order: int) -> tuple[np.ndarray, ...]:
    """Balanced state-space realisation of the [order/order] Padé approximant of exp(-delay*s)."""
    if delay == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    n = order
    # exp(-x) ~ q(-x)/q(x), q(x) = sum_k c_k x^k, c_k = (2n-k)! n! / ((2n)! k! (n-k)!)
    f = math.factorial
    c = np.array([f(2 * n - k) * f(n) / (f(2 * n) * f(k) * f(n - k)) for k in range(n + 1)])
    den = c[::-1] / c[n]
    num = (c * (-1.0) ** np.arange(n + 1))[::-1] / c[n]
    A, B, C, D = _tf_to_ss(num, den)
    A, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    B, C = B / scale[:, None], C * scale[None, :]
    # x = L s: (L s I - A)^-1 = (s I - A/L)^-1 / L
    return A / delay, B / delay, C, D


def _block_diag_ss(blocks: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
    return tuple(scipy.linalg.block_diag(*(block[i] for block in blocks)) for i in range(4))


def _series_ss(first: tuple[np.ndarray, ...], second: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """``u -> first -> second -> y`` with the states of ``first`` before those of ``second``."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = A1
    A[n1:, :n1] = B2 @ C1
    A[n1:, n1:] = A2
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


def _zoh_pieces(A: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(exp(A h), integral_0^h exp(A s) ds b) from one augmented matrix exponential."""
    n = A.shape[0]
    k = b.shape[1]
    M = np.zeros((n + k, n + k))
    M[:n, :n] = A
    M[:n, n:] = b
    E = scipy.linalg.expm(M * h)
    return E[:n, :n], E[:n, n:]


def _discretize(plant: Plant, dt: float) -> DiscretePlant:
    if not np.isfinite(dt) or dt <= 0:
        raise PlantError(f"the sample time must be positive and finite, found {dt!r}")
    in_delay = np.asarray(plant.input_delay, dtype=float)
    out_delay = np.asarray(plant.output_delay, dtype=float)
    if plant.is_siso and out_delay[0] > 0:
        in_delay = in_delay + out_delay
        out_delay = np.zeros(1)
    out_samples = out_delay / dt
    if np.any(np.abs(out_samples - np.round(out_samples)) > 1e-6 * np.maximum(1.0, out_samples)):
        raise PlantError(
            f"output delays {out_delay.tolist()} s are not whole multiples of the sample time "
            f"{dt} s; for a MIMO plant put the dead time on the inputs, or choose a sample time "
            "that divides the output delays"
        )
    out_shift = np.round(out_samples).astype(int)

    n, m, p = plant.nstates, plant.ninputs, plant.noutputs
    Phi, _ = _zoh_pieces(plant.A, np.zeros((n, 0)), dt)
    # Per input j: L = d*dt + tau, 0 <= tau < dt.
    blocks_now = np.zeros((n, m))  # multiplies u_{k-d}
    blocks_prev = np.zeros((n, m))  # multiplies u_{k-d-1}
    d_int = np.zeros(m, dtype=int)
    frac = np.zeros(m)
    for j in range(m):
        ratio = in_delay[j] / dt
        d = int(np.floor(ratio + _DELAY_TOL))
        tau = in_delay[j] - d * dt
        if tau < _DELAY_TOL * dt:
            tau = 0.0
        d_int[j], frac[j] = d, tau
        bj = plant.B[:, [j]]
        _, gamma_now = _zoh_pieces(plant.A, bj, dt - tau)
        blocks_now[:, j] = gamma_now[:, 0]
        if tau > 0:
            _, gamma_tau = _zoh_pieces(plant.A, bj, tau)
            E_rest, _ = _zoh_pieces(plant.A, np.zeros((n, 0)), dt - tau)
            blocks_prev[:, j] = (E_rest @ gamma_tau)[:, 0]

    # Shift register per input holds u_{k-1}, ..., u_{k-r_j}, r_j = d_j (+1 when tau>0).
    reg_len = [int(d_int[j] + (1 if frac[j] > 0 else 0)) for j in range(m)]
    offsets = np.cumsum([0] + reg_len)
    nreg = int(offsets[-1])
    N = n + nreg
    A = np.zeros((N, N))
    B = np.zeros((N, m))
    C = np.zeros((p, N))
    D = np.zeros((p, m))
    A[:n, :n] = Phi
    C[:, :n] = plant.C

    def register_index(j: int, lag: int) -> int:
        """State index holding u_{k-lag} of input j (lag >= 1)."""
        return n + int(offsets[j]) + lag - 1

    for j in range(m):
        r = reg_len[j]
        for lag in range(1, r + 1):
            row = register_index(j, lag)
            if lag == 1:
                B[row, j] = 1.0
            else:
                A[row, register_index(j, lag - 1)] = 1.0
        # x_{k+1} += blocks_now u_{k-d} + blocks_prev u_{k-d-1}
        d = d_int[j]
        if d == 0:
            B[:n, j] += blocks_now[:, j]
        else:
            A[:n, register_index(j, d)] += blocks_now[:, j]
        if frac[j] > 0:
            A[:n, register_index(j, d + 1)] += blocks_prev[:, j]
        # y_k = C x_k + D u(kT - L): u_{k-d} if tau == 0 else u_{k-d-1}
        lag_y = d + (1 if frac[j] > 0 else 0)
        if lag_y == 0:
            D[:, j] += plant.D[:, j]
        else:
            C[:, register_index(j, lag_y)] += plant.D[:, j]

    # Whole-sample output delays: shift registers on the outputs.
    if np.any(out_shift > 0):
        A, B, C, D = _add_output_shifts(A, B, C, D, out_shift)

    has_delay = np.any(in_delay > 0) or np.any(out_shift > 0)
    method = "exact: shift register + modified z-transform" if has_delay else "exact ZOH (no delay)"
    return DiscretePlant(
        A,
        B,
        C,
        D,
        dt,
        plant.input_names,
        plant.output_names,
        plant.input_units,
        plant.output_units,
        plant.name,
        method,
    )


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


@overload
def siso_channel(plant: Plant, output: int, input: int) -> Plant: ...
@overload
def siso_channel(plant: DiscretePlant, output: int, input: int) -> DiscretePlant: ...
def siso_channel(plant: Plant | DiscretePlant, output: int, input: int) -> Plant | DiscretePlant:
    """The channel ``output <- input`` of a continuous or sampled plant (the plant itself when SISO).

    Raises
    ------
    PlantError
        When ``plant`` is not a plant or the channel does not exist.
    """
    if not isinstance(plant, (Plant, DiscretePlant)):
        raise PlantError(f"expected a Plant or DiscretePlant, found {type(plant).__name__}")
    if not (0 <= output < plant.noutputs and 0 <= input < plant.ninputs):
        raise PlantError(
            f"channel output={output}, input={input} does not exist: the plant has "
            f"{plant.noutputs} output(s) and {plant.ninputs} input(s)"
        )
    if plant.noutputs == 1 and plant.ninputs == 1:
        return plant
    return plant.subsystem(output, input)
