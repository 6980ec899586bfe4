"""Robust (multi-model) synthesis: the spec section, model sampling, the NLP on several models, verification.

Independent references: the closed loop of a sampled FOPDT ``K e^{-Ls}/(Ts+1)``
with a Tustin PI is recomputed here in closed form with numpy (exact ZOH of a
first-order lag, ``G(z) = K (1-a) z^{-d} / (z - a)`` with ``a = e^{-dt/T}`` and
the delay ``L = d dt`` a whole number of samples), and its sensitivity peak
``max |1/(1 + C G)|`` on a dense grid up to Nyquist; stage models are compared
with :func:`pidsynth.plant.xytheta.xytheta_plant` built directly from
``XYThetaParameters``.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pidsynth.errors import SpecError
from pidsynth.pipeline import problem_from_spec
from pidsynth.spec import load_spec, parse_spec

FOPDT = """plant: {{fopdt: {{K: 1, T: 1 s, L: 0.3 s}}}}
sample_time: 0.1 s
controller: {{loops: [{{output: 0, structure: pi}}]}}
scenarios: [{{name: load, type: load_step, input: 0, size: 1}}]
horizon: 8 s
requirements: [{{type: ms, limit: 1.4}}]
start: {{rules: [amigo]}}
solver: {{frequency_points: 60}}
{robust}
"""
MS_LIMIT = 1.4


def _spec(robust: str):
    return parse_spec(FOPDT.format(robust=robust), source="robust.yaml")


# ---------------------------------------------------------------------- spec validation
@pytest.mark.parametrize(
    ("robust", "message"),
    [
        (
            "robust: {variations: {Kp: 20 %}}",
            r"robust\.variations\.Kp: unknown parameter 'Kp' of a fopdt plant; did you mean 'K'\?",
        ),
        ("robust: {variations: {K: 150 %}}", r"between 0 % and 100 %"),
        ("robust: {variations: {K: 0.2}}", r"expected a relative spread such as '20 %'"),
        ("robust: {variations: {L: {range: [0.4 s, 0.2 s]}}}", r"robust\.variations\.L\.range: .*low < high"),
        (
            "robust: {variations: {T: {range: [1 kg, 2 s]}}}",
            r"robust\.variations\.T\.range\[0\]: .*mass, expected a time",
        ),
        ("robust: {variations: {K: {range: [-1, 2]}}}", r"K of the nominal's sign"),
        ("robust: {variations: {K: {rnage: [1, 2]}}}", r"did you mean 'range'\?"),
        ("robust: {variations: {K: 20 %}, objective: best}", r"robust\.objective: expected one of 'worst' or 'mean'"),
        ("robust: {variations: {K: 20 %}, monte_carlo: {count: 0}}", r"robust\.monte_carlo\.count"),
        ("robust: {variations: {K: 20 %}, models: {corners: false}}", r"at least one model besides the nominal"),
        ("robust: {models: [{K: '+20 %'}], monte_carlo: {count: 3}}", r"Monte Carlo check samples the ranges"),
        ("robust: {models: [{LL: 0.5 s}]}", r"robust\.models\[0\]\.LL: unknown parameter 'LL'.*did you mean 'L'\?"),
        ("robust: {varations: {K: 20 %}}", r"unknown key 'varations'; did you mean 'variations'\?"),
    ],
)
def test_bad_robust_sections_are_refused_at_their_key(robust, message):
    with pytest.raises(SpecError, match=message) as info:
        _spec(robust)
    line = FOPDT.format(robust="ROBUST").splitlines().index("ROBUST") + 1
    assert info.value.file == "robust.yaml" and info.value.line == line


def test_robust_needs_a_plant_kind_with_named_parameters():
    text = FOPDT.format(robust="robust: {variations: {K: 20 %}}").replace(
        "{fopdt: {K: 1, T: 1 s, L: 0.3 s}}", "{expression: 'exp(-0.3*s)/(s+1)'}"
    )
    with pytest.raises(
        SpecError, match=r"robust variations need a plant of kind 'fopdt', 'transfer_matrix' or 'xytheta_stage'"
    ):
        parse_spec(text, source="robust.yaml")


# ---------------------------------------------------------------------- sampling
def _fopdt_values(plant) -> tuple[float, float, float]:
    """(K, T, L) of a built first-order plant: DC gain, -1/pole, input delay."""
    pole = float(np.real(plant.poles()[0]))
    return float(plant.dc_gain()[0, 0]), -1.0 / pole, float(plant.input_delay[0])


@pytest.mark.parametrize(
    ("variations", "corners"),
    [
        ("{K: 20 %}", 2),
        ("{K: 20 %, T: 10 %}", 4),
        ("{K: 20 %, T: 10 %, L: {range: [0.2 s, 0.4 s]}}", 8),
    ],
)
def test_corners_are_all_two_to_the_k_combinations(variations, corners):
    problem = problem_from_spec(_spec(f"robust: {{variations: {variations}}}"))
    assert len(problem.models) == corners + 1 and problem.model_labels[0] == "nominal"
    values = {_fopdt_values(m) for m in problem.models[1:]}
    assert len(values) == corners
    ranges = {"K": (0.8, 1.2), "T": (0.9, 1.1), "L": (0.2, 0.4)}
    for k, name in enumerate("KTL"):
        if name in variations:
            assert {round(v[k], 9) for v in values} == set(ranges[name])  # every corner sits on a bound


def test_random_models_are_seeded_reproducible_and_inside_the_ranges():
    text = "robust: {variations: {K: 50 %, L: {range: [0.2 s, 0.5 s]}}, models: {corners: false, random: 6, seed: 4}}"
    first = [_fopdt_values(m) for m in problem_from_spec(_spec(text)).models[1:]]
    again = [_fopdt_values(m) for m in problem_from_spec(_spec(text)).models[1:]]
    other = [_fopdt_values(m) for m in problem_from_spec(_spec(text.replace("seed: 4", "seed: 5"))).models[1:]]
    assert len(first) == 6 and first == again and first != other
    for K, T, L in first:
        assert 0.5 <= K <= 1.5 and pytest.approx(1.0) == T and 0.2 <= L <= 0.5


def test_monte_carlo_models_are_never_optimization_models():
    # the same seed for both: the Monte Carlo draws come from a separate random stream
    text = (
        "robust: {variations: {K: 50 %}, models: {corners: false, random: 5, seed: 3}, "
        "monte_carlo: {count: 12, seed: 3}}"
    )
    problem = problem_from_spec(_spec(text))
    optimized = {round(_fopdt_values(m)[0], 12) for m in problem.models}
    checked = [round(_fopdt_values(m)[0], 12) for m in problem.robust.monte_carlo]
    assert len(checked) == 12 and not optimized & set(checked)
    assert all(0.5 <= K <= 1.5 for K in checked)
    assert problem.robust.monte_carlo_labels[0] == "mc-1" and problem.robust.monte_carlo_seed == 3


def test_explicit_models_take_values_with_units_or_signed_percentages():
    problem = problem_from_spec(_spec("robust: {models: [{K: '+20 %', name: strong}, {L: 450 ms, T: '-10 %'}]}"))
    assert problem.model_labels == ("nominal", "strong", "L=0.45s,T-10%")
    assert _fopdt_values(problem.models[1]) == pytest.approx((1.2, 1.0, 0.3))
    assert _fopdt_values(problem.models[2]) == pytest.approx((1.0, 0.9, 0.45))


STAGE = """plant:
  xytheta_stage:
    parameters: {lever_x: 2 mm}
    lags: {amplifier: 0.1 ms, computation_delay: [0.1 ms, 0.1 ms, 0.2 ms]}
