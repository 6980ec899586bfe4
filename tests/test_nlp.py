"""The NLP's symbolic closed loop against independent numeric code (python-control / numpy)."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import control
import numpy as np
import pytest

from pidsynth.analysis.closedloop import discrete_closed_loop, loop_at_a_time
from pidsynth.constraints.frequency_domain import (
    GainMargin,
    PhaseMargin,
    SensitivityPeak,
    Stability,
)
from pidsynth.constraints.time_domain import Overshoot
from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.plant.lti import Plant
from pidsynth.plant.xytheta import XYThetaLags, XYThetaParameters, xytheta_plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario
from pidsynth.synthesis.nlp.solver import SynthesisNLP, frequency_grid
from pidsynth.synthesis.nlp.symbolic_loop import interacting_blocks
from pidsynth.verification.simulate import simulate_scenarios

_FIVE_PERCENT_OVERSHOOT = (Overshoot(0.05),)


def _stage_problem(requirements=_FIVE_PERCENT_OVERSHOOT) -> Problem:
    # the demo stage: x and y coil forces 2 mm off the centre
    plant = xytheta_plant(
        XYThetaParameters(lever_x=0.002, lever_y=0.002),
        lags=XYThetaLags(amplifier_time_constant=1e-4, computation_delay=1e-4),
    )
    loops = tuple(LoopConfig(n, i, i, "pid", c=0.0, b=0.7) for i, n in enumerate(("x", "y", "theta")))
    scenarios = (
        Scenario("step-x", "reference_step", 10.0, loop=0),
        Scenario("step-theta", "reference_step", 0.2, loop=2),
        Scenario("load-y", "load_step", 0.05, input=1),
    )
    return Problem(
        plant=plant,
        loops=loops,
        scenarios=scenarios,
        requirements=requirements,
        objective=Objective(),
        horizon=0.02,
        dt=2e-4,
    )


STAGE_GAINS = [
    PIDGains(kp=0.03, ki=5.0, kd=9e-5, tf=3e-4, b=0.7, c=0.0),
    PIDGains(kp=0.03, ki=5.0, kd=9e-5, tf=3e-4, b=0.7, c=0.0),
    PIDGains(kp=0.2, ki=70.0, kd=1e-3, tf=5e-4, b=0.7, c=0.0),
]


def _theta(nlp, gains):
    return nlp.scaling.theta(gains)


def test_symbolic_responses_equal_the_independent_simulation():
    """The unrolled CasADi loop (transposed direct form) equals the verifier's numpy loop (direct form)."""
    problem = _stage_problem()
    nlp = SynthesisNLP(problem, STAGE_GAINS)
    ys, us, _ = nlp.outputs_at(_theta(nlp, STAGE_GAINS))
    reference = simulate_scenarios(problem, STAGE_GAINS, oversample=1)
    for name, resp in reference.items():
        np.testing.assert_allclose(ys[name], resp.y, rtol=1e-9, atol=1e-9 * np.abs(resp.y).max())
        np.testing.assert_allclose(us[name], resp.u, rtol=1e-9, atol=1e-9 * np.abs(resp.u).max())


def test_symbolic_closed_loop_matrix_has_the_mimo_poles():
    problem = _stage_problem()
    nlp = SynthesisNLP(problem, STAGE_GAINS)
    a_cl = np.asarray(ca.Function("a", [nlp.sym.theta], [nlp.sym.a_cl])(_theta(nlp, STAGE_GAINS)))
    plant_d = problem.plant.discretize(problem.dt)
    recs = [discretize_pid(g, problem.dt) for g in STAGE_GAINS]
    poles = discrete_closed_loop(plant_d, recs, problem.pairing).poles()
    np.testing.assert_allclose(np.sort(np.abs(np.linalg.eigvals(a_cl))), np.sort(np.abs(poles)), rtol=1e-8)


