"""LTI plants with exact dead time on inputs, outputs or every transfer-matrix element.

A :class:`Plant` is a continuous-time state-space model (A, B, C, D) plus a
dead time on each input and on each output. A process plant given as a matrix
of transfer functions, each element with its own dead time (the Wood–Berry
column: 1, 3, 7 and 3 min), cannot be written with input and output delays
alone; :meth:`Plant.from_transfer_matrix` realizes it with *delay channels*:
each element is driven by its input delayed by the element's own dead time
(:attr:`Plant.input_map`), and the states are the sum of the element orders.
Delays are kept exact:

* frequency responses multiply by ``exp(-j*omega*L)``;
* :meth:`Plant.discretize` gives the exact ZOH sampled-data model, the integer
  part of each delay as a shift register and the fractional part by the
  modified z-transform;
* step responses are the delay-free responses shifted in time.

A rational approximation (Padé) is made only when asked for, by
:meth:`Plant.pade`, and the result records it in :attr:`Plant.delay_model`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, TypedDict, Unpack, overload

import numpy as np
import scipy

from pidsynth.errors import PlantError
from pidsynth.plant.realization import (
    block_diagonal,
    delay_free_step,
    pade_state_space,
    series_connection,
    states_reached_from,
    states_seen_by,
    tf_to_state_space,
)
from pidsynth.plant.sampled import DiscretePlant, Resolvent, sample_state_space

if TYPE_CHECKING:
    import control
    from numpy.typing import ArrayLike

__all__ = ["DiscretePlant", "Plant", "PlantLabels", "siso_channel"]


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


def _check_map(input_map: tuple[int, ...] | None, channels: int) -> int:
    """The number of plant inputs of a delay-channel map (checked); ``channels`` when there is no map."""
    if input_map is None:
        return channels
    values = list(input_map)
    if len(values) != channels:
        raise PlantError(f"input_map needs one input index per column of B and D ({channels}), found {len(values)}")
    if any(isinstance(j, bool) or not isinstance(j, (int, np.integer)) or j < 0 for j in values):
        raise PlantError(f"input_map holds 0-based input indices, found {values}")
    m = max(values) + 1 if values else 0
    missing = sorted(set(range(m)) - set(values))
    if missing:
        raise PlantError(f"input_map: inputs {missing} feed no channel; every input must reach the plant")
    return m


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
    input_map
        None for an ordinary plant. Otherwise the plant has *delay channels*:
        column ``k`` of B and D is driven by the input ``input_map[k]``
        delayed by ``input_delay[k]`` (one entry per channel, not per input),
        so one input may reach different elements with different dead times.
        Every input feeds at least one channel. Made by
        :meth:`from_transfer_matrix`; every method accounts for it.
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
    input_map: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        A = _as_matrix(self.A, "A") if np.size(self.A) else np.zeros((0, 0))
        n = A.shape[0]
        if A.shape != (n, n):
            raise PlantError(f"A must be square, found shape {A.shape}")
        D = _as_matrix(self.D, "D")
        p, channels = D.shape
        m = _check_map(self.input_map, channels)
        if self.input_map is not None:
            object.__setattr__(self, "input_map", tuple(int(j) for j in self.input_map))
            object.__setattr__(self, "tf_data", None)
        B = _as_matrix(self.B, "B") if n else np.zeros((0, channels))
        C = _as_matrix(self.C, "C") if n else np.zeros((p, 0))
        if B.shape != (n, channels):
            raise PlantError(f"B must be {n}x{channels} to match A and D, found {B.shape}")
        if C.shape != (p, n):
            raise PlantError(f"C must be {p}x{n} to match A and D, found {C.shape}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)
        # np.size, not truthiness: delays may arrive as numpy arrays
        in_delay = self.input_delay if np.size(self.input_delay) else None
        out_delay = self.output_delay if np.size(self.output_delay) else None
        object.__setattr__(self, "input_delay", _delays(in_delay, channels, "input"))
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
        A, B, C, D = tf_to_state_space(num_a, den_a)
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

    @classmethod
    def from_transfer_matrix(
        cls,
        elements: Sequence[Sequence[Plant | float | None]] | control.TransferFunction,
        delays: ArrayLike | None = None,
        **labels: Unpack[PlantLabels],
    ) -> Plant:
        """A plant given as a matrix of transfer functions, each element with its own dead time.

        Parameters
        ----------
        elements
            Rows of SISO plants (each with its own delay, e.g. from
            :meth:`from_tf` or :func:`~pidsynth.plant.expression.parse_plant`),
            with ``0`` or None for a zero element; or a python-control MIMO
            ``TransferFunction``.
        delays
            With a python-control system: the dead time of every element
            (p×m, seconds; a scalar applies to all). Not allowed otherwise.
        **labels
            Signal names, units and the name (:class:`PlantLabels`).

        Returns
        -------
        Plant
            The realization with one block per nonzero element, so the states
            are the sum of the element orders. When every column shares one
            dead time it is an ordinary plant with input delays; otherwise it
            has delay channels (:attr:`input_map`), one per nonzero element.

        Examples
        --------
        The Wood–Berry column (minutes):

        >>> g = [[Plant.from_tf([12.8], [16.7, 1], 1.0), Plant.from_tf([-18.9], [21.0, 1], 3.0)],
        ...      [Plant.from_tf([6.6], [10.9, 1], 7.0), Plant.from_tf([-19.4], [14.4, 1], 3.0)]]
        >>> wb = Plant.from_transfer_matrix(g)
        >>> wb.nstates, wb.element_delays().tolist()
        (4, [[1.0, 3.0], [7.0, 3.0]])
        """
        rows = _transfer_rows(elements, delays)
        p = len(rows)
        m = len(rows[0])
        blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        channel_input: list[int] = []
        channel_delay: list[float] = []
        channel_output: list[int] = []
        for i, row in enumerate(rows):
            for j, element in enumerate(row):
                if element is None:
                    continue
                channels = element.channel_form()
                for k in range(channels.nchannels):
                    sub = replace(channels, B=channels.B[:, [k]], D=channels.D[:, [k]], input_delay=(0.0,))
                    blocks.append((sub.A, sub.B, sub.C, sub.D))
                    channel_input.append(j)
                    channel_output.append(i)
                    channel_delay.append(channels.input_delay[k] + channels.output_delay[0])
        used = set(channel_input)
        empty = [j for j in range(m) if j not in used]
        if empty:
            raise PlantError(f"transfer matrix: input column(s) {empty} are all zero; every input must reach an output")
        n = sum(b[0].shape[0] for b in blocks)
        A = np.zeros((n, n))
        B = np.zeros((n, len(blocks)))
        C = np.zeros((p, n))
        D = np.zeros((p, len(blocks)))
        at = 0
        for k, (Ak, Bk, Ck, Dk) in enumerate(blocks):
            size = Ak.shape[0]
            A[at : at + size, at : at + size] = Ak
            B[at : at + size, k] = Bk[:, 0]
            C[channel_output[k], at : at + size] = Ck[0]
            D[channel_output[k], k] = Dk[0, 0]
            at += size
        plant = cls(A, B, C, D, input_delay=tuple(channel_delay), input_map=tuple(channel_input), **labels)
        return plant.folded()

    # ------------------------------------------------------------------ properties
    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        return self.D.shape[1] if self.input_map is None else max(self.input_map, default=-1) + 1

    @property
    def noutputs(self) -> int:
        return self.D.shape[0]

    @property
    def is_siso(self) -> bool:
        return self.ninputs == 1 and self.noutputs == 1

    @property
    def has_delay(self) -> bool:
        return any(self.input_delay) or any(self.output_delay)

    @property
    def nchannels(self) -> int:
        """Columns of B and D: the inputs, or the delay channels when :attr:`input_map` is set."""
        return self.D.shape[1]

    def total_delay(self, output: int = 0, input: int = 0) -> float:
        """The dead time of the channel ``output <- input`` in seconds.

        With delay channels, the shortest dead time by which ``input`` reaches
        ``output`` (0 for an element that is structurally zero).
        """
        if self.input_map is None:
            return self.output_delay[output] + self.input_delay[input]
        element = self.subsystem(output, input)
        return min(element.input_delay, default=0.0)

    def element_delays(self) -> np.ndarray:
        """The dead time of every element ``output <- input`` (p×m, s); NaN where an element is zero."""
        out = np.full((self.noutputs, self.ninputs), np.nan)
        inputs = self.input_map if self.input_map is not None else range(self.nchannels)
        for i in range(self.noutputs):
            seen = states_seen_by(self.A, self.C[i])
            for k, j in enumerate(inputs):
                if self.D[i, k] != 0 or np.any(states_reached_from(self.A, self.B[:, k]) & seen):
                    delay = self.input_delay[k] + self.output_delay[i]
                    out[i, j] = delay if np.isnan(out[i, j]) else min(out[i, j], delay)
        return out

    def channel_matrix(self) -> np.ndarray:
        """``M`` (channels × inputs) with ``v = M u``: which input drives each column of B and D."""
        if self.input_map is None:
            return np.eye(self.nchannels)
        M = np.zeros((self.nchannels, self.ninputs))
        M[np.arange(self.nchannels), list(self.input_map)] = 1.0
        return M

    def channel_form(self) -> Plant:
        """The plant seen from its delay channels: an ordinary plant with one input per column of B.

        Its responses, multiplied on the right by :meth:`channel_matrix`, are this plant's.
        """
        if self.input_map is None:
            return self
        names = tuple(f"{self.input_names[j]}[{k}]" for k, j in enumerate(self.input_map))
        return replace(
            self,
            input_map=None,
            input_names=names,
            input_units=tuple(self.input_units[j] for j in self.input_map),
            tf_data=None,
        )

    def _from_channels(self, channels: Plant) -> Plant:
        """This plant's map and labels around a transformed :meth:`channel_form`."""
        return replace(
            channels,
            input_map=self.input_map,
            input_names=self.input_names,
            input_units=self.input_units,
        )

    def poles(self) -> np.ndarray:
        """Open-loop poles (eigenvalues of A)."""
        return np.linalg.eigvals(self.A) if self.nstates else np.zeros(0, dtype=complex)

    def is_stable(self) -> bool:
        """True when every open-loop pole has a negative real part."""
        return bool(np.all(self.poles().real < 0))

    # ------------------------------------------------------------------ responses
    @cached_property
    def resolvent(self) -> Resolvent:
        """``s -> C (sI - A)^-1 B + D`` (delays excluded), with the Hessenberg form of ``A`` computed once."""
        return Resolvent.of(self.A, self.B, self.C, self.D)

    def frequency_response(self, omega: ArrayLike) -> np.ndarray:
        """Exact complex frequency response, shape ``(p, m, len(omega))``, delays included."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        if self.input_map is not None:
            return np.einsum("pkw,km->pmw", self.channel_form().frequency_response(w), self.channel_matrix())
        n, p, m = self.nstates, self.noutputs, self.ninputs
        out = np.empty((p, m, w.size), dtype=complex)
        if self.tf_data is not None:
            num, den = self.tf_data
            s = 1j * w
            out[0, 0] = np.polyval(num, s) / np.polyval(den, s)
        elif n == 0:
            out[:] = self.D[:, :, None]
        else:
            out[:] = self.resolvent(1j * w)
        if self.has_delay:
            li = np.asarray(self.input_delay)[None, :, None]
            lo = np.asarray(self.output_delay)[:, None, None]
            out = out * np.exp(-1j * w[None, None, :] * (li + lo))
        return out

    def dc_gain(self) -> np.ndarray:
        """Static gain matrix (p×m); inf where the plant integrates."""
        if self.input_map is not None:
            per_channel = self.channel_form().dc_gain()
            out = np.zeros((self.noutputs, self.ninputs))
            for k, j in enumerate(self.input_map):
                out[:, j] += per_channel[:, k]
            return out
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
        if self.input_map is not None:
            channels = self.channel_form()
            ks = [k for k, j in enumerate(self.input_map) if j == input]
            return sum((channels.step_response(t_arr, k) for k in ks), np.zeros((self.noutputs, t_arr.size)))
        result = np.zeros((self.noutputs, t_arr.size))
        for out in range(self.noutputs):
            delay = self.total_delay(out, input)
            shifted = t_arr - delay
            mask = shifted >= 0
            if np.any(mask):
                result[out, mask] = delay_free_step(
                    self.A, self.B[:, input], self.C[out], float(self.D[out, input]), shifted[mask]
                )
        return result

    # ------------------------------------------------------------------ transformations
    def subsystem(self, output: int, input: int) -> Plant:
        """The SISO channel ``output <- input`` (uncontrollable/unobservable states kept).

        With delay channels, the element is reduced to the states its channels
        reach and the output sees (exact: the other states do not enter its
        transfer function), so an element of a transfer matrix comes back as
        the element itself, an ordinary SISO plant with its own dead time.
        """
        if self.input_map is not None:
            return self._element(output, input)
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

    def _element(self, output: int, input: int) -> Plant:
        labels: PlantLabels = {
            "input_names": (self.input_names[input],),
            "output_names": (self.output_names[output],),
            "input_units": (self.input_units[input],),
            "output_units": (self.output_units[output],),
            "name": f"{self.name}[{self.output_names[output]}<-{self.input_names[input]}]",
            "delay_model": self.delay_model,
        }
        ks = [k for k, j in enumerate(self.input_map or ()) if j == input]
        seen = states_seen_by(self.A, self.C[output])
        kept: list[int] = []
        states = np.zeros(self.nstates, dtype=bool)
        for k in ks:
            reached = states_reached_from(self.A, self.B[:, k]) & seen
            if np.any(reached) or self.D[output, k] != 0:
                kept.append(k)
                states |= reached
        if not kept:
            return Plant(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)), **labels)
        idx = np.flatnonzero(states)
        cols = np.asarray(kept, dtype=np.intp)
        A = self.A[np.ix_(idx, idx)]
        B = self.B[np.ix_(idx, cols)]
        C = self.C[output, idx].reshape(1, -1)
        D = self.D[output, cols].reshape(1, -1)
        delays = [self.input_delay[k] + self.output_delay[output] for k in kept]
        if all(d == delays[0] for d in delays):
            return Plant(
                A, B.sum(axis=1, keepdims=True), C, D.sum(axis=1, keepdims=True), input_delay=(delays[0],), **labels
            )
        return Plant(A, B, C, D, input_delay=tuple(delays), input_map=(0,) * len(kept), **labels)

    def with_inputs(self, other: Plant) -> Plant:
        """``[self other]``: the same outputs driven by this plant's inputs, then by ``other``'s.

        The states are both plants' (block diagonal); each input keeps its
        dead times. Used for disturbance inputs beside the manipulated ones.

        Raises
        ------
        PlantError
            When the outputs differ in number or in output delay.
        """
        if other.noutputs != self.noutputs:
            raise PlantError(f"expected a plant with {self.noutputs} outputs beside this one, found {other.noutputs}")
        if other.output_delay != self.output_delay:
            raise PlantError(
                f"the output delays differ ({list(self.output_delay)} s and {list(other.output_delay)} s); "
                "put the dead time into the elements instead"
            )
        first, second = self.channel_form(), other.channel_form()
        n1 = first.nstates
        A = scipy.linalg.block_diag(first.A, second.A)
        B = np.zeros((A.shape[0], first.nchannels + second.nchannels))
        B[:n1, : first.nchannels] = first.B
        B[n1:, first.nchannels :] = second.B
        own = self.input_map or range(self.ninputs)
        mapping = [*own, *(self.ninputs + j for j in (other.input_map or range(other.ninputs)))]
        return Plant(
            A,
            B,
            np.hstack([first.C, second.C]),
            np.hstack([first.D, second.D]),
            input_delay=(*first.input_delay, *second.input_delay),
            output_delay=self.output_delay,
            input_names=(*self.input_names, *other.input_names),
            output_names=self.output_names,
            input_units=(*self.input_units, *other.input_units),
            output_units=self.output_units,
            name=self.name,
            delay_model=self.delay_model,
            input_map=tuple(mapping),
        ).folded()

    def select_inputs(self, inputs: Sequence[int]) -> Plant:
        """The plant driven by ``inputs`` only (in that order), every element's dead time kept.

        States that only the other inputs reach are dropped (exact: they stay
        at rest). Used to set disturbance inputs aside.

        Raises
        ------
        PlantError
            When an index is out of range or repeated, or none is given.
        """
        chosen = [int(j) for j in inputs]
        if not chosen or len(set(chosen)) != len(chosen) or not all(0 <= j < self.ninputs for j in chosen):
            raise PlantError(f"expected distinct input indices in 0..{self.ninputs - 1}, found {chosen}")
        if chosen == list(range(self.ninputs)):
            return self
        form = self.channel_form()
        mapping = self.input_map if self.input_map is not None else tuple(range(self.ninputs))
        columns = [k for k, j in enumerate(mapping) if j in chosen]
        # states no chosen input reaches stay at rest: dropping them is exact
        reached = np.zeros(self.nstates, dtype=bool)
        for k in columns:
            reached |= states_reached_from(form.A, form.B[:, k])
        idx = np.flatnonzero(reached)
        return Plant(
            form.A[np.ix_(idx, idx)],
            form.B[np.ix_(idx, np.asarray(columns, dtype=np.intp))],
            form.C[:, idx],
            form.D[:, columns],
            input_delay=tuple(form.input_delay[k] for k in columns),
            output_delay=self.output_delay,
            input_names=tuple(self.input_names[j] for j in chosen),
            output_names=self.output_names,
            input_units=tuple(self.input_units[j] for j in chosen),
            output_units=self.output_units,
            name=self.name,
            delay_model=self.delay_model,
            input_map=tuple(chosen.index(mapping[k]) for k in columns),
        ).folded()

    def tf(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator (delay excluded) of a SISO plant."""
        if not self.is_siso:
            raise PlantError(f"tf() needs a SISO plant, this one is {self.noutputs}x{self.ninputs}")
        if self.tf_data is not None:
            return self.tf_data
        if self.input_map is not None:
            raise PlantError(
                f"plant {self.name!r} reaches its output through channels with different dead times; "
                "it has no single num/den (use frequency_response, or pade() for a rational model)"
            )
        # G(s) = C (sI - A)^-1 B + D: det(sI - A + a B C) = det(sI - A) (1 + a C (sI - A)^-1 B) for the
        # rank-one B C, so the numerator is (det(sI - A + a B C) - det(sI - A)) / a + D det(sI - A), from
        # numpy's characteristic polynomials (no python-control or scipy.signal import). B C is scaled to
        # A's size by a, so that what cancels in the difference is judged against the numerator's own
        # size, whatever the plant's gain and units.
        den = np.real(np.atleast_1d(np.poly(self.A))).astype(float) if self.nstates else np.ones(1)
        d = float(self.D[0, 0])
        bc = float(np.linalg.norm(self.B) * np.linalg.norm(self.C)) if self.nstates else 0.0
        if bc == 0.0:  # no path from the input to the output through the states
            return np.array([d]), den
        a = max(float(np.linalg.norm(self.A)), 1.0) / bc
        closed = np.real(np.atleast_1d(np.poly(self.A - a * self.B @ self.C)))
        num = (closed - den) / a + d * den
        # leading terms that cancel (the relative degree) are rounding noise of the two polynomials' size
        scale = (np.abs(closed) + np.abs(den)) / a + abs(d) * np.abs(den)
        lead = 0
        while lead < num.size - 1 and abs(num[lead]) <= 1e-12 * scale[lead]:
            lead += 1
        return num[lead:], den

    def with_delay(self, input_delay: ArrayLike | None = None, output_delay: ArrayLike | None = None) -> Plant:
        """The same plant with the given delays added to the present ones."""
        add_in = np.asarray(_delays(input_delay, self.ninputs, "input"))
        add_out = np.asarray(_delays(output_delay, self.noutputs, "output"))
        if self.input_map is not None:
            add_in = add_in[list(self.input_map)]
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
        if self.input_map is not None:
            return self._from_channels(self.channel_form().pade(order)).folded()
        inputs = block_diagonal([pade_state_space(L, int(order)) for L in self.input_delay])
        outputs = block_diagonal([pade_state_space(L, int(order)) for L in self.output_delay])
        A, B, C, D = series_connection(series_connection(inputs, (self.A, self.B, self.C, self.D)), outputs)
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
        if self.input_map is not None:
            # a lag commutes with the channel's dead time: one copy per channel
            return self._from_channels(self.channel_form().series_input_lag(taus[list(self.input_map)]))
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
        if self.input_map is not None:
            return self._from_channels(self.channel_form().series_output_lag(taus))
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
        plant = self.folded()
        return control.ss(plant.A, plant.B, plant.C, plant.D)

    def folded(self) -> Plant:
        """An ordinary plant (no :attr:`input_map`) with the same responses, where one exists.

        Channels of the same input are merged when their dead times are
        equal; otherwise the plant is returned unchanged.
        """
        if self.input_map is None:
            return self
        groups: dict[int, set[float]] = {}
        for k, j in enumerate(self.input_map):
            groups.setdefault(j, set()).add(self.input_delay[k])
        if any(len(delays) > 1 for delays in groups.values()):
            return self
        M = self.channel_matrix()
        return replace(
            self,
            B=self.B @ M,
            D=self.D @ M,
            input_delay=tuple(next(iter(groups[j])) for j in range(self.ninputs)),
            input_map=None,
        )

    def discretize(self, dt: float) -> DiscretePlant:
        """The exact ZOH sampled-data model at sample time ``dt`` (seconds).

        Input delays are exact: ``L = d*dt + tau`` with the integer part ``d``
        as a shift register and the fraction ``tau`` by the modified
        z-transform. Output delays must be whole samples unless the plant has
        one output (then they are moved to the inputs, which is exact). Delay
        channels are sampled one by one and summed per input.

        The model is computed once per sample time and plant (the verifier
        samples the same plant for every design it checks).
        """
        key = float(dt)
        known = self.sampled_models.get(key)
        if known is None:
            known = self._discretized(key)
            for matrix in (known.A, known.B, known.C, known.D):
                matrix.setflags(write=False)  # shared by every caller: nobody may change it in place
            self.sampled_models[key] = known
        return known

    def __getstate__(self) -> dict[str, object]:
        """The fields only: the computed caches (sampled models, resolvent) are not pickled."""
        return {k: v for k, v in self.__dict__.items() if k not in ("sampled_models", "resolvent")}

    @cached_property
    def sampled_models(self) -> dict[float, DiscretePlant]:
        """The sampled models computed so far, by sample time (s)."""
        return {}

    def _discretized(self, dt: float) -> DiscretePlant:
        sampled = sample_state_space(self.A, self.B, self.C, self.D, self.input_delay, self.output_delay, dt)
        M = self.channel_matrix()
        return DiscretePlant(
            sampled.A,
            sampled.B @ M,
            sampled.C,
            sampled.D @ M,
            dt,
            self.input_names,
            self.output_names,
            self.input_units,
            self.output_units,
            self.name,
            sampled.delay_method,
        )