sample_time: 0.2 ms
horizon: 40 ms
robust:
  models:
    - {mass: "+20 %", stiffness: "-10 %", force_constant: "+5 %", computation_delay: "+10 %"}
    - {stiffness_theta: 40 N*m/rad}
"""


def test_stage_models_match_the_plant_built_from_the_changed_parameters():
    from pidsynth.plant.xytheta import XYThetaLags, XYThetaParameters, xytheta_plant

    problem = problem_from_spec(parse_spec(STAGE, source="stage.yaml"))
    base = XYThetaParameters().replace(lever_x=0.002)
    changed = base.replace(
        mass=base.mass * 1.2,
        stiffness_x=base.stiffness_x * 0.9,
        stiffness_y=base.stiffness_y * 0.9,
        stiffness_theta=base.stiffness_theta * 0.9,
        force_constant_x=base.force_constant_x * 1.05,
        force_constant_y=base.force_constant_y * 1.05,
        force_constant_theta=base.force_constant_theta * 1.05,
    )
    lags = XYThetaLags(amplifier_time_constant=1e-4, computation_delay=(1.1e-4, 1.1e-4, 2.2e-4))
    expected = xytheta_plant(changed, lags=lags)
    omega = np.array([10.0, 300.0, 2000.0])
    np.testing.assert_allclose(
        problem.models[1].frequency_response(omega), expected.frequency_response(omega), rtol=1e-9
    )
    np.testing.assert_allclose(problem.models[1].input_delay, (1.1e-4, 1.1e-4, 2.2e-4), rtol=1e-12)
    other = xytheta_plant(
        base.replace(stiffness_theta=40.0),
        lags=XYThetaLags(amplifier_time_constant=1e-4, computation_delay=(1e-4, 1e-4, 2e-4)),
    )
    np.testing.assert_allclose(problem.models[2].frequency_response(omega), other.frequency_response(omega), rtol=1e-9)


# ---------------------------------------------------------------------- independent closed loop
def _fopdt_ms(K: float, T: float, L: float, kp: float, ki: float, dt: float = 0.1) -> float:
    """Ms of a Tustin PI on the exact ZOH FOPDT (L a whole number of samples), or inf if unstable."""
    d = round(L / dt)
    assert abs(d * dt - L) < 1e-9
    a = math.exp(-dt / T)
    # stability: roots of (z - a)(z - 1) z^d + K(1-a) (c0 z + c1) with C(z) = (c0 z + c1)/(z - 1)
    c0, c1 = kp + ki * dt / 2, -kp + ki * dt / 2
    char = np.polymul(np.polymul([1, -a], [1, -1]), np.r_[1, np.zeros(d)])
    char = np.polyadd(char, K * (1 - a) * np.array([c0, c1]))
    if np.max(np.abs(np.roots(char))) >= 1:
        return math.inf
    w = np.linspace(1e-4, math.pi / dt, 200001)
    z = np.exp(1j * w * dt)
    G = K * (1 - a) / (z - a) * z ** (-d)
    C = (c0 * z + c1) / (z - 1)
    return float(np.max(np.abs(1 / (1 + C * G))))


@pytest.fixture(scope="module")
def designs():
    """Nominal-only, worst-case and mean designs for K within +-50 % (optimized on the two corners)."""
    from pidsynth.pipeline import run_spec

    monte_carlo = "monte_carlo: {count: 4, seed: 2}"
    return {
        "nominal": run_spec(_spec("")),
        "worst": run_spec(_spec(f"robust: {{variations: {{K: 50 %}}, objective: worst, {monte_carlo}}}")),
        "mean": run_spec(_spec("robust: {variations: {K: 50 %}, objective: mean}")),
    }


@pytest.mark.slow
def test_the_robust_pi_meets_ms_on_both_corners_and_the_nominal_one_does_not(designs):
    robust, nominal = designs["worst"], designs["nominal"]
    assert robust.met and robust.problem.model_labels == ("nominal", "K-50%", "K+50%")
    g = robust.gains[0]
    for K in (0.5, 1.0, 1.5):
        assert _fopdt_ms(K, 1.0, 0.3, g.kp, g.ki) <= MS_LIMIT * (1 + 1e-3)
    # the Ms constraint is active on the high-gain corner (the robust optimum pushes against it)
    assert _fopdt_ms(1.5, 1.0, 0.3, g.kp, g.ki) == pytest.approx(MS_LIMIT, rel=5e-3)
    n = nominal.gains[0]
    assert nominal.met and _fopdt_ms(1.0, 1.0, 0.3, n.kp, n.ki) == pytest.approx(MS_LIMIT, rel=5e-3)
    assert _fopdt_ms(1.5, 1.0, 0.3, n.kp, n.ki) > MS_LIMIT * 1.05  # nominal tuning breaks the corner
    # the verified robust table agrees: every model meets Ms, the worst is the K+50% corner
    ms_row = next(k for k, r in enumerate(robust.verdict.requirements) if r.name == "ms")
    assert robust.robust.worst_models[ms_row] == "K+50%"
    assert robust.verdict.requirements[ms_row].measured == pytest.approx(_fopdt_ms(1.5, 1.0, 0.3, g.kp, g.ki), rel=2e-3)


@pytest.mark.slow
def test_worst_and_mean_objectives_differ_in_the_expected_direction(designs):
    def objectives(result):
        return np.array([m.verdict.objective for m in result.robust.models])

    worst, mean = objectives(designs["worst"]), objectives(designs["mean"])
    assert designs["worst"].met and designs["mean"].met
    # each design is best in its own sense (up to solver tolerance); here the Ms constraint on the
    # K+50% corner holds both optima close to one curve, so the designs differ little
    assert worst.max() <= mean.max() * (1 + 1e-4)
    assert mean.mean() <= worst.mean() * (1 + 1e-4)
    assert designs["worst"].verdict.objective == pytest.approx(worst.max())
    assert designs["mean"].verdict.objective == pytest.approx(mean.mean())


@pytest.mark.slow
def test_monte_carlo_fraction_matches_an_independent_reevaluation(designs):
    from pidsynth.verification.robust import monte_carlo_check

    # the nominal design (Ms = 1.4 at K = 1), checked on K within +-50 %: the stronger plants fail
    problem = problem_from_spec(_spec("robust: {variations: {K: 50 %}, monte_carlo: {count: 8, seed: 7}}"))
    g = designs["nominal"].gains[0]
    mc = monte_carlo_check(problem, [g])
    gains = [_fopdt_values(m)[0] for m in problem.robust.monte_carlo]
    independent = [_fopdt_ms(K, 1.0, 0.3, g.kp, g.ki) <= MS_LIMIT for K in gains]
    assert mc.count == 8 and mc.seed == 7
    assert 0 < mc.met < mc.count
    assert mc.met == sum(independent) and mc.fraction_met == pytest.approx(sum(independent) / 8)
    failed = {label for label, ok in zip(problem.robust.monte_carlo_labels, independent) if not ok}
    assert set(mc.failed_models) == failed
    worst = next(w for w in mc.worst if w.name == "ms")
    k_worst = max(gains)
    assert worst.model == problem.robust.monte_carlo_labels[gains.index(k_worst)] and not worst.met
    assert worst.measured == pytest.approx(_fopdt_ms(k_worst, 1.0, 0.3, g.kp, g.ki), rel=2e-3)


@pytest.mark.slow
def test_result_json_summary_and_report_show_every_model(designs):
    from pidsynth.reports.html import report_context
    from pidsynth.results import result_dict, summary_text

    result = designs["worst"]
    data = result_dict(result)
    json.dumps(data, allow_nan=False)
    rb = data["robust"]
    assert rb["objective"] == "worst" and rb["met_on_all"] is True
    assert [m["label"] for m in rb["models"]] == ["nominal", "K-50%", "K+50%"]
    assert len(rb["worst_models"]) == len(data["requirements"])
    assert (
        rb["monte_carlo"]["count"] == 4 and rb["monte_carlo"]["fraction_met"] == result.robust.monte_carlo.fraction_met
    )
    assert "robust" not in result_dict(designs["nominal"])  # single-model results unchanged
    text = summary_text(result)
    assert "robust design (worst-case objective) on 3 models" in text and "Monte Carlo check on 4 models" in text
    context = report_context(result)
    assert [m["label"] for m in context["robust"]["models"]] == ["nominal", "K-50%", "K+50%"]
    from pidsynth.reports.html import render_html

    page = render_html(context)
    assert 'data-model="K+50%"' in page and "Monte Carlo check on 4 models" in page
    assert report_context(designs["nominal"])["robust"] is None


def test_combined_verdict_keeps_each_requirements_worst_model():
    from pidsynth.controller.gains import PIDGains
    from pidsynth.verification.robust import verify_models

    problem = problem_from_spec(_spec("robust: {variations: {K: 50 %}}"))
    gains = [PIDGains(kp=0.5, ki=0.6)]
    checked = verify_models(problem, gains)
    per_model = {m.label: m.verdict for m in checked.models}
    ms = {label: next(r for r in v.requirements if r.name == "ms").measured for label, v in per_model.items()}
    for label, K in (("nominal", 1.0), ("K-50%", 0.5), ("K+50%", 1.5)):
        assert ms[label] == pytest.approx(_fopdt_ms(K, 1.0, 0.3, 0.5, 0.6), rel=2e-3)
    row = next(r for r in checked.verdict.requirements if r.name == "ms")
    assert row.measured == max(ms.values()) and "worst model K+50%" in row.detail


# ---------------------------------------------------------------------- model parameters (plant kind model)
REPO = Path(__file__).resolve().parents[1]
TANK = (REPO / "examples" / "quadruple_tank_minimum_phase.pidsynth.yaml").read_text()  # pump voltages given
TANK_OUTPUTS = (REPO / "examples" / "quadruple_tank_nonminimum_phase.pidsynth.yaml").read_text()  # levels given
G_CM = 981.0  # cm/s^2, as in both files
# the minimum-phase file's parameters in cm, s and V
P_MINUS = {"a1": 0.071, "a2": 0.057, "a3": 0.071, "a4": 0.057, "k1": 3.33, "k2": 3.35, "gamma1": 0.70, "gamma2": 0.60}


def _tank(robust: str, text: str = TANK):
    return parse_spec(text + "\n" + robust, source="tank.yaml")


def tank_levels(p: dict[str, float], v: tuple[float, float]) -> np.ndarray:
    """The equilibrium levels h1..h4 (cm) of the quadruple tank for pump voltages v (V), in closed form."""
    g = G_CM
    h3 = ((1 - p["gamma2"]) * p["k2"] * v[1] / p["a3"]) ** 2 / (2 * g)
    h4 = ((1 - p["gamma1"]) * p["k1"] * v[0] / p["a4"]) ** 2 / (2 * g)
    h1 = ((p["gamma1"] * p["k1"] * v[0] + p["a3"] * math.sqrt(2 * g * h3)) / p["a1"]) ** 2 / (2 * g)
    h2 = ((p["gamma2"] * p["k2"] * v[1] + p["a4"] * math.sqrt(2 * g * h4)) / p["a2"]) ** 2 / (2 * g)
    return np.array([h1, h2, h3, h4])


def _trims(spec):
    """(sample, operating point) of every optimization model besides the nominal, through the robust spec path."""
    from pidsynth.spec.model import model_operating_point
    from pidsynth.spec.robust import model_spec, sample_models

    out = []
    for sample in sample_models(spec)[0]:
        found = model_operating_point(model_spec(spec, sample))
        assert found is not None
        out.append((sample, found[1]))
    return out


def test_model_parameter_corners_are_trimmed_at_the_closed_form_equilibrium():
    # relative and absolute spreads, with units and (gamma2, dimensionless) without
    spec = _tank(
        "robust:\n  variations:\n    a1: 10 %\n    a3: {range: [0.06 cm^2, 0.08 cm^2]}\n    k1: 5 %\n"
        "    gamma2: {range: [0.55, 0.65]}\n"
    )
    trims = _trims(spec)
    ranges = {"a1": (0.071 * 0.9, 0.071 * 1.1), "a3": (0.06, 0.08), "k1": (3.33 * 0.95, 3.33 * 1.05)}
    ranges["gamma2"] = (0.55, 0.65)
    corners = list(itertools.product(*ranges.values()))  # the corners in the order the variations are written
    assert len(trims) == 16 == len(corners)
    for (sample, point), corner in zip(trims, corners):
        values = {**P_MINUS, **dict(zip(ranges, corner))}
        # the pump voltages of the operating point stay; the levels move to the new equilibrium
        assert point.inputs == (3.0, 3.0)
        np.testing.assert_allclose(point.states, tank_levels(values, (3.0, 3.0)), rtol=1e-10, err_msg=sample.label)
        np.testing.assert_allclose(point.outputs, 0.5 * tank_levels(values, (3.0, 3.0))[:2], rtol=1e-10)
    assert trims[0][0].label == "a1-10%,a3=0.06cm^2,k1-5%,gamma2=0.55"


def test_model_parameter_models_are_linearized_at_their_own_equilibrium():
    """The DC gain of each model is dy/dv of the closed-form equilibrium at its parameters (central differences)."""
    problem = problem_from_spec(
        _tank("robust:\n  variations: {a1: 10 %, k2: {range: [3.0 cm^3/(V*s), 3.6 cm^3/(V*s)]}}")
    )
    assert problem.model_labels[1:] == (
        "a1-10%,k2=3cm^3/(V*s)",
        "a1-10%,k2=3.6cm^3/(V*s)",
        "a1+10%,k2=3cm^3/(V*s)",
        "a1+10%,k2=3.6cm^3/(V*s)",
    )
    corners = itertools.product((0.071 * 0.9, 0.071 * 1.1), (3.0, 3.6))
    for plant, (a1, k2) in zip(problem.models[1:], corners):
        values = {**P_MINUS, "a1": a1, "k2": k2}
        step = 1e-4
        gain = np.zeros((2, 2))
        for j in range(2):
            up, down = [3.0, 3.0], [3.0, 3.0]
            up[j] += step
            down[j] -= step
            dh = tank_levels(values, (up[0], up[1])) - tank_levels(values, (down[0], down[1]))
            gain[:, j] = 0.5 * dh[:2] / (2 * step)  # y = kc h, kc = 0.5 V/cm
        np.testing.assert_allclose(plant.dc_gain(), gain, rtol=1e-7)
    # the nominal is the spec's own plant
    np.testing.assert_allclose(problem.models[0].dc_gain(), problem.plant.dc_gain(), rtol=0)


def test_an_operating_point_given_by_outputs_keeps_the_levels_and_moves_the_inputs():
    """P+ gives the levels h1, h2; the pump voltages solve a linear system in k1 v1 and k2 v2 (closed form)."""
    trims = _trims(_tank("robust:\n  variations: {k1: 10 %, a4: 5 %}", TANK_OUTPUTS))
    p = {"a1": 0.071, "a2": 0.057, "a3": 0.071, "a4": 0.057, "k1": 3.14, "k2": 3.29, "gamma1": 0.43, "gamma2": 0.34}
    h1, h2 = 12.6, 13.0
    for (sample, point), (k1, a4) in zip(trims, itertools.product((0.9, 1.1), (0.95, 1.05))):
        values = {**p, "k1": p["k1"] * k1, "a4": p["a4"] * a4}
        # a1 sqrt(2 g h1) = gamma1 k1 v1 + (1 - gamma2) k2 v2, a2 sqrt(2 g h2) = gamma2 k2 v2 + (1 - gamma1) k1 v1
        flows = np.linalg.solve(
            [[values["gamma1"], 1 - values["gamma2"]], [1 - values["gamma1"], values["gamma2"]]],
            [values["a1"] * math.sqrt(2 * G_CM * h1), values["a2"] * math.sqrt(2 * G_CM * h2)],
        )
        v = (flows[0] / values["k1"], flows[1] / values["k2"])
        np.testing.assert_allclose(point.outputs, (6.3, 6.5), rtol=1e-10, err_msg=sample.label)
        np.testing.assert_allclose(point.inputs, v, rtol=1e-10, err_msg=sample.label)
        np.testing.assert_allclose(point.states, tank_levels(values, v), rtol=1e-9, err_msg=sample.label)


def test_listed_models_and_monte_carlo_draws_vary_model_parameters():
    spec = _tank(
        "robust:\n  models:\n    - {name: fouled, a1: 0.06 cm^2}\n    - {k1: '+5 %', gamma1: 0.72}\n"
        "    - {A1: 2.9e-3 m^2}\n"
    )
    trims = _trims(spec)
    assert [s.label for s, _ in trims] == ["fouled", "k1+5%,gamma1=0.72", "A1=29cm^2"]
    np.testing.assert_allclose(trims[0][1].states, tank_levels({**P_MINUS, "a1": 0.06}, (3, 3)), rtol=1e-10)
    expected = tank_levels({**P_MINUS, "k1": 3.33 * 1.05, "gamma1": 0.72}, (3, 3))
    np.testing.assert_allclose(trims[1][1].states, expected, rtol=1e-10)
    np.testing.assert_allclose(trims[2][1].states, tank_levels(P_MINUS, (3, 3)), rtol=1e-10)  # A1: no effect at rest
    # the copy of the spec writes a value in the unit of the file (SI in m^2 given, cm^2 written)
    number, unit = model_parameters(spec, trims[2][0])["A1"].split(" ")
    assert unit == "cm^2" and float(number) == pytest.approx(29.0, rel=1e-15)
    problem = problem_from_spec(_tank("robust:\n  variations: {a2: 10 %}\n  monte_carlo: {count: 3, seed: 2}"))
    assert len(problem.robust.monte_carlo) == 3 and problem.robust.monte_carlo_labels == ("mc-1", "mc-2", "mc-3")
    gains = {round(float(m.dc_gain()[1, 1]), 12) for m in problem.robust.monte_carlo}
    assert len(gains) == 3  # three different outlet areas, each re-trimmed


def model_parameters(spec, sample) -> dict:
    """The parameters as the copy of the spec writes them."""
    from pidsynth.spec.robust import model_spec

    return dict(model_spec(spec, sample).plant.model.parameters)


def test_the_robust_tank_example_builds_five_models():
    spec = load_spec(REPO / "examples" / "quadruple_tank_robust.pidsynth.yaml")
    problem = problem_from_spec(spec)
    assert problem.model_labels == ("nominal", "a1-10%,k1-10%", "a1-10%,k1+10%", "a1+10%,k1-10%", "a1+10%,k1+10%")
    assert len(problem.robust.monte_carlo) == 20
    trims = _trims(spec)
    for (sample, point), (a1, k1) in zip(trims, itertools.product((0.9, 1.1), (0.9, 1.1))):
        values = {**P_MINUS, "a1": 0.071 * a1, "k1": 3.33 * k1}
        np.testing.assert_allclose(point.states, tank_levels(values, (3, 3)), rtol=1e-10, err_msg=sample.label)


@pytest.mark.parametrize(
    ("robust", "message"),
    [
        (
            "robust: {variations: {A11: 10 %}}",
            r"robust\.variations\.A11: unknown parameter 'A11' of a model plant; did you mean 'A1'\?",
        ),
        (
            "robust: {variations: {A1: {range: [25, 31]}}}",
            r"robust\.variations\.A1\.range\[0\]: 'A1' is in cm\^2: give the value with a unit, e\.g\. '25 cm\^2'",
        ),
        (
            "robust: {variations: {A1: {range: [25 cm^2, 31]}}}",
            r"robust\.variations\.A1\.range\[1\]: 'A1' is in cm\^2: give the value with a unit",
        ),
        (
            "robust: {variations: {A1: {range: [25 cm, 31 cm]}}}",
            r"robust\.variations\.A1\.range\[0\]: the unit 'cm' \(m\) does not match the parameter 'A1', "
            r"cm\^2 \(m\^2\)",
        ),
        (
            "robust: {variations: {gamma1: {range: [0.6 V, 0.8 V]}}}",
            r"robust\.variations\.gamma1\.range\[0\]: the unit 'V' .* does not match the parameter 'gamma1', a number",
        ),
        ("robust: {variations: {A1: {range: [25 furlong, 31 cm^2]}}}", r"range\[0\]: unknown unit 'furlong'"),
        ("robust: {variations: {A1: {range: [31 cm^2, 25 cm^2]}}}", r"low < high, found \[31, 25\] cm\^2"),
        ("robust: {variations: {A1: {range: [true, 31 cm^2]}}}", r"range\[0\]: expected a value such as '28 cm\^2'"),
        ("robust: {variations: {A1: 0.1}}", r"robust\.variations\.A1: expected a relative spread such as '20 %'"),
        (
            "robust: {models: [{k3: 3 cm^3/(V*s)}]}",
            r"robust\.models\[0\]\.k3: unknown parameter 'k3' of a model plant; the parameters are A1, A2, .*gamma2$",
        ),
        ("robust: {models: [{k1: 3}]}", r"robust\.models\[0\]\.k1: 'k1' is in cm\^3/\(V\*s\): give the value"),
        ("robust: {models: [{g: '-100 %'}]}", r"robust\.models\[0\]\.g: expected a change above -100 %"),
    ],
)
def test_bad_model_parameter_variations_are_refused_at_their_key(robust, message):
    with pytest.raises(SpecError, match=message) as info:
        _tank(robust)
    assert info.value.file == "tank.yaml" and info.value.line == TANK.count("\n") + 2


def test_a_relative_spread_of_a_parameter_at_zero_is_refused():
    text = TANK.replace("      gamma2: 0.60\n", "      gamma2: 0.60\n      offset: 0 cm\n")
    with pytest.raises(SpecError, match=r"robust\.variations\.offset: 'offset' is 0 in the model, .*give a range"):
        _tank("robust: {variations: {offset: 10 %}}", text)
    _tank("robust: {variations: {offset: {range: [-1 mm, 1 mm]}}}", text)  # a range is fine, of either sign


@pytest.mark.parametrize(
    ("text", "robust", "message"),
    [
        # the corner a1 = 0.02 cm^2 would need h1 = 154 cm, above the states' limit of 20 cm
        (
            TANK,
            "robust: {variations: {a1: {range: [0.02 cm^2, 0.071 cm^2]}, k2: 5 %}}",
            r"robust\.variations: the corner model a1=0\.02cm\^2,k2-5%: no equilibrium found: .*"
            r"\(at plant\.model\.operating_point\); these parameter values move the equilibrium",
        ),
        # levels given: at k1 = 0.9 cm^3/(V s) pump 1 would need 10.7 V, above its 10 V
        (
            TANK_OUTPUTS,
            "robust: {variations: {k1: {range: [0.9 cm^3/(V*s), 3.14 cm^3/(V*s)]}}}",
            r"robust\.variations: the corner model k1=0\.9cm\^3/\(V\*s\): the operating point needs input "
            r"v1 = 10\.\d+ V, outside its limits \[0, 10\] V",
        ),
        (
            TANK,
            "robust: {models: [{a1: 0.071 cm^2}, {name: tiny-hole, a1: 0.01 cm^2}]}",
            r"robust\.models\[1\]: the listed model tiny-hole: no equilibrium found",
        ),
        (
            TANK,
            "robust: {variations: {a1: {range: [0.01 cm^2, 0.071 cm^2]}}, models: {corners: false, random: 40}}",
            r"robust\.models\.random: the random model random-\d+: no equilibrium found",
        ),
    ],
)
def test_a_model_without_an_equilibrium_names_its_corner(text, robust, message):
    spec = _tank(robust, text)  # the ranges themselves are valid: the trim fails when the models are built
    with pytest.raises(SpecError, match=message) as info:
        problem_from_spec(spec)
    assert info.value.file == "tank.yaml" and info.value.line == text.count("\n") + 2
