"""Convex-concave PI/PID design: Ms checked independently, the method's properties, a brute-force optimum.

References: the method of Hast, Åström, Bernhardsson and Boyd (ECC 2013); the
optimum of "maximize ki subject to Ms <= 1.4" is recomputed here by an
independent brute-force search (a kp grid, bisection on ki, numpy on a dense
frequency grid from the closed-form plant). Sampled designs are checked with
python-control's ZOH discretization and the closed-form Tustin PI.
"""

from __future__ import annotations

import numpy as np
import pytest

from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.errors import NotApplicableError, SolverError, SpecError
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.convex.design import controller_basis, convex_pid_design

DENSE = np.logspace(-4, 3, 200_001)


# ---------------------------------------------------------------------- independent closed forms
def fopdt(w: np.ndarray, k: float = 1.0, t: float = 1.0, delay: float = 1.0) -> np.ndarray:
    return k * np.exp(-1j * w * delay) / (1 + 1j * w * t)


def integrating(w: np.ndarray, delay: float = 0.5) -> np.ndarray:
    """AMIGO batch G6: e^{-sL}/(s(1 + (1 - L)s))."""
    s = 1j * w
    return np.exp(-s * delay) / (s * (1 + (1 - delay) * s))


def lag4(w: np.ndarray) -> np.ndarray:
    """AMIGO batch G4 with n = 4: 1/(s + 1)^4."""
    return 1.0 / (1 + 1j * w) ** 4


def pid_response(g: PIDGains, w: np.ndarray) -> np.ndarray:
    s = 1j * w
    return g.kp + g.ki / s + (g.kd * s / (1 + g.tf * s) if g.kd else 0.0)


def peak_s(p: np.ndarray, c: np.ndarray) -> float:
    return float(np.max(np.abs(1.0 / (1.0 + p * c))))


PLANTS = {
    "fopdt": (Plant.from_tf([1.0], [1.0, 1.0], delay=1.0), fopdt),
    "fopdt-negative": (Plant.from_tf([-2.0], [1.0, 1.0], delay=1.0), lambda w: fopdt(w, k=-2.0)),
    "integrating-delay": (Plant.from_tf([1.0], [0.5, 1.0, 0.0], delay=0.5), integrating),
    "lag4": (Plant.from_tf([1.0], np.poly([-1.0] * 4)), lag4),
}


@pytest.mark.parametrize(
    "case, structure, kwargs",
    [
        ("fopdt", "pi", {}),
        ("fopdt", "pid", {"filter_time_constant": 0.05}),
        ("fopdt", "pi", {"mt": 1.3}),
        ("fopdt-negative", "pi", {}),
        ("integrating-delay", "pi", {}),
        ("lag4", "pid", {"filter_time_constant": 0.1}),
    ],
)
def test_design_meets_ms_on_a_dense_grid(case, structure, kwargs):
    plant, closed_form = PLANTS[case]
    design = convex_pid_design(plant, structure=structure, ms=1.4, **kwargs)
    assert design.status == "converged" and design.solver in ("CLARABEL", "SCS")
    g = design.gains
    p, c = closed_form(DENSE), pid_response(g, DENSE)
    ms = peak_s(p, c)
    assert ms <= 1.4 * (1 + 1e-5)
    assert ms >= 1.4 * (1 - 1e-3)  # the constraint is active at the optimum
    assert np.sign(g.ki) == np.sign(g.kp) == (-1.0 if case == "fopdt-negative" else 1.0)
    if "mt" in kwargs:
        assert float(np.max(np.abs(p * c / (1 + p * c)))) <= kwargs["mt"] * (1 + 1e-5)


