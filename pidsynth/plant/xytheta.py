"""The X–Y–θ flexure positioning stage of the thesis chapter, numeric and CasADi-symbolic.

Physics
-------
A flexure-guided platform of mass ``M`` and rotational inertia ``I`` is driven by
three electromagnetic coils. By symmetry the three axes are decoupled
mass–spring–damper systems (eqs. 4-1..4-3, 4-14..4-16)::

    M x'' + 2 b_x x' + 2 k_x x = f_x
    M y'' + 2 b_y y' + 2 k_y y = f_y
    I θ'' +   b_θ θ' +   k_θ θ = τ

(two flexure legs act on each translation, hence the factors 2; ``k_θ`` and
``b_θ`` are the total torsional values as in eq. 4-16). The axes are coupled
only through the actuators: the coil currents ``u = (u_x, u_y, u_θ)`` in A
produce forces and torque through a 3×3 **allocation matrix**,
``(f_x, f_y, τ) = Allocation · u``. Each coil's force constant is
``K_i = 2 N L B`` (eq. 4-13) with N turns, effective wire length L and flux
density B. The default allocation is eqs. 4-4..4-6::

    [[k_ux,        0,           -(√2/2) k_uθ],
     [0,           k_uy,        +(√2/2) k_uθ],
     [k_ux d_x,   -k_uy d_y,     k_uθ d_θ   ]]

Sign conventions in the thesis chapter
----------------------------
The seed is not self-consistent, which is why the allocation is explicit and
can be overridden (``allocation=`` of :func:`xytheta_plant`):

* eqs. 4-4..4-6 (used here) give ``-(√2/2) k_uθ`` in ``f_x``, ``+(√2/2) k_uθ``
  in ``f_y`` and ``-k_uy d_y`` in ``τ``;
* the collected equations 4-10..4-12 and 4-14..4-16 write ``+`` for the
  θ-coil term of ``f_x`` and for the ``k_uy d_y`` term of ``τ``;
* the transfer functions write ``G_xθ = -a0/Δ`` (eq. 4-22, agrees with 4-4),
  ``G_yθ = -b0/Δ`` (eq. 4-25, disagrees with 4-5), ``G_θx = +c1/Δ`` and
  ``G_θy = -c0/Δ`` (eqs. 4-28, 4-29, agree with 4-6).

Other errata corrected here: ``a_2 = 2 k_k / M`` reads ``2 k_x / M``; the
printed ``c_2 = k_uθ / I`` drops the lever arm that eq. 4-6 gives the θ coil
(``c_2`` must have units of rad/(s² A), so ``c_2 = k_uθ d_θ / I``); "rewrite
(4-6)~(4-8)" means eqs. 4-14..4-16; in the θ-axis Routh argument "a_3 > 0"
reads ``c_4 > 0``. The Routh argument proves only open-loop stability.

Model
-----
States ``(x, x', y, y', θ, θ')`` in m, m/s, rad, rad/s, then one state per
non-zero amplifier lag (coil order) and one per non-zero sensor lag (output
order), exactly the order of :meth:`Plant.series_input_lag` followed by
:meth:`Plant.series_output_lag`. Inputs ``u_x, u_y, u_theta`` in A; outputs
``x, y, theta`` scaled by ``output_scale`` (default µm, µm, mrad). A
computation or sample-and-hold delay is an exact input delay.

The matrices are built once, with CasADi, for both the symbolic model
(:func:`xytheta_symbolic`, for derivatives with respect to physical
parameters) and the numeric one (:func:`xytheta_plant`, which evaluates the
same expressions), so the two cannot disagree.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any, Literal, TypedDict, Unpack, cast

import numpy as np

from pidsynth.errors import PlantError
from pidsynth.plant.lti import Plant

if TYPE_CHECKING:
    import casadi
    from numpy.typing import ArrayLike

__all__ = [
    "PHYSICAL_PARAMETERS",
    "CoilWinding",
    "XYThetaLags",
    "XYThetaParameters",
    "XYThetaSymbolic",
    "default_allocation",
    "xytheta_plant",
    "xytheta_symbolic",
    "xytheta_transfer_functions",
]

INPUT_NAMES = ("u_x", "u_y", "u_theta")
OUTPUT_NAMES = ("x", "y", "theta")
_AXES = ("x", "y", "theta")
_LENGTH_UNITS = {1.0: "m", 1e3: "mm", 1e6: "um", 1e9: "nm"}
_ANGLE_UNITS = {1.0: "rad", 1e3: "mrad", 1e6: "urad"}


def _check_positive(owner: str, name: str, value: object, unit: str, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise PlantError(f"{owner}.{name} must be a number in {unit}, found {type(value).__name__} {value!r}")
    number = float(value)
    bad = not math.isfinite(number) or number < 0 or (number == 0 and not allow_zero)
    if bad:
        expected = ">= 0" if allow_zero else "> 0"
        raise PlantError(f"{owner}.{name} must be finite and {expected} {unit}, found {value!r}")
    return number


def _spec(default: float | None, unit: str, symbol: str, dimension: str, description: str) -> Any:
    metadata = {"unit": unit, "symbol": symbol, "dimension": dimension, "description": description}
    return field(default=default, metadata=metadata)


# ---------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class CoilWinding:
    """One voice coil described by its winding; its force constant is ``2 N L B`` (eq. 4-13).

    Parameters
    ----------
    turns
        Number of turns N (dimensionless).
    wire_length
        Effective length L of wire of one turn in the air gap, m.
    flux_density
        Air-gap flux density B, T.
    """

    turns: float
    wire_length: float
    flux_density: float

    def __post_init__(self) -> None:
        for name, unit in (("turns", "turns"), ("wire_length", "m"), ("flux_density", "T")):
            object.__setattr__(self, name, _check_positive("CoilWinding", name, getattr(self, name), unit))

    @property
    def force_constant(self) -> float:
        """``K = 2 N L B`` in N/A."""
        return 2.0 * self.turns * self.wire_length * self.flux_density


#: 150 turns, 20 mm of wire in a 0.5 T gap: K = 2 * 150 * 0.02 * 0.5 = 3.0 N/A.
DEFAULT_COIL = CoilWinding(turns=150, wire_length=0.02, flux_density=0.5)

_ForceConstant = Literal["force_constant_x", "force_constant_y", "force_constant_theta"]
_FORCE_CONSTANTS: tuple[_ForceConstant, ...] = ("force_constant_x", "force_constant_y", "force_constant_theta")


class XYThetaChanges(TypedDict, total=False):
    """The keyword arguments of :meth:`XYThetaParameters.replace`: any of its fields (SI units)."""

    mass: float
    inertia: float
    stiffness_x: float
    stiffness_y: float
    stiffness_theta: float
    damping_x: float
    damping_y: float
    damping_theta: float
    force_constant_x: float | None
    force_constant_y: float | None
    force_constant_theta: float | None
    lever_x: float
    lever_y: float
    lever_theta: float
    coil_x: CoilWinding | None
    coil_y: CoilWinding | None
    coil_theta: CoilWinding | None


@dataclass(frozen=True)
class XYThetaParameters:
    """Physical parameters of the X–Y–θ stage, SI units.

    The defaults are a plausible stage (the chapter gives no numbers), chosen so that

    * x: sqrt(2 k_x / M) = sqrt(2·2.0e4 / 0.4) = 316.2 rad/s (50.3 Hz), ζ_x = b_x / sqrt(2 k_x M) = 0.0198;
    * y: sqrt(2 k_y / M) = 331.7 rad/s (52.8 Hz), ζ_y = 0.0188 (slightly stiffer, so axes are distinguishable);
    * θ: sqrt(k_θ / I) = sqrt(36 / 2.5e-4) = 379.5 rad/s (60.4 Hz), ζ_θ = b_θ / (2 sqrt(k_θ I)) = 0.0316;
    * each coil: 150 turns, 20 mm, 0.5 T, so K = 3.0 N/A; lever arms 20, 20 and 25 mm;
    * static gains 75 µm/A (x from u_x) and 2.08 mrad/A (θ from u_θ).

    Parameters
    ----------
    mass
        Moving mass M, kg (default 0.4).
    inertia
        Rotational inertia I about the stage centre, kg m² (default 2.5e-4).
    stiffness_x, stiffness_y
        Stiffness k_x, k_y of one flexure leg, N/m; the axis stiffness is 2 k (defaults 2.0e4, 2.2e4).
    stiffness_theta
        Torsional stiffness k_θ, N m/rad (default 36).
    damping_x, damping_y
        Damping b_x, b_y of one leg, N s/m; the axis damping is 2 b (defaults 2.5, 2.5).
    damping_theta
        Torsional damping b_θ, N m s/rad (default 6e-3).
    force_constant_x, force_constant_y, force_constant_theta
        Coil force constants k_ux, k_uy, k_uθ, N/A. When ``None`` they are
        computed from the ``coil_*`` windings; when given they win over the coil.
    lever_x, lever_y, lever_theta
        Moment arms d_x, d_y, d_θ of the three coil forces about the centre, m
        (>= 0; signs live in the allocation matrix; defaults 0.02, 0.02, 0.025).
    coil_x, coil_y, coil_theta
        Windings used when the force constant is not given (default 3.0 N/A each).

    Notes
    -----
    After construction every ``force_constant_*`` holds the value in use.
    :meth:`replace` recomputes force constants that came from a coil, so
    ``p.replace(coil_x=...)`` takes effect.
    """

    mass: float = _spec(0.4, "kg", "M", "mass", "moving mass")
    inertia: float = _spec(2.5e-4, "kg*m^2", "I", "inertia", "rotational inertia about the centre")
    stiffness_x: float = _spec(2.0e4, "N/m", "k_x", "stiffness", "x stiffness of one flexure leg")
    stiffness_y: float = _spec(2.2e4, "N/m", "k_y", "stiffness", "y stiffness of one flexure leg")
    stiffness_theta: float = _spec(36.0, "N*m/rad", "k_theta", "torsional_stiffness", "torsional stiffness")
    damping_x: float = _spec(2.5, "N*s/m", "b_x", "damping", "x damping of one flexure leg")
    damping_y: float = _spec(2.5, "N*s/m", "b_y", "damping", "y damping of one flexure leg")
    damping_theta: float = _spec(6e-3, "N*m*s/rad", "b_theta", "torsional_damping", "torsional damping")
    force_constant_x: float | None = _spec(None, "N/A", "k_ux", "force_constant", "x coil force constant")
    force_constant_y: float | None = _spec(None, "N/A", "k_uy", "force_constant", "y coil force constant")
    force_constant_theta: float | None = _spec(None, "N/A", "k_utheta", "force_constant", "theta coil force constant")
    lever_x: float = _spec(0.02, "m", "d_x", "length", "moment arm of the x coil force")
    lever_y: float = _spec(0.02, "m", "d_y", "length", "moment arm of the y coil force")
    lever_theta: float = _spec(0.025, "m", "d_theta", "length", "moment arm of the theta coil force")
    coil_x: CoilWinding | None = DEFAULT_COIL
    coil_y: CoilWinding | None = DEFAULT_COIL
    coil_theta: CoilWinding | None = DEFAULT_COIL
    _from_coil: tuple[str, ...] = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self) -> None:
        units = self.units()
        from_coil = []
        for axis in _AXES:
            name = f"force_constant_{axis}"
            coil = getattr(self, f"coil_{axis}")
            if coil is not None and not isinstance(coil, CoilWinding):
                raise PlantError(f"XYThetaParameters.coil_{axis} must be a CoilWinding or None, found {coil!r}")
            if getattr(self, name) is None:
                if coil is None:
                    raise PlantError(
                        f"XYThetaParameters needs {name} (N/A) or coil_{axis} (turns, wire length, flux density)"
                    )
                object.__setattr__(self, name, coil.force_constant)
                from_coil.append(name)
        object.__setattr__(self, "_from_coil", tuple(from_coil))
        for name, unit in units.items():
            allow_zero = name.startswith("lever_")
            object.__setattr__(
                self, name, _check_positive("XYThetaParameters", name, getattr(self, name), unit, allow_zero=allow_zero)
            )

    @classmethod
    def units(cls) -> dict[str, str]:
        """Unit of every physical parameter, e.g. ``{"mass": "kg", ...}``."""
        return {f.name: f.metadata["unit"] for f in fields(cls) if "unit" in f.metadata}

    @classmethod
    def dimensions(cls) -> dict[str, str]:
        """Dimension of every physical parameter as understood by :func:`pidsynth.units.parse_quantity`."""
        return {f.name: f.metadata["dimension"] for f in fields(cls) if "dimension" in f.metadata}

    @classmethod
    def symbols(cls) -> dict[str, str]:
        """The thesis chapter's symbol of every physical parameter, e.g. ``{"mass": "M", ...}``."""
        return {f.name: f.metadata["symbol"] for f in fields(cls) if "symbol" in f.metadata}

    def as_dict(self) -> dict[str, float]:
        """The physical parameters in SI (force constants as in use); ``XYThetaParameters(**d)`` rebuilds them."""
        return {name: float(getattr(self, name)) for name in self.units()}

    def replace(self, **changes: Unpack[XYThetaChanges]) -> XYThetaParameters:
        """A copy with some parameters changed (validated again; unknown names raise :class:`PlantError`)."""
        known = {f.name for f in fields(self) if f.init}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise PlantError(f"unknown X–Y–θ parameter(s) {unknown}; the parameters are {sorted(known)}")
        for name in _FORCE_CONSTANTS:
            if name in self._from_coil:
                changes.setdefault(name, None)
        return replace(self, **changes)

    def natural_frequencies(self) -> dict[str, float]:
        """Undamped natural frequency of each axis in rad/s: sqrt(2k_x/M), sqrt(2k_y/M), sqrt(k_θ/I)."""
        return {
            "x": math.sqrt(2 * self.stiffness_x / self.mass),
            "y": math.sqrt(2 * self.stiffness_y / self.mass),
            "theta": math.sqrt(self.stiffness_theta / self.inertia),
        }

    def damping_ratios(self) -> dict[str, float]:
        """Damping ratio of each axis: b/sqrt(2kM) for x and y, b_θ/(2 sqrt(k_θ I)) for θ."""
        return {
            "x": self.damping_x / math.sqrt(2 * self.stiffness_x * self.mass),
            "y": self.damping_y / math.sqrt(2 * self.stiffness_y * self.mass),
            "theta": self.damping_theta / (2 * math.sqrt(self.stiffness_theta * self.inertia)),
        }


