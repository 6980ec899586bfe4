"""Luyben's biggest log modulus ``L_cm`` of decentralized loops, as one requirement.

W. L. Luyben, "Simple method for tuning SISO controllers in multivariable systems", Ind. Eng. Chem.
Process Des. Dev. 25(3), 654-660 (1986), measures the robustness of the coupled loops of a diagonal
controller ``C = diag(C_i)`` on the paired plant ``G`` (loops x loops) by

    ``L_cm = max_w 20 log10 |W(jw) / (1 + W(jw))|``,  ``W = -1 + det(I + G C)``,

the peak of the complementary sensitivity of one equivalent loop whose ``1 + W`` is the closed-loop
characteristic function of the multivariable Nyquist criterion. For a single loop ``W = G C`` and ``L_cm``
is the peak of ``|T|`` in dB. His rule asks for ``L_cm = 2N`` dB with ``N`` loops.

:class:`BiggestLogModulus` is verified on the dense grid with refinement around the peak (exact dead
times; exact ZOH for a sampled design). In the NLP it is a smooth pointwise condition at each grid
frequency: ``|W|^2 <= b^2 |1 + W|^2``, i.e. ``|det - 1|^2 <= b^2 |det|^2`` with ``b = 10^(limit/20)``
after the frequency back-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from pidsynth.analysis.interaction import biggest_log_modulus
from pidsynth.constraints.base import BACKOFF_FREQUENCY, Evaluation, Instance, Measurement, Requirement
from pidsynth.constraints.mimo import complex_matrix, refined_grid
from pidsynth.constraints.symbolic import ComplexPair, determinant
from pidsynth.problem import Problem

__all__ = ["BiggestLogModulus", "log_modulus_row"]


def log_modulus_row(det: ComplexPair, bound: float) -> Any:
    """The row ``<= 0`` iff ``|det - 1| <= bound |det|``, i.e. ``|W/(1 + W)| <= bound`` with ``W = det - 1``.

    Parameters
    ----------
    det : ComplexPair
        ``det(I + G C)`` at one frequency (numbers or CasADi expressions).
    bound : float
        The largest allowed ``|W/(1 + W)|`` (absolute, > 0).

    Returns
    -------
    Any
        ``(|det - 1|^2 - bound^2 |det|^2) / (1 + bound^2 |det|^2)``: smooth everywhere, since the
        denominator is at least 1, and close to ``|W/(1 + W)|^2 / bound^2 - 1`` where ``|det|`` is large
        (low frequencies with integral action), so its scale is that of the other normalized rows.
    """
    w = det - ComplexPair(1.0, 0.0)
    w2 = w.re * w.re + w.im * w.im
    d2 = det.re * det.re + det.im * det.im
    b2 = bound * bound
    return (w2 - b2 * d2) / (1.0 + b2 * d2)


@dataclass(frozen=True)
class BiggestLogModulus(Requirement):
    """Luyben's biggest log modulus ``L_cm`` of the full decentralized loop, ``<= limit`` (dB).

    ``L_cm = max_w 20 log10 |W/(1 + W)|`` with ``W = -1 + det(I + G C)``, ``G`` the plant restricted to
    the paired outputs and inputs and ``C = diag(C_i)`` (Luyben 1986, "Simple method for tuning SISO
    controllers in multivariable systems", Ind. Eng. Chem. Process Des. Dev. 25, 654-660). Luyben's rule
    is a limit of ``2N`` dB for ``N`` loops. The requirement applies to the whole loop (one instance); it
    says nothing about stability by itself (the NLP always adds the stability row).

    Parameters
    ----------
    limit
        The largest allowed ``L_cm`` in dB (> 0: with integral action ``|W/(1 + W)| -> 1`` at low
        frequency, so no design reaches 0 dB or less).
    """

    kind: ClassVar[str] = "biggest_log_modulus"
    unit: ClassVar[str] = "dB"
    needs_mimo: ClassVar[bool] = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (math.isfinite(self.limit) and self.limit > 0):
            raise ValueError(
                f"biggest_log_modulus: expected a finite limit in dB > 0 (Luyben's rule: 2N dB for N loops), "
                f"found {self.limit:g}"
            )

    @property
    def bound(self) -> float:
        """The limit as the largest allowed ``|W/(1 + W)|`` (absolute)."""
        return float(10.0 ** (self.limit / 20.0))

    def instances(self, problem: Problem) -> list[Instance]:
        """One instance: the full loop."""
        return [Instance(None, None)]

    def _log_modulus(self, ev: Evaluation, omega: np.ndarray) -> np.ndarray:
        if ev.mimo is None:
            raise ValueError("biggest_log_modulus needs the MIMO frequency response of the loop (Evaluation.mimo)")
        paired, controllers = ev.mimo(omega)
        with np.errstate(invalid="ignore"):
            value = biggest_log_modulus(paired, controllers)
        # NaN only where det(I + G C) = 0 (a closed-loop pole on the axis): unbounded there
        return np.where(np.isnan(value), math.inf, value)

    def measure(self, ev: Evaluation, inst: Instance) -> Measurement:
        """``L_cm`` in dB: the peak on the grid, refined between the grid's neighbours of the peak."""
        if ev.mimo is None:
            return Measurement(math.nan, "no MIMO frequency response")
        coarse = self._log_modulus(ev, ev.omega)
        k = int(np.argmax(coarse))
        w = refined_grid(ev.omega, k)
        fine = self._log_modulus(ev, w)
        j = int(np.argmax(fine))
        value, where = (float(fine[j]), float(w[j])) if fine[j] > coarse[k] else (float(coarse[k]), float(ev.omega[k]))
        n = len(ev.problem.loops)
        return Measurement(value, f"at {where:.4g} rad/s (Luyben's rule for {n} loops: {2 * n} dB)", where)

    def constraints(self, sym: Any, inst: Instance) -> Any:
        """``|det(I + G C) - 1| <= b |det(I + G C)|`` at every grid frequency, ``b`` the backed-off limit."""
        import casadi as ca

        if sym.plant_loop is None or not sym.controller:
            return None
        bound = self.bound * (1 - BACKOFF_FREQUENCY)
        # det(I + G C) = det(I + C G): the side where the loop is broken does not matter
        rows = [log_modulus_row(determinant(complex_matrix(sym, k, "output")), bound) for k in range(len(sym.omega))]
        return ca.vertcat(*rows)

    def describe_limit(self) -> str:
        """The limit in dB, of the full loop."""
        return f"<= {self.limit:.4g} dB (biggest log modulus of the full loop)"
