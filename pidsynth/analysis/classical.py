"""The loop that ``pidsynth analyze``'s classical options work on, and the open-loop poles of a plant.

:func:`classical_loop` turns what the user gave (a characteristic polynomial,
an open loop ``L`` in s or z, or a plant) together with a controller and a
sample time into a :class:`ClassicalLoop`: either the characteristic
polynomial itself, or the open loop ``L = C·P`` (continuous) or
``L(z) = C(z)·G(z)`` with ``G(z)`` the exact ZOH model of the plant and
``C(z)`` the controller's recurrence (sampled), whose characteristic equation
is ``1 + L = 0``. From it come the polynomial for the Routh or Jury test, the
``num/den`` pair of a root locus and the ``G(z)`` of a w-transform.

:func:`open_loop_factors` factors ``det(sI - A)`` of a plant along the
strongly connected blocks of ``A`` (a block-triangular permutation), so
decoupled axes give one factor each; a factor of degree 1 or 2 is computed
from the matrix entries themselves, e.g. ``s^2 + (2 b/M) s + 2 k/M`` for a
mass-spring-damper axis, whose positive coefficients prove it stable.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import scipy

from pidsynth.analysis.gainpoly import GainPolynomial
from pidsynth.analysis.polyexpr import ParsedExpression
from pidsynth.analysis.stability import RouthTable, routh_table
from pidsynth.analysis.wplane import zoh_pulse_transfer_function
from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant

__all__ = [
    "CharacteristicFactor",
    "ClassicalLoop",
    "classical_loop",
    "controller_polynomials",
    "open_loop_factors",
    "sampled_controller_polynomials",
]

_ONE = GainPolynomial(((Fraction(1),),), "s")


def _times(a: GainPolynomial, b: GainPolynomial, variable: str) -> GainPolynomial:
    """The product of two polynomials in the variable (coefficients polynomial in K)."""
    out: list[dict[int, Fraction]] = [{} for _ in range(a.degree + b.degree + 1)]
    for i, p in enumerate(a.coefficients):
        for j, q in enumerate(b.coefficients):
            for u, x in enumerate(p):
                for v, y in enumerate(q):
                    out[i + j][u + v] = out[i + j].get(u + v, Fraction(0)) + x * y
    return GainPolynomial(
        tuple(tuple(c.get(k, Fraction(0)) for k in range(max(c, default=-1) + 1)) for c in out), variable
    )


def _plus(a: GainPolynomial, b: GainPolynomial, variable: str) -> GainPolynomial:
    size = max(a.degree, b.degree) + 1
    rows_a = [()] * (size - len(a.coefficients)) + list(a.coefficients)
    rows_b = [()] * (size - len(b.coefficients)) + list(b.coefficients)
    out = []
    for p, q in zip(rows_a, rows_b):
        width = max(len(p), len(q))
        out.append(
            tuple((p[k] if k < len(p) else Fraction(0)) + (q[k] if k < len(q) else Fraction(0)) for k in range(width))
        )
    return GainPolynomial(tuple(out), variable)


def _trim(poly: np.ndarray) -> np.ndarray:
    out = np.trim_zeros(np.asarray(poly, dtype=float), "f")
    return out if out.size else np.zeros(1)


def controller_polynomials(gains: PIDGains) -> tuple[np.ndarray, np.ndarray]:
    """``C(s) = kp + ki/s + kd s/(tf s + 1)`` as ``(num, den)``, highest power first.

    The feedback path of the controller: the setpoint weights ``b``, ``c`` do
    not enter the characteristic polynomial. Without a filter (``tf = 0``) the
    derivative is ideal and ``num`` has the higher degree.
    """
    den = np.array([1.0])
    if gains.ki:
        den = np.polymul(den, [1.0, 0.0])
    if gains.kd and gains.tf > 0:
        den = np.polymul(den, [gains.tf, 1.0])
    num = gains.kp * den
    if gains.ki:
        num = np.polyadd(num, gains.ki * np.polydiv(den, [1.0, 0.0])[0])
    if gains.kd:
        rest = np.polydiv(den, [gains.tf, 1.0])[0] if gains.tf > 0 else den
        num = np.polyadd(num, gains.kd * np.polymul([1.0, 0.0], rest))
    return _trim(num), _trim(den)


def sampled_controller_polynomials(gains: PIDGains, dt: float, method: str) -> tuple[np.ndarray, np.ndarray]:
    """``C(z)`` of the controller's recurrence at ``dt`` (feedback path), highest power of z first."""
    try:
        recurrence = discretize_pid(gains, dt, method)
    except ValueError as exc:
        raise NotApplicableError(str(exc)) from exc
    size = max(len(recurrence.by), len(recurrence.a))
    num = np.array(list(recurrence.by) + [0.0] * (size - len(recurrence.by)))
    den = np.array(list(recurrence.a) + [0.0] * (size - len(recurrence.a)))
    return _trim(num), _trim(den)


