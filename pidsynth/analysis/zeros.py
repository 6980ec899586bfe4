"""Transmission zeros of a square plant: where its gain matrix loses rank.

The zeros are the finite generalized eigenvalues of the Rosenbrock system matrix pencil
``([[A, B], [C, D]], [[I, 0], [0, 0]])`` (Skogestad and Postlethwaite, *Multivariable Feedback
Control*, 2nd ed., §4.5): for a SISO plant the zeros of its numerator. A zero in the right half
plane limits how fast any controller can make the loops (the non-minimum-phase zero of the
quadruple tank at its P+ point). Dead times are left out: the zeros are those of the delay-free part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy

from pidsynth.errors import NotApplicableError
from pidsynth.plant.lti import Plant

__all__ = ["TransmissionZeros", "transmission_zeros"]

#: a generalized eigenvalue larger than this (relative to the plant's scale) is at infinity
_INFINITE = 1e8


@dataclass(frozen=True)
class TransmissionZeros:
    """The finite transmission zeros of a square plant (rad/s, s-plane), slowest first."""

    zeros: np.ndarray

    @property
    def right_half_plane(self) -> np.ndarray:
        """The zeros with a positive real part (non-minimum phase)."""
        return self.zeros[self.zeros.real > 0]

    @property
    def minimum_phase(self) -> bool:
        """True when no zero lies in the closed right half plane."""
        return not bool(np.any(self.zeros.real >= 0))


def transmission_zeros(plant: Plant) -> TransmissionZeros:
    """The transmission zeros of a square plant (its delay-free part).

    Parameters
    ----------
    plant
        A plant with as many inputs as outputs.

    Returns
    -------
    TransmissionZeros
        The finite zeros, sorted by magnitude.

    Raises
    ------
    NotApplicableError
        When the plant is not square.
    """
    if plant.ninputs != plant.noutputs:
        raise NotApplicableError(
            f"transmission zeros need as many inputs as outputs; the plant has {plant.ninputs} inputs and "
            f"{plant.noutputs} outputs"
        )
    # the delay channels of one input sum into its column: the delays are left out
    form = plant.channel_form()
    matrix = plant.channel_matrix() if plant.input_map is not None else np.eye(plant.ninputs)
    a, b, c, d = form.A, form.B @ matrix, form.C, form.D @ matrix
    n = a.shape[0]
    pencil = np.block([[a, b], [c, d]])
    identity = np.zeros_like(pencil)
    identity[:n, :n] = np.eye(n)
    values = scipy.linalg.eigvals(pencil, identity)
    scale = max(1.0, float(np.max(np.abs(a))) if n else 1.0)
    finite = values[np.isfinite(values) & (np.abs(values) < _INFINITE * scale)]
    return TransmissionZeros(np.asarray(sorted(finite, key=lambda z: (abs(z), z.imag)), dtype=complex))
