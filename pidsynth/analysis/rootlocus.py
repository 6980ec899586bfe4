"""Root locus of ``1 + K num/den = 0`` for ``K >= 0``, in the s-plane or the z-plane.

Polynomials are given highest power first. The closed-loop characteristic
polynomial is ``den + K num``; the loop must be proper
(``deg num <= deg den``).

The construction rules are the ones the textbook chapter lists (section 4.6):
asymptote angles ``(2k+1)·180/(n-m)`` through the centroid
``(sum poles - sum zeros)/(n-m)``; breakaway and break-in points among the
roots of ``dK/ds = 0`` with ``K = -den/num``; crossings of the stability
boundary (imaginary axis, unit circle); departure and arrival angles from the
angle condition. The rules do not depend on the plane, only the stability
boundary does.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
import scipy

from pidsynth.errors import PlantError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "Asymptotes",
    "BoundaryCrossing",
    "GainInterval",
    "LocusAngle",
    "RootLocus",
    "arrival_angles",
    "asymptotes",
    "breakaway_points",
    "crossing_gains",
    "departure_angles",
    "locus_gain",
    "root_locus",
    "stable_gain_intervals",
]

Domain = Literal["s", "z"]


def _polys(num: ArrayLike, den: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    n = np.trim_zeros(np.atleast_1d(np.asarray(num, dtype=float)).ravel(), "f")
    d = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)).ravel(), "f")
    if n.size == 0 or d.size == 0:
        raise PlantError("the root locus needs a non-zero numerator and denominator (coefficients highest power first)")
    if not (np.all(np.isfinite(n)) and np.all(np.isfinite(d))):
        raise PlantError("root-locus polynomials must have finite coefficients")
    if n.size > d.size:
        raise PlantError(
            f"the loop num/den is improper (numerator degree {n.size - 1} > denominator degree "
            f"{d.size - 1}); the root locus needs a proper loop"
        )
    return n, d


def _domain(domain: object) -> Domain:
    """``domain`` checked to be ``"s"`` or ``"z"`` (any input is checked)."""
    if domain == "s":
        return "s"
    if domain == "z":
        return "z"
    raise ValueError(f"domain must be 's' (continuous) or 'z' (discrete), found {domain!r}")


def _characteristic(num: np.ndarray, den: np.ndarray, k: float) -> np.ndarray:
    return np.polyadd(den, k * num)


def locus_gain(num: ArrayLike, den: ArrayLike, point: complex) -> float:
    """The gain ``K = -den(p)/num(p)`` that puts a closed-loop root at ``point``.

    Real for points on the locus (the imaginary part is dropped); inf at a zero.
    """
    n, d = _polys(num, den)
    value_n = np.polyval(n, point)
    if value_n == 0:
        return math.inf
    return float(np.real(-np.polyval(d, point) / value_n))


@dataclass(frozen=True)
class RootLocus:
    """Closed-loop roots along the gain.

    Attributes
    ----------
    gains
        The gains ``K`` (increasing, starting at 0 unless given).
    roots
        ``roots[i, j]`` is branch ``j`` at ``gains[i]``; branches are ordered
        so every branch moves continuously with the gain.
    domain
        ``"s"`` or ``"z"``.
    """

    gains: np.ndarray
    roots: np.ndarray
    domain: str

    @property
    def branches(self) -> int:
        return int(self.roots.shape[1])

    def stable(self) -> np.ndarray:
        """Per gain: True when every root is inside the stability region."""
        if self.domain == "s":
            return np.all(self.roots.real < 0, axis=1)
        return np.all(np.abs(self.roots) < 1, axis=1)


def _match(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Order ``current`` so each entry continues the branch of ``previous``."""
    cost = np.abs(previous[:, None] - current[None, :])
    _, cols = scipy.optimize.linear_sum_assignment(cost)
    return current[cols]


def _default_gains(num: np.ndarray, den: np.ndarray, domain: Domain) -> np.ndarray:
    special = [c.gain for c in crossing_gains(num, den, domain)]
    special += [locus_gain(num, den, p) for p in breakaway_points(num, den)]
    special = [k for k in special if np.isfinite(k) and k > 0]
    reference = max(special) if special else float(np.max(np.abs(den)) / np.max(np.abs(num)))
    grid = np.concatenate([[0.0], reference * np.logspace(-4, 3, 600)])
    return np.unique(np.concatenate([grid, special]))