PHYSICAL_PARAMETERS: tuple[str, ...] = tuple(XYThetaParameters.units())


def _triple(owner: str, name: str, value: object, unit: str) -> tuple[float, float, float]:
    """One value or three, each checked by :func:`_check_positive` (any input is checked)."""
    values = np.atleast_1d(np.asarray(value, dtype=object)).ravel()
    if values.size == 1:
        values = np.repeat(values, 3)
    if values.size != 3:
        raise PlantError(f"{owner}.{name} must be one value or three (x, y, theta), found {values.size}")
    checked = [_check_positive(owner, name, v, unit, allow_zero=True) for v in values]
    return (checked[0], checked[1], checked[2])


@dataclass(frozen=True)
class XYThetaLags:
    """Extra dynamics between the controller and the stage; 0 means none.

    Each field is one value for all three channels or three values (x, y, θ).

    Parameters
    ----------
    amplifier_time_constant
        First-order lag 1/(τ s + 1) of each coil's current amplifier, s.
    sensor_time_constant
        First-order lag of each position sensor, s.
    computation_delay
        Exact dead time on each input, s: a computation delay of one sample, or
        T/2 for the average delay of a sample-and-hold.
    """

    amplifier_time_constant: float | tuple[float, float, float] = 0.0
    sensor_time_constant: float | tuple[float, float, float] = 0.0
    computation_delay: float | tuple[float, float, float] = 0.0

    def __post_init__(self) -> None:
        for name in ("amplifier_time_constant", "sensor_time_constant", "computation_delay"):
            object.__setattr__(self, name, _triple("XYThetaLags", name, getattr(self, name), "s"))


