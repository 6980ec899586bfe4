"""Convex–concave frequency-domain PI/PID design (Hast, Åström, Bernhardsson, Boyd).

Reference: M. Hast, K. J. Åström, B. Bernhardsson, S. Boyd, "PID design by
convex-concave optimization", European Control Conference 2013.

Formulation
-----------
For a SISO plant ``P`` and ``C = kp + ki I + kd D`` with fixed term responses
``I`` and ``D`` (continuous: ``I = 1/(jw)``, ``D = jw/(1 + jw tf)`` with a fixed
filter time constant ``tf``; sampled: the exact frequency responses of the
integral and derivative terms of the recurrence that
:func:`~pidsynth.controller.discretize.discretize_pid` exports, which are the
same for every gain, so ``C(e^{jwT})`` is linear in the gains too), the loop
gain ``L_k(x) = P(jw_k) C(jw_k)`` on a frequency grid is affine in
``x = (kp, ki[, kd])``.

* ``|1 + L_k| >= 1/Ms`` is reverse convex. At the current iterate ``L⁰`` it is
  replaced by the half-plane ``Re(conj(u_k) (1 + L_k(x))) >= 1/Ms`` with
  ``u_k = (1 + L⁰_k)/|1 + L⁰_k|``: the tangent to the disk around -1 through the
  point of the Nyquist curve nearest to it. The half-plane lies outside the
  disk, so the restricted problem is feasible at the current iterate and every
  solution satisfies the original constraint (a convex restriction).
* ``|T| <= Mt`` is ``|L - c| >= r`` for the M-circle (``c = -Mt²/(Mt²-1)``,
  ``r = Mt/(Mt²-1)``), linearized the same way.
* optional noise sensitivity ``|C S| <= cs_max`` is ``|C(x)| <= cs_max |1 + L(x)|``:
  replacing ``|1 + L|`` on the right by the same (smaller) linear form gives a
  second-order cone constraint, again a restriction.
* the objective is to maximize ``ki`` (the paper's integral-gain criterion,
  i.e. the minimal IAE for a load step when the loop is well damped).

One convex program (an LP for Ms/Mt, an SOCP with ``cs_max``) is solved per
iteration with CLARABEL (SCS as fallback). The program is built once; the
linearization points enter as ``cvxpy.Parameter`` vectors in a DPP-compliant
form, so each re-solve skips the canonicalization. The objective is
non-decreasing from iterate to iterate (the previous iterate is feasible for
the next program) and the iteration stops when it changes by less than the
tolerance.

Start
-----
A feasible start is needed. Unless one is given, the start is the scaled PI
controller ``kp = λ/(K ω0)``, ``ki = 0.1 λ²/(K ω0)`` (``K`` the static gain,
``ω0`` a characteristic frequency of the plant; for an integrating plant
``kp = λ/Kv``, ``ki = 0.1 λ²/Kv`` with the velocity gain ``Kv``), with ``λ``
halved from ``ω0`` until Ms and Mt hold on the grid. As ``λ → 0`` this
controller's Nyquist curve tends to that of a small integrator (stable plant)
or of a well-damped PI on a pure integrator (integrating plant), so the start
is feasible and stable. Open-loop unstable plants need a stabilizing ``start``.

Grid
----
Log-spaced points; after convergence, ``|S|`` and ``|T|`` are checked on a 16
times denser grid (plus, with dead time L, a linear grid with steps of 0.2/L),
and where they exceed a limit between design points those points are added
and the iteration continues (at most three rounds per filter).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from pidsynth.analysis.margins import zoh_response
from pidsynth.controller.discretize import Method, discretize_pid
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError, SolverError, SpecError
from pidsynth.plant.lti import Plant

if TYPE_CHECKING:
    import cvxpy as cp

#: the disks are widened by this fraction so that the grid constraints hold between grid points
BACKOFF = 1e-4
#: design grid size, decades below and above the characteristic frequency
GRID_POINTS = 300
_DENSE_FACTOR = 16
_REFINEMENTS = 3
_GAIN_NAMES = ("kp", "ki", "kd")


@dataclass(frozen=True)
class ConvexDesign:
    """The outcome of :func:`convex_pid_design`.

    Attributes
    ----------
    gains
        The designed controller (``tf`` as used by the design).
    iterations
        Convex programs solved.
    solve_time_s
        Wall time of the whole design (grid, start search, program build and solves), seconds.
    status
        ``"converged"`` (objective change below the tolerance) or ``"max_iterations"``.
    history
        The objective ``sign(K) * ki`` at the start and after each iteration (non-decreasing).
    ms, mt
        Peak ``|S|`` and ``|T|`` of the design on its (refined) design grid.
    solver
        The conic solver that solved the last program (``"CLARABEL"`` or ``"SCS"``).
    iterates
        The controller at the start and after each iteration.
    start
        The feasible start used.
    refinements
        Grid refinement rounds (at most three after each convergence with a given filter).
    violations
        Per iterate, ``max(0, max |S| - ms)`` on the grid in use at that iterate.
    omega
        The final design grid (rad/s).
    """

    gains: PIDGains
    iterations: int
    solve_time_s: float
    status: str
    history: tuple[float, ...]
    ms: float
    mt: float
    solver: str
    iterates: tuple[PIDGains, ...] = field(repr=False)
    start: PIDGains = field(repr=False)
    refinements: int = 0
    violations: tuple[float, ...] = ()
    omega: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False, compare=False)


# ---------------------------------------------------------------------- frequency data
def plant_frequency_response(plant: Plant, dt: float | None) -> Callable[[np.ndarray], np.ndarray]:
    """``omega -> P`` of a SISO plant: exact continuous response, or the exact ZOH sampled plant."""
    if dt is None:
        return lambda w: plant.frequency_response(w)[0, 0]

    sampled = zoh_response(plant, dt)
    return lambda w: sampled(w)[0, 0]


def controller_basis(
    omega: np.ndarray,
    structure: Structure,
    *,
    tf: float = 0.0,
    dt: float | None = None,
    method: Method | str = Method.TUSTIN,
    prewarp: float | None = None,
) -> np.ndarray:
    """Rows ``(1, I, D)`` with ``C = kp + ki I + kd D`` on ``omega`` (shape (gains, N)).

    Continuous: ``I = 1/(jw)``, ``D = jw/(1 + jw tf)``. Sampled: the responses
    at ``z = e^{jw dt}`` of the recurrences of unit integral and derivative
    gains (the exported recurrence is linear in the gains for a fixed filter).
    """
    w = np.asarray(omega, dtype=float)
    rows = [np.ones(w.size, dtype=complex)]
    if dt is None:
        s = 1j * w
        rows.append(1.0 / s)
        if structure.has_derivative:
            rows.append(s / (1.0 + s * tf))
        return np.array(rows)
    zinv = np.exp(-1j * w * dt)
    unit = [PIDGains(kp=0.0, ki=1.0)]
    if structure.has_derivative:
        unit.append(PIDGains(kp=0.0, kd=1.0, tf=tf))
    for g in unit:
        rec = discretize_pid(g, dt, method, prewarp=prewarp)
        num = sum(c * zinv**j for j, c in enumerate(rec.by))
        den = sum(c * zinv**j for j, c in enumerate(rec.a))
        rows.append(np.asarray(num / den))
    return np.array(rows)


def characteristic_frequency(plant: Plant) -> float:
    """``1 / (sum of the time constants of the non-zero poles + dead time)`` in rad/s."""
    poles = plant.poles()
    total = float(sum(1.0 / abs(p) for p in poles if abs(p) > 1e-9)) + plant.total_delay(0, 0)
    return 1.0 / total if total > 0 else 1.0


def _static_gain(plant: Plant, integrating: bool) -> float:
    """The static gain, or the velocity gain ``lim s P(s)`` of an integrating plant (signed)."""
    if integrating:
        w = 1e-6 * characteristic_frequency(plant)
        return float((1j * w * plant.frequency_response([w])[0, 0, 0]).real)
    return float(plant.dc_gain()[0, 0])


def design_grid(plant: Plant, dt: float | None, tf: float, points: int = GRID_POINTS) -> np.ndarray:
    """Log grid from ``1e-3 ω0`` to ``1e3 ω0`` (and past ``10/tf``), capped just below Nyquist."""
    w0 = characteristic_frequency(plant)
    hi = 1e3 * w0
    if tf > 0:
        hi = max(hi, 10.0 / tf)
    if dt is not None:
        hi = min(hi, math.pi / dt * (1 - 1e-6))
    lo = min(1e-3 * w0, hi / 1e3)
    return np.logspace(math.log10(lo), math.log10(hi), points)


# ---------------------------------------------------------------------- validation
def _check_inputs(
    plant: Plant,
    structure: str | Structure,
    ms: float,
    mt: float | None,
    cs_max: float | None,
    dt: float | None,
    method: str | Method,
    filter_time_constant: float | None,
    filter_ratio: float | None,
) -> tuple[Structure, Method]:
    if not isinstance(plant, Plant):
        raise SpecError(
            f"the plant must be a pidsynth Plant, found {type(plant).__name__}; "
            "build one with Plant.from_tf(num, den, delay)"
        )
    if not plant.is_siso:
        raise NotApplicableError(
            f"the convex design is for SISO loops, the plant has {plant.noutputs} outputs and {plant.ninputs} "
            "inputs; design one channel with plant.subsystem(output, input), or use the NLP for coupled loops"
        )
    try:
        struct = Structure(structure)
    except ValueError as exc:
        raise SpecError(f"structure must be 'pi' or 'pid', found {structure!r}") from exc
    if struct not in (Structure.PI, Structure.PID):
        raise SpecError(
            f"the convex design maximizes the integral gain: structure must be 'pi' or 'pid', found {struct.value!r}"
        )
    if not (isinstance(ms, (int, float)) and math.isfinite(ms) and ms > 1):
        raise SpecError(f"ms is a sensitivity peak and must be a number > 1 (e.g. 1.4), found {ms!r}")
    if mt is not None and not (isinstance(mt, (int, float)) and math.isfinite(mt) and mt > 1):
        raise SpecError(f"mt is a peak magnitude and must be a number > 1 (e.g. 1.3), found {mt!r}")
    if cs_max is not None and not (isinstance(cs_max, (int, float)) and math.isfinite(cs_max) and cs_max > 0):
        raise SpecError(f"cs_max bounds |C S| and must be a positive number, found {cs_max!r}")
    if dt is not None and not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise SpecError(f"the sample time dt must be a positive number of seconds or None, found {dt!r}")
    try:
        meth = Method(method)
    except ValueError as exc:
        raise SpecError(
            f"unknown discretization method {method!r}; expected one of {', '.join(m.value for m in Method)}"
        ) from exc
    if dt is not None and meth is Method.MATCHED:
        raise NotApplicableError(
            "the matched controller discretization is not linear in the gains; "
            "use tustin, backward, forward or zoh for the convex design"
        )
    if struct is Structure.PID:
        if filter_time_constant is None and filter_ratio is None:
            raise SpecError("a PID design needs a derivative filter: give filter_time_constant (s) or filter_ratio N")
        if filter_time_constant is not None and not (math.isfinite(filter_time_constant) and filter_time_constant > 0):
            raise SpecError(f"filter_time_constant must be > 0 s, found {filter_time_constant!r}")
        if filter_ratio is not None and not (math.isfinite(filter_ratio) and filter_ratio > 0):
            raise SpecError(f"filter_ratio must be > 0, found {filter_ratio!r}")
    return struct, meth


# ---------------------------------------------------------------------- the convex program
@dataclass(frozen=True)
class _Program:
    """One DPP program on a fixed grid and filter: parameters set per linearization point."""

    problem: cp.Problem
    z: cp.Variable
    alpha: cp.Parameter
    beta: cp.Parameter
    gamma: cp.Parameter | None
    delta: cp.Parameter | None
    a_re: np.ndarray
    a_im: np.ndarray
    scale: np.ndarray
    objective_row: np.ndarray


def _build_program(
    F: np.ndarray,
    basis: np.ndarray,
    scale: np.ndarray,
    ms: float,
    mt: float | None,
    cs_max: float | None,
    bounds: Mapping[str, tuple[float, float]],
    names: tuple[str, ...],
) -> _Program:
    """The linearized program in scaled gains ``z = x / scale`` (``F`` = sign-corrected plant response)."""
    import cvxpy as cp

    A = (F[None, :] * basis).T * scale[None, :]  # L = A @ z
    a_re, a_im = np.ascontiguousarray(A.real), np.ascontiguousarray(A.imag)
    n = A.shape[0]
    z = cp.Variable(len(names))
    alpha, beta = cp.Parameter(n), cp.Parameter(n)
    # Re(conj(u) (1 + L)) with u = alpha + j beta
    lin_s = cp.multiply(alpha, 1.0 + a_re @ z) + cp.multiply(beta, a_im @ z)
    cons = [lin_s >= (1.0 + BACKOFF) / ms]
    gamma = delta = None
    if mt is not None:
        c = -(mt**2) / (mt**2 - 1.0)
        r = mt / (mt**2 - 1.0)
        gamma, delta = cp.Parameter(n), cp.Parameter(n)
        cons.append(cp.multiply(gamma, a_re @ z - c) + cp.multiply(delta, a_im @ z) >= r * (1.0 + BACKOFF))
    if cs_max is not None:
        B = basis.T * scale[None, :]
        c_parts = cp.vstack([B.real @ z, B.imag @ z])
        cons.append(cp.norm(c_parts, 2, axis=0) <= cs_max * lin_s)
    for k, name in enumerate(names):
        if name in bounds:
            lo, hi = bounds[name]
            cons += [z[k] >= lo / scale[k], z[k] <= hi / scale[k]]
    objective_row = np.zeros(len(names))
    objective_row[names.index("ki")] = scale[names.index("ki")]
    problem = cp.Problem(cp.Maximize(objective_row @ z), cons)
    return _Program(problem, z, alpha, beta, gamma, delta, a_re, a_im, scale, objective_row)


def _solve(program: _Program, z0: np.ndarray, mt: float | None) -> tuple[np.ndarray, str]:
    import cvxpy as cp

    L0 = program.a_re @ z0 + 1j * (program.a_im @ z0)
    u = 1.0 + L0
    u = u / np.maximum(np.abs(u), 1e-300)
    program.alpha.value, program.beta.value = u.real, u.imag
    if mt is not None:
        gamma, delta = program.gamma, program.delta
        if gamma is None or delta is None:
            raise ValueError("an Mt limit needs a program built with the Mt constraint (mt given to _build_program)")
        c = -(mt**2) / (mt**2 - 1.0)
        v = L0 - c
        v = v / np.maximum(np.abs(v), 1e-300)
        gamma.value, delta.value = v.real, v.imag
    last = ""
    for solver in (cp.CLARABEL, cp.SCS):
        try:
            program.problem.solve(solver=solver)
        except cp.error.SolverError as exc:
            last = f"{solver}: {exc}"
            continue
        status = program.problem.status
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and program.z.value is not None:
            return np.asarray(program.z.value, dtype=float), solver
        if status in (cp.UNBOUNDED, cp.UNBOUNDED_INACCURATE):
            raise SolverError(
                "the integral gain is unbounded under the Ms/Mt constraints (a loop with little phase lag); "
                "bound the gains (bounds={'kp': (lo, hi), ...}), add a noise limit cs_max, or model the "
                "plant's lags, delay and sampling"
            )
        last = f"{solver}: status {status}"
    raise SolverError(f"the convex program could not be solved ({last}); try another start or fewer grid points")


# ---------------------------------------------------------------------- start
def _peaks(F: np.ndarray, basis: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    L = F * (x @ basis)
    with np.errstate(divide="ignore", invalid="ignore"):
        S = 1.0 / (1.0 + L)
    return float(np.max(np.abs(S))), float(np.max(np.abs(1.0 - S)))


def _feasible(
    F: np.ndarray, basis: np.ndarray, x: np.ndarray, ms: float, mt: float | None, cs_max: float | None
) -> bool:
    L = F * (x @ basis)
    d = np.abs(1.0 + L)
    if np.any(d * ms < 1.0):
        return False
    if mt is not None and np.any(np.abs(L) > mt * d):
        return False
    return not (cs_max is not None and np.any(np.abs(x @ basis) > cs_max * d))


def _scaled_start(
    F: np.ndarray,
    basis: np.ndarray,
    gain: float,
    integrating: bool,
    w0: float,
    n: int,
    ms: float,
    mt: float | None,
    cs_max: float | None,
) -> np.ndarray:
    lam = w0
    for _ in range(80):
        if integrating:
            x = np.array([lam / gain, 0.1 * lam**2 / gain])
        else:
            x = np.array([lam / (gain * w0), 0.1 * lam**2 / (gain * w0)])
        x = np.concatenate([x, np.zeros(n - 2)])
        if _feasible(F, basis, x, ms * (1 - 1e-3), mt * (1 - 1e-3) if mt else None, cs_max):
            return x
        lam *= 0.5
    raise SolverError(
        "no feasible start found by scaling down a PI controller; give a start controller "
        "that meets Ms (and Mt) on the design grid"
    )


# ---------------------------------------------------------------------- main entry
def convex_pid_design(
    plant: Plant,
    *,
    structure: str | Structure = "pi",
    ms: float = 1.4,
    mt: float | None = None,
    dt: float | None = None,
    method: str | Method = "tustin",
    prewarp: float | None = None,
    filter_time_constant: float | None = None,
    filter_ratio: float | None = None,
    cs_max: float | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    omega: np.ndarray | None = None,
    max_iterations: int = 50,
    tolerance: float = 1e-6,
    start: PIDGains | None = None,
) -> ConvexDesign:
    """Maximize the integral gain of a PI/PID loop subject to Ms (and Mt, ``|CS|``) by convex–concave iterations.

    Parameters
    ----------
    plant
        A SISO plant (exact delays kept).
    structure
        ``"pi"`` or ``"pid"``.
    ms, mt
        Limits on the peaks of ``|S|`` and ``|T|`` (``mt=None``: no limit).
    dt, method, prewarp
        Controller sample time (``None``: continuous design) and discretization; with ``dt`` the plant
        is the exact ZOH sampled plant and ``C`` the exported recurrence's exact response.
    filter_time_constant
        Fixed derivative filter ``tf`` in seconds (PID).
    filter_ratio
        Alternatively ``tf = kd/(kp N)`` with N = ``filter_ratio``: the filter is held fixed during the
        convex iterations and moved towards ``kd/(kp N)`` of the converged gains in outer rounds (the
        gains backed off slightly where needed to stay feasible, so the objective is monotone within a
        round, not across rounds). Where no move is feasible the returned ``tf`` differs from the
        ratio; it is always the filter that the design's Ms holds for.
    cs_max
        Optional limit on the noise sensitivity ``|C S|`` (second-order cone after linearization).
    bounds
        Optional ``{gain: (low, high)}`` in absolute units.
    omega
        Design grid (rad/s); default :func:`design_grid`.
    max_iterations, tolerance
        Iteration limit and the relative change of the objective that stops it.
    start
        A feasible start (meets the limits on the grid, stable closed loop); default: scaled-down PI.

    Returns
    -------
    ConvexDesign

    Raises
    ------
    SpecError
        Bad arguments or an infeasible ``start``.
    NotApplicableError
        MIMO plant, matched discretization, open-loop unstable plant without ``start``.
    SolverError
        The conic solver fails or the integral gain is unbounded.
    """
    t0 = time.perf_counter()
    struct, meth = _check_inputs(plant, structure, ms, mt, cs_max, dt, method, filter_time_constant, filter_ratio)
    if not (isinstance(max_iterations, int) and max_iterations >= 1):
        raise SpecError(f"max_iterations must be an integer >= 1, found {max_iterations!r}")
    if not (isinstance(tolerance, (int, float)) and tolerance > 0):
        raise SpecError(f"tolerance must be > 0, found {tolerance!r}")
    bounds = dict(bounds or {})
    for key, pair in bounds.items():
        if key not in _GAIN_NAMES or len(pair) != 2 or not pair[0] <= pair[1]:
            raise SpecError(f"bounds must map kp/ki/kd to (low, high) with low <= high, found {key!r}: {pair!r}")
    names = ("kp", "ki", "kd") if struct is Structure.PID else ("kp", "ki")

    poles = plant.poles()
    at_origin = int(np.sum(np.abs(poles) < 1e-9))
    unstable = bool(np.any(poles.real > 1e-9)) or at_origin > 1
    if unstable and start is None:
        raise NotApplicableError(
            "the plant is open-loop unstable (or has more than one integrator): the scaled-down start is not "
            "stabilizing; give a stabilizing start controller"
        )
    integrating = at_origin == 1
    gain = _static_gain(plant, integrating)
    if not (math.isfinite(gain) and gain != 0):
        raise NotApplicableError(f"the plant's static gain is {gain!r}: a PI controller cannot act on it")
    sign = 1.0 if gain > 0 else -1.0
    w0 = characteristic_frequency(plant)
    scale = np.array([1.0, w0, 1.0 / w0][: len(names)]) / abs(gain)
    if integrating:
        scale = scale * w0
    fresp = plant_frequency_response(plant, dt)

    if start is not None:
        x = np.array([start.kp, start.ki, start.kd][: len(names)]) * sign
        tf = filter_time_constant if filter_time_constant is not None else _ratio_tf(start.kp, start.kd, filter_ratio)
    else:
        x = None
        tf = filter_time_constant if filter_time_constant is not None else 0.0
    w = np.sort(np.asarray(omega, dtype=float)) if omega is not None else design_grid(plant, dt, tf or 0.1 / w0)
    if w.ndim != 1 or w.size < 8 or not np.all(np.isfinite(w)) or w[0] <= 0:
        raise SpecError("omega must be a 1-D grid of at least 8 positive frequencies in rad/s")
    if dt is not None and w[-1] >= math.pi / dt:
        raise SpecError(f"omega must stay below the Nyquist frequency {math.pi / dt:.6g} rad/s for dt = {dt:g} s")
    if struct is Structure.PID and tf == 0.0:
        # (tf is 0 only without filter_time_constant, so a PID has its filter_ratio: see _check_inputs)
        if filter_ratio is None:
            raise SpecError("a PID design needs a derivative filter: give filter_time_constant (s) or filter_ratio N")
        # filter from the ratio with a generous nominal td = 1/w0 until the first round's gains are known:
        # starting slow, the later rounds mostly shorten the filter, which keeps the gains feasible
        tf = 1.0 / (w0 * filter_ratio)

    F = sign * fresp(w)
    basis = controller_basis(w, struct, tf=tf, dt=dt, method=meth, prewarp=prewarp)
    if x is None:
        x = _scaled_start(F, basis, abs(gain), integrating, w0, len(names), ms, mt, cs_max)
    elif not _feasible(F, basis, x, ms, mt, cs_max):
        got_ms, got_mt = _peaks(F, basis, x)
        raise SpecError(
            f"the start controller is infeasible on the design grid (Ms {got_ms:.4g}, Mt {got_mt:.4g} "
            f"against ms {ms:g}, mt {mt}); give a smaller or stabilizing start, or none"
        )
    start_gains = _gains(x, sign, tf, names)

    iterates = [start_gains]
    history = [float(x[1])]
    violations = [max(0.0, _peaks(F, basis, x)[0] - ms)]
    iterations, refinements, round_refinements, status, used = 0, 0, 0, "max_iterations", ""
    outer = 0
    while True:
        program = _build_program(F, basis, scale, ms, mt, cs_max, _signed_bounds(bounds, sign), names)
        z = x / scale
        converged = False
        while iterations < max_iterations:
            z_new, used = _solve(program, z, mt)
            iterations += 1
            x_new = z_new * scale
            change = abs(x_new[1] - history[-1])
            x, z = x_new, z_new
            iterates.append(_gains(x, sign, tf, names))
            history.append(float(x[1]))
            violations.append(max(0.0, _peaks(F, basis, x)[0] - ms))
            if change <= tolerance * max(abs(x[1]), 1e-12):
                converged = True
                break
        status = "converged" if converged else "max_iterations"
        if not converged:
            break
        # peaks between the design points: add the dense points around them and go on
        if round_refinements < _REFINEMENTS:
            extra = _peak_points(fresp, sign, w, x, struct, tf, dt, meth, prewarp, ms, mt, plant.total_delay(0, 0))
            if extra.size:
                refinements += 1
                round_refinements += 1
                w = np.unique(np.concatenate([w, extra]))
                F = sign * fresp(w)
                basis = controller_basis(w, struct, tf=tf, dt=dt, method=meth, prewarp=prewarp)
                continue
        if (
            struct is Structure.PID
            and filter_ratio is not None
            and filter_time_constant is None
            and outer < 8
            and x[0] > 0
            and x[2] > 0
        ):
            target = _ratio_tf(x[0], x[2], filter_ratio)
            if abs(target - tf) > 1e-3 * tf:
                # move the filter towards kd/(kp N) (halving the step at most three times), backing the
                # gains off slightly towards the start (which has no derivative term, so it is feasible
                # for any filter) where the new filter alone would violate the limits
                accepted = None
                x0 = np.array([start_gains.kp, start_gains.ki, start_gains.kd]) * sign
                for step in (1.0, 0.5, 0.25, 0.125):
                    cand = tf + step * (target - tf)
                    w_c = _extend_grid(w, cand, dt)
                    F_c = sign * fresp(w_c) if w_c.size != w.size else F
                    b_c = controller_basis(w_c, struct, tf=cand, dt=dt, method=meth, prewarp=prewarp)
                    for t in (1.0, 0.99, 0.95, 0.9, 0.8, 0.5):
                        trial = x0 + t * (x - x0)
                        if _feasible(F_c, b_c, trial, ms, mt, cs_max):
                            accepted = (cand, w_c, F_c, b_c, trial)
                            break
                    if accepted is not None:
                        break
                if accepted is not None:
                    outer += 1
                    round_refinements = 0
                    tf, w, F, basis, x = accepted
                    iterates.append(_gains(x, sign, tf, names))
                    history.append(float(x[1]))
                    violations.append(max(0.0, _peaks(F, basis, x)[0] - ms))
                    continue
        break

    got_ms, got_mt = _peaks(F, basis, x)
    return ConvexDesign(
        gains=_gains(x, sign, tf, names),
        iterations=iterations,
        solve_time_s=time.perf_counter() - t0,
        status=status,
        history=tuple(history),
        ms=got_ms,
        mt=got_mt,
        solver=str(used),
        iterates=tuple(iterates),
        start=start_gains,
        refinements=refinements,
        violations=tuple(violations),
        omega=w,
    )


def _extend_grid(w: np.ndarray, tf: float, dt: float | None) -> np.ndarray:
    """The grid continued with the same log density up to ``10/tf`` (below Nyquist) when it ends earlier."""
    hi = 10.0 / tf
    if dt is not None:
        hi = min(hi, math.pi / dt * (1 - 1e-6))
    if hi <= w[-1] * 1.001:
        return w
    density = (w.size - 1) / math.log(w[-1] / w[0])
    count = max(math.ceil(density * math.log(hi / w[-1])), 2)
    return np.concatenate([w, np.logspace(math.log10(w[-1]), math.log10(hi), count + 1)[1:]])


def _ratio_tf(kp: float, kd: float, ratio: float | None) -> float:
    if not ratio or kd == 0 or kp == 0:
        return 0.0
    return abs(kd / (kp * ratio))


def _gains(x: np.ndarray, sign: float, tf: float, names: tuple[str, ...]) -> PIDGains:
    values = dict(zip(names, (sign * float(v) for v in x)))
    kd = values.get("kd", 0.0)
    return PIDGains(kp=values["kp"], ki=values["ki"], kd=kd, tf=tf if "kd" in values else 0.0)


def _signed_bounds(bounds: Mapping[str, tuple[float, float]], sign: float) -> dict[str, tuple[float, float]]:
    """Bounds on the sign-corrected gains ``sign * x``."""
    return {k: (lo, hi) if sign > 0 else (-hi, -lo) for k, (lo, hi) in bounds.items()}


def _peak_points(
    fresp: Callable,
    sign: float,
    w: np.ndarray,
    x: np.ndarray,
    struct: Structure,
    tf: float,
    dt: float | None,
    meth: Method,
    prewarp: float | None,
    ms: float,
    mt: float | None,
    delay: float = 0.0,
) -> np.ndarray:
    """Dense-grid frequencies where ``|S|`` or ``|T|`` exceeds its limit, with their neighbours.

    Empty when none does.
    """
    logw = np.log(w)
    dense = np.exp(np.interp(np.arange((w.size - 1) * _DENSE_FACTOR + 1) / _DENSE_FACTOR, np.arange(w.size), logw))
    if delay > 0:
        # a dead time turns the phase by delay * dw: resolve it linearly too (at most 200 000 points)
        step = max(0.2 / delay, (w[-1] - w[0]) / 200_000)
        dense = np.unique(np.concatenate([dense, np.arange(w[0], w[-1], step)]))
    L = sign * fresp(dense) * (x @ controller_basis(dense, struct, tf=tf, dt=dt, method=meth, prewarp=prewarp))
    with np.errstate(divide="ignore", invalid="ignore"):
        S = 1.0 / (1.0 + L)
    extra = []
    for mag, limit in ((np.abs(S), ms), (np.abs(1.0 - S), mt)):
        if limit is None or np.max(mag) <= limit:
            continue
        # every violating dense point and its neighbours: with dead time, |S| has many lobes at high
        # frequency and the peak can move from one to the next between rounds
        bad = np.nonzero(mag > limit)[0]
        near = np.unique(np.clip(np.concatenate([bad - 2, bad - 1, bad, bad + 1, bad + 2]), 0, dense.size - 1))
        extra.extend(dense[near])
    return np.unique(np.asarray(extra))