def test_symbolic_sensitivities_equal_loop_at_a_time():
    problem = _stage_problem()
    nlp = SynthesisNLP(problem, STAGE_GAINS)
    _, _, s = nlp.outputs_at(_theta(nlp, STAGE_GAINS))
    w = nlp.omega
    G = problem.plant.discretize(problem.dt).frequency_response(w)
    zinv = np.exp(-1j * w * problem.dt)
    C = []
    for g in STAGE_GAINS:
        rec = discretize_pid(g, problem.dt)
        C.append(sum(c * zinv**j for j, c in enumerate(rec.by)) / sum(c * zinv**j for j, c in enumerate(rec.a)))
    L = loop_at_a_time(G, np.array(C), problem.pairing)
    np.testing.assert_allclose(s, 1.0 / (1.0 + L), rtol=1e-8)


BLOCK_PATTERNS = [
    # (coupling of the loops' plant channels, the groups that interact): i -> j means G[out_i, in_j] != 0
    ([], [[0], [1], [2], [3]]),
    ([(0, 1)], [[0, 1], [2], [3]]),
    ([(0, 1), (2, 3)], [[0, 1], [2, 3]]),
    ([(3, 0)], [[0, 3], [1], [2]]),
    ([(0, 1), (1, 2), (2, 3)], [[0, 1, 2, 3]]),
]


@pytest.mark.parametrize(("links", "groups"), BLOCK_PATTERNS)
def test_interacting_blocks_are_the_connected_loops(links, groups):
    pattern = np.zeros((4, 4, 3), dtype=complex)
    for i in range(4):
        pattern[i, i, :] = 1.0
    for i, j in links:
        pattern[i, j, 1] = 0.2j  # one grid frequency is enough to couple them
    assert interacting_blocks(pattern) == groups


def test_sensitivities_of_uncoupled_blocks_equal_loop_at_a_time():
    # two blocks of two coupled loops: S_ii from each block alone equals the loop at a time of the whole
    n = 4
    A = -np.diag([1.0, 1.5, 2.0, 2.5])
    B = np.eye(n) + 0.3 * (np.eye(n, k=1) + np.eye(n, k=-1))
    B[1, 2] = B[2, 1] = 0.0
    plant = Plant(A, B, np.eye(n), np.zeros((n, n)), input_delay=(0.1,) * n)
    gains = [PIDGains(kp=0.8 + 0.1 * i, ki=0.6) for i in range(n)]
    problem = Problem(
        plant=plant,
        loops=tuple(LoopConfig(f"l{i}", i, i, "pi") for i in range(n)),
        scenarios=tuple(Scenario(f"step-{i}", "reference_step", 1.0, loop=i) for i in range(n)),
        requirements=(Overshoot(0.2),),
        objective=Objective(),
        horizon=6.0,
        dt=0.05,
    )
    nlp = SynthesisNLP(problem, gains)
    _, _, s = nlp.outputs_at(_theta(nlp, gains))
    w = nlp.omega
    G = plant.discretize(problem.dt).frequency_response(w)
    zinv = np.exp(-1j * w * problem.dt)
    C = []
    for g in gains:
        rec = discretize_pid(g, problem.dt)
        C.append(sum(c * zinv**j for j, c in enumerate(rec.by)) / sum(c * zinv**j for j, c in enumerate(rec.a)))
    L = loop_at_a_time(G, np.array(C), problem.pairing)
    np.testing.assert_allclose(s, 1.0 / (1.0 + L), rtol=1e-8)


def test_siso_sensitivity_matches_python_control():
    plant = Plant.from_tf([1.0], [1.0, 1.0], delay=0.3)
    problem = Problem(
        plant=plant,
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("s", "reference_step", 1.0, loop=0),),
        requirements=(SensitivityPeak(1.5),),
        objective=Objective(),
        horizon=10.0,
        dt=0.1,
    )
    gains = [PIDGains(kp=0.8, ki=0.6)]
    nlp = SynthesisNLP(problem, gains)
    _, _, s = nlp.outputs_at(_theta(nlp, gains))
    # python-control: ZOH of the rational part, the 3-sample delay as z^-3, Tustin PI
    g = control.sample_system(control.tf([1.0], [1.0, 1.0]), 0.1, "zoh") * control.tf([1], [1, 0, 0, 0], 0.1)
    c = control.sample_system(control.tf([0.8, 0.6], [1, 0]), 0.1, "tustin")
    z = np.exp(1j * nlp.omega * 0.1)
    expected = 1.0 / (1.0 + np.squeeze(g(z)) * np.squeeze(c(z)))
    np.testing.assert_allclose(s[0], expected, rtol=1e-9)