def _per_channel(value: float | tuple[float, float, float]) -> tuple[float, float, float]:
    """A field of :class:`XYThetaLags` as the three values (x, y, theta) it holds after construction."""
    # XYThetaLags.__post_init__ replaces every field by the checked triple of _triple()
    return cast("tuple[float, float, float]", value)


# ---------------------------------------------------------------------- allocation
def _allocation_expression(p: Mapping[str, Any]) -> list[list[Any]]:
    """Eqs. 4-4..4-6 from (numeric or symbolic) parameter values."""
    half_root2 = math.sqrt(2.0) / 2.0
    kx, ky, kt = p["force_constant_x"], p["force_constant_y"], p["force_constant_theta"]
    return [
        [kx, 0.0, -half_root2 * kt],
        [0.0, ky, half_root2 * kt],
        [kx * p["lever_x"], -ky * p["lever_y"], kt * p["lever_theta"]],
    ]


def default_allocation(parameters: XYThetaParameters | None = None) -> np.ndarray:
    """The 3×3 map (u_x, u_y, u_θ) [A] -> (f_x [N], f_y [N], τ [N m]) of eqs. 4-4..4-6."""
    p = (parameters or XYThetaParameters()).as_dict()
    return np.array(_allocation_expression(p), dtype=float)


def _checked_allocation(allocation: ArrayLike | None) -> np.ndarray | None:
    if allocation is None:
        return None
    try:
        matrix = np.asarray(allocation, dtype=float)
    except (TypeError, ValueError) as exc:
        raise PlantError(f"the allocation must be a 3x3 numeric matrix, found {allocation!r}") from exc
    if matrix.shape != (3, 3):
        raise PlantError(
            f"the allocation must be 3x3 (rows f_x, f_y, tau; columns u_x, u_y, u_theta), found shape {matrix.shape}"
        )
    if not np.all(np.isfinite(matrix)):
        raise PlantError("the allocation matrix must be finite, found NaN or inf")
    return matrix