@dataclass(frozen=True)
class ClassicalLoop:
    """A characteristic polynomial, or an open loop ``L = numerator/denominator`` with ``1 + L = 0``.

    Attributes
    ----------
    numerator, denominator
        The polynomial (denominator 1), or ``L``; coefficients may depend on K.
    variable
        ``"s"``, ``"z"``, or None for a coefficient list (its variable is the test's).
    is_polynomial
        True when ``numerator`` is the characteristic polynomial itself.
    delay
        A continuous dead time left in ``L`` (no characteristic polynomial then).
    sample_time
        The sample time of a z-loop, when known.
    description
        What the loop is, e.g. ``"L(z) = C(z)·G(z), G(z) the ZOH model of the plant at 0.1 s"``.
    """

    numerator: GainPolynomial
    denominator: GainPolynomial
    variable: str | None
    is_polynomial: bool
    delay: float
    sample_time: float | None
    description: str

    @property
    def has_gain(self) -> bool:
        return self.numerator.has_gain or self.denominator.has_gain

    def _no_delay(self) -> None:
        if self.delay:
            raise NotApplicableError(
                f"the loop has a dead time of {self.delay:g} s, so it has no characteristic polynomial; "
                "give --sample-time for the sampled loop (its z-polynomial is exact), or a rational model"
            )

    def characteristic(self, variable: str) -> GainPolynomial:
        """The characteristic polynomial (``den + num`` of an open loop), in ``variable`` if it has none."""
        self._no_delay()
        name = self.variable or variable
        if self.is_polynomial:
            return GainPolynomial(self.numerator.coefficients, name)
        return _plus(self.denominator, self.numerator, name)

    def locus(self) -> tuple[np.ndarray, np.ndarray]:
        """``(num, den)`` with the characteristic equation ``1 + K num/den = 0`` (numbers, highest power first).

        An open loop without K is multiplied by the locus gain K; with K (or for
        a polynomial) the characteristic polynomial is split as ``den + K num``.
        """
        self._no_delay()
        if not self.has_gain:
            if self.is_polynomial:
                raise NotApplicableError(
                    "the root locus needs the gain K: the characteristic polynomial has none; write it as "
                    "den + K*num (e.g. '(z-1)^2 + K*(z+1)') or give the open loop (e.g. '(z+1)/(z-1)^2')"
                )
            return self.numerator.at(), self.denominator.at()
        try:
            den, num = self.characteristic(self.variable or "s").split()
        except ValueError as exc:
            raise NotApplicableError(str(exc)) from None
        if not np.any(num):
            raise NotApplicableError("K cancels out of the characteristic polynomial; it has no root locus in K")
        if not np.any(den):
            raise NotApplicableError(
                "the characteristic polynomial is K times a polynomial: its roots do not move with K"
            )
        return _trim(num), _trim(den)

    def pulse(self) -> tuple[np.ndarray, np.ndarray]:
        """``G(z) = (num, den)`` of a z-loop without K (for the w-transform)."""
        if self.variable != "z" or self.is_polynomial:
            raise NotApplicableError(
                "the w-transform needs a sampled plant: a plant in s with --sample-time (ZOH), or G(z) in z"
            )
        if self.has_gain:
            raise NotApplicableError("the w-transform needs numbers: write G(z) without the gain K")
        return self.numerator.at(), self.denominator.at()


def _exact(values: np.ndarray, variable: str) -> GainPolynomial:
    return GainPolynomial.from_numbers([float(v) for v in values], variable)


