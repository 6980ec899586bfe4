"""One loop's controller as a transfer function: continuous ``C(s)`` or the exported recurrence's ``C(z)``.

A loop's control law (see :mod:`pidsynth.controller.gains`) has two paths::

    u = C_r r - C_y y

``C_y`` (the *feedback path*, from ``-y`` to ``u``) is the one in the loop gain and in every
margin; ``C_r`` (the *reference path*) differs from it only by the setpoint weights ``b`` and
``c``. For a 1-DOF loop (``b = c = 1``) both are the error-driven ``C(s) = kp + ki/s + kd s/(tf s + 1)``.

A sampled design runs the recurrence of :func:`~pidsynth.controller.discretize.discretize_pid`;
its transfer function is ``C(z) = sum_j by_j z^-j / sum_i a_i z^-i`` (``br`` for the reference
path), with the sample time as python-control's ``dt``. Both paths share one denominator, as in
the exported recurrence.

python-control is imported inside the functions that need it: importing pidsynth does not load it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from pidsynth.controller.discretize import Method, Recurrence, discretize_pid
from pidsynth.controller.gains import PIDGains, Structure

if TYPE_CHECKING:
    import control

__all__ = [
    "ControllerPath",
    "LoopController",
    "pid_polynomials",
    "pid_transfer_function",
    "recurrence_transfer_function",
]

#: ``"y"``: the feedback path ``C_y`` (from ``-y`` to ``u``); ``"r"``: the reference path ``C_r``
ControllerPath = Literal["y", "r"]


def _check_path(path: str) -> None:
    if path not in ("y", "r"):
        raise ValueError(f"path must be 'y' (feedback, from -y to u) or 'r' (reference, from r to u), found {path!r}")


def pid_polynomials(gains: PIDGains, path: ControllerPath = "y") -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of a continuous PID path, coefficients of descending powers of ``s``.

    Parameters
    ----------
    gains
        The loop's gains.
    path
        ``"y"`` for ``C_y = kp + ki/s + kd s/(tf s + 1)``, ``"r"`` for
        ``C_r = b kp + ki/s + c kd s/(tf s + 1)``.

    Returns
    -------
    tuple of numpy.ndarray
        ``(num, den)``. A term whose gain is zero is left out (a PI has the
        denominator ``s``); both paths share the denominator. An unfiltered
        derivative (``tf = 0``) makes the numerator one degree higher than the
        denominator (improper).
    """
    _check_path(path)
    p_gain = gains.kp if path == "y" else gains.kp * gains.b
    d_gain = gains.kd if path == "y" else gains.kd * gains.c
    num = np.array([p_gain])
    den = np.array([1.0])
    if gains.ki != 0:
        # kp + ki/s = (kp s + ki) / s
        num = np.polyadd(np.polymul(num, [1.0, 0.0]), [gains.ki])
        den = np.polymul(den, [1.0, 0.0])
    if gains.kd != 0:
        # ... + kd s/(tf s + 1): over the common denominator den (tf s + 1)
        lag = np.array([gains.tf, 1.0]) if gains.tf > 0 else np.array([1.0])
        num = np.polyadd(np.polymul(num, lag), np.polymul([d_gain, 0.0], den))
        den = np.polymul(den, lag)
    return num, den


def pid_transfer_function(
    gains: PIDGains, path: ControllerPath = "y", *, name: str | None = None
) -> control.TransferFunction:
    """The continuous controller path as a python-control ``TransferFunction``.

    Parameters
    ----------
    gains
        The loop's gains.
    path
        ``"y"`` (feedback path ``C_y``, the default) or ``"r"`` (reference path ``C_r``).
    name
        The system's name in python-control (its default name when None).

    Returns
    -------
    control.TransferFunction
        ``C(s)`` (see :func:`pid_polynomials`).
    """
    import control

    num, den = pid_polynomials(gains, path)
    return control.tf(num, den, name=name) if name else control.tf(num, den)