def _checked_scale(output_scale: ArrayLike) -> tuple[float, float, float]:
    values = np.asarray(output_scale, dtype=float).ravel()
    if values.size != 3 or not np.all(np.isfinite(values)) or np.any(values <= 0):
        raise PlantError(
            f"output_scale must be three positive numbers (x, y, theta per SI unit), found {output_scale!r}"
        )
    return (float(values[0]), float(values[1]), float(values[2]))


def _output_units(scale: tuple[float, float, float]) -> tuple[str, str, str]:
    def unit(value: float, table: dict[float, str], si: str) -> str:
        for factor, name in table.items():
            if math.isclose(value, factor, rel_tol=1e-12):
                return name
        return f"{1.0 / value:g} {si}"

    return (unit(scale[0], _LENGTH_UNITS, "m"), unit(scale[1], _LENGTH_UNITS, "m"), unit(scale[2], _ANGLE_UNITS, "rad"))


# ---------------------------------------------------------------------- one code path
def _assemble(
    p: Mapping[str, Any],
    allocation: np.ndarray | None,
    lags: XYThetaLags,
    scale: tuple[float, float, float],
) -> tuple[Any, Any, Any, Any]:
    """(A, B, C, D) as CasADi SX from parameter values that are SX symbols or SX constants."""
    import casadi as ca

    alloc = ca.SX(ca.DM(allocation)) if allocation is not None else ca.SX(_to_sx_rows(_allocation_expression(p)))
    A = ca.SX(6, 6)
    B = ca.SX(6, 3)
    C = ca.SX(3, 6)
    # (mass, stiffness, damping) of each axis in the form  m q'' + c q' + k q = force
    axes = (
        (p["mass"], 2 * p["stiffness_x"], 2 * p["damping_x"]),
        (p["mass"], 2 * p["stiffness_y"], 2 * p["damping_y"]),
        (p["inertia"], p["stiffness_theta"], p["damping_theta"]),
    )
    for i, (m, k, c) in enumerate(axes):
        q, v = 2 * i, 2 * i + 1
        A[q, v] = 1
        A[v, q] = -k / m
        A[v, v] = -c / m
        B[v, :] = alloc[i, :] / m
        C[i, q] = scale[i]
    D = ca.SX(3, 3)
    A, B, C, D = _input_lag_sx(A, B, C, D, _per_channel(lags.amplifier_time_constant))
    return _output_lag_sx(A, B, C, D, _per_channel(lags.sensor_time_constant))