def test_sampled_design_meets_ms_with_the_exported_recurrence():
    import control

    dt = 0.05
    design = convex_pid_design(PLANTS["fopdt"][0], ms=1.4, dt=dt, method="tustin")
    g = design.gains
    # independent: python-control's ZOH plant with the 1 s delay as 20 samples, closed-form Tustin PI
    plant_z = control.sample_system(control.tf([1.0], [1.0, 1.0]), dt, "zoh") * control.tf([1], [1] + [0] * 20, dt)
    w = np.linspace(1e-4, np.pi / dt * (1 - 1e-9), 200_001)
    z = np.exp(1j * w * dt)
    c = g.kp + g.ki * dt / 2 * (z + 1) / (z - 1)
    ms = peak_s(np.squeeze(plant_z(z)), c)
    assert 1.4 * (1 - 1e-3) <= ms <= 1.4 * (1 + 1e-5)
    # sampling costs integral gain: below the continuous design's
    assert g.ki < convex_pid_design(PLANTS["fopdt"][0], ms=1.4).gains.ki


@pytest.mark.parametrize("method", ["tustin", "backward", "forward", "zoh"])
def test_sampled_controller_response_is_linear_in_the_gains(method):
    dt, tf = 0.05, 0.08
    w = np.logspace(-2, np.log10(np.pi / dt * 0.99), 50)
    basis = controller_basis(w, Structure.PID, tf=tf, dt=dt, method=method)
    for gains in (PIDGains(1.3, 0.7, 0.2, tf), PIDGains(-0.4, 2.0, 0.05, tf)):
        rec = discretize_pid(gains, dt, method)
        zinv = np.exp(-1j * w * dt)
        direct = np.polyval(rec.by[::-1], zinv) / np.polyval(rec.a[::-1], zinv)
        np.testing.assert_allclose(np.array([gains.kp, gains.ki, gains.kd]) @ basis, direct, rtol=1e-9, atol=1e-12)


def test_every_iterate_is_feasible_and_the_objective_is_monotone():
    grid = np.logspace(-3, 2.5, 3000)  # dense design grid: no refinement needed between its points
    design = convex_pid_design(PLANTS["fopdt"][0], structure="pid", filter_time_constant=0.05, omega=grid)
    assert design.iterations >= 3 and len(design.iterates) == design.iterations + 1
    p = fopdt(DENSE)
    for g in design.iterates:
        assert peak_s(p, pid_response(g, DENSE)) <= 1.4 * (1 + 1e-4)
    steps = np.diff(design.history)
    assert np.all(steps >= -1e-7 * abs(design.history[-1]))
    assert design.history[-1] > 10 * design.history[0]  # it did climb from the small start
    np.testing.assert_allclose([g.ki for g in design.iterates], design.history, rtol=1e-12)


def _brute_force_max_ki(closed_form, kp_grid: np.ndarray, ki_max: float, ms: float = 1.4) -> tuple[float, float]:
    """Largest ki over kp_grid with max|S| <= ms on the branch connected to ki = 0+ (numpy only).

    Per kp, ki is scanned upwards from 0 in 100 steps to the first violation (so that an unstable loop
    with a small |S| on the grid is never reached), then bisected in that step.
    """
    w = np.logspace(-2.5, 1.5, 3000)  # both plants' |S| peaks lie between 0.1 and 3 rad/s
    p = closed_form(w)
    steps = np.linspace(0.0, ki_max, 101)[1:]
    best = (0.0, 0.0)
    for kp in kp_grid:
        s = np.max(np.abs(1.0 / (1.0 + p[None, :] * (kp + steps[:, None] / (1j * w[None, :])))), axis=1)
        bad = np.nonzero(s > ms)[0]
        if bad.size == 0 or bad[0] == 0:
            continue
        lo, hi = steps[bad[0] - 1], steps[bad[0]]
        for _ in range(30):
            ki = 0.5 * (lo + hi)
            if peak_s(p, kp + ki / (1j * w)) <= ms:
                lo = ki
            else:
                hi = ki
        if lo > best[1]:
            best = (float(kp), float(lo))
    return best


