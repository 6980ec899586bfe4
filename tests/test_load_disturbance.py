"""The minimum-IAE load-disturbance design under Ms: independent checks of the optimum.

References: IE = ∫ e dt = 1/ki for a unit load step at the plant input under a
controller with integral action (Åström and Hägglund, *Advanced PID Control*,
ISA 2006, ch. 4, "integrated error"); the AMIGO PI formulas (Åström and
Hägglund, J. Process Control 14 (2004) 635–650). Sensitivity peaks and time
responses are recomputed here with numpy/scipy from the closed-form plants.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import tf2ss

from pidsynth.controller.gains import PIDGains, Structure
from pidsynth.plant.batches import batch_plant
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.load_disturbance import (
    LOAD_SCENARIO,
    load_disturbance_problem,
    load_response,
    tune_load_disturbance,
)

pytest_plugins = ["pytester"]


def _ms_fopdt(kp: float, ki: float, T: float, L: float) -> float:
    w = np.logspace(-4, 3, 40000)
    s = 1j * w
    loop = np.exp(-s * L) / (1 + s * T) * (kp + ki / s)
    return float(np.max(np.abs(1 / (1 + loop))))


def _simulate_fopdt_load(kp: float, ki: float, T: float, L: float, horizon: float, h: float = 1e-3) -> np.ndarray:
    """Unit load step at the input of e^{-sL}/(1+sT) under PI, r = 0: exact first-order step, delay buffer."""
    a = math.exp(-h / T)
    m = round(L / h)
    n = round(horizon / h)
    u_hist = np.zeros(m + 1)
    y = np.zeros(n + 1)
    integral = 0.0
    for k in range(n):
        u = -(kp * y[k] + ki * integral)
        u_hist = np.roll(u_hist, 1)
        u_hist[0] = u
        y[k + 1] = a * y[k] + (1 - a) * (u_hist[m] + 1.0)
        integral += h * 0.5 * (y[k] + y[k + 1])
    return y


@pytest.fixture(scope="module")
def fopdt_design():
    return tune_load_disturbance(batch_plant("G1", 1.0).plant, structure="pi", ms=1.4, grid=5)


def test_the_optimum_meets_ms_recomputed_from_the_closed_form(fopdt_design) -> None:
    d = fopdt_design
    assert d.met and d.result.status == "met"
    ms = _ms_fopdt(d.gains.kp, d.gains.ki, 1.0, 1.0)
    assert ms <= 1.4 * (1 + 1e-4)
    # the constraint is active at a minimum-IAE design (a looser loop has a larger IAE)
    assert ms >= 1.39
    assert d.ms == pytest.approx(ms, rel=1e-3)


def test_iae_against_an_independent_simulation_and_ie_equals_one_over_ki(fopdt_design) -> None:
    d = fopdt_design
    y = _simulate_fopdt_load(d.gains.kp, d.gains.ki, 1.0, 1.0, d.result.problem.horizon)
    h = 1e-3
    ie = float(np.trapezoid(y, dx=h))
    iae = float(np.trapezoid(np.abs(y), dx=h))
    assert ie == pytest.approx(1.0 / d.gains.ki, rel=2e-3)
    assert d.iae == pytest.approx(iae, rel=5e-3)
    assert d.iae >= ie * (1 - 2e-3)
    # the verifier's own response integrates to 1/ki as well
    resp = d.result.evaluation.responses[LOAD_SCENARIO]
    assert float(np.trapezoid(resp.y[0], resp.t)) == pytest.approx(1.0 / d.gains.ki, rel=2e-3)
    # no overshoot below zero here, so IAE == IE (the optimum is almost monotone on this plant)
    if np.min(y) >= -1e-3 * np.max(y):
        assert d.iae == pytest.approx(ie, rel=3e-3)
    else:
        assert d.iae > ie


def test_the_optimum_is_no_worse_than_amigo_where_amigo_meets_ms(fopdt_design) -> None:
    d = fopdt_design
    amigo = next(b for b in d.result.baselines if b.rule == "amigo")
    g = amigo.gains[0]
    # AMIGO PI on K = T = L = 1 (Åström & Hägglund 2004): kp = 0.15 + (0.35 - 1/4) = 0.25, Ti = 0.35 + 13/20 = 1
    assert (g.kp, g.ki) == pytest.approx((0.25, 0.25), rel=1e-9)
    assert _ms_fopdt(g.kp, g.ki, 1.0, 1.0) <= 1.4
    # AMIGO's load response has no undershoot either: its IAE is its IE = 1/ki = 4
    y = _simulate_fopdt_load(g.kp, g.ki, 1.0, 1.0, d.result.problem.horizon)
    assert float(np.trapezoid(np.abs(y), dx=1e-3)) == pytest.approx(4.0, rel=2e-3)
    assert amigo.verdict.objective == pytest.approx(4.0, rel=2e-3)
    assert d.iae <= amigo.verdict.objective * 1.01


def test_load_response_integrates_to_one_over_ki() -> None:
    problem = load_disturbance_problem(batch_plant("G6", 0.5).plant)
    for gains in (PIDGains(0.3, 0.04), PIDGains(0.35, 0.35 / 13.4)):
        r = load_response(problem, gains)
        assert r.settled
        assert r.ie == pytest.approx(1.0 / gains.ki, rel=1e-3)
        assert r.iae >= r.ie * (1 - 1e-9)


# ---------------------------------------------------------------------- a multi-modal landscape
#: a lag with a lightly damped pole pair below a zero pair and a short delay: the Ms <= 1.4 set of PI
#: gains has two islands, a low-gain one (crossover below the resonance) and a high-gain one
#: (crossover above the zero pair, a conditionally stable loop)
_NUM = [0.25, 0.2, 1.0]
_DEN = list(np.polymul([1.0, 1.0], [1.0, 0.4, 1.0]))
_DELAY = 0.05


def _coarse_grid(kps: np.ndarray, kis: np.ndarray, horizon: float = 100.0, h: float = 2e-3):
    """Ms (numpy, closed form) and IAE (vectorized ZOH simulation, delay buffer) on a grid of PI gains."""
    w = np.logspace(-3, 3, 6000)
    s = 1j * w
    g = np.polyval(_NUM, s) / np.polyval(_DEN, s) * np.exp(-s * _DELAY)
    KP, KI = np.meshgrid(kps, kis, indexing="ij")
    kp, ki = KP.ravel(), KI.ravel()
    ms = np.max(np.abs(1 / (1 + g[None, :] * (kp[:, None] + ki[:, None] / s[None, :]))), axis=1)
    A, B, C, _ = tf2ss(_NUM, _DEN)
    n = A.shape[0]
    big = expm(np.block([[A, B], [np.zeros((1, n + 1))]]) * h)
    Ad, Bd = big[:n, :n], big[:n, n:]
    m = round(_DELAY / h)
    x = np.zeros((n, kp.size))
    buf = np.zeros((m + 1, kp.size))
    integral = np.zeros(kp.size)
    iae = np.zeros(kp.size)
    tail = np.zeros(kp.size)
    steps = round(horizon / h)
    with np.errstate(all="ignore"):
        for k in range(steps):
            y = (C @ x).ravel()
            u = -(kp * y + ki * integral)
            buf = np.roll(buf, 1, axis=0)
            buf[0] = u
            x = Ad @ x + Bd * (buf[m] + 1.0)
            integral += h * y
            iae += h * np.abs(y)
            if k >= steps // 2:
                tail = np.maximum(tail, np.abs(y))
    ok = (ms <= 1.4) & np.isfinite(iae) & (tail < 1e-2)
    return np.where(ok, iae, np.inf).reshape(KP.shape)


def test_two_islands_exist_and_the_multistart_finds_the_better_one() -> None:
    kps = np.logspace(-2, 2, 33)
    kis = np.logspace(-2, 2, 17)
    iae = _coarse_grid(kps, kis)
    feasible_kp = np.isfinite(iae).any(axis=1)
    low = feasible_kp & (kps < 0.5)
    high = feasible_kp & (kps > 10)
    middle = (kps > 0.5) & (kps < 10)
    # two islands: feasible low-gain and high-gain columns, none in between
    assert low.any() and high.any() and not feasible_kp[middle].any()
    best_low = float(np.min(iae[low]))
    best_high = float(np.min(iae[high]))
    assert best_high < 0.2 * best_low

    plant = Plant.from_tf(_NUM, _DEN, _DELAY)
    d = tune_load_disturbance(plant, structure="pi", ms=1.4)
    assert d.met
    assert d.gains.kp > 10  # in the high-gain island
    assert d.iae <= best_high * 1.01  # no worse than the best coarse-grid point of that island
    assert d.iae < 0.2 * best_low


# ---------------------------------------------------------------------- the problem
def test_problem_states_the_standard_load_disturbance_problem() -> None:
    plant = batch_plant("G2", 1.0).plant
    p = load_disturbance_problem(plant, structure="pid", ms=1.4, mt=1.3)
    assert [sc.kind.value for sc in p.scenarios] == ["load_step"]
    assert p.scenarios[0].size == 1.0 and p.scenarios[0].input == 0
    assert p.objective.kind.value == "iae"
    assert [r.kind for r in p.requirements] == ["ms", "mt", "stability"]
    assert [r.limit for r in p.requirements[:2]] == [1.4, 1.3]
    assert p.loops[0].structure is Structure.PID and p.loops[0].filter_ratio == 10.0
    assert p.dt is None and p.horizon > 10.0
    p2 = load_disturbance_problem(plant, structure="pid", filter_time_constant=0.1, horizon=30.0, dt=0.05)
    assert p2.loops[0].filter_time_constant == 0.1 and p2.horizon == 30.0 and p2.dt == 0.05


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"structure": "pd"}, "structure must be 'pi' or 'pid'"),
        ({"structure": "xyz"}, "structure must be 'pi' or 'pid'"),
        ({"ms": 0.9}, "ms must be a number > 1"),
        ({"mt": 0.5}, "mt must be a number >= 1"),
        ({"filter_ratio": 10.0}, "only meaningful for structure 'pid'"),
        ({"structure": "pid", "filter_ratio": 10.0, "filter_time_constant": 0.1}, "not both"),
    ],
)
def test_bad_problem_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_disturbance_problem(batch_plant("G1", 1.0).plant, **kwargs)


def test_mimo_plant_is_rejected() -> None:
    from pidsynth.errors import PlantError

    plant = Plant(np.diag([-1.0, -2.0]), np.eye(2), np.eye(2), np.zeros((2, 2)))
    with pytest.raises(PlantError, match="SISO"):
        load_disturbance_problem(plant)


# ---------------------------------------------------------------------- the spec route
def test_the_example_spec_states_this_problem_and_its_stored_gains_verify(pytester) -> None:
    """The example spec is the same problem; the pytest plugin's check passes on its stored gains."""
    import importlib.metadata
    import shutil
    from pathlib import Path

    import pidsynth.pytest_plugin  # noqa: F401 -- imported before pytester runs (it drops modules imported inside)
    from pidsynth.plant.fopdt import FOPDT
    from pidsynth.testing import check

    example = Path(__file__).resolve().parents[1] / "examples" / "load_disturbance_fopdt.pidsynth.yaml"
    verdict = check(example)
    assert verdict.met
    ms = next(r.measured for r in verdict.requirements if r.name == "ms")
    # the stored gains, checked against the closed form: the 100 ms Tustin PI adds the ZOH's lag
    assert ms == pytest.approx(1.4, abs=2e-3)
    # the same problem through the Python API gives the same IAE for these gains
    problem = load_disturbance_problem(FOPDT(1.0, 1.0, 1.0).plant(), dt=0.1, horizon=40.0)
    from pidsynth.verification.robust import verify_gains

    same, _ = verify_gains(problem, [PIDGains(0.346, 0.3547)])
    assert same.objective == pytest.approx(verdict.objective, rel=1e-6)
    assert verdict.objective >= 1 / 0.3547 * (1 - 2e-3)  # IAE >= IE = 1/ki

    installed = any(ep.value == "pidsynth.pytest_plugin" for ep in importlib.metadata.entry_points(group="pytest11"))
    shutil.copy(example, pytester.path / example.name)
    quiet = ("no:cacheprovider", "no:unraisableexception", "no:hypothesispytest", "no:benchmark")
    result = pytester.runpytest(
        *([] if installed else ["-p", "pidsynth.pytest_plugin"]),
        *(a for p in quiet for a in ("-p", p)),
        "-W",
        "ignore::pytest.PytestAssertRewriteWarning",
        "-v",
    )
    result.assert_outcomes(passed=2)
    result.stdout.fnmatch_lines(["*load_disturbance_fopdt.pidsynth.yaml::y::ms PASSED*"])


def test_integrating_plant_with_a_short_delay_starts_from_amigo_for_integrating_processes() -> None:
    """G6 with L = 0.01 s: the ultimate-point rules start far off; AMIGO's integrating form does not."""
    d = tune_load_disturbance(batch_plant("G6", 0.01).plant, structure="pi", grid=5)
    assert d.met and d.ms <= 1.4 * (1 + 1e-4)
    assert d.iae >= (1.0 / d.gains.ki) * (1 - 2e-3)  # IAE >= IE = 1/ki
    # AMIGO for integrating processes, Kv = 1 and apparent dead time 1 s: kp = 0.35, Ti = 13.4 s, IE = 13.4/0.35
    assert d.iae < 13.4 / 0.35
    assert d.result.problem.horizon >= 100.0  # a hundred apparent dead times
