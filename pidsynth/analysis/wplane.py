"""The w-transform of a sampled plant and its Bode data (the discrete-control textbook chapter, section 4.7).

A sampled plant ``G(z)`` (the exact ZOH model, :func:`zoh_pulse_transfer_function`)
is mapped to the w-plane by

    z = (1 + (T/2) w) / (1 - (T/2) w),   i.e.   w = (2/T) (z - 1)/(z + 1),

which takes the unit circle of z onto the imaginary axis of w, so the
continuous-time design tools (Bode plots, margins, asymptotes) apply to
``G(w)``. On the unit circle ``z = e^{jωT}`` the w-plane frequency is

    w = j ν,   ν = (2/T) tan(ω T / 2),

with ``ν ≈ ω`` well below the Nyquist frequency ``π/T`` (``ν -> ∞`` there),
and ``G(jν)`` equals ``G(e^{jωT})`` exactly. A plant of ``z``-degree ``n``
has ``w``-degree ``n`` in both numerator and denominator: the zeros that
``G(z)`` has at infinity appear at ``w = 2/T``.

Coefficients are highest power first unless a name says otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.json_numbers import json_value
from pidsynth.plant.lti import Plant

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "PulseTransferFunction",
    "WPlaneAnalysis",
    "WPlanePoint",
    "WPlaneTransferFunction",
    "w_plane",
    "w_transform",
    "zoh_pulse_transfer_function",
]

# a coefficient below this fraction of the numbers it was computed from is a rounding residue of zero
_ZERO_RTOL = 1e-12


def _trimmed(poly: np.ndarray, scale: float) -> np.ndarray:
    out = np.asarray(poly, dtype=float).copy()
    out[np.abs(out) <= _ZERO_RTOL * scale] = 0.0
    out = np.trim_zeros(out, "f")
    return out if out.size else np.zeros(1)


def _ascending_text(coefficients: np.ndarray, variable: str) -> str:
    parts: list[str] = []
    for power, c in enumerate(coefficients):
        if c == 0:
            continue
        monomial = "" if power == 0 else (variable if power == 1 else f"{variable}^{power}")
        magnitude = abs(float(c))
        body = f"{magnitude:.6g}" if not monomial else (monomial if magnitude == 1 else f"{magnitude:.6g} {monomial}")
        if not parts:
            parts.append(f"-{body}" if c < 0 else body)
        else:
            parts.append(f"{'-' if c < 0 else '+'} {body}")
    return " ".join(parts) if parts else "0"


def _descending_text(coefficients: np.ndarray, variable: str) -> str:
    n = coefficients.size - 1
    parts: list[str] = []
    for i, c in enumerate(coefficients):
        if c == 0:
            continue
        power = n - i
        monomial = "" if power == 0 else (variable if power == 1 else f"{variable}^{power}")
        magnitude = abs(float(c))
        body = f"{magnitude:.6g}" if not monomial else (monomial if magnitude == 1 else f"{magnitude:.6g} {monomial}")
        if not parts:
            parts.append(f"-{body}" if c < 0 else body)
        else:
            parts.append(f"{'-' if c < 0 else '+'} {body}")
    return " ".join(parts) if parts else "0"


def _ratio_text(top: str, bottom: str, top_terms: int, bottom_terms: int) -> str:
    if bottom == "1":
        return top
    top = top if top_terms <= 1 else f"({top})"
    bottom = bottom if bottom_terms <= 1 else f"({bottom})"
    return f"{top} / {bottom}"


@dataclass(frozen=True)
class PulseTransferFunction:
    """``G(z) = num(z)/den(z)`` at sample time ``dt``, ``den`` monic (highest power first)."""

    num: np.ndarray
    den: np.ndarray
    dt: float

    def text(self) -> str:
        """E.g. ``"0.190325 / (z - 0.904837)"``."""
        return _ratio_text(
            _descending_text(self.num, "z"),
            _descending_text(self.den, "z"),
            int(np.count_nonzero(self.num)),
            int(np.count_nonzero(self.den)),
        )

    def as_dict(self) -> dict[str, Any]:
        return {"num": self.num.tolist(), "den": self.den.tolist(), "sample_time": self.dt, "text": self.text()}


def zoh_pulse_transfer_function(plant: Plant, dt: float) -> PulseTransferFunction:
    """The exact ZOH model of a SISO plant at ``dt``, as a ratio of polynomials in z.

    The dead time is exact (:meth:`pidsynth.plant.lti.Plant.discretize`: a
    shift register of whole samples and the modified z-transform of the rest),
    so ``2 e^{-0.2 s}/(s+1)`` at 0.1 s has a factor ``z^2`` in the denominator.

    Examples
    --------
    The discrete-control textbook chapter's example 4.7.1, ``2/(s+1)`` at T = 0.1 s:
    ``G(z) = 2 (1 - e^{-0.1})/(z - e^{-0.1}) = 0.1903/(z - 0.9048)``.

    >>> g = zoh_pulse_transfer_function(Plant.from_tf([2], [1, 1]), 0.1)
    >>> g.text()
    '0.190325 / (z - 0.904837)'
    """
    if not isinstance(plant, Plant) or not plant.is_siso:
        raise PlantError("the pulse transfer function needs a SISO plant")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise NotApplicableError(f"the sample time must be a positive number of seconds, found {dt!r}")
    sampled = plant.discretize(float(dt))
    A, B, C, D = sampled.A, sampled.B, sampled.C, sampled.D
    if A.shape[0] == 0:
        return PulseTransferFunction(np.array([float(D[0, 0])]), np.ones(1), float(dt))
    # det(zI - A + B C) - det(zI - A) + D det(zI - A) = num (the SISO transfer function over det(zI - A))
    den = np.real(np.poly(A))
    shifted = np.real(np.poly(A - B @ C))
    num = shifted - den + float(D[0, 0]) * den
    scale = max(1.0, float(np.max(np.abs(shifted))), float(np.max(np.abs(den))))
    num = _trimmed(num, scale)
    den = _trimmed(den, scale)
    return PulseTransferFunction(num / den[0], den / den[0], float(dt))


def w_transform(num: ArrayLike, den: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``G(w)`` from ``G(z)`` by ``z = (1 + (T/2) w)/(1 - (T/2) w)``: both polynomials times ``(1 - (T/2) w)^N``.

    ``N`` is the larger of the two z-degrees. Returns ``(num_w, den_w)``, highest power of w first.
    """
    n_z = np.atleast_1d(np.asarray(num, dtype=float))
    d_z = np.atleast_1d(np.asarray(den, dtype=float))
    order = max(n_z.size, d_z.size) - 1
    half = dt / 2.0
    plus, minus = np.poly1d([half, 1.0]), np.poly1d([-half, 1.0])

    def mapped(p: np.ndarray) -> np.ndarray:
        out = np.zeros(1)
        degree = p.size - 1
        for i, c in enumerate(p):
            k = degree - i
            out = np.polyadd(out, c * (plus**k * minus ** (order - k)).coeffs)
        return out

    num_w, den_w = mapped(n_z), mapped(d_z)
    scale = max(float(np.max(np.abs(num_w))), float(np.max(np.abs(den_w))), 1e-300)
    return _trimmed(num_w, scale), _trimmed(den_w, scale)