def _to_sx_rows(rows: list[list[Any]]) -> Any:
    import casadi as ca

    def entry(value: Any) -> Any:
        # A literal 0.0 becomes a structural zero, so the sparsity (and the NLP's derivatives) stay lean.
        if isinstance(value, float):
            return ca.SX(1, 1) if value == 0.0 else ca.SX(value)
        return value

    return ca.vertcat(*[ca.horzcat(*[entry(v) for v in row]) for row in rows])


def _input_lag_sx(A: Any, B: Any, C: Any, D: Any, taus: Sequence[float]) -> tuple[Any, Any, Any, Any]:
    """Same augmentation and state order as :meth:`Plant.series_input_lag`."""
    import casadi as ca

    idx = [j for j, tau in enumerate(taus) if tau > 0]
    if not idx:
        return A, B, C, D
    n, m, k = A.size1(), B.size2(), len(idx)
    A2 = ca.SX(n + k, n + k)
    B2 = ca.SX(n + k, m)
    A2[:n, :n] = A
    B2[:n, :] = B
    for row, j in enumerate(idx):
        A2[:n, n + row] = B[:, j]
        B2[:n, j] = 0
        A2[n + row, n + row] = -1.0 / taus[j]
        B2[n + row, j] = 1.0 / taus[j]
    C2 = ca.horzcat(C, D[:, idx])
    D2 = ca.SX(D)
    for j in idx:
        D2[:, j] = 0
    return A2, B2, C2, D2


