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

import json
import math

import numpy as np
import pytest

from pidsynth.errors import SpecError
from pidsynth.pipeline import problem_from_spec
from pidsynth.spec import parse_spec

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
