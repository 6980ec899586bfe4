"""One CasADi NLP for the gains of all loops at once.

Formulation (chosen for speed and convergence):

* decision variables are log-gains relative to a reference start,
  ``g = sign * g_ref * exp(theta)`` (:mod:`~pidsynth.synthesis.nlp.scaling`), so
  every variable is O(1) and gains keep their sign;
* the closed loop is the exact ZOH plant (delays as shift registers) in
  feedback with each loop's discrete recurrence, built with the very function
  that produces the exported coefficients
  (:func:`~pidsynth.controller.discretize.recurrence_coefficients`); the rows
  are expressions of the gains and of symbols of the simulated trajectories
  (:mod:`~pidsynth.synthesis.nlp.symbolic_loop`), whose values and sensitivities
  come from a compiled step or an unrolled SX graph
  (:mod:`~pidsynth.synthesis.nlp.trajectories`);
* time-domain requirements are pointwise constraints at every sample;
  frequency-domain requirements are disk conditions on a grid, with the loop
  at a time (other loops closed) from ``S_ii = cof_ii / det(I + K G)``; the
  phase margin is the phase condition near the gain crossover, faded out
  smoothly away from it (:class:`~pidsynth.constraints.requirements.PhaseMargin`),
  so that no row switches on or off as the crossover moves;
* smooth objectives (IAE with a smoothed absolute value);
* IPOPT with exact first derivatives from CasADi; infeasible specs are
  re-solved in elastic mode (one slack per requirement instance), so the best
  compromise and the conflicting requirements are reported;
* pointwise rows far from their limits are screened out and exchanged back
  when a solution violates them; gain-margin rows whose grid point has left the
  phase crossover are dropped again when they bind. The closed-loop stability row (a matrix
  power, as costly as all other rows together) is screened the same way: it
  enters when a solution nears instability, and the round then restarts from
  the stable start. Later rounds are warm-started; rounds before the
  exchange settles run at a looser IPOPT tolerance, and the settled set is
  solved once more at the full one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import scipy

from pidsynth.constraints.base import Evaluation, Instance, Requirement, Response
from pidsynth.constraints.frequency_domain import (
    FrequencyRequirement,
    GainMargin,
    PhaseMargin,
    Stability,
)
from pidsynth.constraints.time_domain import input_scales
from pidsynth.controller.gains import PIDGains
from pidsynth.problem import ObjectiveKind, Problem, RobustObjective
from pidsynth.synthesis.nlp.blas import single_blas_thread
from pidsynth.synthesis.nlp.objective import objective_expression
from pidsynth.synthesis.nlp.scaling import make_scaling
from pidsynth.synthesis.nlp.symbolic_loop import SymbolicLoop, build_symbolic_loop
from pidsynth.synthesis.nlp.symbols import sx_function
from pidsynth.synthesis.nlp.trajectories import Trajectories
from pidsynth.synthesis.starts import instability
from pidsynth.workers import thread_count

_TRUST_REGION = math.log(30.0)  # each gain within a factor 30 of its start
_SCREEN_MARGIN = 0.05  # pointwise rows further than this (normalized) from their limit start out screened
_SCREEN_MARGIN_DISK = 0.5  # disk rows (|S| r)^2 - 1: kept where |S| > 0.7 of its limit
_SCREEN_MARGIN_STABILITY = 10.0  # log ||A^N||^2: kept once ||A^N|| > e^-5 (spectral radius near 1)
_MAX_EXCHANGE_ROUNDS = 8
_RECENTRES = 3  # re-solves of a solution on the trust region's edge
_EXCHANGE_TOLERANCE = 1e-4  # IPOPT's tol in the exchange rounds before the final one
# The full-tolerance re-solve of a settled row set starts at that set's solution and takes a handful of
# iterations (9 on the stage); one that has not converged by this many keeps the settled point instead
# of spending the whole budget (a detuned start on 20 loops: 300 iterations, 7.9 s, for no better point).
_POLISH_ITERATIONS = 60
_ELASTIC_PENALTY = 1e4  # exact l1 penalty on the slack of a hard requirement (objective scaled to ~1)
# The compromise's price of moving a relaxable limit by its own scale (100 % of the limit), times the
# requirement's weight: far above the objective (scaled to ~1), far below the exact penalty of the
# requirements kept, so that those stay met whenever moving the relaxable limits can meet them.
_COMPROMISE_PENALTY = 1e2
_RELAXATION_BISECTIONS = 40  # bisection steps of a consistent start of the relaxed limits
_EXTRA_IPOPT: dict = {}  # extra IPOPT options for experiments (e.g. {"print_level": 5}); empty in normal use
# Exchange rounds after the first start from the previous round's point and multipliers (the new rows'
# multipliers at zero): about half the iterations of a cold restart. (mu_init is not set: IPOPT uses it
# under the monotone barrier strategy only, not under the adaptive one used here.)
_WARM_IPOPT: dict = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}
# The re-solve of a settled row set at the full tolerance starts at that set's optimum (to 1e-4). Both
# barrier oracles take mu to its floor within a few iterations there, but the quality function raises it
# again now and then, where Mehrotra's probing heuristic keeps it down: the stage's benchmark solve
# re-solves in 19 iterations against 37, to the same optimum (1e-11). Over a hundred small test problems'
# starts this re-solve hit its iteration budget less often (12 against 17 times), and ended lower in 10 and
# higher in 4. For the other rounds it is not used: from a cold or an exchanged start it reached another,
# poorer optimum from some starts.
_POLISH_IPOPT: dict = {"mu_oracle": "probing"}


def frequency_grid(problem: Problem, points: int) -> np.ndarray:
    """Log grid for the NLP's frequency constraints (rad/s)."""
    step = problem.step
    if problem.dt is not None:
        w_hi = (math.pi / problem.dt) * 0.999
    else:
        w_hi = 20 * math.pi / step / 100
        # a loop's dead time much shorter than the simulation step still sets how fast the loop may be:
        # the crossover of a tight loop is near 1/L, and its Ms peak above it (the responses are exact
        # there); never beyond the verifier's own grid
        delays = problem.plant.element_delays()
        paired = np.array([delays[lp.output, lp.input] for lp in problem.loops])
        shortest = float(np.min(paired[paired > 0])) if np.any(paired > 0) else math.inf
        if math.isfinite(shortest):
            w_hi = min(max(w_hi, 5.0 / shortest), 100 * math.pi / step)
    w_lo = 2 * math.pi / (problem.horizon * 20)
    return np.logspace(math.log10(w_lo), math.log10(w_hi), points)