def root_locus(
    num: ArrayLike,
    den: ArrayLike,
    *,
    domain: Domain = "s",
    gains: ArrayLike | None = None,
) -> RootLocus:
    """Closed-loop roots of ``den + K num`` for a range of gains.

    Parameters
    ----------
    num, den
        Loop numerator and denominator, highest power first.
    domain
        ``"s"`` or ``"z"``; only affects :meth:`RootLocus.stable`.
    gains
        The gains; by default 0 plus a log range spanning the interesting
        gains (breakaways, boundary crossings) by several decades.
    """
    n, d = _polys(num, den)
    domain = _domain(domain)
    k = _default_gains(n, d, domain) if gains is None else np.sort(np.atleast_1d(np.asarray(gains, dtype=float)))
    if k.size == 0 or np.any(~np.isfinite(k)):
        raise ValueError("gains must be a non-empty array of finite numbers")
    order = d.size - 1
    roots = np.empty((k.size, order), dtype=complex)
    previous = None
    for i, ki in enumerate(k):
        poly = _characteristic(n, d, ki)
        r = np.roots(poly) if poly.size > 1 else np.zeros(0)
        if r.size != order:
            raise PlantError(
                f"at K = {ki:g} the characteristic polynomial loses degree (den + K num has leading "
                "coefficient 0); the loop is biproper with a negative high-frequency gain"
            )
        r = np.sort_complex(r) if previous is None else _match(previous, r)
        roots[i] = r
        previous = r
    return RootLocus(k, roots, domain)


@dataclass(frozen=True)
class Asymptotes:
    """Asymptotes of the branches that go to infinity.

    ``angles_deg`` are ``(2k+1)·180/(n-m)``, k = 0..n-m-1; ``centroid`` is
    where they meet the real axis (nan without asymptotes).
    """

    angles_deg: tuple[float, ...]
    centroid: float


def asymptotes(num: ArrayLike, den: ArrayLike) -> Asymptotes:
    """Asymptote angles and centroid of the root locus.

    Examples
    --------
    >>> a = asymptotes([1], [1, 3, 2, 0])   # 1/(s(s+1)(s+2))
    >>> a.angles_deg, a.centroid
    ((60.0, 180.0, 300.0), -1.0)
    """
    n, d = _polys(num, den)
    excess = (d.size - 1) - (n.size - 1)
    if excess == 0:
        return Asymptotes((), math.nan)
    # sum of roots = -c1/c0 for a monic-normalised polynomial
    sum_poles = -d[1] / d[0] if d.size > 1 else 0.0
    sum_zeros = -n[1] / n[0] if n.size > 1 else 0.0
    angles = tuple(float((2 * k + 1) * 180.0 / excess) for k in range(excess))
    return Asymptotes(angles, float((sum_poles - sum_zeros) / excess))


def breakaway_points(num: ArrayLike, den: ArrayLike, *, tol: float = 1e-7) -> np.ndarray:
    """Real breakaway and break-in points of the locus for ``K >= 0``.

    They are the real roots of ``den' num - den num' = 0`` (i.e. ``dK/ds = 0``)
    at which ``K = -den/num`` is finite and non-negative (``K = 0`` at a
    multiple open-loop pole). Break-in points at multiple zeros (``K = inf``)
    are not returned.

    Examples
    --------
    The textbook chapter's example 4.6.1, ``1 + K (z+1)/(z-1)^2``:

    >>> breakaway_points([1, 1], [1, -2, 1])
    array([-3.,  1.])
    """
    n, d = _polys(num, den)
    condition: np.ndarray = np.polysub(np.polymul(np.polyder(d), n), np.polymul(d, np.polyder(n)))
    condition = np.trim_zeros(condition, "f")
    if condition.size <= 1:
        return np.zeros(0)
    candidates = np.roots(condition)
    scale = max(1.0, float(np.max(np.abs(candidates)))) if candidates.size else 1.0
    points = []
    for c in candidates:
        if abs(c.imag) > tol * scale:
            continue
        x = float(c.real)
        value_n = np.polyval(n, x)
        value_d = np.polyval(d, x)
        if abs(value_n) <= tol * np.sum(np.abs(n)) * max(1.0, abs(x)) ** (n.size - 1):
            continue
        k = -value_d / value_n
        if k >= -tol * max(1.0, abs(k)):
            points.append(x)
    points.sort()
    merged: list[float] = []
    for x in points:
        if not merged or abs(x - merged[-1]) > 1e-6 * max(1.0, abs(x)):
            merged.append(x)
    return np.array(merged)


@dataclass(frozen=True)
class BoundaryCrossing:
    """Where the locus meets the stability boundary.

    ``point`` is the closed-loop root on the boundary (imaginary axis for s,
    unit circle for z), ``omega`` its frequency (rad/s for s; the angle in
    rad, ``omega·T``, for z), ``gain`` the value of K there (> 0).
    """

    gain: float
    point: complex
    omega: float