def classical_loop(
    target: ParsedExpression | Plant,
    gains: PIDGains | None = None,
    *,
    sample_time: float | None = None,
    method: str = "tustin",
) -> ClassicalLoop:
    """The loop of ``target`` with the controller ``gains`` (None: none), sampled at ``sample_time`` if given.

    Raises
    ------
    NotApplicableError
        For a controller with a characteristic polynomial, a polynomial in s
        with a sample time, K in a plant that is to be sampled, a controller in
        a z-loop without a sample time, or a MIMO plant.
    """
    if isinstance(target, ParsedExpression) and target.is_polynomial:
        if gains is not None:
            raise NotApplicableError(
                "the target is a characteristic polynomial already; a controller applies to a plant or an open loop"
            )
        if sample_time is not None and target.variable == "s":
            raise NotApplicableError("a polynomial in s cannot be sampled; give the plant, or the polynomial in z")
        return ClassicalLoop(
            target.numerator, _ONE, target.variable, True, 0.0, sample_time, "the characteristic polynomial as given"
        )
    if isinstance(target, Plant):
        if not target.is_siso:
            raise NotApplicableError(
                f"the classical tests need a single loop; the plant has {target.noutputs} outputs and "
                f"{target.ninputs} inputs"
            )
        num_s, den_s = target.tf()
        numerator, denominator = _exact(num_s, "s"), _exact(den_s, "s")
        variable: str = "s"
        delay = float(target.total_delay(0, 0))
        has_gain = False
    else:
        numerator, denominator = target.numerator, target.denominator
        variable = target.variable or "s"
        delay = float(target.delay)
        has_gain = target.has_gain
    if variable == "s":
        if sample_time is None:
            if gains is not None:
                num_c, den_c = controller_polynomials(gains)
                numerator = _times(numerator, _exact(num_c, "s"), "s")
                denominator = _times(denominator, _exact(den_c, "s"), "s")
            text = "1 + L(s) = 0, " + ("L(s) = C(s) P(s)" if gains is not None else "L(s) as given")
            return ClassicalLoop(numerator, denominator, "s", False, delay, None, text)
        if has_gain:
            raise NotApplicableError(
                "K cannot be sampled with the plant: write the plant without K (the root-locus gain multiplies it)"
            )
        plant = target if isinstance(target, Plant) else Plant.from_tf(numerator.at(), denominator.at(), delay)
        g = zoh_pulse_transfer_function(plant, sample_time)
        numerator, denominator = _exact(g.num, "z"), _exact(g.den, "z")
        origin = f"G(z), the ZOH model of the plant at T = {sample_time:g} s"
    else:
        origin = "G(z) as given"
    if gains is not None:
        if sample_time is None:
            raise NotApplicableError("a controller in a z-loop needs the sample time (--sample-time) to be discretized")
        num_c, den_c = sampled_controller_polynomials(gains, sample_time, method)
        numerator = _times(numerator, _exact(num_c, "z"), "z")
        denominator = _times(denominator, _exact(den_c, "z"), "z")
        text = f"1 + L(z) = 0, L(z) = C(z) G(z), C(z) by {method}, {origin}"
    elif origin == "G(z) as given":
        text = "1 + L(z) = 0, L(z) as given"
    else:
        text = f"1 + L(z) = 0, L(z) = {origin}"
    return ClassicalLoop(numerator, denominator, "z", False, 0.0, sample_time, text)


@dataclass(frozen=True)
class CharacteristicFactor:
    """One factor of ``det(sI - A)``: the characteristic polynomial of a strongly connected block of A.

    Attributes
    ----------
    coefficients
        Monic, highest power first.
    states
        The plant states of the block (0-based).
    from_entries
        True when the coefficients were computed from the matrix entries
        (blocks of one or two states), False when from the block's eigenvalues.
    routh
        The Routh array of the factor.
    """

    coefficients: np.ndarray
    states: tuple[int, ...]
    from_entries: bool
    routh: RouthTable

    @property
    def positive_coefficients(self) -> bool:
        """All coefficients positive: necessary for stability, and sufficient up to degree 2."""
        return bool(np.all(self.coefficients > 0))


def open_loop_factors(plant: Plant) -> tuple[CharacteristicFactor, ...]:
    """``det(sI - A)`` of the plant as the product of its blocks' characteristic polynomials.

    The states are split into the strongly connected components of the graph
    of A's non-zero entries; ordering them topologically makes A block
    triangular, so its characteristic polynomial is the product of the
    diagonal blocks' (dead time does not enter it).

    Examples
    --------
    A mass-spring-damper ``x'' = -(2k/M) x - (2b/M) x'`` with 2k/M = 1e5, 2b/M = 12.5:

    >>> f, = open_loop_factors(Plant.from_tf([1], [1, 12.5, 1e5]))
    >>> f.coefficients.tolist(), f.positive_coefficients, f.routh.is_stable
    ([1.0, 12.5, 100000.0], True, True)
    """
    A = np.asarray(plant.A, dtype=float)
    n = A.shape[0]
    if n == 0:
        return ()
    count, labels = scipy.sparse.csgraph.connected_components(A != 0, directed=True, connection="strong")
    factors = []
    for label in range(count):
        states = tuple(int(i) for i in np.flatnonzero(labels == label))
        block = A[np.ix_(states, states)]
        if len(states) == 1:
            coefficients = np.array([1.0, -block[0, 0]])
        elif len(states) == 2:
            trace = block[0, 0] + block[1, 1]
            det = block[0, 0] * block[1, 1] - block[0, 1] * block[1, 0]
            coefficients = np.array([1.0, -trace, det])
        else:
            coefficients = np.real(np.poly(block))
        factors.append(CharacteristicFactor(coefficients, states, len(states) <= 2, routh_table(coefficients)))
    factors.sort(key=lambda f: f.states[0])
    return tuple(factors)