# ---------------------------------------------------------------------- helpers
def _transfer_rows(
    elements: Sequence[Sequence[Plant | float | None]] | control.TransferFunction, delays: ArrayLike | None
) -> list[list[Plant | None]]:
    """The elements of a transfer matrix as rows of SISO plants (None for zero), checked."""
    if hasattr(elements, "num") and hasattr(elements, "den"):
        if getattr(elements, "dt", 0) not in (0, None):
            raise PlantError("expected a continuous-time TransferFunction (dt = 0), found a discrete one")
        num, den = elements.num, elements.den
        p, m = len(num), len(num[0])
        theta = np.broadcast_to(np.asarray(0.0 if delays is None else delays, dtype=float), (p, m))
        return [
            [
                Plant.from_tf(num[i][j], den[i][j], float(theta[i, j])) if np.any(np.asarray(num[i][j])) else None
                for j in range(m)
            ]
            for i in range(p)
        ]
    if delays is not None:
        raise PlantError("delays= is for a python-control TransferFunction; give each element its own delay")
    if isinstance(elements, Plant) or not isinstance(elements, Sequence) or not elements:
        raise PlantError("a transfer matrix is a non-empty list of rows, each a list of SISO plants (or 0)")
    rows: list[list[Plant | None]] = []
    for i, row in enumerate(elements):
        if isinstance(row, Plant) or not isinstance(row, Sequence):
            raise PlantError(f"transfer matrix row {i}: expected a list of elements, found {type(row).__name__}")
        if len(row) != len(elements[0]) or not row:
            raise PlantError(
                f"transfer matrix row {i} has {len(row)} elements, row 0 has {len(elements[0])}; rows must be equal"
            )
        out: list[Plant | None] = []
        for j, element in enumerate(row):
            if element is None or (not isinstance(element, Plant) and element == 0):
                out.append(None)
            elif not isinstance(element, Plant) or element.noutputs != 1 or element.ninputs != 1:
                found = (
                    f"a {element.noutputs}x{element.ninputs} plant"
                    if isinstance(element, Plant)
                    else type(element).__name__
                )
                raise PlantError(f"transfer matrix element ({i}, {j}): expected a SISO Plant or 0, found {found}")
            else:
                out.append(element)
        rows.append(out)
    return rows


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
