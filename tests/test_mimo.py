"""MIMO sensitivity peak and disk margins of the full loop (pidsynth.constraints.mimo).

References are independent computations: python-control's closed loops and its
SISO ``disk_margins``, the closed-form ``mu`` of rank-one matrices (Packard &
Doyle, Automatica 29 (1993), sec. 3: ``mu(a b^H) = sum |a_i b_i|`` for complex
scalar blocks), and a brute-force lower bound ``max rho(M Phi)`` over unitary
diagonal ``Phi`` (for complex blocks ``mu`` is attained there).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pidsynth.constraints.mimo import (
    DiskMargin,
    MimoSensitivityPeak,
    disk_alpha,
    disk_gain,
    max_singular_values,
    optimal_scaling,
    sensitivity_matrices,
    structured_peak,
)
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import SpecError
from pidsynth.plant.lti import Plant
from pidsynth.problem import LoopConfig, Objective, Problem, Scenario
from pidsynth.spec import parse_spec
from pidsynth.synthesis.synthesize import synthesize
from pidsynth.verification.robust import verify_gains


def _mu_lower_bound(m: np.ndarray, steps: int) -> float:
    """max over unitary diagonal Phi of the spectral radius of M Phi (phase of the first channel fixed)."""
    n = m.shape[0]
    phases = np.linspace(0.0, 2 * np.pi, steps, endpoint=False)
    grids = np.meshgrid(*([phases] * (n - 1)), indexing="ij")
    phi = np.stack([np.zeros_like(grids[0])] + list(grids), axis=-1).reshape(-1, n)
    stack = m[None, :, :] * np.exp(1j * phi)[:, None, :]
    return float(np.max(np.abs(np.linalg.eigvals(stack))))


def _tf_matrix(num, den):
    """A 2x2 transfer matrix as one state-space system (python-control needs slycot for MIMO tf2ss)."""
    import control

    elements = control.append(*[control.ss(control.tf(num[i][j], den[i][j])) for i in range(2) for j in range(2)])
    m_in = control.ss([], [], [], [[1, 0], [0, 1], [1, 0], [0, 1]])
    m_out = control.ss([], [], [], [[1, 1, 0, 0], [0, 0, 1, 1]])
    return m_out * elements * m_in


# ---------------------------------------------------------------------- numbers
def test_sensitivity_matrices_match_python_control_closed_loop():
    import control

    # a coupled 2x2 plant and two PI controllers
    g = _tf_matrix([[[1.0], [0.4]], [[-0.3], [2.0]]], [[[1.0, 1.0], [0.5, 1.0]], [[2.0, 1.0], [1.0, 3.0, 1.0]]])
    pi = [control.tf([2.0, 1.0], [1.0, 0.0]), control.tf([0.5, 0.8], [1.0, 0.0])]
    k = control.append(control.ss(pi[0]), control.ss(pi[1]))
    omega = np.logspace(-2, 2, 25)
    gl = control.frequency_response(g, omega).complex  # (2, 2, N)
    c = np.array([control.frequency_response(pi[i], omega).complex.ravel() for i in range(2)])
    s_out = control.frequency_response(
        control.feedback(control.ss([], [], [], np.eye(2)), control.ss(g * k)), omega
    ).complex
    s_in = control.frequency_response(
        control.feedback(control.ss([], [], [], np.eye(2)), control.ss(k * g)), omega
    ).complex
    np.testing.assert_allclose(
        sensitivity_matrices(gl, c, at="output"), np.moveaxis(s_out, -1, 0), rtol=1e-9, atol=1e-12
    )
    np.testing.assert_allclose(sensitivity_matrices(gl, c, at="input"), np.moveaxis(s_in, -1, 0), rtol=1e-9, atol=1e-12)


def test_max_singular_values_are_the_spectral_norms():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(7, 3, 3)) + 1j * rng.normal(size=(7, 3, 3))
    expected = [np.linalg.norm(m, 2) for m in x]
    np.testing.assert_allclose(max_singular_values(x), expected, rtol=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_scaled_bound_equals_mu_of_rank_one_matrices(seed):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=3) + 1j * rng.normal(size=3)
    b = rng.normal(size=3) + 1j * rng.normal(size=3)
    mu, _ = optimal_scaling(np.outer(a, b.conj()))
    assert mu == pytest.approx(float(np.sum(np.abs(a) * np.abs(b))), rel=1e-5)


@pytest.mark.parametrize("n, seed, steps", [(2, 4, 7200), (2, 5, 7200), (3, 6, 400), (3, 7, 400)])
def test_scaled_bound_matches_brute_force_mu(n, seed, steps):
    # for up to three complex scalar blocks the D-scaled bound is mu itself (Doyle 1982)
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))
    upper, _ = optimal_scaling(m)
    lower = _mu_lower_bound(m, steps)
    assert lower <= upper * (1 + 1e-9)
    assert upper == pytest.approx(lower, rel=2e-3)
    assert upper <= np.linalg.norm(m, 2) + 1e-12


def test_structured_peak_takes_the_largest_frequency():
    rng = np.random.default_rng(8)
    stack = rng.normal(size=(30, 2, 2)) + 1j * rng.normal(size=(30, 2, 2))
    values = [optimal_scaling(m)[0] for m in stack]
    peak, where = structured_peak(stack)
    assert peak == pytest.approx(max(values), rel=1e-9)
    assert where == int(np.argmax(values))


@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0, 1.9])
def test_disk_gain_and_alpha_are_inverse(alpha):
    g = disk_gain(alpha)
    assert g == pytest.approx((2 + alpha) / (2 - alpha))
    assert disk_alpha(g) == pytest.approx(alpha)


def test_spinning_satellite_input_disk_margin():
    # Doyle's spinning satellite, K = I: each loop alone has an infinite gain margin, yet a
    # simultaneous perturbation of about 10 % destabilizes the loop. The reference is the brute-force mu.
    import control

    p = control.ss([[0, 10], [-10, 0]], np.eye(2), [[1, 10], [-10, 1]], np.zeros((2, 2)))
    omega = np.logspace(-2, 3, 1500)
    gl = control.frequency_response(p, omega).complex
    c = np.ones((2, omega.size), dtype=complex)
    x = sensitivity_matrices(gl, c, at="input") - 0.5 * np.eye(2)[None]
    peak, k = structured_peak(x)
    reference = max(_mu_lower_bound(x[j], 3600) for j in range(max(k - 2, 0), min(k + 3, omega.size)))
    assert peak == pytest.approx(reference, rel=2e-3)
    alpha = 1 / peak
    # each loop alone, the other closed (K = I): L_1 = G11 - G12 G21 / (1 + G22), and likewise L_2;
    # its disk margin 1 / max |1/(1 + L_i) - 1/2| is a SISO formula, computed here with numpy
    g = gl
    single = []
    for i, j in ((0, 1), (1, 0)):
        loop_i = g[i, i] - g[i, j] * g[j, i] / (1 + g[j, j])
        single.append(1 / np.max(np.abs(1 / (1 + loop_i) - 0.5)))
    assert min(single) > 1.0  # each loop alone tolerates large simultaneous gain and phase changes
    assert alpha < 0.2 * min(single)  # together, a small simultaneous perturbation destabilizes the loop
    # every real gain combination inside the disk's gain range keeps the loop stable
    lo, hi = (2 - alpha) / (2 + alpha), (2 + alpha) / (2 - alpha)
    for f1 in (lo * 1.001, 1.0, hi * 0.999):
        for f2 in (lo * 1.001, 1.0, hi * 0.999):
            cl = control.feedback(p * control.ss([], [], [], np.diag([f1, f2])), control.ss([], [], [], np.eye(2)))
            assert np.max(np.real(cl.poles())) < 0


# ---------------------------------------------------------------------- requirements on problems
def _siso_problem(requirements=()) -> Problem:
    plant = Plant.from_tf([2.0], [1.0, 1.0, 0.0])
    plant = plant.series_input_lag(0.1)
    return Problem(
        plant=plant,
        loops=(LoopConfig("y", 0, 0, structure="pd", filter_ratio=10.0),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=tuple(requirements),
        objective=Objective(),
        horizon=10.0,
        dt=None,
    )


def test_single_loop_disk_margin_matches_python_control():
    import control

    gains = PIDGains(kp=1.0, ki=0.0, kd=0.0)
    problem = _siso_problem((DiskMargin(1.5), DiskMargin(1.5, simultaneous=False)))
    verdict, _ = verify_gains(problem, [gains])
    loop = control.tf([2.0], [1.0, 1.0, 0.0]) * control.tf([1.0], [0.1, 1.0])
    _, dgm_db, _ = control.disk_margins(loop, np.logspace(-3, 4, 20000), skew=0.0)
    measured = [r for r in verdict.requirements if r.name == "disk_margin"]
    assert len(measured) == 2
    for r in measured:
        assert r.requirement.to_display(r.measured) == pytest.approx(float(dgm_db), rel=1e-3)


def _coupled_problem(requirements) -> Problem:
    # a strongly coupled 2x2 plant (RGA 11 = 1/(1 - 0.36 * 0.8 ... )), sampled PI loops
    num = [[[1.0], [0.6]], [[0.6], [1.0]]]
    den = [[[1.0, 1.0], [0.5, 1.0]], [[0.7, 1.0], [1.2, 1.0]]]
    plant = Plant.from_control(_tf_matrix(num, den)).series_input_lag(0.05)
    loops = (LoopConfig("a", 0, 0, structure="pi"), LoopConfig("b", 1, 1, structure="pi"))
    scenarios = (Scenario("step-a", "reference_step", 1.0, loop=0), Scenario("step-b", "reference_step", 1.0, loop=1))
    from pidsynth.constraints.frequency_domain import SensitivityPeak
    from pidsynth.problem import SolverOptions

    return Problem(
        plant=plant,
        loops=loops,
        scenarios=scenarios,
        requirements=(SensitivityPeak(1.6), *requirements),
        objective=Objective(),
        horizon=12.0,
        dt=0.05,
        solver=SolverOptions(start_rules=("amigo", "skogestad-simc"), max_iterations=300),
    )


@pytest.fixture(scope="module")
def coupled_free():
    return synthesize(_coupled_problem(()))


def _sigma(result) -> float:
    verdict, _ = verify_gains(_coupled_problem((MimoSensitivityPeak(1.0 + 1e-9),)), list(result.gains))
    return next(r.measured for r in verdict.requirements if r.name == "mimo_ms")


def test_mimo_sensitivity_constraint_holds_at_the_optimum(coupled_free):
    free = _sigma(coupled_free)
    loop_ms = max(r.measured for r in coupled_free.verdict.requirements if r.name == "ms")
    assert free > loop_ms  # the coupled loop is less robust than each loop alone
    limit = 0.5 * (free + loop_ms)
    result = synthesize(_coupled_problem((MimoSensitivityPeak(limit),)))
    assert result.status == "met"
    assert _sigma(result) <= limit * (1 + 1e-6)
    # a constraint costs performance: no better than the free problem's best local optimum, found from its own
    # starts and from the constrained design (the two loops' aggressive/gentle roles give two optima)
    from dataclasses import replace

    relaxed = synthesize(replace(_coupled_problem(()), start_gains=tuple(result.gains)))
    best_free = min(coupled_free.verdict.objective, relaxed.verdict.objective)
    assert result.verdict.objective >= best_free * (1 - 1e-3)


# ---------------------------------------------------------------------- spec
_STAGE = """
schema: 1
plant: {{expression: "1/(s+1)"}}
sample_time: 10 ms
controller: {{loops: [{{output: 0, structure: pi}}]}}
requirements:
  - {req}