@pytest.mark.parametrize("phi_deg", [30.0, 45.0, 60.0])
def test_phase_margin_disk_contains_the_forbidden_arc(phi_deg):
    """Every point of the unit circle with phase margin below phi lies inside the PM disk around -1."""
    phi = math.radians(phi_deg)
    r = PhaseMargin(phi).radius()
    angles = np.linspace(-phi, phi, 101)[1:-1]
    points = np.exp(1j * (math.pi + angles))
    assert np.all(np.abs(points + 1) < r)
    assert PhaseMargin(phi).from_radius(r) == pytest.approx(phi, rel=1e-12)


@pytest.mark.parametrize("gm", [2.0, 3.0])
def test_gain_margin_disk_contains_the_forbidden_segment(gm):
    """Negative real points -a with a > 1/gm (GM below the limit) lie inside the GM disk."""
    r = GainMargin(gm).radius()
    a = np.linspace(1 / gm, 1.0, 50)[1:]
    assert np.all(np.abs(-a + 1) < r)


def test_stability_constraint_separates_stable_and_unstable_gains():
    problem = _stage_problem(requirements=(Stability(0.0),))
    nlp = SynthesisNLP(problem, STAGE_GAINS)
    recs = [discretize_pid(g, problem.dt) for g in STAGE_GAINS]
    assert np.max(np.abs(discrete_closed_loop(problem.plant.discretize(problem.dt), recs, problem.pairing).poles())) < 1
    stable = float(np.max(nlp._rows_at(_theta(nlp, STAGE_GAINS))))
    # ten times the gains on every loop: unstable (checked independently on the poles)
    loud = [PIDGains(kp=g.kp * 10, ki=g.ki * 10, kd=g.kd * 10, tf=g.tf, b=g.b, c=g.c) for g in STAGE_GAINS]
    recs = [discretize_pid(g, problem.dt) for g in loud]
    rho = np.max(np.abs(discrete_closed_loop(problem.plant.discretize(problem.dt), recs, problem.pairing).poles()))
    assert rho > 1
    unstable = nlp._rows_at(_theta(nlp, loud))
    assert stable < 0
    # overflow (NaN/inf) makes IPOPT shorten its step; a finite value must be positive
    assert not np.all(unstable <= 0)


def test_an_nlp_on_a_refined_grid_reuses_the_simulation_and_has_the_same_rows():
    problem = _stage_problem()
    first = SynthesisNLP(problem, STAGE_GAINS)
    omega = np.unique(np.concatenate([first.omega, [1234.5, 2345.6]]))
    refined = SynthesisNLP(problem, STAGE_GAINS, omega=omega, reuse=first)
    fresh = SynthesisNLP(problem, STAGE_GAINS, omega=omega)
    assert refined.reused_simulation and not fresh.reused_simulation
    assert refined.sym.trajectories is first.sym.trajectories
    theta = _theta(first, STAGE_GAINS) + 0.05
    np.testing.assert_allclose(refined._rows_at(theta), fresh._rows_at(theta), rtol=1e-12, atol=1e-12)
    # another reference (another scaling) builds its own
    other = [PIDGains(kp=2 * g.kp, ki=g.ki, kd=g.kd, tf=g.tf, b=g.b, c=g.c) for g in STAGE_GAINS]
    assert not SynthesisNLP(problem, other, omega=omega, reuse=first).reused_simulation


def test_frequency_grid_reaches_nyquist():
    problem = _stage_problem()
    w = frequency_grid(problem, 50)
    assert w[-1] < math.pi / problem.dt and w[-1] > 0.99 * math.pi / problem.dt
    assert np.all(np.diff(w) > 0)


def test_continuous_frequency_grid_covers_a_dead_time_shorter_than_the_step():
    """e^{-0.01 s}/(s (0.99 s + 1)) over 100 s: the step (0.05 s) is five dead times, the grid reaches 5/L."""
    from pidsynth.plant.batches import batch_plant

    problem = dataclasses.replace(_fopdt_problem(), plant=batch_plant("G6", 0.01).plant, horizon=100.0, dt=None)
    w = frequency_grid(problem, 50)
    assert problem.step == pytest.approx(0.05)
    assert w[-1] == pytest.approx(5 / 0.01)
    longer = dataclasses.replace(problem, plant=batch_plant("G6", 1.0).plant)  # 20 steps of dead time
    assert frequency_grid(longer, 50)[-1] == pytest.approx(20 * math.pi / 0.05 / 100)


