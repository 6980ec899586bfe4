"""Verification on the nonlinear equations (pidsynth.verification.nonlinear) and its wiring.

The reference is K. H. Johansson's quadruple tank (IEEE Trans. Control Systems Technology 8(3),
456-465, 2000) in its minimum-phase setting. Everything the tests compare pidsynth against is
written here, independently of pidsynth: the tank's right-hand side in numpy, its closed-form
equilibrium, a PI in velocity form with clamping anti-windup (the Tustin recurrence
u_k = u_(k-1) + kp (e_k - e_(k-1)) + ki T/2 (e_k + e_(k-1)), limited to the pump range) and
scipy's solve_ivp (DOP853, rtol 1e-10) between the samples on the same zero-order-hold input.
"""

from __future__ import annotations

import fnmatch
import importlib.metadata
import json
import math
import textwrap
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from pidsynth.cli import app
from pidsynth.controller.gains import PIDGains
from pidsynth.pipeline import exit_code, problem_from_spec, run_spec, with_nonlinear
from pidsynth.reports.html import render_html, report_context
from pidsynth.results import result_dict, summary_text
from pidsynth.spec import parse_spec
from pidsynth.spec.model import model_operating_point
from pidsynth.synthesis.result import SynthesisStatus
from pidsynth.testing import assert_meets, check_design, describe_finding, findings
from pidsynth.verification.nonlinear import (
    LINEAR_ONLY,
    LINEAR_RANGE,
    runtime_loops,
    simulate_nonlinear,
    verify_nonlinear,
)
from pidsynth.verification.simulate import simulate_scenarios
from pidsynth.verification.verdict import verify_single_model

pytest_plugins = ["pytester"]
runner = CliRunner()
# when pidsynth is installed with its entry point the plugin loads by itself; "-p" would register it twice
_INSTALLED = any(ep.value == "pidsynth.pytest_plugin" for ep in importlib.metadata.entry_points(group="pytest11"))
PLUGIN = [] if _INSTALLED else ["-p", "pidsynth.pytest_plugin"]

# ------------------------------------------------------------------------------ the process, by hand
AREAS = np.array([28.0, 32.0, 28.0, 32.0])  # A1..A4, cm^2
HOLES = np.array([0.071, 0.057, 0.071, 0.057])  # a1..a4, cm^2
G, KC = 981.0, 0.50  # cm/s^2, V/cm
K1, K2, GAMMA1, GAMMA2 = 3.33, 3.35, 0.70, 0.60  # cm^3/(V s), valve ratios (P-)
V0 = np.array([3.0, 3.0])  # V, the operating point
LIMITS = (0.0, 10.0)  # V, the pumps' range
PAPER_PI = (PIDGains(kp=3.0, ki=0.1), PIDGains(kp=2.7, ki=0.0675))  # the paper's (K, Ti) = (3, 30), (2.7, 40)