@dataclass(frozen=True)
class WPlaneTransferFunction:
    """``G(w)``, also in the time-constant form ``gain · N(w) / (w^integrators · D(w))``.

    Attributes
    ----------
    num, den
        Highest power of w first.
    gain
        The constant of the time-constant form (the static gain ``G(z=1)`` without integrators).
    integrators
        Poles at ``w = 0`` minus zeros there (negative: zeros at the origin).
    numerator_form, denominator_form
        ``N(w)`` and ``D(w)`` in **ascending** powers, constant term 1.
    dt
        The sample time of the plant.
    """

    num: np.ndarray
    den: np.ndarray
    gain: float
    integrators: int
    numerator_form: np.ndarray
    denominator_form: np.ndarray
    dt: float

    def text(self) -> str:
        """E.g. ``"2 (1 - 0.05 w) / (1 + 1.00083 w)"``."""
        top = _ascending_text(self.numerator_form, "w")
        bottom = _ascending_text(self.denominator_form, "w")
        top_terms = int(np.count_nonzero(self.numerator_form))
        bottom_terms = int(np.count_nonzero(self.denominator_form))
        gain = f"{self.gain:.6g}"
        if top == "1":
            numerator = gain
        else:
            factor = f"({top})" if top_terms > 1 else top
            # a unit gain is left out: "(1 - 0.5 w) / w^2", not "1 (1 - 0.5 w) / w^2"
            numerator = factor if gain == "1" else f"-{factor}" if gain == "-1" else f"{gain} {factor}"
        power = abs(self.integrators)
        origin = "" if power == 0 else ("w" if power == 1 else f"w^{power}")
        if self.integrators < 0:
            numerator = f"{numerator} {origin}"
        if self.integrators > 0:
            if bottom == "1":
                denominator = origin
            else:
                denominator = f"{origin} ({bottom})" if bottom_terms > 1 else f"{origin} {bottom}"
            return f"{numerator} / ({denominator})" if " " in denominator else f"{numerator} / {denominator}"
        return _ratio_text(numerator, bottom, 1, bottom_terms)

    def response(self, nu: ArrayLike) -> np.ndarray:
        """``G(jν)`` at w-plane frequencies ``ν``."""
        w = 1j * np.atleast_1d(np.asarray(nu, dtype=float))
        return np.asarray(np.polyval(self.num, w) / np.polyval(self.den, w))

    def as_dict(self) -> dict[str, Any]:
        return {
            "num": self.num.tolist(),
            "den": self.den.tolist(),
            "gain": self.gain,
            "integrators": self.integrators,
            "numerator_ascending": self.numerator_form.tolist(),
            "denominator_ascending": self.denominator_form.tolist(),
            "text": self.text(),
        }