"""


@pytest.mark.parametrize(
    "req, message",
    [
        ("{type: ms, limit: 1.5, at: input}", "'at' applies to mimo_ms and disk_margin only"),
        ("{type: mimo_ms, limit: 2, simultaneous: false}", "'simultaneous' applies to disk_margin only"),
        ("{type: mimo_ms, limit: 0.5}", "singular value of S >= 1"),
        ("{type: disk_margin, limit: -3 dB}", "disk gain margin >= 1"),
        ("{type: mimo_ms, limit: 2, loops: [y]}", "mimo_ms measures the full loop"),
        ("{type: disk_margin, limit: 6 dB, at: middle}", "input"),
    ],
)
def test_bad_mimo_requirements(req, message):
    with pytest.raises(SpecError, match=message):
        parse_spec(_STAGE.format(req=req), source="stage.yaml")


def test_mimo_requirements_from_a_spec():
    from pidsynth.pipeline import problem_from_spec

    spec = parse_spec(
        _STAGE.format(req="{type: disk_margin, limit: 6 dB, simultaneous: false, at: output}")
        + "  - {type: mimo_ms, limit: 1.8, at: input}\n",
        source="stage.yaml",
    )
    reqs = problem_from_spec(spec).requirements
    dm = next(r for r in reqs if isinstance(r, DiskMargin))
    assert (dm.simultaneous, dm.at) == (False, "output")
    assert dm.limit == pytest.approx(10 ** (6 / 20))
    assert dm.alpha == pytest.approx(2 * (dm.limit - 1) / (dm.limit + 1))
    ms = next(r for r in reqs if isinstance(r, MimoSensitivityPeak))
    assert (ms.at, ms.limit) == ("input", 1.8)
    assert math.isclose(disk_gain(dm.alpha), dm.limit)


def _alpha(result) -> float:
    verdict, _ = verify_gains(_coupled_problem((DiskMargin(1.0 + 1e-9),)), list(result.gains))
    return disk_alpha(next(r.measured for r in verdict.requirements if r.name == "disk_margin"))


def test_simultaneous_disk_margin_constraint_holds_at_the_optimum(coupled_free):
    free = _alpha(coupled_free)
    target = free * 1.25  # ask for a 25 % larger disk than the unconstrained optimum has
    result = synthesize(_coupled_problem((DiskMargin(disk_gain(target)),)))
    assert result.status == "met"
    assert _alpha(result) >= target * (1 - 1e-6)