def _output_lag_sx(A: Any, B: Any, C: Any, D: Any, taus: Sequence[float]) -> tuple[Any, Any, Any, Any]:
    """Same augmentation and state order as :meth:`Plant.series_output_lag`."""
    import casadi as ca

    idx = [i for i, tau in enumerate(taus) if tau > 0]
    if not idx:
        return A, B, C, D
    n, m, p, k = A.size1(), B.size2(), C.size1(), len(idx)
    A2 = ca.SX(n + k, n + k)
    B2 = ca.vertcat(B, ca.SX(k, m))
    C2 = ca.SX(p, n + k)
    A2[:n, :n] = A
    C2[:, :n] = C
    D2 = ca.SX(D)
    for row, i in enumerate(idx):
        A2[n + row, :n] = C[i, :] / taus[i]
        A2[n + row, n + row] = -1.0 / taus[i]
        B2[n + row, :] = D[i, :] / taus[i]
        C2[i, :] = 0
        C2[i, n + row] = 1
        D2[i, :] = 0
    return A2, B2, C2, D2


def _plant_from_matrices(
    matrices: Sequence[Any],
    lags: XYThetaLags,
    scale: tuple[float, float, float],
    name: str,
) -> Plant:
    A, B, C, D = (np.asarray(m.full(), dtype=float) for m in matrices)
    return Plant(
        A,
        B,
        C,
        D,
        input_delay=_per_channel(lags.computation_delay),
        input_names=INPUT_NAMES,
        output_names=OUTPUT_NAMES,
        input_units=("A", "A", "A"),
        output_units=_output_units(scale),
        name=name,
    )