def recurrence_transfer_function(
    recurrence: Recurrence, path: ControllerPath = "y", *, name: str | None = None
) -> control.TransferFunction:
    """A recurrence as a discrete python-control ``TransferFunction`` with ``dt`` its sample time.

    Parameters
    ----------
    recurrence
        The exported difference equation.
    path
        ``"y"`` for ``sum by_j z^-j / sum a_i z^-i`` (the feedback path, the
        default), ``"r"`` for the reference path with ``br``.
    name
        The system's name in python-control (its default name when None).

    Returns
    -------
    control.TransferFunction
        ``C(z)``, equal to :meth:`Recurrence.frequency_response` at ``z = exp(j omega dt)``.
    """
    import control

    _check_path(path)
    coeffs = recurrence.by if path == "y" else recurrence.br
    # Multiplying numerator and denominator in z^-1 by z^n (n = the recurrence's order) turns the
    # coefficient lists into polynomials in descending powers of z, as python-control reads them;
    # the lists have equal length, so no coefficient shifts.
    n = max(len(coeffs), len(recurrence.a))
    num = np.zeros(n)
    num[: len(coeffs)] = coeffs
    den = np.zeros(n)
    den[: len(recurrence.a)] = recurrence.a
    if name:
        return control.tf(num, den, recurrence.dt, name=name)
    return control.tf(num, den, recurrence.dt)


@dataclass(frozen=True)
class LoopController:
    """One loop's designed controller, as :meth:`pidsynth.SynthesisResult.controller` returns it.

    Attributes
    ----------
    name
        The loop's name.
    gains
        Its verified gains (parallel form, see :class:`~pidsynth.controller.gains.PIDGains`).
    structure
        The loop's structure (P, PI, PD or PID) as the design chose it.
    sample_time
        The controller's sample time in s; None for a continuous design.
    method
        The discretization of a sampled design (``tustin``, ...); None for a continuous design.
    prewarp
        The Tustin pre-warp frequency in rad/s, if any.
    """

    name: str
    gains: PIDGains
    structure: Structure
    sample_time: float | None = None
    method: Method | None = None
    prewarp: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "structure", Structure.parse(self.structure))
        if self.sample_time is not None:
            if not (math.isfinite(self.sample_time) and self.sample_time > 0):
                raise ValueError(f"loop {self.name}: the sample time must be > 0 s, found {self.sample_time!r}")
            object.__setattr__(self, "method", Method(self.method if self.method is not None else Method.TUSTIN))
        elif self.method is not None:
            raise ValueError(f"loop {self.name}: a continuous design (no sample time) has no discretization method")

    @property
    def sampled(self) -> bool:
        """Whether the design is sampled (runs a recurrence at :attr:`sample_time`)."""
        return self.sample_time is not None

    def recurrence(self, dt: float | None = None) -> Recurrence:
        """The loop's difference equation.

        Parameters
        ----------
        dt
            The sample time of a continuous design's recurrence (Tustin, as the
            verifier simulates it). A sampled design has its own; ``dt`` must
            then be None or equal to it.

        Returns
        -------
        Recurrence
            The exported recurrence of a sampled design.

        Raises
        ------
        ValueError
            For a continuous design without ``dt``, or a sampled one with another ``dt``.
        """
        if self.sample_time is None:
            if dt is None:
                raise ValueError(f"loop {self.name} is a continuous design: pass the sample time dt= of its recurrence")
            return discretize_pid(self.gains, dt, Method.TUSTIN)
        if dt is not None and not math.isclose(dt, self.sample_time, rel_tol=1e-12):
            raise ValueError(
                f"loop {self.name} was designed at the sample time {self.sample_time:g} s, not {dt:g} s; "
                "re-synthesize for another sample time"
            )
        return discretize_pid(self.gains, self.sample_time, self.method or Method.TUSTIN, prewarp=self.prewarp)

    def to_control(self, path: ControllerPath = "y") -> control.TransferFunction:
        """The controller as a python-control ``TransferFunction``.

        Parameters
        ----------
        path
            ``"y"`` (the default): the feedback path ``C_y``, from ``-y`` to ``u``,
            the one in the loop gain ``L = G C_y``; the closed loop of a 1-DOF
            loop is ``control.feedback(C * G)``. ``"r"``: the reference path
            ``C_r`` (setpoint weights ``b`` and ``c``); with both,
            ``y = control.feedback(G, C_y) * C_r`` from ``r``.

        Returns
        -------
        control.TransferFunction
            ``C(s) = kp + ki/s + kd s/(tf s + 1)`` for a continuous design;
            for a sampled design the exported recurrence's ``C(z)`` with
            ``dt`` = :attr:`sample_time`. Named after the loop.
        """
        if self.sample_time is None:
            return pid_transfer_function(self.gains, path, name=self.name)
        return recurrence_transfer_function(self.recurrence(), path, name=self.name)