def _real_roots(poly: np.ndarray, tol: float = 1e-8) -> np.ndarray:
    poly = np.asarray(poly, dtype=float).copy()
    if poly.size and np.any(poly):
        # rounding leaves tiny leading terms that np.roots would turn into huge roots
        poly[np.abs(poly) <= 1e-13 * np.max(np.abs(poly))] = 0.0
    poly = np.trim_zeros(poly, "f")
    if poly.size <= 1:
        return np.zeros(0)
    r = np.roots(poly)
    scale = np.maximum(1.0, np.abs(r))
    return np.sort(r[np.abs(r.imag) <= tol * scale].real)


def _vanishes(poly: np.ndarray, value: complex | np.ndarray, radius: float) -> bool:
    """Whether ``value = poly(p)`` at ``|p| = radius`` is a rounding residue of zero (p is then a zero).

    Sampled models carry their zeros in rounded coefficients (the ZOH double
    integrator's zero at z = -1 leaves num(-1) ~ 1e-17): dividing by such a
    residue would report a crossing at an absurd gain.
    """
    size = float(np.sum(np.abs(poly) * max(1.0, radius) ** np.arange(poly.size - 1, -1, -1)))
    return bool(float(np.abs(value)) <= 1e-12 * size)


def _imag_axis_crossings(n: np.ndarray, d: np.ndarray) -> list[tuple[float, float]]:
    """(omega >= 0, K > 0) with den(j w) + K num(j w) = 0."""

    # P(j w) as a polynomial in w with complex coefficients: c_k (j)^k
    def in_omega(p: np.ndarray) -> np.ndarray:
        deg = p.size - 1
        return np.array([p[i] * (1j) ** (deg - i) for i in range(p.size)])

    dj, nj = in_omega(d), in_omega(n)
    # K real  <=>  Im(den(jw) conj(num(jw))) = 0
    cross = np.polymul(dj, np.conj(nj))
    out = []
    for w in _real_roots(cross.imag):
        if w < -1e-12:
            continue
        w = max(w, 0.0)
        num_value = np.polyval(n, 1j * w)
        if _vanishes(n, num_value, w):
            continue
        k = -np.polyval(d, 1j * w) / num_value
        if abs(k.imag) <= 1e-6 * max(1.0, float(abs(k))) and k.real > 1e-12:
            out.append((w, float(k.real)))
    return out


def _bilinear(p: np.ndarray, degree: int) -> np.ndarray:
    """(1-w)^degree p((1+w)/(1-w)): maps the unit circle of z onto the imaginary axis of w."""
    out = np.zeros(1)
    deg_p = p.size - 1
    for i, c in enumerate(p):
        k = deg_p - i
        term = np.polymul(np.poly1d([1.0, 1.0]) ** k, np.poly1d([-1.0, 1.0]) ** (degree - k)).coeffs
        out = np.polyadd(out, c * term)
    return out


def crossing_gains(num: ArrayLike, den: ArrayLike, domain: Domain = "s") -> tuple[BoundaryCrossing, ...]:
    """Gains at which a closed-loop root lies on the stability boundary.

    For ``"s"`` the imaginary axis (``den(jw) + K num(jw) = 0``, solved as a
    polynomial in ``w``); for ``"z"`` the unit circle, mapped onto the
    imaginary axis by ``z = (1+w)/(1-w)`` (``z = -1`` is checked directly).
    Only ``K > 0`` is returned, upper half-plane points (``omega >= 0``),
    sorted by gain.

    Examples
    --------
    ``1/(s(s+1)(s+2))`` reaches the imaginary axis at ``K = 6``, ``w = sqrt(2)``:

    >>> c = crossing_gains([1], [1, 3, 2, 0])
    >>> [(round(x.gain, 6), round(x.omega, 6)) for x in c]
    [(6.0, 1.414214)]
    """
    n, d = _polys(num, den)
    domain = _domain(domain)
    found: list[BoundaryCrossing] = []
    if domain == "s":
        for w, k in _imag_axis_crossings(n, d):
            found.append(BoundaryCrossing(k, complex(0.0, w), float(w)))
    else:
        degree = d.size - 1
        nw, dw = _bilinear(n, degree), _bilinear(d, degree)
        for v, k in _imag_axis_crossings(np.trim_zeros(nw, "f") if np.any(nw) else nw, np.trim_zeros(dw, "f")):
            z = (1 + 1j * v) / (1 - 1j * v)
            found.append(BoundaryCrossing(k, complex(z), float(np.angle(z))))
        # z = -1 is the image of w = infinity
        value_n = np.polyval(n, -1.0)
        if not _vanishes(n, value_n, 1.0):
            k_end = -np.polyval(d, -1.0) / value_n
            if k_end > 1e-12:
                found.append(BoundaryCrossing(float(k_end), complex(-1.0, 0.0), math.pi))
    found.sort(key=lambda c: (c.gain, c.omega))
    unique: list[BoundaryCrossing] = []
    for c in found:
        if not unique or abs(c.gain - unique[-1].gain) > 1e-9 * c.gain or abs(c.point - unique[-1].point) > 1e-9:
            unique.append(c)
    return tuple(unique)