# ---------------------------------------------------------------------- several plant models (robust synthesis)
def _fopdt_problem(robust=None) -> Problem:
    from pidsynth.constraints.frequency_domain import SensitivityPeak
    from pidsynth.plant.fopdt import FOPDT

    return Problem(
        plant=FOPDT(1.0, 1.0, 0.3).plant(),
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("load", "load_step", 1.0, input=0),),
        requirements=(SensitivityPeak(1.4),),
        objective=Objective(),
        horizon=6.0,
        dt=0.1,
        robust=robust,
    )


@pytest.mark.parametrize("objective", ["worst", "mean"])
def test_every_model_has_its_own_closed_loop_on_the_shared_gains(objective):
    from pidsynth.plant.fopdt import FOPDT
    from pidsynth.problem import ModelSet

    models = (FOPDT(0.5, 1.0, 0.3).plant(), FOPDT(1.5, 1.0, 0.4).plant())
    problem = _fopdt_problem(ModelSet(models, ("weak", "strong-slow"), objective))
    gains = [PIDGains(kp=0.5, ki=0.6)]
    nlp = SynthesisNLP(problem, gains)
    theta = _theta(nlp, gains)
    singles = []
    for k, plant in enumerate(problem.models):
        ys, us, _ = nlp.outputs_at(theta, k)
        reference = simulate_scenarios(problem.for_model(plant), gains, oversample=1)["load"]
        np.testing.assert_allclose(ys["load"], reference.y, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(us["load"], reference.u, rtol=1e-9, atol=1e-12)
        single = SynthesisNLP(problem.for_model(plant), gains)
        singles.append(single.objective_at(gains))
    combined = max(singles) if objective == "worst" else sum(singles) / len(singles)
    assert nlp.objective_at(gains) == pytest.approx(combined, rel=1e-12)
    assert len({b.model for b in nlp.blocks}) == 3
    assert len(nlp.blocks) == 3 * len(SynthesisNLP(problem.for_model(problem.plant), gains).blocks)


# ---------------------------------------------------------------------- solver mechanics
def test_sx_function_jacobian_through_mx_equals_the_sx_jacobian():
    """The custom Jacobian handed to CasADi's MX differentiation is the SX expression's own."""
    from pidsynth.synthesis.nlp.symbols import sx_function

    x = ca.SX.sym("x", 3)
    expr = ca.vertcat(ca.sin(x[0]) * x[1], ca.exp(x[2]) - x[0] ** 2, x[1] * x[2])
    fun = sx_function("rows", x, expr)
    X = ca.MX.sym("X", 3)
    through_mx = ca.Function("j", [X], [ca.jacobian(fun(X), X)])
    point = np.array([0.3, -1.2, 0.5])
    expected = np.array(
        [
            [math.cos(0.3) * -1.2, math.sin(0.3), 0.0],
            [-0.6, 0.0, math.exp(0.5)],
            [0.0, 0.5, -1.2],
        ]
    )
    np.testing.assert_allclose(np.asarray(through_mx(point)), expected, rtol=1e-12, atol=1e-14)
    # and CasADi takes the handed Jacobian (the speed-up depends on it): a deliberately doubled one shows
    out = ca.SX.sym("out", 3, 1)
    doubled = ca.Function("jac_rows2", [x, out], [2 * ca.jacobian(expr, x)])
    honoured = ca.Function("rows2", [x], [expr], {"custom_jacobian": doubled, "jac_penalty": 0})
    np.testing.assert_allclose(
        np.asarray(ca.Function("j2", [X], [ca.jacobian(honoured(X), X)])(point)), 2 * expected, rtol=1e-12, atol=1e-14
    )


def test_stability_row_enters_when_the_solution_would_be_unstable():
    """Maximum integral gain with no other requirement runs into the stability limit.

    The costly stability row starts screened out; the unconstrained maximum is
    unstable, so the exchange adds the row and solves again from the stable
    start. The result must be stable (poles checked independently) and close to
    the limit: ten percent more integral gain is unstable.
    """
    plant = Plant.from_control(control.tf([1.0], [1.0, 1.0])).series_input_lag(0.2)
    loops = (LoopConfig("l", 0, 0, "pi", fixed={"kp": 0.2}),)
    problem = Problem(
        plant=plant,
        loops=loops,
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(),
        objective=Objective("max_integral_gain"),
        horizon=5.0,
        dt=0.05,
    )

    def rho(ki):
        recs = [discretize_pid(PIDGains(kp=0.2, ki=ki), problem.dt)]
        return np.max(np.abs(discrete_closed_loop(problem.plant.discretize(problem.dt), recs, problem.pairing).poles()))

    lo, hi = 0.01, 100.0  # the integral gain at the stability limit, by bisection on the poles
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if rho(mid) < 1 else (lo, mid)
    start = [PIDGains(kp=0.2, ki=lo / 5)]  # the limit lies inside the factor-30 trust region
    nlp = SynthesisNLP(problem, start)
    assert not nlp._screen(nlp.scaling.theta(start))[nlp._stability_row].any()  # screened out at the start
    sol = nlp.solve(start)
    assert rho(sol.gains[0].ki) < 1
    assert sol.gains[0].ki > 0.9 * lo


def test_margin_rows_that_leave_the_crossover_band_hold_no_slack_open():
    """The demo stage from its pole-placement start, in elastic mode.

    Gain-margin rows are the disk condition on grid points near the phase
    crossover; a row kept from an earlier exchange round whose point has since
    left that band restricts the loop needlessly. Such a row must not hold a
    requirement's slack open: at the solution, every positive slack of a margin
    block is the violation of one of its rows inside the band. (Phase-margin
    rows fade out away from the gain crossover by themselves: all of them apply.)
    """
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import load_spec, packaged_spec_path
    from pidsynth.synthesis.starts import classical_starts, stabilize_start

    problem = problem_from_spec(load_spec(packaged_spec_path()))
    start = stabilize_start(problem, next(s for s in classical_starts(problem) if s.name == "pole-placement"))
    nlp = SynthesisNLP(problem, list(start.gains), elastic=True)
    sol = nlp.solve(list(start.gains))
    assert sol.success, sol.status
    values = nlp._rows_at(sol.theta)
    applicable = nlp._applicable(sol.theta)
    checked = 0
    for index, block in enumerate(nlp.blocks):
        if not isinstance(block.requirement, (PhaseMargin, GainMargin)):
            continue
        rows = slice(block.start, block.stop)
        in_band = values[rows][applicable[rows]]
        worst = float(in_band.max()) if in_band.size else -math.inf
        where = (block.requirement.kind, block.instance.loop)
        assert worst <= sol.slacks[index] + 1e-6, where  # every row in the band holds, up to its slack
        assert sol.slacks[index] <= max(worst, 0.0) + 1e-6, where  # and nothing else holds the slack open
        checked += 1
    assert checked == 6  # phase and gain margin of x, y and theta


def test_an_exchange_cut_short_by_the_iteration_budget_says_so():
    """The demo stage needs several exchange rounds (92 iterations from pole placement); 40 end it early.

    The solution of an unfinished exchange may violate a row that was never in
    the solver, so it must not be reported as a success.
    """
    from dataclasses import replace

    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import load_spec, packaged_spec_path
    from pidsynth.synthesis.starts import classical_starts, stabilize_start

    problem = problem_from_spec(load_spec(packaged_spec_path()))
    problem = replace(problem, solver=replace(problem.solver, max_iterations=40))
    start = stabilize_start(problem, next(s for s in classical_starts(problem) if s.name == "pole-placement"))
    nlp = SynthesisNLP(problem, list(start.gains), elastic=True)
    sol = nlp.solve(list(start.gains))
    assert "exchange limit" in sol.status
    if "last complete round" not in sol.status:
        assert not sol.success
    # the returned slacks are the solver's own at the returned point: none exceeds its block's worst row
    values = nlp._rows_at(sol.theta)
    for index, block in enumerate(nlp.blocks):
        if index in sol.slacks:
            assert sol.slacks[index] <= max(float(values[block.start : block.stop].max()), 0.0) + 1e-6


def test_loose_exchange_rounds_end_at_the_optimum_of_tight_ones(monkeypatch):
    """Rounds before the exchange settles run at a looser IPOPT tolerance; the settled set is re-solved at
    the full one. The result must be the optimum an all-tight exchange finds (same constraints, same point)."""
    import pidsynth.synthesis.nlp.solver as nlp_module

    problem = _stage_problem(requirements=(Overshoot(0.02), SensitivityPeak(1.8)))
    rounds, results = {}, {}
    for label, tolerance in (("loose", nlp_module._EXCHANGE_TOLERANCE), ("tight", problem.solver.tolerance)):
        monkeypatch.setattr(nlp_module, "_EXCHANGE_TOLERANCE", tolerance)
        nlp = SynthesisNLP(problem, STAGE_GAINS)
        tolerances = []
        make = nlp._make_solver

        def counting(
            f_scale, rows, warm=False, tolerance=None, max_iterations=None, polish=False, make=make, seen=tolerances
        ):
            seen.append(tolerance)
            return make(f_scale, rows, warm, tolerance, max_iterations, polish)

        nlp._make_solver = counting
        sol = nlp.solve(STAGE_GAINS)
        assert sol.success, (label, sol.status)
        assert nlp.max_violation(sol.theta) <= 1e-6, label
        rounds[label], results[label] = tolerances, sol
    assert len(rounds["loose"]) >= 2 and rounds["loose"][-1] is None  # several rounds, the last one tight
    assert all(t is None for t in rounds["tight"])
    assert results["loose"].objective == pytest.approx(results["tight"].objective, rel=1e-5)
    np.testing.assert_allclose(results["loose"].theta, results["tight"].theta, atol=1e-3)


def _tolerances_of(nlp, solvers=None):
    """Record the IPOPT tolerance of every solver the exchange builds (None: the spec's own)."""
    tolerances = []
    make = nlp._make_solver

    def counting(f_scale, rows, warm=False, tolerance=None, max_iterations=None, polish=False):
        tolerances.append(tolerance)
        built = make(f_scale, rows, warm, tolerance, max_iterations, polish)
        if solvers is not None:
            solvers.append(built[0])
        return built

    nlp._make_solver = counting
    return tolerances


def test_only_the_full_tolerance_re_solve_of_a_settled_set_has_a_short_iteration_budget():
    problem = _stage_problem(requirements=(Overshoot(0.02), SensitivityPeak(1.8)))
    nlp = SynthesisNLP(problem, STAGE_GAINS)
    budgets, polished = [], []
    make = nlp._make_solver

    def recording(f_scale, rows, warm=False, tolerance=None, max_iterations=None, polish=False):
        budgets.append((tolerance, max_iterations))
        polished.append(polish)
        return make(f_scale, rows, warm, tolerance, max_iterations, polish)

    nlp._make_solver = recording
    sol = nlp.solve(STAGE_GAINS)
    assert sol.success, sol.status
    loose = [b for t, b in budgets if t is not None]
    polish = [b for t, b in budgets if t is None]
    assert loose and all(b is None for b in loose)  # the exchange rounds have the spec's budget
    assert polish == [min(problem.solver.max_iterations, 60)]
    # ... and only it uses the barrier oracle of a re-solve from an optimum
    assert polished == [b is not None for _, b in budgets] and any(polished)


def test_the_full_tolerance_round_runs_even_at_the_round_limit(monkeypatch):
    import pidsynth.synthesis.nlp.solver as nlp_module

    monkeypatch.setattr(nlp_module, "_MAX_EXCHANGE_ROUNDS", 1)
    problem = _stage_problem(requirements=(Overshoot(0.02), SensitivityPeak(1.8)))
    nlp = SynthesisNLP(problem, STAGE_GAINS)
    tolerances = _tolerances_of(nlp)
    sol = nlp.solve(STAGE_GAINS)
    assert tolerances == [nlp_module._EXCHANGE_TOLERANCE, None]  # one exchange round, then the refinement
    assert sol.success and "exchange limit" not in sol.status, sol.status


def nlp_module_tolerance():
    import pidsynth.synthesis.nlp.solver as nlp_module

    return nlp_module._EXCHANGE_TOLERANCE


def test_an_iteration_budget_spent_before_the_refinement_says_so():
    from dataclasses import replace

    problem = _stage_problem(requirements=(Overshoot(0.02), SensitivityPeak(1.8)))
    first = SynthesisNLP(problem, STAGE_GAINS)
    solvers = []
    tolerances = _tolerances_of(first, solvers)
    first.solve(STAGE_GAINS)
    assert tolerances == [nlp_module_tolerance(), None]
    loose_iterations = int(solvers[0].stats()["iter_count"])
    # a budget that the loose round uses up entirely: no iterations remain for the refinement
    limited = replace(problem, solver=replace(problem.solver, max_iterations=loose_iterations))
    sol = SynthesisNLP(limited, STAGE_GAINS).solve(STAGE_GAINS)
    assert sol.iterations == loose_iterations
    assert sol.status.endswith("(exchange limit: the last complete round, at tolerance 1e-4 only)"), sol.status


class _FailingSolver:
    """Stands in for IPOPT's full-tolerance round: returns its start, reporting a failure."""

    def __init__(self, real):
        self.real = real

    def size_in(self, name):
        return self.real.size_in(name)

    def __call__(self, **kwargs):
        x0 = np.asarray(kwargs["x0"], dtype=float)
        return {"x": x0 + 0.5, "lam_g": np.zeros(int(self.real.size_in("lam_g0")[0])), "lam_x": np.zeros(x0.size)}

    def stats(self):
        return {"iter_count": 3, "return_status": "Restoration_Failed", "success": False}


def test_a_failed_full_tolerance_round_leaves_the_settled_point():
    problem = _stage_problem(requirements=(Overshoot(0.02), SensitivityPeak(1.8)))
    reference = SynthesisNLP(problem, STAGE_GAINS)
    settled = reference.solve(STAGE_GAINS)  # for comparison: the same exchange with a working refinement
    nlp = SynthesisNLP(problem, STAGE_GAINS)
    make = nlp._make_solver

    def failing_refinement(f_scale, rows, warm=False, tolerance=None, max_iterations=None, polish=False):
        solver, order = make(f_scale, rows, warm, tolerance, max_iterations, polish)
        return (_FailingSolver(solver) if tolerance is None else solver), order

    nlp._make_solver = failing_refinement
    sol = nlp.solve(STAGE_GAINS)
    assert sol.status.endswith("(the full-tolerance re-solve: Restoration_Failed)"), sol.status
    assert sol.success
    # the point returned is the loose round's, not the failed round's (which moved every variable by 0.5)
    assert nlp.max_violation(sol.theta) <= 1e-6
    np.testing.assert_allclose(sol.theta, settled.theta, atol=1e-2)


def test_a_solution_on_the_trust_region_edge_is_solved_again_from_there(monkeypatch):
    """With the trust region narrowed to a factor 1.5, the optimum (kp about 1.9x the start) lies outside the
    first region; the re-centred solves reach the optimum of the unrestricted solve."""
    import pidsynth.synthesis.nlp.solver as nlp_module

    problem = _fopdt_problem()
    start = [PIDGains(kp=0.5, ki=0.8)]
    nlp = SynthesisNLP(problem, start, elastic=True)
    reference = nlp.solve(start)
    assert reference.success, reference.status
    theta0 = nlp.scaling.theta(start)
    assert np.max(np.abs(reference.theta - theta0)) > math.log(1.5) + 0.1  # (else the test shows nothing)
    monkeypatch.setattr(nlp_module, "_TRUST_REGION", math.log(1.5))
    sol = nlp.solve(start)
    assert sol.success, sol.status
    assert np.max(np.abs(sol.theta - theta0)) > math.log(1.5) + 0.1
    assert sol.objective == pytest.approx(reference.objective, rel=1e-4)
    assert nlp.max_violation(sol.theta) <= 1e-6


def test_re_solves_share_the_iteration_budget(monkeypatch):
    """The re-centred solves spend what the first one left of max_iterations: none starts once it is spent,
    and a re-solve that runs out says so."""
    from dataclasses import replace

    import pidsynth.synthesis.nlp.solver as nlp_module

    problem = _fopdt_problem()
    start = [PIDGains(kp=0.5, ki=0.8)]
    monkeypatch.setattr(nlp_module, "_TRUST_REGION", math.log(1.5))
    monkeypatch.setattr(nlp_module, "_RECENTRES", 0)
    first = SynthesisNLP(problem, start, elastic=True).solve(start)
    assert first.success, first.status
    monkeypatch.setattr(nlp_module, "_RECENTRES", 3)
    budget = first.iterations + 1  # room for one more round after the first solve, not for a whole re-solve
    limited = replace(problem, solver=replace(problem.solver, max_iterations=budget))
    sol = SynthesisNLP(limited, start, elastic=True).solve(start)
    assert sol.iterations > first.iterations  # the re-solve ran ...
    assert sol.iterations < 2 * budget  # ... within the documented overrun of one round
    assert "exchange limit" in sol.status, sol.status


def test_no_re_solve_starts_after_the_deadline(monkeypatch):
    import pidsynth.synthesis.nlp.solver as nlp_module

    problem = _fopdt_problem()
    start = [PIDGains(kp=0.5, ki=0.8)]
    monkeypatch.setattr(nlp_module, "_TRUST_REGION", math.log(1.5))
    nlp = SynthesisNLP(problem, start, elastic=True)
    sol = nlp.solve(start, deadline=0.0)  # (perf_counter() is past it)
    assert sol.success, sol.status
    # stopped on the first region's edge, where the re-centring would have gone on
    assert np.max(np.abs(sol.theta - nlp.scaling.theta(start))) == pytest.approx(math.log(1.5), abs=1e-5)
    assert nlp.solve(start).objective < sol.objective


@pytest.mark.parametrize("factor", [1.0, 0.3, 2.0])
def test_phase_margin_rows_apply_everywhere_and_gain_margin_rows_near_the_phase_crossover(factor):
    """Which rows the exchange may use at a point: every phase-margin row (they fade out by themselves, so
    none switches on or off as the crossover moves), and the gain-margin rows where L is within 45 deg of
    the negative real axis inside the unit circle, computed here from the NLP's own sensitivities."""
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import load_spec, packaged_spec_path
    from pidsynth.synthesis.starts import classical_starts, stabilize_start

    problem = problem_from_spec(load_spec(packaged_spec_path()))
    start = stabilize_start(problem, next(s for s in classical_starts(problem) if s.name == "zn-ultimate"))
    gains = [g.with_(kp=g.kp * factor) for g in start.gains]
    nlp = SynthesisNLP(problem, list(start.gains), elastic=True)
    theta = nlp.scaling.theta(gains)
    applicable = nlp._applicable(theta)
    _, _, s = nlp.outputs_at(theta)
    seen = set()
    for block in nlp.blocks:
        rows = applicable[block.start : block.stop]
        if isinstance(block.requirement, PhaseMargin):
            assert rows.all()
        elif isinstance(block.requirement, GainMargin):
            L = 1.0 / s[block.instance.loop] - 1.0
            near = (np.abs(L) < 1.0) & (L.real < 0) & (np.abs(L.imag) < np.abs(L.real))
            assert np.array_equal(rows, near)
            assert 0 < rows.sum() < rows.size
        else:
            assert rows.all()
        seen.add(type(block.requirement).__name__)
    assert {"PhaseMargin", "GainMargin"} <= seen


@pytest.mark.parametrize("workers", ["1", "2"])
def test_objectives_at_many_designs_equal_one_at_a_time(monkeypatch, workers):
    """The mapped evaluation (threads where worker processes would run) gives each design's own value."""
    monkeypatch.setenv("PIDSYNTH_WORKERS", workers)
    problem = _fopdt_problem()
    designs = [[PIDGains(kp=kp, ki=ki)] for kp in (0.1, 0.5, 2.0, 40.0) for ki in (0.05, 0.6, 30.0)]
    nlp = SynthesisNLP(problem, designs[4])
    one_at_a_time = np.array([nlp.objective_at(d) for d in designs])
    together = nlp.objectives_at(designs)
    # bit for bit, non-finite values (an unstable design's overflow) included
    np.testing.assert_array_equal(together, one_at_a_time)
    assert np.isfinite(together[:6]).all()
    assert nlp.objectives_at([]).shape == (0,)
