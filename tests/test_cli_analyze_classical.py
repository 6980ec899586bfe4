"""``pidsynth analyze --routh/--jury/--root-locus/--w-plane``: the classical toolbox, by the commands a user types.

Reference values are computed here independently of the package (closed forms, ``numpy.roots``):

* the discrete-control textbook chapter's example 4.6.1, ``1 + K (z+1)/(z-1)^2``: ``K = -(z-1)^2/(z+1)``
  gives ``dK/dz ∝ -(z - 1)(z + 3)``, so breakaway at ``z = 1`` (K = 0) and break-in at ``z = -3``
  (K = 16/2 = 8; the text prints ``z = -1``, a slip); the closed-loop roots have product ``1 + K > 1``, so no
  ``K > 0`` is stable;
* example 4.6.2, ``1 + K z/((z-1)(z-0.368))``: ``F(-1) = 2.736 - K``, critical gain 2.736 at ``z = -1``
  (``k = K/0.316 = 8.66``), breakaway points ``±sqrt(0.368)``;
* example 4.7.1, ``2/(s+1)`` with ZOH at T = 0.1 s: ``G(z) = 2 (1 - e^{-T})/(z - e^{-T})`` and
  ``G(w) = 2 (1 - (T/2) w)/(1 + (T/2) coth(T/2) w)`` (the text's ``1.9989 (1 - 0.05w)/(1 + w)`` is rounded);
* problem 5 (a)-(d): the roots of the printed polynomials by ``numpy.roots``;
* problem 6, ``K z (1 - p)/((z - 1)(z - p))`` with ``p = e^{-aT}``, a = 0.1, T = 0.01: ``F(1) = K (1 - p)``,
  ``F(-1) = 2 (1 + p) - K (1 - p)``, so ``0 < K < 2 (1 + p)/(1 - p)``;
* ``K/(s(s+1)(s+2))``: the cubic ``s^3 + a2 s^2 + a1 s + a0`` is Hurwitz iff all ``a > 0`` and
  ``a2 a1 > a0``, so ``0 < K < 6``;
* the X–Y–θ stage: each axis ``M x'' + 2 b x' + 2 k x = f`` has the polynomial ``s^2 + (2b/M) s + 2k/M``,
  each amplifier lag ``s + 1/τ``.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pidsynth.cli import app
from pidsynth.plant.xytheta import XYThetaParameters

runner = CliRunner()
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def invoke(*args: str):
    return runner.invoke(app, ["analyze", *args])


def analyze_json(*args: str) -> dict:
    result = invoke(*args, "--json")
    assert result.exit_code == 0, (result.stdout, result.stderr)
    return json.loads(result.stdout, parse_constant=lambda name: pytest.fail(f"non-standard JSON constant {name}"))


def max_modulus(poly) -> float:
    return float(np.max(np.abs(np.roots(poly))))


def max_real(poly) -> float:
    return float(np.max(np.roots(poly).real))


# ---------------------------------------------------------------------- example 4.6.1
def test_461_breakaway_points_are_1_and_minus_3_and_no_gain_is_stable():
    data = analyze_json("K*(z+1)/(z-1)^2", "--root-locus")["root_locus"]
    assert data["plane"] == "z"
    points = sorted((b["point"], b["gain"]) for b in data["breakaway_points"])
    # roots of -(z - 1)(z + 3); K = -(z-1)^2/(z+1) there
    expected = sorted((z, -((z - 1) ** 2) / (z + 1)) for z in (1.0, -3.0))
    np.testing.assert_allclose(points, expected, atol=1e-9)
    assert data["stable_gains"] == [] and data["boundary_crossings"] == []
    for k in np.logspace(-4, 4, 81):  # the roots of z^2 + (K - 2) z + (1 + K) multiply to 1 + K > 1
        assert max_modulus([1.0, k - 2.0, 1.0 + k]) > 1.0
    assert data["asymptote_angles_deg"] == [180.0]
    assert data["centroid"] == pytest.approx((1 + 1 - (-1)) / 1, abs=1e-12)


def test_461_text_output_and_the_zoh_double_integrator():
    result = invoke("K*(z+1)/(z-1)^2", "--root-locus")
    assert result.exit_code == 0, result.stderr
    assert "breakaway / break-in points on the real axis: -3 (K = 8), 1 (K = 0)" in result.stdout
    assert "no K > 0 makes the closed loop stable" in result.stdout
    # 1/s^2 sampled by ZOH at T = 1: G(z) = T^2 (z + 1)/(2 (z - 1)^2), so the locus gain is k = 2 K
    data = analyze_json("1/s^2", "--sample-time", "1", "--root-locus")["root_locus"]
    np.testing.assert_allclose(np.asarray(data["num"]) / data["num"][0], [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(data["num"][0], 0.5, rtol=1e-12)
    np.testing.assert_allclose(data["den"], [1.0, -2.0, 1.0], atol=1e-12)
    (break_in,) = [b for b in data["breakaway_points"] if b["point"] < 0]
    assert break_in["point"] == pytest.approx(-3.0, abs=1e-9) and break_in["gain"] == pytest.approx(16.0, rel=1e-9)
    assert data["stable_gains"] == [] and data["boundary_crossings"] == []


# ---------------------------------------------------------------------- example 4.6.2
def test_462_critical_gain_at_minus_one():
    data = analyze_json("K*z/((z-1)*(z-0.368))", "--root-locus", "--jury")
    critical = (1 + 1) * (1 + 0.368)  # -den(-1)/num(-1)
    locus = data["root_locus"]
    (crossing,) = locus["boundary_crossings"]
    assert crossing["point"] == pytest.approx([-1.0, 0.0], abs=1e-9)
    assert crossing["gain"] == pytest.approx(critical, rel=1e-12) == pytest.approx(2.736, abs=1e-12)
    assert locus["stable_gains"] == [{"low": 0.0, "high": pytest.approx(critical, rel=1e-12)}]
    assert critical / 0.316 == pytest.approx(8.658, abs=5e-4)  # the text's k < 8.65 with K = 0.316 k
    np.testing.assert_allclose(sorted(b["point"] for b in locus["breakaway_points"]), [-(0.368**0.5), 0.368**0.5])
    jury = data["jury"]
    assert jury["stable_gains"] == [{"low": 0.0, "high": pytest.approx(critical, rel=1e-12)}]
    assert jury["stable_range"] == "0 < K < 2.736"
    for k, stable in ((0.01, True), (2.73, True), (2.74, False), (-0.01, False)):
        assert (max_modulus([1.0, k - 1.368, 0.368]) < 1.0) is stable


def test_462_jury_of_the_polynomial_and_the_plot(tmp_path):
    result = invoke("(z-1)*(z-0.368) + K*z", "--jury")
    assert result.exit_code == 0, result.stderr
    assert "Schur (every root inside the unit circle) for: 0 < K < 2.736" in result.stdout
    for name, magic in (("locus.svg", b"<svg"), ("locus.png", b"\x89PNG")):
        path = tmp_path / name
        plotted = invoke("K*z/((z-1)*(z-0.368))", "--root-locus", "--plot", str(path))
        assert plotted.exit_code == 0, plotted.stderr
        assert magic in path.read_bytes()[:400]
        assert f"plot: {path}" in plotted.stdout
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left


# ---------------------------------------------------------------------- example 4.7.1
def test_471_w_plane_of_the_sampled_speed_loop():
    data = analyze_json("2/(s+1)", "--sample-time", "0.1", "--w-plane")["w_plane"]
    T = 0.1
    a = math.exp(-T)
    assert data["g_z"]["num"] == pytest.approx([2 * (1 - a)], rel=1e-12)
    assert data["g_z"]["den"] == pytest.approx([1.0, -a], rel=1e-12)
    assert 2 * (1 - a) == pytest.approx(0.1903, abs=5e-5) and a == pytest.approx(0.9048, abs=5e-5)
    g_w = data["g_w"]
    assert g_w["gain"] == pytest.approx(2.0, rel=1e-12) and g_w["integrators"] == 0
    assert g_w["numerator_ascending"] == pytest.approx([1.0, -T / 2], rel=1e-12)
    pole = (T / 2) * (1 + a) / (1 - a)  # (T/2) coth(T/2)
    assert g_w["denominator_ascending"] == pytest.approx([1.0, pole], rel=1e-12)
    assert pole == pytest.approx(1.0008, abs=5e-5)
    for row in data["bode"]:  # |G(j nu)| is |G(e^{j omega T})| exactly, nu = (2/T) tan(omega T/2)
        omega = row["omega_rad_s"]
        z = np.exp(1j * omega * T)
        direct = 2 * (1 - a) / (z - a)
        assert row["nu"] == pytest.approx(2 / T * math.tan(omega * T / 2), rel=1e-12)
        assert row["magnitude"] == pytest.approx(abs(direct), rel=1e-10)
        assert row["phase_deg"] == pytest.approx(math.degrees(np.angle(direct)), abs=1e-8)
        assert omega < math.pi / T
    text = invoke("2/(s+1)", "--sample-time", "0.1", "--w-plane").stdout
    assert "G(z) = 0.190325 / (z - 0.904837)" in text
    assert "G(w) = 2 (1 - 0.05 w) / (1 + 1.00083 w)" in text


def test_w_plane_at_given_frequencies():
    data = analyze_json("2/(s+1)", "--sample-time", "100 ms", "--w-plane", "--frequency", "1", "--frequency", "0.5 Hz")
    assert [r["omega_rad_s"] for r in data["w_plane"]["bode"]] == pytest.approx([1.0, math.pi])


# ---------------------------------------------------------------------- problem 5
PROBLEM_5 = [
    ("a", "z^3 + 0.8z^2 + 0.17z + 0.01", [1, 0.8, 0.17, 0.01]),
    ("b", "z^4 + 1.4z^3 + 0.65z^2 + 0.112z + 0.006", [1, 1.4, 0.65, 0.112, 0.006]),
    ("c", "z^5 + 2.39z^4 + 2.036z^3 + 0.7555z^2 + 0.1169z + 0.0059", [1, 2.39, 2.036, 0.7555, 0.1169, 0.0059]),
    ("d", "z^5 + 11.4z^4 + 14.65z^3 + 6.6120z^2 + 1.126z + 0.06", [1, 11.4, 14.65, 6.612, 1.126, 0.06]),
]


@pytest.mark.parametrize(("part", "expression", "coefficients"), PROBLEM_5, ids=[p[0] for p in PROBLEM_5])
def test_problem_5_jury_verdicts_agree_with_the_roots(part, expression, coefficients):
    stable = max_modulus(coefficients) < 1.0
    for target in (expression, "[" + ", ".join(str(c) for c in coefficients) + "]"):
        jury = analyze_json(target, "--jury")["jury"]
        assert jury["coefficients"] == pytest.approx(coefficients, rel=1e-15)
        assert jury["stable"] is stable
        assert len(jury["conditions"]) == len(coefficients)  # n + 1 conditions
    text = invoke(expression, "--jury").stdout
    assert ("stable: all" in text) is stable and ("UNSTABLE" in text) is not stable


def test_problem_5_root_facts():
    np.testing.assert_allclose(np.sort(np.roots(PROBLEM_5[0][2]).real), [-0.5, -0.2, -0.1], atol=1e-9)
    np.testing.assert_allclose(np.sort(np.roots(PROBLEM_5[1][2]).real), [-0.6, -0.5, -0.2, -0.1], atol=1e-7)
    assert max_modulus(PROBLEM_5[2][2]) == pytest.approx(0.990, abs=5e-4)  # stable, barely
    assert min(np.roots(PROBLEM_5[3][2]).real) == pytest.approx(-10.0, abs=1e-6)
    failed = analyze_json(PROBLEM_5[3][1], "--jury")["jury"]["failed"]
    assert failed == ["(-1)^5 F(-1) > 0", "|d_0| > |d_2|"]


# ---------------------------------------------------------------------- problem 6
def test_problem_6_stable_range_of_k():
    p = math.exp(-0.1 * 0.01)
    critical = 2 * (1 + p) / (1 - p)
    target = "K*z*(1-exp(-0.001))/((z-1)*(z-exp(-0.001)))"
    data = analyze_json(target, "--jury", "--root-locus")
    assert data["jury"]["stable_gains"] == [{"low": 0.0, "high": pytest.approx(critical, rel=1e-12)}]
    assert critical == pytest.approx(2 / math.tanh(0.0005), rel=1e-12) == pytest.approx(4000.0003, abs=1e-4)
    (crossing,) = data["root_locus"]["boundary_crossings"]
    assert crossing["point"] == pytest.approx([-1.0, 0.0], abs=1e-9)
    assert crossing["gain"] == pytest.approx(critical, rel=1e-9)
    for k, stable in ((1.0, True), (critical * 0.999, True), (critical * 1.001, False), (-1.0, False)):
        assert (max_modulus([1.0, k * (1 - p) - 1 - p, p]) < 1.0) is stable


# ---------------------------------------------------------------------- Routh with a symbolic gain
@pytest.mark.parametrize("target", ["K/(s*(s+1)*(s+2))", "s^3+3*s^2+2*s+K", "[1, 3, 2, K]"])
def test_routh_range_of_k_for_the_third_order_loop(target):
    data = analyze_json(target, "--routh")["routh"]
    a3, a2, a1 = 1.0, 3.0, 2.0  # s^3 + a2 s^2 + a1 s + K: Hurwitz iff K > 0 and a2 a1 > a3 K
    assert data["stable_gains"] == [{"low": 0.0, "high": pytest.approx(a2 * a1 / a3, rel=1e-15)}]
    assert data["first_column"] == ["1", "3", "(6 - K)/3", "K"]
    for k, stable in ((5.9, True), (6.1, False), (0.01, True), (-0.01, False)):
        assert (max_real([1, 3, 2, k]) < 0) is stable
    assert "Hurwitz (every root in the left half-plane) for: 0 < K < 6" in invoke(target, "--routh").stdout


def test_routh_of_a_plant_with_a_controller():
    # 1/(s(s+1)(s+2)) with kp = 7 > 6: s^3 + 3 s^2 + 2 s + 7 has two right-half-plane roots
    data = analyze_json("1/(s*(s+1)*(s+2))", "--controller", "p:kp=7", "--routh")["routh"]
    assert data["coefficients"] == [1.0, 3.0, 2.0, 7.0]
    assert data["right_half_plane_roots"] == int(np.sum(np.roots([1, 3, 2, 7]).real > 0)) == 2
    assert data["stable"] is False
    stable = analyze_json("1/(s*(s+1)*(s+2))", "--controller", "p:kp=5", "--routh")["routh"]
    assert stable["stable"] is True and max_real([1, 3, 2, 5]) < 0


def test_routh_of_the_stage_axes_proves_open_loop_stability():
    data = analyze_json(str(EXAMPLES / "stage.pidsynth.yaml"), "--routh")["routh"]
    p = XYThetaParameters()  # the spec changes only the lever arms, which A does not contain
    axes = [
        [1.0, 2 * p.damping_x / p.mass, 2 * p.stiffness_x / p.mass],
        [1.0, 2 * p.damping_y / p.mass, 2 * p.stiffness_y / p.mass],
        [1.0, p.damping_theta / p.inertia, p.stiffness_theta / p.inertia],
    ]
    factors = data["open_loop_factors"]
    quadratics = [f["coefficients"] for f in factors if len(f["coefficients"]) == 3]
    assert len(quadratics) == 3
    for found, expected in zip(quadratics, axes):
        np.testing.assert_allclose(found, expected, rtol=1e-12)
    lags = [f["coefficients"] for f in factors if len(f["coefficients"]) == 2]
    np.testing.assert_allclose(lags, [[1.0, 1 / 0.1e-3]] * 3, rtol=1e-9)  # the 0.1 ms amplifiers
    assert all(f["positive_coefficients"] and f["stable"] for f in factors) and data["stable"] is True
    assert data["states"] == sum(len(f["states"]) for f in factors)
    assert all(max_real(c) < 0 for c in axes)


# ---------------------------------------------------------------------- JSON and combinations
def test_json_is_one_strict_object_with_every_section():
    data = analyze_json("2/(s+1)", "--sample-time", "0.1", "--routh", "--jury", "--root-locus", "--w-plane")
    assert set(data) == {"target", "routh", "jury", "root_locus", "w_plane"}
    assert data["routh"]["coefficients"] == [1.0, 3.0]  # the continuous loop s + 1 + 2
    assert data["root_locus"]["plane"] == "z"  # with a sample time the locus is of the sampled loop
    assert data["jury"]["stable"] is (max_modulus(data["jury"]["coefficients"]) < 1)


def test_a_single_loop_spec_uses_its_plant_gains_and_sample_time():
    spec = EXAMPLES / "textbook_5_3_1_zn_step_pid.pidsynth.yaml"
    data = analyze_json(str(spec), "--jury")["jury"]
    direct = analyze_json(
        "2*exp(-0.2*s)/(s+1)", "--controller", "pid:kp=3,ki=7.5,kd=0.3,n=10", "--sample-time", "10 ms", "--jury"
    )["jury"]
    assert data["coefficients"] == pytest.approx(direct["coefficients"], rel=1e-12, abs=1e-15)
    # the 20-sample dead time makes a degree-24 polynomial: Jury's rows are rescaled, the verdict is the roots'
    assert data["stable"] is (max_modulus(data["coefficients"]) < 1) is True


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (("s^3+3*s^2+2*s", "--root-locus"), r"--root-locus: the root locus needs the gain K"),
        (("[1, 3, 2, K]", "--root-locus"), r"--root-locus: a coefficient list has no plane"),
        (("K^2/(s+1)", "--root-locus"), r"--root-locus: K appears with power 2"),
        (("2/(s+1)", "--w-plane"), r"--w-plane: needs the sample time"),
        (("s^3+s+1", "--jury"), r"--jury: needs a discrete loop"),
        (("z^2+0.5", "--routh"), r"--routh: tests a continuous polynomial in s"),
        (("exp(-0.1*s)/(s+1)", "--routh"), r"--routh: the loop has a dead time of 0.1 s"),
        (("s^0.5 + 1", "--routh"), r"an exponent must be a non-negative integer at character 3"),
        (("sin(s) + 1", "--routh"), r"unknown name 'sin'"),
        (("s + z", "--routh"), r"the expression mixes s and z"),
        (("[1, s, 2]", "--jury"), r"a coefficient list holds numbers or polynomials in K"),
        (("s^2+2*s+1", "--controller", "p:kp=1", "--routh"), r"--routh: the target is a characteristic polynomial"),
        (("K/(s+1)", "--sample-time", "0.1", "--jury"), r"--jury: K cannot be sampled with the plant"),
        (("5", "--routh"), r"--routh: 5 has no roots to test"),
        (("1/(s+1)", "--plot", "x.svg"), r"--plot: draws the root locus; add --root-locus"),
        (("K/(s+1)", "--root-locus", "--plot", "x.pdf"), r"--plot: write the plot as \.svg or \.png"),
        (("K/(s+1)", "--root-locus", "--plot", "missing-dir/x.svg"), r"--plot: the directory of .* does not exist"),
        (("2/(s+1)", "--routh", "--frequency", "1"), r"--frequency: with the classical tests"),
        (("2/(s+1)", "--sample-time", "0.1", "--w-plane", "--frequency", "40"), r"below|between 0 and the Nyquist"),
        (("K*(z+1)/(z-1)^2", "--w-plane", "--sample-time", "1"), r"--w-plane: the w-transform needs numbers"),
        (("2/(s+1)", "--jury", "--method", "euler", "--sample-time", "1"), r"--method: expected tustin"),
    ],
    ids=[
        "locus-without-K",
        "locus-list-has-no-plane",
        "locus-K-squared",
        "w-plane-without-sample-time",
        "jury-in-s",
        "routh-in-z",
        "routh-dead-time",
        "fractional-exponent",
        "unknown-function",
        "mixed-variables",
        "list-with-variable",
        "controller-on-polynomial",
        "sampled-K",
        "constant",
        "plot-without-locus",
        "plot-suffix",
        "plot-directory",
        "frequency-without-w-plane",
        "frequency-above-nyquist",
        "w-plane-with-K",
        "bad-method",
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, monkeypatch, args, pattern):
    monkeypatch.chdir(tmp_path)
    result = invoke(*args)
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("pidsynth: error: ")
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in result.stderr + result.stdout
    assert not list(tmp_path.iterdir())  # nothing written