@dataclass(frozen=True)
class GainInterval:
    """An open interval of gains ``(low, high)`` for which the closed loop is stable (high may be inf)."""

    low: float
    high: float


def stable_gain_intervals(num: ArrayLike, den: ArrayLike, domain: Domain = "s") -> tuple[GainInterval, ...]:
    """The ranges of ``K > 0`` that make every closed-loop root stable.

    Stability can only change where a root crosses the boundary, so the
    crossing gains split ``(0, inf)`` into open intervals, each tested at an
    interior point.

    Examples
    --------
    The textbook chapter's example 4.6.2, ``1 + K z/((z-1)(z-0.368))``:

    >>> [(i.low, round(i.high, 6)) for i in stable_gain_intervals([1, 0], [1, -1.368, 0.368], "z")]
    [(0.0, 2.736)]
    """
    n, d = _polys(num, den)
    domain = _domain(domain)
    edges = sorted({c.gain for c in crossing_gains(n, d, domain)})
    bounds = [0.0] + edges + [math.inf]
    intervals: list[GainInterval] = []
    for low, high in itertools.pairwise(bounds):
        if math.isinf(high):
            probe = 2.0 * low + 1.0
        else:
            probe = 0.5 * high if low == 0 else math.sqrt(low * high)
        poly = _characteristic(n, d, probe)
        r = np.roots(poly) if poly.size > 1 else np.zeros(0)
        ok = np.all(r.real < 0) if domain == "s" else np.all(np.abs(r) < 1)
        if ok:
            # neighbours stay separate: at the shared gain a root sits on the boundary
            intervals.append(GainInterval(low, high))
    return tuple(intervals)


@dataclass(frozen=True)
class LocusAngle:
    """The angle (degrees, in (-180, 180]) at which a branch leaves a pole or enters a zero."""

    point: complex
    angle_deg: float


def _group(values: np.ndarray, tol: float = 1e-6) -> list[tuple[complex, int]]:
    groups: list[list[complex]] = []
    for v in values:
        for g in groups:
            if abs(v - g[0]) <= tol * max(1.0, abs(v)):
                g.append(v)
                break
        else:
            groups.append([v])
    return [(complex(np.mean(g)), len(g)) for g in groups]


def _wrap(angle: float) -> float:
    wrapped = (angle + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped


def _direction_angles(own: np.ndarray, other: np.ndarray) -> tuple[LocusAngle, ...]:
    out: list[LocusAngle] = []
    groups = _group(own)
    for point, multiplicity in groups:
        if abs(point.imag) <= 1e-9 * max(1.0, abs(point)):
            continue
        rest_same = [p for p, m in groups for _ in range(m) if p != point]
        angle_other = sum(math.degrees(np.angle(point - x)) for x in other)
        angle_same = sum(math.degrees(np.angle(point - x)) for x in rest_same)
        # the angle condition at the point; the sign of the "other" sum is the
        # same for departures (others = zeros) and arrivals (others = poles)
        # because each side moves to the other side of the equation
        for ell in range(multiplicity):
            base = 180.0 + 360.0 * ell + angle_other - angle_same
            out.append(LocusAngle(point, _wrap(base / multiplicity)))
    return tuple(out)


def departure_angles(num: ArrayLike, den: ArrayLike) -> tuple[LocusAngle, ...]:
    """Departure angles of the branches from the complex open-loop poles.

    From the angle condition at the pole ``p`` of multiplicity ``q``:
    ``q·theta = 180 + 360 l + sum arg(p - z_i) - sum_{p_j != p} arg(p - p_j)``.
    """
    n, d = _polys(num, den)
    poles = np.roots(d) if d.size > 1 else np.zeros(0)
    zeros = np.roots(n) if n.size > 1 else np.zeros(0)
    return _direction_angles(poles, zeros)


def arrival_angles(num: ArrayLike, den: ArrayLike) -> tuple[LocusAngle, ...]:
    """Arrival angles of the branches at the complex open-loop zeros.

    ``q·phi = 180 + 360 l + sum arg(z - p_j) - sum_{z_i != z} arg(z - z_i)``.
    """
    n, d = _polys(num, den)
    poles = np.roots(d) if d.size > 1 else np.zeros(0)
    zeros = np.roots(n) if n.size > 1 else np.zeros(0)
    return _direction_angles(zeros, poles)