# ---------------------------------------------------------------------- public API
def xytheta_plant(
    parameters: XYThetaParameters | None = None,
    *,
    allocation: ArrayLike | None = None,
    lags: XYThetaLags | None = None,
    output_scale: tuple[float, float, float] = (1e6, 1e6, 1e3),
    name: str = "xytheta-stage",
) -> Plant:
    """The numeric 3×3 X–Y–θ stage model.

    Parameters
    ----------
    parameters
        Physical parameters; the documented default set when ``None``.
    allocation
        3×3 map from coil currents (A) to (f_x [N], f_y [N], τ [N m]); eqs.
        4-4..4-6 from ``parameters`` when ``None``. When given, the force
        constants and lever arms of ``parameters`` are not used.
    lags
        Amplifier and sensor lags, computation delay.
    output_scale
        Factors from SI to the output units: m -> µm and rad -> mrad by default.
    name
        Label of the plant.

    Returns
    -------
    Plant
        Inputs ``u_x, u_y, u_theta`` (A), outputs ``x, y, theta`` (``um, um, mrad``
        by default), states ``(x, x', y, y', θ, θ')`` then lag states.
    """
    import casadi as ca

    params = parameters if parameters is not None else XYThetaParameters()
    if not isinstance(params, XYThetaParameters):
        raise PlantError(f"parameters must be XYThetaParameters, found {type(params).__name__}")
    lags = _checked_lags(lags)
    scale = _checked_scale(output_scale)
    values = {key: ca.SX(value) for key, value in params.as_dict().items()}
    matrices = _assemble(values, _checked_allocation(allocation), lags, scale)
    return _plant_from_matrices([ca.evalf(m) for m in matrices], lags, scale, name)


def _checked_lags(lags: XYThetaLags | None) -> XYThetaLags:
    if lags is None:
        return XYThetaLags()
    if not isinstance(lags, XYThetaLags):
        raise PlantError(f"lags must be XYThetaLags, found {type(lags).__name__}")
    return lags


@dataclass(frozen=True, eq=False)
class XYThetaSymbolic:
    """The stage model with some physical parameters as CasADi symbols.

    Attributes
    ----------
    parameter_names
        The symbolic parameters, in the order of :attr:`function`'s inputs.
    symbols
        ``{name: casadi.SX}`` scalar symbol of each symbolic parameter.
    A, B, C, D
        The state-space matrices as ``casadi.SX`` (same state order and
        output scaling as :func:`xytheta_plant`).
    function
        ``casadi.Function`` with one scalar input per symbol (named like the
        parameters) and outputs ``A, B, C, D``.
    base
        Values of the parameters that are not symbolic (and defaults for
        :meth:`numeric`).
    lags
        The lags included in the matrices; the computation delay is applied by
        :meth:`numeric` as an exact input delay.
    output_scale
        Factors from SI to the output units.
    """

    parameter_names: tuple[str, ...]
    symbols: dict[str, casadi.SX]
    A: casadi.SX
    B: casadi.SX
    C: casadi.SX
    D: casadi.SX
    function: casadi.Function
    base: XYThetaParameters
    lags: XYThetaLags
    output_scale: tuple[float, float, float]

    @property
    def vector(self) -> casadi.SX:
        """The symbols stacked in a column, in :attr:`parameter_names` order."""
        import casadi as ca

        return ca.vertcat(*[self.symbols[n] for n in self.parameter_names])

    def numeric(self, values: Mapping[str, float] | None = None, *, name: str = "xytheta-stage") -> Plant:
        """The numeric :class:`Plant` at the given values of the symbolic parameters.

        Symbolic parameters missing from ``values`` take their value in
        :attr:`base`. The values are validated like :class:`XYThetaParameters`.
        """
        values = dict(values or {})
        fixed = sorted(set(values) - set(self.parameter_names))
        if fixed:
            raise PlantError(
                f"{fixed} are not symbols of this model (symbols: {list(self.parameter_names)}); "
                "build it with xytheta_symbolic(parameter_names=...) including them"
            )
        # every key is a symbolic parameter (checked above), i.e. a physical parameter: a float field
        params = self.base.replace(**cast("XYThetaChanges", values))
        args = [getattr(params, n) for n in self.parameter_names]
        matrices = self.function.call(args)
        return _plant_from_matrices(matrices, self.lags, self.output_scale, name)