def tank_rate(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    """dh/dt of the four tanks (cm/s) for pump voltages v (V)."""
    out = HOLES * np.sqrt(2 * G * h) / AREAS
    return np.array(
        [
            -out[0] + HOLES[2] / AREAS[0] * np.sqrt(2 * G * h[2]) + GAMMA1 * K1 / AREAS[0] * v[0],
            -out[1] + HOLES[3] / AREAS[1] * np.sqrt(2 * G * h[3]) + GAMMA2 * K2 / AREAS[1] * v[1],
            -out[2] + (1 - GAMMA2) * K2 / AREAS[2] * v[1],
            -out[3] + (1 - GAMMA1) * K1 / AREAS[3] * v[0],
        ]
    )


def equilibrium(v: np.ndarray) -> np.ndarray:
    """The levels (cm) at constant pump voltages: each outflow a sqrt(2 g h) equals the inflow."""
    h3 = ((1 - GAMMA2) * K2 * v[1] / HOLES[2]) ** 2 / (2 * G)
    h4 = ((1 - GAMMA1) * K1 * v[0] / HOLES[3]) ** 2 / (2 * G)
    h1 = ((GAMMA1 * K1 * v[0] + HOLES[2] * math.sqrt(2 * G * h3)) / HOLES[0]) ** 2 / (2 * G)
    h2 = ((GAMMA2 * K2 * v[1] + HOLES[3] * math.sqrt(2 * G * h4)) / HOLES[1]) ** 2 / (2 * G)
    return np.array([h1, h2, h3, h4])


def closed_loop_by_hand(sizes: tuple[float, float], gains, dt: float, samples: int):
    """The decentralized PI loop (y1 <- v1, y2 <- v2) by solve_ivp: levels' deviations and commands per sample."""
    h = equilibrium(V0)
    y0 = KC * h[:2]
    low, high = LIMITS[0] - V0, LIMITS[1] - V0
    du = np.zeros(2)
    e_prev = np.zeros(2)
    ys, us = np.empty((samples, 2)), np.empty((samples, 2))
    for k in range(samples):
        e = np.array(sizes) - (KC * h[:2] - y0)
        for i, g in enumerate(gains):
            step = g.kp * (e[i] - e_prev[i]) + g.ki * dt / 2 * (e[i] + e_prev[i])
            v = du[i] + step
            limited = min(max(v, low[i]), high[i])
            # clamping: the integrator keeps its value while the output is limited and the step pushes out
            pushes_out = (v > high[i] and step > 0) or (v < low[i] and step < 0)
            du[i] = du[i] if pushes_out else v
            us[k, i] = limited
        ys[k] = KC * h[:2] - y0
        e_prev = e
        # the controller's state is the unlimited v unless clamped; the plant gets the limited command
        held = V0 + us[k]
        sol = solve_ivp(lambda _t, x, u=held: tank_rate(x, u), (0.0, dt), h, method="DOP853", rtol=1e-10, atol=1e-12)
        h = sol.y[:, -1]
    return ys, us


SPEC = textwrap.dedent(
    """\
    schema: 1
    name: tank
    plant:
      model:
        parameters:
          A1: 28 cm^2
          A2: 32 cm^2
          A3: 28 cm^2
          A4: 32 cm^2
          a1: 0.071 cm^2
          a2: 0.057 cm^2
          a3: 0.071 cm^2
          a4: 0.057 cm^2
          kc: 0.50 V/cm
          g: 981 cm/s^2
          k1: 3.33 cm^3/(V*s)
          k2: 3.35 cm^3/(V*s)
          gamma1: 0.70
          gamma2: 0.60
        states:
          h1: {unit: cm, guess: 12.4, limits: [0, 20]}
          h2: {unit: cm, guess: 12.7, limits: [0, 20]}
          h3: {unit: cm, guess: 1.8, limits: [0, 20]}
          h4: {unit: cm, guess: 1.4, limits: [0, 20]}
        inputs:
          v1: {unit: V, limits: [0, 10]}
          v2: {unit: V, limits: [0, 10]}
        outputs:
          y1: {expression: kc*h1, unit: V}
          y2: {expression: kc*h2, unit: V}
        equations:
          h1: "-a1/A1*sqrt(2*g*h1) + a3/A1*sqrt(2*g*h3) + gamma1*k1/A1*v1"
          h2: "-a2/A2*sqrt(2*g*h2) + a4/A2*sqrt(2*g*h4) + gamma2*k2/A2*v2"
          h3: "-a3/A3*sqrt(2*g*h3) + (1 - gamma2)*k2/A3*v2"
          h4: "-a4/A4*sqrt(2*g*h4) + (1 - gamma1)*k1/A4*v1"
        operating_point:
          inputs: {v1: 3.0 V, v2: 3.0 V}
    sample_time: 1 s
    controller:
      method: tustin
      loops:
        - {name: level1, output: y1, input: v1, structure: pi}
        - {name: level2, output: y2, input: v2, structure: pi}
    scenarios:
      - {name: step-y1, loop: level1, size: SIZE1}
      - {name: step-y2, loop: level2, size: SIZE2}
    horizon: 400 s
    requirements:
      - {type: stability, min_decay_rate: 0}
      - {type: ms, limit: 1.6}
      - {type: overshoot, limit: OVERSHOOT}
      - {type: settling_time, limit: 300 s}
      - {type: peak_control, limit: PEAK, inputs: [v1, v2]}
    objective: {type: iae}
    start: {rules: [pole-placement]}
    outputs: {export: []}
    """
)


def tank_text(size1: float = 1.0, size2: float = 1.0, *, overshoot: str = "10 %", peak: float = 3.0, gains=None):
    """The quadruple-tank spec with these step sizes and limits (and stored gains for check mode)."""
    text = SPEC.replace("SIZE1", repr(size1)).replace("SIZE2", repr(size2))
    text = text.replace("OVERSHOOT", overshoot).replace("PEAK", repr(peak))
    if gains is not None:
        for name, g in zip(("level1", "level2"), gains):
            old = f"{{name: {name}, output: y{name[-1]}, input: v{name[-1]}, structure: pi}}"
            text = text.replace(old, old[:-1] + f", gains: {{kp: {g.kp!r}, ki: {g.ki!r}}}}}")
    return text


def tank_spec(*args, **kwargs):
    """:func:`tank_text`, validated."""
    return parse_spec(tank_text(*args, **kwargs), source="tank.pidsynth.yaml")


#: one tank with a pump, y = h: its level drains to zero in finite time when the pump stops
ONE_TANK = textwrap.dedent(
    """\
    plant:
      model:
        parameters: {a: 0.2, b: 0.5}
        states: {h: {guess: 4, limits: [0, 100]}}
        inputs: {v: {limits: [0, 3]}}
        outputs: {y: {expression: h}}
        equations: {h: "-a*sqrt(h) + b*v"}
        operating_point: {inputs: {v: 0.8}}
        DELAYS
    sample_time: 0.2 s
    controller: {loops: [{name: level, output: y, input: v, structure: pi}]}
    scenarios:
      - {name: step, loop: level, size: SIZE}
      - {name: load, type: load_step, input: v, size: 0.2}
    horizon: 20 s
    requirements: [{type: overshoot, limit: 20 %}]
    verification: {oversample: 4}
    """
)


def one_tank_by_hand(r: float, d: float, gains: PIDGains, samples: int):
    """:data:`ONE_TANK` with 0.3 s input and 0.25 s output delay by solve_ivp: the level's deviation as a
    function of time, and the PI's commands per sample (0.2 s)."""
    a, b, dt, tau_in, tau_out, v0 = 0.2, 0.5, 0.2, 0.3, 0.25, 0.8
    h0 = (b * v0 / a) ** 2
    pieces: list = []  # (t0, t1, dense solution) of every piece of constant input

    def level(t: float) -> float:
        if t <= 0:
            return 0.0  # at rest in the equilibrium before the start
        for t0, t1, sol in pieces:
            if t0 <= t <= t1:
                return float(sol(t)[0]) - h0
        raise AssertionError(f"no piece covers t = {t}")

    commands, du, e_prev, h = [], 0.0, 0.0, h0
    for k in range(samples):
        e = r - level(k * dt - tau_out)
        step = gains.kp * (e - e_prev) + gains.ki * dt / 2 * (e + e_prev)
        du = min(max(du + step, 0.0 - v0), 3.0 - v0)  # the pump's range; not reached here
        e_prev = e
        commands.append(du)
        if k == samples - 1:
            break
        # within a sample the input changes once: 0.1 s in, the command of the sample before arrives
        for t0, t1 in ((k * dt, k * dt + tau_in - dt), (k * dt + tau_in - dt, (k + 1) * dt)):
            m = math.floor((t0 - tau_in) / dt + 1e-9)
            u = v0 + (commands[m] + d if m >= 0 else 0.0)
            sol = solve_ivp(
                lambda _t, x, u=u: [-a * math.sqrt(x[0]) + b * u],
                (t0, t1),
                [h],
                method="DOP853",
                rtol=1e-10,
                atol=1e-12,
                dense_output=True,
            )
            pieces.append((t0, t1, sol.sol))
            h = float(sol.y[0, -1])
    return level, commands


def nonlinear_of(spec, gains=PAPER_PI):
    """The nonlinear report of ``gains`` on ``spec`` (with its linear verdict and evaluation)."""
    problem = problem_from_spec(spec)
    model, point = model_operating_point(spec)
    verdict, evaluation = verify_single_model(problem, list(gains))
    return verify_nonlinear(problem, model, point, gains, verdict, evaluation)


# ------------------------------------------------------------------------------ the simulation
@pytest.mark.parametrize("sizes", [(1.0, 0.5), (3.0, -1.0)])
def test_closed_loop_matches_an_independent_integrator_at_the_samples(sizes):
    # (3, -1): pump 1 saturates at 10 V (3.0 x 3 = 9 V asked above 3 V) and clamping holds its integrator
    spec = tank_spec(*sizes)
    problem = problem_from_spec(spec)
    model, point = model_operating_point(spec)
    sims = simulate_nonlinear(problem, model, point, runtime_loops(problem, model, point, PAPER_PI))
    samples = 121
    fine = problem.verification.oversample
    # each scenario steps one loop; the hand-written loop runs the same experiment
    for k, name in enumerate(("step-y1", "step-y2")):
        one = tuple(s if j == k else 0.0 for j, s in enumerate(sizes))
        ys, us = closed_loop_by_hand(one, PAPER_PI, 1.0, samples)
        response = sims[name].response
        at_samples = slice(0, samples * fine, fine)
        np.testing.assert_allclose(response.y[:, at_samples].T, ys, rtol=0, atol=1e-8)  # V of level signal
        np.testing.assert_allclose(response.u[:, at_samples].T, us, rtol=0, atol=1e-8)  # V of pump command
    saturated = sims["step-y1"].limited
    if sizes[0] == 3.0:
        assert saturated and saturated[0].startswith("v1 at its upper limit 10 V")
    else:
        assert saturated == ()


def test_the_fine_grid_and_delays_match_an_independent_integrator():
    # one tank, a PI at 0.2 s, an input delay of 0.3 s and an output delay of 0.25 s (neither a multiple
    # of the sample time) and a load step: readings between samples and delayed inputs are exact
    delays = "input_delay: 0.3 s\n    output_delay: 0.25 s"
    spec = parse_spec(ONE_TANK.replace("DELAYS", delays).replace("SIZE", "1"))
    problem = problem_from_spec(spec)
    model, point = model_operating_point(spec)
    gains = (PIDGains(kp=1.2, ki=0.4),)
    sims = simulate_nonlinear(problem, model, point, runtime_loops(problem, model, point, gains))
    oversample = problem.verification.oversample
    for name, (r, d) in {"step": (1.0, 0.0), "load": (0.0, 0.2)}.items():
        level, commands = one_tank_by_hand(r, d, gains[0], samples=101)
        response = sims[name].response
        # every fine point reads the level 0.25 s earlier; the commands change at the samples
        np.testing.assert_allclose(response.y[0], [level(t - 0.25) for t in response.t], rtol=0, atol=1e-8)
        np.testing.assert_allclose(response.u[0, ::oversample], commands, rtol=0, atol=1e-8)


def test_small_steps_agree_with_the_linearization_to_first_order():
    gaps = []
    for size in (0.2, 0.1, 0.05):
        spec = tank_spec(size, size)
        problem = problem_from_spec(spec)
        model, point = model_operating_point(spec)
        sims = simulate_nonlinear(problem, model, point, runtime_loops(problem, model, point, PAPER_PI))
        linear = simulate_scenarios(problem, list(PAPER_PI), oversample=problem.verification.oversample)
        gaps.append(max(float(np.max(np.abs(sims[n].response.y - linear[n].y))) for n in sims))
    # the linearization's error is of second order in the step: halving the step quarters it
    ratios = [gaps[0] / gaps[1], gaps[1] / gaps[2]]
    assert ratios == [pytest.approx(4.0, rel=0.06), pytest.approx(4.0, rel=0.03)], ratios
    assert gaps[-1] < 1e-3 * 0.05  # and it is small: 0.1 % of the step


def test_a_big_step_that_saturates_a_pump_leaves_the_linear_range():
    # a 4 V step of the level signal (8 cm) asks pump 1 for 3 + 12 V at once: it saturates at 10 V
    report = nonlinear_of(tank_spec(4.0, 0.2, peak=20.0))
    big, small = report.scenario("step-y1"), report.scenario("step-y2")
    assert big.left_linear_range and big.limited[0].startswith("v1 at its upper limit 10 V (du = 7)")
    assert "the step left the linear range: v1 at its upper limit" in big.note
    assert big.deviation > LINEAR_RANGE
    assert not small.left_linear_range and small.note == "" and small.deviation < 0.01
    rows = {(r.name, r.loop, r.scenario): r for r in report.rows}
    overshoot, settling = rows[("overshoot", "level1", "step-y1")], rows[("settling_time", "level1", "step-y1")]
    for row in (overshoot, settling):
        assert row.measured is not None and row.linear > 0
        assert abs(row.measured - row.linear) > 0.2 * row.linear, (row.name, row.linear, row.measured)
    # the saturated pump cannot push as hard as the linear loop assumes: a smaller overshoot, a slower settling
    assert overshoot.measured < overshoot.linear and settling.measured > settling.linear
    peak = rows[("peak_control", "level1", "step-y1")]
    assert peak.linear == pytest.approx(4 * (3.0 + 0.1 / 2)) and peak.measured == pytest.approx(7.0)  # kp + ki T/2
    # frequency-domain rows are the linearization's alone
    assert rows[("ms", "level1", None)].met is None and rows[("ms", "level1", None)].detail == LINEAR_ONLY
    assert rows[("stability", None, None)].measured is None


def test_a_state_that_leaves_the_equations_domain_fails_its_scenario():
    # a step to a level below zero stops the pump (v = 0): the outflow a sqrt(h) empties the tank in finite
    # time, and the equations have no value below an empty tank
    # (it takes 2 sqrt(h0) / a = 20 s: the horizon is 40 s)
    spec = parse_spec(ONE_TANK.replace("DELAYS", "").replace("SIZE", "-5").replace("horizon: 20 s", "horizon: 40 s"))
    report = nonlinear_of(spec, (PIDGains(kp=1.2, ki=0.4),))
    drained = report.scenario("step")
    assert drained.left_linear_range and drained.failure is not None
    assert "domain" in drained.failure and "t = " in drained.failure
    assert drained.limited[0].startswith("v at its lower limit 0")
    rows = [r for r in report.rows if r.scenario == "step"]
    assert rows and all(r.met is False and math.isnan(r.measured) for r in rows)
    assert not report.met and report.scenario("load").failure is None


# ------------------------------------------------------------------------------ the verdict and the outputs
@pytest.fixture(scope="module")
def at_the_limit():
    """The synthesis of the tank spec: the linear optimum's overshoot of step-y2 sits at 9.8 % of 10 %."""
    return run_spec(tank_spec())


def test_the_verdict_needs_the_nonlinear_model_too(at_the_limit):
    result = at_the_limit
    assert result.verdict.met  # every hard requirement holds on the linearization
    report = result.nonlinear
    assert report is not None and not report.met
    failed = report.failed()
    assert [(r.name, r.scenario) for r in failed] == [("overshoot", "step-y2")]
    row = failed[0]
    assert row.linear <= 0.10 < row.measured  # linear 9.8 %, nonlinear about 10.2 %
    assert result.status is SynthesisStatus.NOT_MET and not result.met and exit_code(result) == 1
    # without the report the same result is met: the status alone changed
    assert with_nonlinear(replace(result, nonlinear=None, status=SynthesisStatus.MET), None).met
    data = json.loads(json.dumps(result_dict(result), allow_nan=False))
    assert data["status"] == "not_met" and data["met"] is False
    assert data["nonlinear"]["met"] is False and data["nonlinear"]["left_linear_range"] == []
    assert data["nonlinear"]["simulation_time_s"] > 0
    assert [s["name"] for s in data["nonlinear"]["scenarios"]] == ["step-y1", "step-y2"]
    assert data["nonlinear"]["loops"][0] == {
        "name": "level1",
        "input": "v1",
        "u_min": -3.0,
        "u_max": 7.0,
        "rate_limit": "inf",
        "anti_windup": "clamping",
    }
    assert data["nonlinear"]["operating_point"]["inputs"] == {"v1": 3.0, "v2": 3.0}
    rows = {(r["name"], r["loop"], r["scenario"]): r for r in data["requirements"]}
    overshoot = rows[("overshoot", "level2", "step-y2")]
    assert overshoot["met"] is True and overshoot["nonlinear"]["met"] is False
    assert overshoot["nonlinear"]["measured_display"] == pytest.approx(100 * row.measured)
    assert rows[("ms", "level1", None)]["nonlinear"] is None
    assert all(r["nonlinear"] is None for b in data["baselines"] for r in b["requirements"])
    text = summary_text(result)
    assert "status: not_met (NOT all requirements met)" in text
    assert "| nonlinear model):" in text and "| nonlinear: linear only" in text
    assert "nonlinear 10.2" in text and "FAIL" in text.split("step-y2")[1].splitlines()[0]


def test_the_cli_run_exits_1_when_only_the_nonlinear_model_fails(tmp_path):
    path = tmp_path / "tank.pidsynth.yaml"
    path.write_text(tank_text())
    result = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert result.exit_code == 1, result.stdout
    data = json.loads((tmp_path / "out" / "result.json").read_text())
    assert data["status"] == "not_met" and data["nonlinear"]["met"] is False


def test_the_report_overlays_the_nonlinear_response_and_notes_the_saturated_step():
    spec = tank_spec(2.5, 1.0, peak=8.0)  # the linear design may ask for 8 V above u0, the pump has 7
    result = run_spec(spec)
    report = result.nonlinear
    assert report is not None and report.scenario("step-y1").left_linear_range
    context = report_context(result)
    assert context["nonlinear"]["rows"][0] == {
        "applicable": False,
        "measured": "linear only",
        "met": None,
        "detail": LINEAR_ONLY,
    }
    notes = {f["title"].split(":")[0]: f["note"] for f in context["time_figures"]}
    assert notes["step-y1"].startswith("The step left the linear range: v1 at its upper limit 10 V")
    assert all(bool(notes[s.name]) == s.left_linear_range for s in report.scenarios)
    page = render_html(context)
    assert page.count('class="warning nonlinear-note"') == len(report.left_linear_range)
    assert "optimum (nonlinear)" in context["time_figures"][0]["svg"]
    assert "<th>nonlinear model</th>" in page and 'id="nonlinear"' in page


def test_a_plant_without_equations_has_no_nonlinear_check():
    spec = parse_spec(
        textwrap.dedent(
            """\
            plant: {expression: "1/(s+1)^2"}
            sample_time: 50 ms
            controller: {loops: [{output: 0, structure: pi}]}
            horizon: 10 s
            requirements: [{type: overshoot, limit: 10 %}, {type: ms, limit: 1.8}]
            start: {rules: [simc]}
            verification: {frequency_points: 300}
            """
        )
    )
    result = run_spec(spec)
    assert result.nonlinear is None and result.status is SynthesisStatus.MET and exit_code(result) == 0
    data = result_dict(result)
    assert data["nonlinear"] is None
    assert all(r["nonlinear"] is None for r in data["requirements"])
    assert "nonlinear" not in summary_text(result)
    assert report_context(result)["nonlinear"] is None
    assert all(f["note"] == "" for f in report_context(result)["time_figures"])


# ------------------------------------------------------------------------------ check mode and the plugin
def test_check_mode_verifies_stored_gains_on_both_models(at_the_limit):
    spec = tank_spec(gains=at_the_limit.gains)
    checked = check_design(spec)
    assert checked.verdict.met and checked.nonlinear is not None and not checked.met
    lines = [describe_finding(f) for f in findings(checked) if not f.met]
    assert len(lines) == 1 and fnmatch.fnmatch(
        lines[0], "level2: overshoot 10.2* % > limit 10 % (scenario step-y2) on the nonlinear model"
    ), lines
    with pytest.raises(AssertionError, match=r"1 of \d+ hard requirements not met.*\n.*on the nonlinear model"):
        assert_meets(checked)
    # the paper's own PI meets the time-domain limits on both models, with a wide margin
    paper = check_design(tank_spec(gains=PAPER_PI, overshoot="30 %", peak=4.0))
    assert paper.nonlinear is not None and paper.nonlinear.met


def test_the_plugin_fails_an_item_that_only_the_nonlinear_model_fails(pytester, at_the_limit):
    import pidsynth.pytest_plugin  # noqa: F401 -- loaded before pytester runs, as in test_pytest_plugin

    pytester.path.joinpath("tank.pidsynth.yaml").write_text(tank_text(gains=at_the_limit.gains))
    quiet = ("no:cacheprovider", "no:unraisableexception", "no:hypothesispytest", "no:benchmark")
    options = [a for p in quiet for a in ("-p", p)] + ["-W", "ignore::pytest.PytestAssertRewriteWarning"]
    result = pytester.runpytest(*PLUGIN, *options, "-v")
    result.stdout.fnmatch_lines(
        [
            "tank.pidsynth.yaml::level1::ms PASSED (margin *)*",
            "tank.pidsynth.yaml::level1::overshoot PASSED (margin * %, nonlinear * %)*",
            "tank.pidsynth.yaml::level2::overshoot FAILED*",
            "level2: overshoot 10.* % > limit 10 % (scenario step-y2) on the nonlinear model",
        ]
    )
    result.assert_outcomes(passed=10, failed=1)  # stability, 2 x (ms, overshoot, settling), 4 peak_control


def test_the_export_reference_is_the_runtime_step():
    # one definition of the step: the export's names are the runtime's objects, not copies
    from pidsynth.controller import runtime
    from pidsynth.export import reference

    for name in runtime.__all__:
        assert getattr(reference, name) is getattr(runtime, name), name