@dataclass(frozen=True)
class WPlanePoint:
    """The response at one frequency: ``omega`` (rad/s) and its w-plane frequency ``nu``."""

    omega: float
    nu: float
    magnitude: float
    magnitude_db: float
    phase_deg: float


@dataclass(frozen=True)
class WPlaneAnalysis:
    """The sampled plant, its w-transform and Bode data (:func:`w_plane`)."""

    sampled: PulseTransferFunction
    transformed: WPlaneTransferFunction
    points: tuple[WPlanePoint, ...]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready mapping (inf as ``"inf"``)."""
        return json_value(
            {
                "sample_time": self.sampled.dt,
                "nyquist_rad_s": math.pi / self.sampled.dt,
                "g_z": self.sampled.as_dict(),
                "g_w": self.transformed.as_dict(),
                "bode": [
                    {
                        "omega_rad_s": p.omega,
                        "nu": p.nu,
                        "magnitude": p.magnitude,
                        "magnitude_db": p.magnitude_db,
                        "phase_deg": p.phase_deg,
                    }
                    for p in self.points
                ],
            }
        )


def _form(num_w: np.ndarray, den_w: np.ndarray, dt: float) -> WPlaneTransferFunction:
    num_up, den_up = num_w[::-1], den_w[::-1]  # ascending powers of w
    i0 = int(np.flatnonzero(num_up)[0])
    j0 = int(np.flatnonzero(den_up)[0])
    return WPlaneTransferFunction(
        num=num_w,
        den=den_w,
        gain=float(num_up[i0] / den_up[j0]),
        integrators=j0 - i0,
        numerator_form=num_up[i0:] / num_up[i0],
        denominator_form=den_up[j0:] / den_up[j0],
        dt=dt,
    )


def _default_frequencies(g: WPlaneTransferFunction) -> np.ndarray:
    """1-2-5 steps from a decade below the slowest corner up to just below the Nyquist frequency."""
    nyquist = math.pi / g.dt
    corners = []
    for form in (g.numerator_form, g.denominator_form):
        if form.size > 1:
            roots = np.roots(form[::-1])
            corners += [float(abs(r)) for r in roots if abs(r) > 0]
    # a w-plane corner nu maps back to the frequency omega = (2/T) atan(nu T/2)
    omegas = [2.0 / g.dt * math.atan(c * g.dt / 2.0) for c in corners]
    low = min(omegas) / 10.0 if omegas else nyquist / 1000.0
    low = min(low, nyquist / 100.0)
    out = []
    decade = 10.0 ** math.floor(math.log10(low))
    while decade < nyquist:
        for step in (1.0, 2.0, 5.0):
            value = step * decade
            if low * (1 - 1e-12) <= value < nyquist * (1 - 1e-9):
                out.append(value)
        decade *= 10.0
    return np.array(out)


def w_plane(num: ArrayLike, den: ArrayLike, dt: float, frequencies: ArrayLike | None = None) -> WPlaneAnalysis:
    """The w-transform of ``G(z) = num/den`` at sample time ``dt`` and its Bode data.

    Parameters
    ----------
    num, den
        ``G(z)``, highest power first.
    dt
        Sample time in seconds.
    frequencies
        Frequencies ``ω`` in rad/s (below the Nyquist frequency ``π/dt``) for
        the Bode data; by default 1-2-5 steps from a decade below the slowest
        corner of ``G(w)`` to the Nyquist frequency.

    Examples
    --------
    The discrete-control textbook chapter's example 4.7.1: ``G(w) = 2 (1 - 0.05 w)/(1 + 1.00083 w)``
    (the pole coefficient is ``(T/2) coth(T/2)`` = 1.000833 at T = 0.1 s).

    >>> math.isclose(w_plane([0.1903252], [1, -0.9048374], 0.1).transformed.gain, 2.0, rel_tol=1e-6)
    True
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise NotApplicableError(f"the w-transform needs a positive sample time, found {dt!r}")
    n_z = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)), "f")
    d_z = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    if n_z.size == 0 or d_z.size == 0 or not (np.all(np.isfinite(n_z)) and np.all(np.isfinite(d_z))):
        raise PlantError("the w-transform needs a non-zero numerator and denominator with finite coefficients")
    if n_z.size > d_z.size:
        raise PlantError("G(z) is improper (numerator degree above the denominator's): it is not causal")
    sampled = PulseTransferFunction(n_z / d_z[0], d_z / d_z[0], float(dt))
    num_w, den_w = w_transform(sampled.num, sampled.den, float(dt))
    transformed = _form(num_w, den_w, float(dt))
    nyquist = math.pi / dt
    if frequencies is None:
        omega = _default_frequencies(transformed)
    else:
        omega = np.atleast_1d(np.asarray(frequencies, dtype=float))
        bad = [w for w in omega if not (0 < w < nyquist)]
        if bad:
            raise NotApplicableError(
                f"the w-plane frequencies must lie between 0 and the Nyquist frequency pi/T = {nyquist:.6g} rad/s, "
                f"found {bad[0]:g} rad/s"
            )
    omega = np.sort(omega)
    nu = 2.0 / dt * np.tan(omega * dt / 2.0)
    values = transformed.response(nu)
    with np.errstate(divide="ignore"):
        magnitude = np.abs(values)
        db = 20.0 * np.log10(magnitude)
    phase = np.degrees(np.unwrap(np.angle(values)))
    points = tuple(
        WPlanePoint(float(w), float(v), float(m), float(d), float(p))
        for w, v, m, d, p in zip(omega, nu, magnitude, db, phase)
    )
    return WPlaneAnalysis(sampled, transformed, points)
