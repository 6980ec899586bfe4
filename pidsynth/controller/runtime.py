"""The runtime step of a deployed PID loop: the one definition of its limits and anti-windup.

An exported controller (:mod:`pidsynth.export`: C, Structured Text, the
Python class) implements exactly the step defined here, operation for
operation, so the tests can compare them sample by sample; the nonlinear
verification (:mod:`pidsynth.verification.nonlinear`) runs the same step in
closed loop with the plant's equations. It lives in the controller layer so
that both can use it: :mod:`pidsynth.export.reference` re-exports every name.

One step of a loop with sample time ``T``
-----------------------------------------
Loops **with integral action** (``a(z^-1) = (1 - z^-1) g(z^-1)``) run in the
velocity form, whose integrator state ``x`` is the only place windup can live::

    du_k = sum_j br_j r_(k-j) - sum_j by_j y_(k-j) - sum_(i>=1) g_i du_(k-i)
    v_k  = x_(k-1) + du_k                        (the linear controller output)
    u_k  = limit(v_k)                            (rate limit, then output limits)
    x_k  = v_k                                   anti_windup = none
    x_k  = x_(k-1) if v_k is outside the limits and du_k pushes further out,
           else v_k                              anti_windup = clamping
    x_k  = v_k + (T / Tt) (u_k - v_k)            anti_windup = back_calculation

Loops **without integral action** (P, PD) run in the direct form (the ``u``
history holds the linear output ``v``, so the limits never distort the
derivative filter)::

    v_k = sum_j br_j r_(k-j) - sum_j by_j y_(k-j) - sum_(i>=1) a_i v_(k-i)
    u_k = limit(v_k)

``limit(v) = min(max(min(max(v, u_prev - R T), u_prev + R T), u_min), u_max)``
with ``u_prev`` the previous output and ``R`` the rate limit (units/s).

Manual mode outputs ``limit(u_manual)`` and the integrator follows it
(``x_k = u_k``) while the histories keep running, so the return to automatic
is bumpless: the first automatic output is ``u_manual + du_k``. A loop
without integral action has no state to absorb the difference, so its return
to automatic is not bumpless. ``reset`` zeroes every state.

Without limits the velocity form equals the direct form up to rounding, so
the reference reproduces :meth:`Recurrence.simulate`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from pidsynth.errors import SpecError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "AntiWindup",
    "ControllerState",
    "ExportLoop",
    "StepResult",
    "simulate_controller",
    "step_controller",
    "with_limits",
]


class AntiWindup(StrEnum):
    """How the integrator state reacts to a limited output."""

    NONE = "none"
    CLAMPING = "clamping"
    BACK_CALCULATION = "back_calculation"


def _finite_tuple(values: object, what: str) -> tuple[float, ...]:
    """``values`` as a tuple of finite floats; any input is checked (coefficients may come from a result file)."""
    try:
        if not isinstance(values, Iterable):
            raise TypeError(f"{type(values).__name__} is not iterable")
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise SpecError(f"expected a list of numbers for {what}, found {values!r}; check the result file") from exc
    if not out or not all(math.isfinite(v) for v in out):
        raise SpecError(f"expected a non-empty list of finite numbers for {what}, found {values!r}")
    return out


@dataclass(frozen=True)
class ExportLoop:
    """One loop as it is exported: recurrence coefficients plus the implementation features.

    Attributes
    ----------
    name
        Loop label; becomes part of identifiers in the generated code (letters,
        digits and ``_``).
    br, by, a
        The recurrence ``u_k = sum br_j r_(k-j) - sum by_j y_(k-j) - sum a_i u_(k-i)``, ``a[0] = 1``.
    dt
        Sample time in seconds.
    method
        Discretization method's name (documentation only).
    u_min, u_max
        Output limits (``-inf``/``inf``: none).
    rate_limit
        Largest output change per second (``inf``: none).
    anti_windup
        :class:`AntiWindup` mode.
    tracking_time
        Back-calculation tracking time ``Tt`` in seconds (``None``: ``dt``, i.e. the
        integrator is reset to the limited output every sample).
    input_name, output_name, input_unit, output_unit
        The plant signals the loop drives and reads (documentation only).
    """

    name: str
    br: tuple[float, ...]
    by: tuple[float, ...]
    a: tuple[float, ...]
    dt: float
    method: str = "tustin"
    u_min: float = -math.inf
    u_max: float = math.inf
    rate_limit: float = math.inf
    anti_windup: AntiWindup = AntiWindup.CLAMPING
    tracking_time: float | None = None
    input_name: str = "u"
    output_name: str = "y"
    input_unit: str = ""
    output_unit: str = ""
    _g: tuple[float, ...] | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.name or not all(ch.isalnum() or ch == "_" for ch in self.name) or not self.name.isascii():
            raise SpecError(
                f"a loop name must be ASCII letters, digits and '_' to become an identifier, "
                f"found {self.name!r}; rename the loop"
            )
        br = _finite_tuple(self.br, f"br of loop {self.name}")
        by = _finite_tuple(self.by, f"by of loop {self.name}")
        a = _finite_tuple(self.a, f"a of loop {self.name}")
        if len(br) != len(by):
            raise SpecError(f"loop {self.name}: br and by must have the same length, found {len(br)} and {len(by)}")
        if a[0] != 1.0:
            raise SpecError(f"loop {self.name}: the denominator must start with a_0 = 1, found {a[0]!r}")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise SpecError(
                f"loop {self.name}: the sample time must be a positive number of seconds, found {self.dt!r}"
            )
        if math.isnan(self.u_min) or math.isnan(self.u_max) or not self.u_min < self.u_max:
            raise SpecError(f"loop {self.name}: expected u_min < u_max, found {self.u_min} and {self.u_max}")
        if not self.rate_limit > 0:
            raise SpecError(f"loop {self.name}: the rate limit must be > 0 per second, found {self.rate_limit}")
        mode = _anti_windup_mode(self.anti_windup, self.name)
        if self.tracking_time is not None and not (math.isfinite(self.tracking_time) and self.tracking_time > 0):
            raise SpecError(f"loop {self.name}: the tracking time must be > 0 s, found {self.tracking_time!r}")
        object.__setattr__(self, "br", br)
        object.__setattr__(self, "by", by)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "anti_windup", mode)
        object.__setattr__(self, "dt", float(self.dt))
        object.__setattr__(self, "_g", _velocity_denominator(a))

    @property
    def integral(self) -> bool:
        """True when the recurrence has a pole at z = 1 (then the velocity form runs)."""
        return self._g is not None

    @property
    def g(self) -> tuple[float, ...]:
        """The velocity-form denominator ``g`` with ``a = (1 - z^-1) g`` (integral loops only)."""
        if self._g is None:
            raise SpecError(f"loop {self.name} has no integral action, so it has no velocity form")
        return self._g

    @property
    def feedback(self) -> tuple[float, ...]:
        """Coefficients of the output history: ``g`` (integral loops) or ``a``."""
        return self._g if self._g is not None else self.a

    @property
    def tracking_gain(self) -> float:
        """Back-calculation gain ``T / Tt``."""
        return self.dt / (self.tracking_time if self.tracking_time is not None else self.dt)


def _anti_windup_mode(value: AntiWindup | str, loop_name: str) -> AntiWindup:
    try:
        return AntiWindup(value)
    except ValueError as exc:
        raise SpecError(
            f"loop {loop_name}: anti_windup must be one of {', '.join(m.value for m in AntiWindup)}, found {value!r}"
        ) from exc


def _velocity_denominator(a: tuple[float, ...]) -> tuple[float, ...] | None:
    total = math.fsum(a)
    if len(a) < 2 or abs(total) > 1e-9 * math.fsum(abs(v) for v in a):
        return None
    # synthetic division by (1 - z^-1); the remainder (sum of a) is zero up to rounding
    g = []
    acc = 0.0
    for v in a[:-1]:
        acc += v
        g.append(acc)
    return tuple(g)


@dataclass(frozen=True)
class ControllerState:
    """The state of one loop between samples (newest first in every history)."""

    r: tuple[float, ...]
    y: tuple[float, ...]
    w: tuple[float, ...]
    x: float
    u: float

    @staticmethod
    def zero(loop: ExportLoop) -> ControllerState:
        """The state after a reset: everything zero."""
        n = len(loop.br)
        return ControllerState((0.0,) * n, (0.0,) * n, (0.0,) * (len(loop.feedback) - 1), 0.0, 0.0)


@dataclass(frozen=True)
class StepResult:
    """The output of one step and the state for the next."""

    u: float
    state: ControllerState


def _limit(loop: ExportLoop, v: float, u_prev: float) -> float:
    if loop.rate_limit != math.inf:
        step = loop.rate_limit * loop.dt
        v = min(max(v, u_prev - step), u_prev + step)
    return min(max(v, loop.u_min), loop.u_max)


def step_controller(
    loop: ExportLoop, state: ControllerState, r: float, y: float, *, manual: bool = False, u_manual: float = 0.0
) -> StepResult:
    """One sample of the controller (see the module docstring for the exact semantics)."""
    rh = (float(r),) + state.r[:-1]
    yh = (float(y),) + state.y[:-1]
    # The order of the sums is part of the contract: every target adds in this order.
    acc = 0.0
    for j in range(len(loop.br)):
        acc += loop.br[j] * rh[j]
        acc -= loop.by[j] * yh[j]
    fb = loop.feedback
    for i in range(1, len(fb)):
        acc -= fb[i] * state.w[i - 1]
    if loop.integral:
        v = state.x + acc
        if manual:
            u = _limit(loop, u_manual, state.u)
            x = u
        else:
            u = _limit(loop, v, state.u)
            if loop.anti_windup is AntiWindup.CLAMPING:
                pushes_out = (v > loop.u_max and acc > 0.0) or (v < loop.u_min and acc < 0.0)
                x = state.x if pushes_out else v
            elif loop.anti_windup is AntiWindup.BACK_CALCULATION:
                x = v + loop.tracking_gain * (u - v)
            else:
                x = v
        w_new = acc
    else:
        v = acc
        u = _limit(loop, u_manual if manual else v, state.u)
        x = 0.0
        w_new = v
    w = ((w_new,) + state.w[:-1]) if state.w else ()
    return StepResult(u, ControllerState(rh, yh, w, x, u))


def simulate_controller(
    loop: ExportLoop,
    r: ArrayLike,
    y: ArrayLike,
    *,
    manual: ArrayLike | None = None,
    u_manual: ArrayLike | None = None,
    reset: ArrayLike | None = None,
) -> np.ndarray:
    """Outputs of the reference controller for sequences ``r`` and ``y`` from the zero state.

    ``manual`` (booleans), ``u_manual`` and ``reset`` (booleans: reset before
    that sample's step) are optional sequences of the same length.
    """
    r_arr = np.asarray(r, dtype=float).ravel()
    y_arr = np.asarray(y, dtype=float).ravel()
    n = r_arr.size
    if y_arr.size != n:
        raise ValueError(f"r and y must have the same length, found {n} and {y_arr.size}")
    man = np.zeros(n, bool) if manual is None else np.asarray(manual, dtype=bool).ravel()
    um = np.zeros(n) if u_manual is None else np.asarray(u_manual, dtype=float).ravel()
    rst = np.zeros(n, bool) if reset is None else np.asarray(reset, dtype=bool).ravel()
    if not (man.size == um.size == rst.size == n):
        raise ValueError("manual, u_manual and reset must have the length of r")
    state = ControllerState.zero(loop)
    out = np.empty(n)
    for k in range(n):
        if rst[k]:
            state = ControllerState.zero(loop)
        res = step_controller(loop, state, r_arr[k], y_arr[k], manual=bool(man[k]), u_manual=float(um[k]))
        out[k] = res.u
        state = res.state
    return out


def with_limits(
    loop: ExportLoop,
    *,
    u_min: float | None = None,
    u_max: float | None = None,
    rate_limit: float | None = None,
    anti_windup: AntiWindup | str | None = None,
    tracking_time: float | None = None,
) -> ExportLoop:
    """A copy of ``loop`` with the given implementation features replaced (None: keep)."""
    return replace(
        loop,
        u_min=loop.u_min if u_min is None else u_min,
        u_max=loop.u_max if u_max is None else u_max,
        rate_limit=loop.rate_limit if rate_limit is None else rate_limit,
        anti_windup=loop.anti_windup if anti_windup is None else _anti_windup_mode(anti_windup, loop.name),
        tracking_time=loop.tracking_time if tracking_time is None else tracking_time,
    )