def xytheta_symbolic(
    parameter_names: Sequence[str] | None = None,
    *,
    parameters: XYThetaParameters | None = None,
    allocation: ArrayLike | None = None,
    lags: XYThetaLags | None = None,
    output_scale: tuple[float, float, float] = (1e6, 1e6, 1e3),
) -> XYThetaSymbolic:
    """The stage model as CasADi expressions in chosen physical parameters.

    Parameters
    ----------
    parameter_names
        Which parameters become symbols (default: all of :data:`PHYSICAL_PARAMETERS`).
    parameters
        Values of the other parameters (default set when ``None``).
    allocation
        Fixed numeric allocation; when ``None`` the allocation of eqs. 4-4..4-6
        is built from the (possibly symbolic) force constants and lever arms.
    lags, output_scale
        As in :func:`xytheta_plant`.

    Examples
    --------
    >>> import casadi as ca
    >>> model = xytheta_symbolic(["mass"])
    >>> dA_dM = ca.jacobian(model.A, model.symbols["mass"])
    """
    import casadi as ca

    names = tuple(PHYSICAL_PARAMETERS if parameter_names is None else parameter_names)
    unknown = [n for n in names if n not in PHYSICAL_PARAMETERS]
    if unknown:
        raise PlantError(f"unknown X–Y–θ parameter(s) {unknown}; choose from {list(PHYSICAL_PARAMETERS)}")
    if len(set(names)) != len(names):
        raise PlantError(f"parameter_names has duplicates: {list(names)}")
    base = parameters if parameters is not None else XYThetaParameters()
    if not isinstance(base, XYThetaParameters):
        raise PlantError(f"parameters must be XYThetaParameters, found {type(base).__name__}")
    lags = _checked_lags(lags)
    scale = _checked_scale(output_scale)
    symbols = {n: ca.SX.sym(n) for n in names}
    values = {key: symbols.get(key, ca.SX(value)) for key, value in base.as_dict().items()}
    A, B, C, D = _assemble(values, _checked_allocation(allocation), lags, scale)
    function = ca.Function("xytheta", [symbols[n] for n in names], [A, B, C, D], list(names), ["A", "B", "C", "D"])
    return XYThetaSymbolic(names, symbols, A, B, C, D, function, base, lags, scale)


def xytheta_transfer_functions(parameters: XYThetaParameters | None = None) -> dict[str, float]:
    """The thesis chapter's coefficients of eqs. 4-17..4-19 (corrected), SI units.

    ``x'' + a3 x' + a2 x = a1 u_x ∓ a0 u_θ``, ``y'' + b3 y' + b2 y = b1 u_y ± b0 u_θ``,
    ``θ'' + c4 θ' + c3 θ = c2 u_θ + c1 u_x ∓ c0 u_y``, with ``a2 = 2 k_x/M`` (the chapter
    prints 2 k_k/M) and ``c2 = k_uθ d_θ/I`` (the chapter drops d_θ). The coefficients
    are magnitudes as in the chapter; with the default allocation the channels are
    ``G_xθ = -a0/Δx``, ``G_yθ = +b0/Δy``, ``G_θx = +c1/Δθ``, ``G_θy = -c0/Δθ``.
    """
    p = parameters if parameters is not None else XYThetaParameters()
    M, inertia = p.mass, p.inertia
    # the force constants in use (from the coils where they were not given), as floats
    in_use = p.as_dict()
    kx, ky, kt = in_use["force_constant_x"], in_use["force_constant_y"], in_use["force_constant_theta"]
    return {
        "a3": 2 * p.damping_x / M,
        "a2": 2 * p.stiffness_x / M,
        "a1": kx / M,
        "a0": math.sqrt(2) * kt / (2 * M),
        "b3": 2 * p.damping_y / M,
        "b2": 2 * p.stiffness_y / M,
        "b1": ky / M,
        "b0": math.sqrt(2) * kt / (2 * M),
        "c4": p.damping_theta / inertia,
        "c3": p.stiffness_theta / inertia,
        "c2": kt * p.lever_theta / inertia,
        "c1": kx * p.lever_x / inertia,
        "c0": ky * p.lever_y / inertia,
    }