@pytest.mark.parametrize("case, kp_max, ki_max", [("fopdt", 1.0, 2.0), ("integrating-delay", 1.0, 0.4)])
def test_pi_optimum_matches_a_brute_force_search(case, kp_max, ki_max):
    plant, closed_form = PLANTS[case]
    step = kp_max / 20
    coarse = _brute_force_max_ki(closed_form, np.linspace(step, kp_max, 20), ki_max)
    kp_ref, ki_ref = _brute_force_max_ki(closed_form, np.linspace(coarse[0] - step, coarse[0] + step, 21), ki_max)
    design = convex_pid_design(plant, ms=1.4)
    # ki is flat in kp at the optimum: ki to 0.3 %, kp to the fine grid's step plus 2 %
    assert design.gains.ki == pytest.approx(ki_ref, rel=3e-3)
    assert design.gains.kp == pytest.approx(kp_ref, abs=step / 10 + 0.02 * kp_ref)


def test_noise_sensitivity_limit_holds_and_costs_integral_gain():
    plant = PLANTS["fopdt"][0]
    free = convex_pid_design(plant, structure="pid", filter_time_constant=0.05)
    limited = convex_pid_design(plant, structure="pid", filter_time_constant=0.05, cs_max=2.0)
    c = pid_response(limited.gains, DENSE)
    p = fopdt(DENSE)
    assert float(np.max(np.abs(c / (1 + p * c)))) <= 2.0 * (1 + 1e-3)
    assert float(np.max(np.abs(pid_response(free.gains, DENSE) / (1 + p * pid_response(free.gains, DENSE))))) > 2.0
    assert limited.gains.ki < free.gains.ki


def test_filter_ratio_design_ends_on_its_ratio():
    design = convex_pid_design(PLANTS["fopdt"][0], structure="pid", filter_ratio=10.0)
    g = design.gains
    assert g.tf == pytest.approx(g.kd / (10.0 * g.kp), rel=2e-3)
    assert peak_s(fopdt(DENSE), pid_response(g, DENSE)) <= 1.4 * (1 + 1e-5)


def test_bounds_are_respected():
    design = convex_pid_design(PLANTS["fopdt"][0], bounds={"kp": (0.0, 0.2)})
    assert design.gains.kp <= 0.2 + 1e-7
    assert design.gains.ki < convex_pid_design(PLANTS["fopdt"][0]).gains.ki


TWO_BY_TWO = Plant(A=-np.eye(2), B=np.eye(2), C=np.eye(2), D=np.zeros((2, 2)))
FOPDT = PLANTS["fopdt"][0]


@pytest.mark.parametrize(
    "plant, kwargs, error, match",
    [
        (TWO_BY_TWO, {}, NotApplicableError, "SISO"),
        (FOPDT, {"structure": "pd"}, SpecError, "'pi' or 'pid'"),
        (FOPDT, {"structure": "pidx"}, SpecError, "'pi' or 'pid'"),
        (FOPDT, {"ms": 1.0}, SpecError, "ms is a sensitivity peak"),
        (FOPDT, {"mt": 0.9}, SpecError, "mt is a peak"),
        (FOPDT, {"dt": -0.1}, SpecError, "sample time"),
        (FOPDT, {"dt": 0.1, "method": "matched"}, NotApplicableError, "not linear"),
        (FOPDT, {"method": "euler"}, SpecError, "unknown discretization method"),
        (FOPDT, {"structure": "pid"}, SpecError, "derivative filter"),
        (FOPDT, {"start": PIDGains(kp=5.0, ki=5.0)}, SpecError, "start controller is infeasible"),
        (FOPDT, {"omega": np.array([1.0, 2.0])}, SpecError, "at least 8"),
        (FOPDT, {"bounds": {"kx": (0.0, 1.0)}}, SpecError, "bounds"),
        (FOPDT, {"max_iterations": 0}, SpecError, "max_iterations"),
        (Plant.from_tf([1.0], [1.0, -1.0]), {}, NotApplicableError, "unstable"),
        (Plant.from_tf([1.0], [1.0, 0.0, 0.0]), {}, NotApplicableError, "more than one integrator"),
        (Plant.from_tf([1.0], [1.0, 1.0]), {}, SolverError, "unbounded"),
    ],
)
def test_bad_input(plant, kwargs, error, match):
    with pytest.raises(error, match=match):
        convex_pid_design(plant, **kwargs)