# ---------------------------------------------------------------------- the solver
@dataclass(frozen=True)
class BlockInfo:
    """One requirement instance's constraint block in the NLP."""

    requirement: Requirement
    instance: Instance
    start: int
    stop: int
    model: int = 0  # index into Problem.models


@dataclass(frozen=True)
class NLPSolution:
    """Raw result of one IPOPT run."""

    theta: np.ndarray
    gains: list[PIDGains]
    objective: float
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    history: tuple[tuple[int, float, float], ...]
    slacks: dict[int, float]
    elastic: bool


class SynthesisNLP:
    """The built NLP for one problem and grid; solve it from any start.

    Building (symbolic unrolling, derivatives, IPOPT set-up) is done once in
    the constructor and timed in :attr:`build_time_s`. ``reuse``, an NLP of the
    same problem and reference (e.g. the one before a grid refinement), hands
    on its simulation, which depends on neither the frequency grid nor the rows.
    ``error_scale`` sets, per scenario name, the scale of the errors that the
    objective's smoothed ``|e|`` follows (see :mod:`.objective`; 1 where absent).
    """

    def __init__(
        self,
        problem: Problem,
        reference: list[PIDGains],
        *,
        omega: np.ndarray | None = None,
        elastic: bool = False,
        compromise: bool = False,
        reuse: SynthesisNLP | None = None,
        error_scale: Mapping[str, float] | None = None,
    ) -> None:
        import casadi as ca

        t0 = time.perf_counter()
        self.problem = problem
        self.scaling = make_scaling(problem, reference)
        #: whether the simulation was handed on by ``reuse`` (not built again)
        self.reused_simulation = False
        self.omega = omega if omega is not None else frequency_grid(problem, problem.solver.frequency_points)
        # the compromise is an elastic NLP whose relaxable hard limits are decision variables
        self.compromise = compromise
        self.elastic = elastic or compromise
        elastic = self.elastic
        # the simulated trajectories depend on the problem and the variables only (not on the frequency
        # grid or the rows): an NLP of the same problem and scaling hands its simulation on
        known: list[Trajectories | None] = [None] * len(problem.models)
        if reuse is not None and reuse.problem is problem and reuse.scaling == self.scaling:
            known = [sm.trajectories for sm in reuse.syms]
            self.reused_simulation = True
        self.sym = build_symbolic_loop(problem, self.scaling, self.omega, trajectories=known[0])
        # robust synthesis: the closed loop of every further model on the same variables
        self.model_problems = tuple(problem.for_model(plant) for plant in problem.models)
        self.syms: tuple[SymbolicLoop, ...] = (
            self.sym,
            *(
                build_symbolic_loop(pm, self.scaling, self.omega, self.sym.theta, trajectories=known[k + 1])
                for k, pm in enumerate(self.model_problems[1:])
            ),
        )

        self.u_scale = input_scales(problem)
        #: per scenario, the scale of its errors that the objective's smoothed |e| follows (1 where absent)
        self.error_scale: dict[str, float] = dict(error_scale or {})
        f = objective_expression(self.sym, problem, self.scaling, self.u_scale, self.error_scale)
        self._f_models = None  # the vector of model objectives (epigraph form of a worst-case objective)
        # (several models imply problem.robust; the condition says so for the type checker)
        if (
            len(self.syms) > 1
            and problem.robust is not None
            and problem.objective.kind is not ObjectiveKind.MAX_INTEGRAL_GAIN
        ):
            values = [
                f,
                *(
                    objective_expression(sm, pm, self.scaling, self.u_scale, self.error_scale)
                    for sm, pm in zip(self.syms[1:], self.model_problems[1:])
                ),
            ]
            if problem.robust.objective is RobustObjective.MEAN:
                f = sum(values[1:], values[0]) / len(values)
            else:
                self._f_models = ca.vertcat(*values)

        g_parts, blocks, soft = [], [], []
        stability: list[tuple[int, int, Stability, Instance]] = []  # (row, model, requirement, instance)
        relaxed: list[float] = []  # per block: the scale of its relaxed limit's variable (0: not relaxed)
        slack_symbols: list[Any] = []  # the compromise's slack of each soft block (in the rows of a relaxed one)
        offset = 0
        requirements = list(problem.requirements)
        if not any(isinstance(r, Stability) for r in requirements):
            requirements.append(Stability(0.0))  # the closed loop must be stable, always
        for model, (sym_m, problem_m) in enumerate(zip(self.syms, self.model_problems)):
            for req in requirements:
                for inst in req.instances(problem_m):
                    # stability is never relaxed: the starts are stable, and an unstable compromise is no answer
                    is_soft = (elastic or not req.hard) and not isinstance(req, Stability)
                    scale = 0.0
                    if compromise and is_soft:
                        symbol = ca.SX.sym(f"slack_{len(slack_symbols)}")
                        if req.hard and req.relaxable:
                            # the limit moves by scale * slack: the slack counts in the requirement's own unit
                            scale = req.relaxation_scale(problem_m)
                            expr = req.relaxed_constraints(sym_m, inst, req.limit + scale * symbol)
                        else:
                            expr = req.constraints(sym_m, inst)
                    elif isinstance(req, Stability):
                        # the matrix power as an SX expression grows with the cube of the states (long dead
                        # times: hundreds of registers) times the squarings; in MX it is a few dense products.
                        # Its rows are an MX function of the gains (self._stability_fun), zeros here.
                        if sym_m.a_cl is None:
                            continue
                        stability.append((offset, model, req, inst))
                        expr = ca.SX.zeros(1)
                    else:
                        expr = req.constraints(sym_m, inst)
                    if expr is None:
                        continue
                    if compromise and is_soft:
                        slack_symbols.append(symbol)
                    size = expr.shape[0]
                    blocks.append(BlockInfo(req, inst, offset, offset + size, model))
                    soft.append(is_soft)
                    relaxed.append(scale)
                    g_parts.append(expr)
                    offset += size
        self.blocks = tuple(blocks)
        self._soft = soft
        self._stability_offsets = np.array([row for row, *_ in stability], dtype=int)
        theta_mx = ca.MX.sym("theta", self.scaling.size)
        stability_rows = []
        for _row, model, req, inst in stability:
            sm = self.syms[model]
            a_cl = ca.Function("a_cl", [self.sym.theta], [sm.a_cl])(theta_mx)
            stability_rows.append(req.constraints(replace(sm, a_cl=a_cl), inst))
        self._stability_fun = ca.Function("stability", [theta_mx], [ca.vertcat(*stability_rows)])
        nslack = sum(soft)
        self.nslack = nslack
        slack = ca.vertcat(*slack_symbols) if compromise and slack_symbols else ca.SX.sym("slack", nslack)
        # per block: the scale of its relaxed limit (0: not relaxed); per row: whether it is such a block's
        self.relaxation_scales = tuple(relaxed)
        self._row_relaxed = np.zeros(offset, dtype=bool)
        # per slack: the bound of a relaxed limit's variable (inf for the other slacks)
        self._relax_bound = np.full(nslack, np.inf)
        # row -> slack index (-1: hard); the penalty of each soft block
        self._row_slack = np.full(offset, -1, dtype=int)
        self._always = np.zeros(offset, dtype=bool)
        self._margin = np.full(offset, _SCREEN_MARGIN)  # screening distance of each row from its limit
        self._stability_row = np.zeros(offset, dtype=bool)
        penalty: float | ca.SX = 0.0  # the soft blocks' penalty (an SX expression once there is one)
        k = 0
        # The gain-margin disk matters only where L is near the negative real axis inside the unit
        # circle. Elsewhere it is a needless, conservative restriction; those rows are switched on by the
        # exchange when the loop moves. (Phase-margin rows fade out away from the crossover by
        # themselves, so they are ordinary rows.)

        self._band = np.zeros(offset, dtype=bool)  # gain-margin rows: they apply near the phase crossover only
        self._band_loop = np.zeros(offset, dtype=int)
        self._band_freq = np.zeros(offset, dtype=int)
        self._band_model = np.zeros(offset, dtype=int)
        for bl, is_soft, scale in zip(blocks, soft, relaxed):
            if isinstance(bl.requirement, GainMargin):
                self._band[bl.start : bl.stop] = True
                self._band_loop[bl.start : bl.stop] = bl.instance.loop
                self._band_model[bl.start : bl.stop] = bl.model
                self._band_freq[bl.start : bl.stop] = np.arange(bl.stop - bl.start)
            elif isinstance(bl.requirement, PhaseMargin):
                pass  # ordinary rows at the pointwise screening margin (they fade out by themselves)
            elif isinstance(bl.requirement, FrequencyRequirement):
                self._margin[bl.start : bl.stop] = _SCREEN_MARGIN_DISK
            elif isinstance(bl.requirement, Stability):
                # the matrix-power row is costly; it enters when the loop nears instability (the exchange
                # re-solves from the stable start should a solve end beyond it)
                self._margin[bl.start : bl.stop] = _SCREEN_MARGIN_STABILITY
                self._stability_row[bl.start : bl.stop] = True
            elif bl.stop - bl.start <= 2:
                self._always[bl.start : bl.stop] = True
            if is_soft:
                self._row_slack[bl.start : bl.stop] = k
                w = bl.requirement.weight
                if scale > 0:
                    # the compromise: the weighted move of the limit, as a fraction of its scale
                    self._row_relaxed[bl.start : bl.stop] = True
                    self._relax_bound[k] = (
                        max(bl.requirement.relaxation_bound(self.model_problems[bl.model]) - bl.requirement.limit, 0.0)
                        / scale
                    )
                    penalty = penalty + _COMPROMISE_PENALTY * w * slack[k]
                else:
                    penalty = penalty + (
                        _ELASTIC_PENALTY * slack[k]
                        if (elastic and bl.requirement.hard)
                        else w * slack[k] ** 2 * 1e2 + w * slack[k]
                    )
                k += 1
        self._slack = slack
        self._g_all = ca.vertcat(*g_parts) if g_parts else ca.SX(0, 1)
        # the rows and objectives are expressions of v = (theta, every model's trajectories); as functions
        # of theta, the trajectories come from their own (compiled) functions
        self._v = ca.vertcat(self.sym.theta, *[sm.trajectory for sm in self.syms])
        # the rows' variables: v, and in the compromise the slacks too (the relaxed limits are in the rows)
        self._rows_in = ca.vertcat(self._v, slack) if compromise else self._v
        if compromise:
            theta_mx, slack_mx = ca.MX.sym("theta", self.scaling.size), ca.MX.sym("slack", nslack)
            rows_v = ca.Function("g_all_v", [self._rows_in], [self._g_all])
            self._g_all_fun = ca.Function(
                "g_all", [theta_mx, slack_mx], [rows_v(ca.vertcat(self._v_of(theta_mx), slack_mx))]
            )
        else:
            self._g_all_fun = self._of_theta("g_all", [self._g_all])
        worst = self._f_models is not None
        self._f_raw = self._of_theta("f", [ca.mmax(self._f_models) if self._f_models is not None else f])
        self._outputs_of = [
            self._of_theta(
                "outputs",
                [
                    *[sm.y[s.name] for s in problem.scenarios],
                    *[sm.u[s.name] for s in problem.scenarios],
                    *sm.s_re,
                    *sm.s_im,
                ],
            )
            for sm in self.syms
        ]
        self._outputs = self._outputs_of[0]
        # worst case: minimize t subject to J_m / f_scale <= t for every model m
        self._epigraph = ca.SX.sym("t", 1 if worst else 0)
        self._fsym = f
        self._penalty = penalty
        self._x = ca.vertcat(self.sym.theta, self._epigraph, slack)
        self._slack_offset = self.scaling.size + self._epigraph.shape[0]
        self.ng = offset
        self.build_time_s = time.perf_counter() - t0
        self.solver_build_time_s = 0.0
        self._solvers: dict = {}
        self._parts: dict = {}
        self._built_constraints = 0

    def _make_solver(
        self,
        f_scale: float,
        rows: np.ndarray,
        warm: bool = False,
        tolerance: float | None = None,
        max_iterations: int | None = None,
        polish: bool = False,
    ) -> tuple[Any, np.ndarray]:
        """IPOPT over the given rows, and the row of each of its constraints (in solver order).

        ``polish``: the re-solve of a settled row set from its optimum (see ``_POLISH_IPOPT``).
        """
        import casadi as ca

        opts = self.problem.solver
        # The stability row (a matrix power) is as costly as all other rows together but is one row:
        # as its own function its gradient is one reverse sweep instead of one forward sweep per variable.
        stab = self._stability_row[rows]
        main, stab_rows = rows[~stab], rows[stab]
        order = np.concatenate([main, stab_rows])  # row of each solver constraint (epigraph rows after)
        # Functions of the gains only (one forward sweep per gain for the Jacobian); the slacks and the
        # epigraph variable enter linearly, in MX.
        x = ca.MX.sym("x", self._x.shape[0])
        theta = x[: self.scaling.size]
        slack = x[self._slack_offset :]
        v = self._v_of(theta)
        parts = []
        if main.size:
            # the first solver differentiates its rows only; once the exchange needs another row set, the
            # Jacobian of every row but the stability rows is formed once and later sets select from it
            # (the stage's seven solver builds: 0.3 s, against 0.4 s each differentiating its own rows)
            # (a row set solved again, at the full tolerance or warm, reuses its function and Jacobian)
            key = ("constraints", main.tobytes())
            if key not in self._parts:
                jac_rows = None
                if self._built_constraints:
                    pointwise = np.flatnonzero(~self._stability_row)
                    jac_all = self._cached(
                        ("jacobian",), lambda: ca.jacobian(self._g_all[pointwise.tolist()], self._rows_in)
                    )
                    jac_rows = jac_all[np.searchsorted(pointwise, main).tolist(), :]
                self._built_constraints += 1
                self._parts[key] = sx_function("constraints", self._rows_in, self._g_all[main.tolist()], jac_rows)
            rows_in = ca.vertcat(v, slack) if self.compromise else v
            parts.append(self._parts[key](rows_in))
            # (a relaxed block's slack is inside its rows already)
            owners = np.where(self._row_relaxed[main], -1, self._row_slack[main])
            if self.nslack and np.any(owners >= 0):
                soft = np.flatnonzero(owners >= 0)
                select = ca.DM(
                    scipy.sparse.csc_matrix((np.ones(soft.size), (soft, owners[soft])), shape=(main.size, self.nslack))
                )
                parts[0] = parts[0] - ca.mtimes(select, slack)
        if stab_rows.size:
            # as its own (MX) function its gradient is one reverse sweep through the matrix products
            parts.append(self._stability_fun(theta)[np.searchsorted(self._stability_offsets, stab_rows).tolist()])
        penalty = self._penalty_function()(slack) if self.nslack else 0.0
        # the objective does not depend on the rows or the start: its function (and Jacobian) is built once
        if self._f_models is not None:
            f_mx = x[self.scaling.size]
            models = self._cached(("objectives",), lambda: sx_function("objectives", self._v, self._f_models))
            parts.append(models(v) / f_scale - f_mx)
        else:
            f_mx = self._cached(("objective",), lambda: sx_function("objective", self._v, self._fsym))(v)
            f_mx = f_mx / f_scale if self._scaled_objective else f_mx
        f_mx = f_mx + penalty
        g_mx = ca.vertcat(*parts) if parts else ca.MX(0, 1)
        nlp = {"x": x, "f": f_mx, "g": g_mx}
        ipopt = {
            "print_level": opts.print_level,
            "max_iter": opts.max_iterations if max_iterations is None else max_iterations,
            "tol": opts.tolerance if tolerance is None else tolerance,
            "acceptable_tol": max(opts.tolerance * 1e3, 1e-6) if tolerance is None else 10 * tolerance,
            "max_wall_time": float(opts.time_limit),
            "mu_strategy": "adaptive",
            # the quasi-Newton update inside the augmented system: one factorization instead of extra
            # back-solves per update column over the ~1000 screened rows (about 15 % less time per iteration)
            "limited_memory_aug_solver": "extended",
            "hessian_approximation": "limited-memory" if opts.hessian == "limited-memory" else "exact",
            "sb": "yes",
            **_EXTRA_IPOPT,
            **(_WARM_IPOPT if warm else {}),
            **(_POLISH_IPOPT if polish else {}),
        }
        # evaluations that overflow (far outside the stable set) are normal: IPOPT shortens its step
        solver = ca.nlpsol(
            "pidsynth",
            "ipopt",
            nlp,
            {"ipopt": ipopt, "print_time": False, "error_on_fail": False, "show_eval_warnings": False},
        )
        return solver, order

    @property
    def simulation_note(self) -> str:
        """How the simulation runs: compiled, or why not."""
        notes = {_trajectories(sm).compile_note for sm in self.syms}
        if all(_trajectories(sm).compiled for sm in self.syms):
            return "simulation compiled"
        return "simulation not compiled: " + "; ".join(sorted(n for n in notes if n))

    def _v_of(self, theta: Any) -> Any:
        """``v`` (the rows' variables) from the gain variables, in MX."""
        import casadi as ca

        return ca.vertcat(theta, *[_trajectories(sm).function(theta) for sm in self.syms])

    def _of_theta(self, name: str, outputs: list) -> Any:
        """A function of the gain variables alone, from expressions of ``v``."""
        import casadi as ca

        theta = ca.MX.sym("theta", self.scaling.size)
        values = ca.Function(f"{name}_v", [self._v], outputs).call([self._v_of(theta)])
        return ca.Function(name, [theta], values)

    @property
    def _scaled_objective(self) -> bool:
        """Whether the solver sees the objective divided by its value at the start (all but max_integral_gain)."""
        return self.problem.objective.kind is not ObjectiveKind.MAX_INTEGRAL_GAIN

    def _penalty_function(self) -> Any:
        """The slacks' penalty as a function of the slack vector."""
        import casadi as ca

        return self._cached(("penalty",), lambda: ca.Function("penalty", [self._slack], [self._penalty]))

    def _cached(self, key: tuple, make: Any) -> Any:
        """A row-independent part of the solver, built on first use (exchange rounds rebuild the rest)."""
        if key not in self._parts:
            self._parts[key] = make()
        return self._parts[key]

    def objective_at(self, gains: list[PIDGains]) -> float:
        """The (unscaled) objective of a gain set as the NLP sees it."""
        return float(self._f_raw(self.scaling.theta(gains)))

    def objectives_at(self, designs: list[list[PIDGains]]) -> np.ndarray:
        """:meth:`objective_at` of many gain sets in one call (NaN where a set has no variables' value).

        One mapped evaluation saves the per-call overhead of CasADi, which is about a third of the
        time of a short simulation (a coarse grid of hundreds of points), and its columns are shared
        among threads where worker processes would be.
        """
        values = np.full(len(designs), np.nan)
        thetas, kept = [], []
        for k, gains in enumerate(designs):
            try:
                thetas.append(self.scaling.theta(gains))
            except ValueError:
                continue
            kept.append(k)
        if not kept:
            return values
        # as many threads as worker processes would run here (1 inside a worker, or with PIDSYNTH_WORKERS=1)
        threads = thread_count()
        mapped = self._f_raw.map(len(kept), "thread", threads) if threads > 1 else self._f_raw.map(len(kept))
        try:
            values[kept] = np.asarray(mapped(np.column_stack(thetas))).ravel()
        except RuntimeError:
            # (one set whose evaluation fails must not lose the others)
            for k, theta in zip(kept, thetas):
                try:
                    values[k] = float(self._f_raw(theta))
                except RuntimeError:
                    continue
        return values

    def outputs_at(self, theta: np.ndarray, model: int = 0) -> tuple[dict, dict, np.ndarray]:
        """The NLP model's own responses and sensitivities at ``theta`` (for the claim) on one plant model."""
        res = self._outputs_of[model](theta)
        ns = len(self.problem.scenarios)
        nl = len(self.problem.loops)
        ys = {s.name: np.asarray(res[i]) for i, s in enumerate(self.problem.scenarios)}
        us = {s.name: np.asarray(res[ns + i]) for i, s in enumerate(self.problem.scenarios)}
        s = np.array(
            [np.asarray(res[2 * ns + i]).ravel() + 1j * np.asarray(res[2 * ns + nl + i]).ravel() for i in range(nl)]
        )
        return ys, us, s

    def _rows_at(self, theta: np.ndarray, slack: np.ndarray | None = None) -> np.ndarray:
        """Every row's value at ``theta`` (and, in the compromise, the relaxed limits of ``slack``; None: none moved).

        A slack that enters its rows linearly is not in these values.
        """
        if not self.compromise:
            values = np.asarray(self._g_all_fun(theta)).ravel()
        else:
            moved = np.zeros(self.nslack) if slack is None else np.where(self._relax_bound < np.inf, slack, 0.0)
            values = np.asarray(self._g_all_fun(theta, moved)).ravel()
        if self._stability_offsets.size:
            values[self._stability_offsets] = np.asarray(self._stability_fun(theta)).ravel()
        return values

    def _screen(self, theta: np.ndarray, slack: np.ndarray | None = None) -> np.ndarray:
        """Rows that may matter near ``theta``: within their screening margin of the limit (or always kept)."""
        values = self._rows_at(theta, slack)
        applicable = self._applicable(theta)
        return self._always | (applicable & ((values > -self._margin) | self._band)) | ~np.isfinite(values)

    def _applicable(self, theta: np.ndarray) -> np.ndarray:
        """Rows that constrain at ``theta``: all, except gain-margin disks away from the phase crossover."""
        out = np.ones(self._band.size, dtype=bool)
        if not np.any(self._band):
            return out
        every = []
        for model in range(len(self.syms)):
            _, _, s_m = self.outputs_at(theta, model)
            with np.errstate(divide="ignore", invalid="ignore"):
                every.append(1.0 / s_m - 1.0)
        L = np.stack(every)  # model x loop x frequency
        gm_points = (np.abs(L) < 1.0) & (L.real < 0) & (np.abs(L.imag) < np.abs(L.real))
        rows = np.flatnonzero(self._band)
        at = (self._band_model[rows], self._band_loop[rows], self._band_freq[rows])
        out[rows] = gm_points[at] | ~np.isfinite(L[at])
        return out

    def solve(
        self, start: list[PIDGains], *, f_scale: float | None = None, deadline: float | None = None
    ) -> NLPSolution:
        """Run IPOPT from a start gain set, through the exchange of :meth:`_exchange`.

        Each gain stays within a trust region around its start (a factor
        30). That region is a safeguard, not a requirement: a solution with a
        gain on its edge is solved again from there, the region re-centred on
        it (at most ``_RECENTRES`` times), and the new solution is kept if it
        is better: no larger hard-requirement slacks, and a lower merit
        (scaled objective plus slack penalty). The re-solves share the
        spec's iteration budget, and none starts after ``deadline`` (a
        ``time.perf_counter()`` value). The returned iterations and time
        count every solve; its history is that of the kept ones.
        """
        if f_scale is None:
            value = float(self._f_raw(self.scaling.theta(start)))
            f_scale = abs(value) if math.isfinite(value) and abs(value) > 1e-12 else 1.0
        budget = self.problem.solver.max_iterations
        sol = self._exchange(start, f_scale, budget)
        elapsed, iterations, history = sol.solve_time_s, sol.iterations, list(sol.history)
        bound_lo, bound_hi = self.scaling.bounds(self.problem)
        for _ in range(_RECENTRES):
            if not sol.success or iterations >= budget or (deadline is not None and time.perf_counter() > deadline):
                break
            _, lo, hi = self._trust_region(start)
            # a gain on an edge of the region that is not its own bound
            at_edge = ((sol.theta < lo + 1e-5) & (lo > bound_lo)) | ((sol.theta > hi - 1e-5) & (hi < bound_hi))
            if not np.any(at_edge):
                break

            if not instability(self.problem, sol.gains) < 0:
                break  # (the exchange restarts from its start should a round end unstable: it must be stable)
            start = sol.gains
            again = self._exchange(start, f_scale, budget - iterations)
            elapsed += again.solve_time_s
            iterations += again.iterations
            if not (
                again.success
                and self._hard_slack(again) <= self._hard_slack(sol) + 1e-9
                and self._merit(again, f_scale) < self._merit(sol, f_scale)
            ):
                break
            history += [(len(history) + i, o, v) for i, o, v in again.history]
            sol = again
        return replace(sol, solve_time_s=elapsed, iterations=iterations, history=tuple(history))

    def _trust_region(self, start: list[PIDGains]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The start's variables (within the gains' bounds) and the box the solve from it keeps to.

        Single shooting leaves the stable set far from the start, where a
        finite horizon can hide a slow divergence: each gain stays within a
        factor ``exp(_TRUST_REGION)`` of its start, and within its own bounds.
        """
        lo, hi = self.scaling.bounds(self.problem)
        theta0 = np.clip(self.scaling.theta(start), lo, hi)
        return theta0, np.maximum(lo, theta0 - _TRUST_REGION), np.minimum(hi, theta0 + _TRUST_REGION)

    def _hard_slack(self, sol: NLPSolution) -> float:
        """The largest slack of a hard requirement (0: the hard problem is solved), relaxed limits aside.

        (The compromise's relaxed limits are priced by the merit.)
        """
        return max(
            [
                max(v, 0.0)
                for k, v in sol.slacks.items()
                if self.blocks[k].requirement.hard and not self.relaxation_scales[k] > 0
            ],
            default=0.0,
        )

    def _merit(self, sol: NLPSolution, f_scale: float) -> float:
        """The NLP's own objective at a solution: scaled objective plus the slacks' penalty."""
        value = sol.objective / f_scale if self._scaled_objective else sol.objective
        if self.nslack:
            slack = [sol.slacks[k] for k, soft in enumerate(self._soft) if soft]
            value += float(self._penalty_function()(slack))
        return value

    def _exchange(self, start: list[PIDGains], f_scale: float, budget: int) -> NLPSolution:
        """Run IPOPT from a start gain set, within the trust region around it.

        Pointwise constraints far from their limits at the start are left out
        (constraint screening); after each solve every left-out row is checked
        at the solution and those near or beyond their limit are added for
        another solve from there, until none is violated (an exchange method:
        the final point satisfies the full set). Gain-margin rows whose grid
        point has left the phase crossover (where the disk would be stricter
        than the margin) are dropped when they bind, and kept for good once
        they come back. Rounds run at IPOPT tolerance 1e-4 until the
        exchange settles; the settled row set is then solved once more, warm, at
        the spec's tolerance (should that fail, the settled point stands). A
        limit that ends the exchange early returns the last round that left no
        violated row out (or reports failure). No round starts once ``budget``
        iterations are spent (one round may still run to the spec's
        ``max_iterations``).
        """
        theta0, lo, hi = self._trust_region(start)
        # slacks start at their block's violation (a consistent start) and may grow tenfold at most
        every = np.ones(self.ng, dtype=bool)
        values0 = self._rows_at(theta0)
        slack0 = self._block_violations(values0, every) + 1e-3
        relaxed = self._relax_bound < np.inf  # the compromise's relaxed limits: in [0, their bound]
        if np.any(relaxed):
            slack0 = np.where(relaxed, self._relaxations(theta0, every, np.zeros(self.nslack)), slack0)
            slack0[relaxed] = np.minimum(slack0[relaxed] + 1e-3, self._relax_bound[relaxed])
            values0 = self._rows_at(theta0, slack0)
        keep = self._screen(theta0, slack0)
        nepi = self._epigraph.shape[0]
        # the epigraph variable starts at the worst model's (scaled) objective
        worst0 = float(self._f_raw(theta0)) / f_scale if nepi else 0.0
        epigraph0 = np.full(nepi, worst0 if math.isfinite(worst0) else 1.0)
        lbx = np.concatenate([lo, np.full(nepi, -np.inf), np.zeros(self.nslack)])
        ubx = np.concatenate(
            [hi, np.full(nepi, np.inf), np.where(relaxed, self._relax_bound, np.maximum(10 * slack0, 1.0))]
        )
        x0 = np.concatenate([theta0, epigraph0, slack0]) if self.nslack or nepi else theta0
        x_start, restarted = x0, False
        lam_row, lam_epigraph, lam_x = np.zeros(self.ng), np.zeros(0), np.zeros(x0.size)  # of the last round
        elapsed, iterations, status, success = 0.0, 0, "not run", False
        history: list[tuple[int, float, float]] = []
        dropped = np.zeros(self.ng, dtype=bool)  # margin rows once removed as stale
        pinned = np.zeros(self.ng, dtype=bool)  # ... and back in the set since: never removed again
        complete = None  # (x, status, success, loose) of the last round whose solution left out no violated row
        settled = None  # (x, status, success) where the exchange settled at the looser tolerance
        finished = False  # the exchange ended with nothing left out and no stale row binding
        x_solution = None  # the last round's solution
        # rounds before the exchange settles need no tight solution: they run at a looser tolerance, and the
        # settled row set is solved once more at the full one
        tight = self.problem.solver.tolerance >= _EXCHANGE_TOLERANCE  # (then every round is at the full one)
        refine = False  # this round re-solves a settled row set at the full tolerance
        for _round in range(_MAX_EXCHANGE_ROUNDS + 1):  # (+1: room for that last round)
            if iterations >= budget or (_round == _MAX_EXCHANGE_ROUNDS and not refine):
                break
            rows = np.flatnonzero(keep)
            warm = _round > 0 and not restarted
            polish = tight or settled is not None  # this round runs at the full tolerance
            tolerance = None if polish else _EXCHANGE_TOLERANCE
            limit = min(self.problem.solver.max_iterations, _POLISH_ITERATIONS) if refine else None
            key = (f_scale, rows.tobytes(), warm, tolerance, limit)  # (a limit: the re-solve, polish=refine)
            if key not in self._solvers:
                tb = time.perf_counter()
                self._solvers = {
                    key: self._make_solver(
                        f_scale, rows, warm=warm, tolerance=tolerance, max_iterations=limit, polish=refine
                    )
                }
                self.solver_build_time_s += time.perf_counter() - tb
            solver, order = self._solvers[key]
            warm_multipliers: dict[str, np.ndarray] = {}
            if warm:
                lam0 = np.zeros(int(solver.size_in("lam_g0")[0]))
                lam0[: order.size] = lam_row[order]
                lam0[order.size :] = lam_epigraph
                warm_multipliers = {"lam_g0": lam0, "lam_x0": lam_x}
            t0 = time.perf_counter()
            with single_blas_thread():
                res = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=-np.inf, ubg=0.0, **warm_multipliers)
            elapsed += time.perf_counter() - t0
            lam_g = np.asarray(res["lam_g"]).ravel()
            lam_row = np.zeros(self.ng)
            lam_row[order] = lam_g[: order.size]
            lam_epigraph = lam_g[order.size :]
            lam_x = np.asarray(res["lam_x"]).ravel()
            stats = solver.stats()
            iterations += int(stats.get("iter_count", 0))
            it = stats.get("iterations", {})
            offset = len(history)
            history += [
                (offset + i, float(o), float(v))
                for i, (o, v) in enumerate(zip(it.get("obj", []), it.get("inf_pr", [])))
            ]
            status = str(stats.get("return_status", "unknown"))
            success = bool(stats.get("success", False)) or status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
            x0 = np.asarray(res["x"]).ravel()
            x_solution = x0  # the next round's start may differ (raised slacks)
            theta = x0[: self.scaling.size]
            values = self._rows_at(theta, x0[self._slack_offset :])
            slack_of_row = (
                np.where(
                    (self._row_slack >= 0) & ~self._row_relaxed,
                    x0[self._slack_offset + np.maximum(self._row_slack, 0)],
                    0.0,
                )
                if self.nslack
                else 0.0
            )
            applicable = self._applicable(theta)
            missing = (~keep) & applicable & ((values - slack_of_row > 1e-9) | ~np.isfinite(values))
            added = applicable & ((values > -self._margin) | self._band) | ~np.isfinite(values)
            restarted = bool(np.any(missing & self._stability_row))
            if restarted:
                # ended unstable: the hard stability rows (of every model at once) are feasible from the
                # stable start, so the next round starts there, cold (the band is not judged at this point)
                keep = keep | added | self._stability_row
                pinned |= dropped & keep
                x0 = x_start
                refine = False  # (a cold restart is an exchange round again, not the re-solve of a settled set)
                continue
            # gain-margin rows kept from an earlier round whose frequency has left the phase crossover: there they
            # are a needless restriction, and one that binds (active, with a multiplier) distorts the
            # solution (in elastic mode it holds a slack open at the exact-penalty price), so it is dropped
            # and the round re-solved
            stale = keep & self._band & ~applicable & ~pinned
            binding = stale & (values - slack_of_row > -1e-6) & (np.abs(lam_row) > 1e-6)
            if not np.any(missing):
                complete = (x0, status, success, not polish)
                if not np.any(binding):
                    if polish or not success:  # (a failed round, e.g. at the iteration limit, is not refined)
                        finished = True
                        if not success and settled is not None:
                            # the full-tolerance re-solve failed; the settled point stands
                            x0, status, success = (
                                settled[0],
                                f"{settled[1]} (the full-tolerance re-solve: {status})",
                                settled[2],
                            )
                        break
                    # the exchange has settled: the same rows once more at the full tolerance, warm
                    settled, refine = (x0, status, success), True
                    continue
            refine = False
            keep = (keep & ~stale) | added
            dropped |= stale
            pinned |= dropped & keep  # a removed row that came back stays for good: the exchange cannot cycle
            if self.nslack:
                # the next round starts consistent: each block's slack covers its kept rows' violation
                x0 = x0.copy()
                need = self._block_violations(values, keep)
                current = x0[self._slack_offset :]
                if np.any(relaxed):
                    # a relaxed limit covers its kept rows when moved far enough
                    need = np.where(relaxed, self._relaxations(theta, keep, np.maximum(current, 0.0)), need)
                grow = need > np.maximum(current, 0.0) + 1e-9  # (slacks at their bound come back at -1e-8)
                current[grow] = np.minimum(need[grow] + 1e-3, ubx[self._slack_offset :][grow])
        if not finished and complete is not None:
            # the round limit or the iteration budget ended the exchange: the point of the last round that
            # left no violated row out
            x0, status, success, loose = complete
            status = f"{status} (exchange limit: the last complete round{', at tolerance 1e-4 only' if loose else ''})"
        elif not finished:
            if x_solution is None:
                status = "not run (the iteration budget is zero)"
            else:
                # an unstable last round returns the stable start; otherwise the last solution, as it came
                x0, success = (x_start if restarted else x_solution), False
                status = (
                    f"{status} (unstable; no iterations left to re-solve with the stability constraint)"
                    if restarted
                    else f"{status} (exchange limit: a violated row was left out)"
                )
        theta = x0[: self.scaling.size]
        slacks = {}
        k = 0
        for b_idx, is_soft in enumerate(self._soft):
            if is_soft:
                slacks[b_idx] = float(x0[self._slack_offset + k])
                k += 1
        return NLPSolution(
            theta=theta,
            gains=self.scaling.gains_numeric(theta, self.problem),
            objective=float(self._f_raw(theta)),
            status=status,
            success=success,
            iterations=iterations,
            solve_time_s=elapsed,
            history=tuple(history),
            slacks=slacks,
            elastic=self.elastic,
        )

    def _block_violations(self, values: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Each soft block's largest violation (0 if none) over the selected rows' values."""
        soft = rows & (self._row_slack >= 0) & np.isfinite(values)
        need = np.zeros(self.nslack)
        np.maximum.at(need, self._row_slack[soft], values[soft])
        return need

    def _relaxations(self, theta: np.ndarray, rows: np.ndarray, low: np.ndarray) -> np.ndarray:
        """The least move (from ``low`` up) of each relaxed limit that meets its selected rows at ``theta``.

        Bisection on all relaxed limits at once (each block's rows depend on
        its own limit only, and do not increase as it is relaxed); a limit no
        move within its bound satisfies ends at the bound. The other slacks
        are returned as 0.
        """
        relaxed = self._relax_bound < np.inf
        lo = np.where(relaxed, np.minimum(low, self._relax_bound), 0.0)
        hi = np.where(relaxed, self._relax_bound, 0.0)
        owner = self._row_slack
        mine = rows & self._row_relaxed

        def unmet(slack: np.ndarray) -> np.ndarray:
            values = self._rows_at(theta, slack)
            bad = mine & ~(values <= 0.0)  # (a NaN row counts as violated)
            out = np.zeros(self.nslack, dtype=bool)
            out[owner[bad]] = True
            return out

        met_low = ~unmet(lo)
        for _ in range(_RELAXATION_BISECTIONS):
            if np.all(met_low | (hi - lo <= 1e-6 * np.maximum(hi, 1.0))):
                break
            middle = 0.5 * (lo + hi)
            bad = unmet(middle)
            lo = np.where(~met_low & bad, middle, lo)
            hi = np.where(~met_low & ~bad, middle, hi)
        return np.where(relaxed, np.where(met_low, lo, hi), 0.0)

    def max_violation(self, theta: np.ndarray) -> float:
        """Largest constraint value (> 0 violated) of the hard blocks at ``theta``."""

        if not self.blocks:
            return 0.0
        return float(np.max(self._rows_at(theta)))


def _trajectories(sm: SymbolicLoop) -> Trajectories:
    """The trajectories of a symbolic loop (:func:`build_symbolic_loop` always sets them)."""
    if sm.trajectories is None:
        raise ValueError("the symbolic loop has no trajectories; build it with build_symbolic_loop")
    return sm.trajectories


def claimed_evaluation(problem: Problem, nlp: SynthesisNLP, theta: np.ndarray, model: int = 0) -> Evaluation:
    """The NLP model's own view of its solution: sampled responses and the grid sensitivities.

    ``model`` indexes ``problem.models`` (robust synthesis); pass the problem of that model.
    """
    ys, us, s = nlp.outputs_at(theta, model) if model else nlp.outputs_at(theta)
    t = np.arange(problem.samples) * problem.step
    responses = {}
    for sc in problem.scenarios:
        responses[sc.name] = Response(sc, t, ys[sc.name], us[sc.name], problem.scenario_signals(sc).target)
    return Evaluation(
        problem=problem, responses=responses, omega=nlp.omega, sensitivity=s, loop_gain=None, poles=None, dt=problem.dt
    )
