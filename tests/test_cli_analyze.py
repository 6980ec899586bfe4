"""``pidsynth analyze SPEC``: the interaction analysis of a MIMO spec, the loop analysis of a SISO spec.

Reference values are computed here by hand from the plant written in the spec:
``G(s) = [[2/(s+1), 0.25/(s+0.5)], [0.1/(s+0.25), 2/(s+2)]]`` (one state per element), so
``G(0) = K = [[2, 0.5], [0.4, 1]]``; the RGA is ``Λ = K ∘ (K⁻¹)ᵀ`` (Bristol 1966), here
``λ11 = 1 / (1 - 0.5·0.4 / (2·1)) = 10/9``; the Niederlinski index of a pairing is the determinant of
``K`` with the paired inputs on the diagonal over the product of that diagonal (Niederlinski 1971;
for 2 x 2 it is ``1/λ`` of the paired element: 0.9 and -9 here); the loop-at-a-time loop gain of loop 1 with loop 2
closed is ``C1 (g11 - g12 g21 C2 / (1 + C2 g22))`` (Skogestad and Postlethwaite, *Multivariable
Feedback Control*, 2nd ed., §10.8).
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
from pidsynth.spec import load_spec
from pidsynth.spec.model import model_operating_point

runner = CliRunner()

K = np.array([[2.0, 0.5], [0.4, 1.0]])
POLES = np.array([[1.0, 0.5], [0.25, 2.0]])  # g_ij = K_ij a_ij / (s + a_ij) with a the pole magnitudes
PI_GAINS = ((1.0, 1.0), (0.5, 1.0))  # (kp, ki) of the loops on top and bottom

PLANT = """\
name: two-by-two
plant:
  state_space:
    A: [[-1, 0, 0, 0], [0, -0.5, 0, 0], [0, 0, -0.25, 0], [0, 0, 0, -2]]
    B: [[1, 0], [0, 1], [1, 0], [0, 1]]
    C: [[2, 0.25, 0, 0], [0, 0, 0.1, 2]]
  inputs: [steam, reflux]
  outputs: [top, bottom]
"""
DIAGONAL = """\
controller:
  loops:
    - {output: top, input: steam, structure: pi}
    - {output: bottom, input: reflux, structure: pi}
"""
CROSSED = """\
controller:
  loops:
    - {output: top, input: reflux, structure: pi}
    - {output: bottom, input: steam, structure: pi}
"""
STORED = """\
controller:
  loops:
    - {output: top, input: steam, structure: pi, gains: {kp: 1, ki: 1}}
    - {output: bottom, input: reflux, structure: pi, gains: {kp: 0.5, ki: 1}}
"""


def write(tmp_path, text: str, name: str = "spec.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def invoke(*args: str):
    return runner.invoke(app, list(args))


def analyze_json(*args: str) -> dict:
    result = invoke("analyze", *args, "--json")
    assert result.exit_code == 0, (result.stdout, result.stderr)
    return json.loads(result.stdout, parse_constant=lambda name: pytest.fail(f"non-standard JSON constant {name}"))


def plant_response(omega: float) -> np.ndarray:
    """G(jω) of the spec's plant, element by element."""
    return K * POLES / (1j * omega + POLES)


def hand_rga(g: np.ndarray) -> np.ndarray:
    return g * np.linalg.inv(g).T


def hand_niederlinski(pairing: tuple[int, int]) -> float:
    paired = K[:, list(pairing)]  # the paired inputs on the diagonal
    return float(np.linalg.det(paired) / (paired[0, 0] * paired[1, 1]))


def hand_rga_number(pairing: tuple[int, int]) -> float:
    target = np.zeros((2, 2))
    target[[0, 1], list(pairing)] = 1.0
    return float(np.sum(np.abs(hand_rga(K) - target)))


# ---------------------------------------------------------------------- steady state
@pytest.mark.parametrize(
    ("loops", "pairing", "rank", "viable"),
    [(DIAGONAL, (0, 1), 1, True), (CROSSED, (1, 0), 2, False)],
    ids=["diagonal", "crossed"],
)
def test_json_numbers_match_the_hand_computation(tmp_path, loops, pairing, rank, viable):
    data = analyze_json(str(write(tmp_path, PLANT + loops)))
    measures = data["interaction"]
    np.testing.assert_allclose(measures["rga"], hand_rga(K), rtol=1e-12, atol=1e-14)
    assert measures["rga"][0][0] == pytest.approx(10 / 9, rel=1e-12)
    assert measures["condition_number"] == pytest.approx(np.linalg.cond(K), rel=1e-12)
    chosen = measures["chosen"]
    assert chosen["pairing"] == {"top": ["steam", "reflux"][pairing[0]], "bottom": ["steam", "reflux"][pairing[1]]}
    assert chosen["niederlinski_index"] == pytest.approx(hand_niederlinski(pairing), rel=1e-12)
    assert chosen["rga_number"] == pytest.approx(hand_rga_number(pairing), rel=1e-12)
    assert data["spec_pairing"]["rank"] == rank and data["spec_pairing"]["of"] == 2
    assert data["spec_pairing"]["viable"] is viable and chosen["viable"] is viable
    assert data["frequencies"] == [] and data["frequency_note"].startswith("steady state only")


def test_text_names_the_spec_pairing_and_its_rank(tmp_path):
    result = invoke("analyze", str(write(tmp_path, PLANT + DIAGONAL)))
    assert result.exit_code == 0, result.stderr
    out = result.stdout
    assert "the spec's pairing top <- steam, bottom <- reflux ranks 1 of 2 and is viable" in out
    assert "steady-state RGA of G(0)" in out and "condition number of G(0): 2.62454" in out
    assert "steady state only: the spec stores no design" in out
    assert f"{10 / 9:.6g}" in out  # λ11 in the RGA table
    assert f"Niederlinski index {hand_niederlinski((0, 1)):.6g}" in out


def test_a_pairing_on_a_negative_rga_element_is_ruled_out_with_the_reason(tmp_path):
    path = str(write(tmp_path, PLANT + CROSSED))
    result = invoke("analyze", path)
    assert result.exit_code == 0, result.stderr
    lam = hand_rga(K)[0, 1]
    assert lam < 0
    line = next(ln for ln in result.stdout.splitlines() if ln.startswith("the spec's pairing"))
    assert line.startswith("the spec's pairing top <- reflux, bottom <- steam ranks 2 of 2 and is ruled out: ")
    assert f"negative RGA element λ(top, reflux) = {lam:.3g}" in line
    assert f"negative Niederlinski index {hand_niederlinski((1, 0)):.3g}" in line
    assert "warning: the chosen pairing top <- reflux, bottom <- steam is ruled out" in result.stdout
    reasons = analyze_json(path)["interaction"]["chosen"]["reasons"]
    assert any(r.startswith(f"negative RGA element λ(bottom, steam) = {hand_rga(K)[1, 0]:.3g}") for r in reasons)


# ---------------------------------------------------------------------- frequencies
@pytest.mark.parametrize(
    ("given", "omega"),
    [("0.5", 0.5), ("0.1 Hz", 2 * math.pi * 0.1), ("3 rad/s", 3.0)],
)
def test_rga_at_a_given_frequency_matches_the_hand_computation(tmp_path, given, omega):
    data = analyze_json(str(write(tmp_path, PLANT + DIAGONAL)), "--frequency", given)
    assert data["frequencies"] == [{"omega_rad_s": pytest.approx(omega, rel=1e-12), "source": f"--frequency {given}"}]
    (at,) = data["interaction"]["at_crossover"]
    lam = hand_rga(plant_response(omega))
    np.testing.assert_allclose(at["rga_magnitude"], np.abs(lam), rtol=1e-10)
    np.testing.assert_allclose(at["rga_phase_deg"], np.degrees(np.angle(lam)), atol=1e-8)


def test_stored_gains_give_the_loops_verified_crossovers(tmp_path):
    data = analyze_json(str(write(tmp_path, PLANT + STORED)), "--frequency", "0.2")
    assert data["design"] == "stored gains" and data["frequency_note"] is None
    sources = [f["source"] for f in data["frequencies"]]
    assert sources == ["crossover of loop top", "crossover of loop bottom", "--frequency 0.2"]
    (kp1, ki1), (kp2, ki2) = PI_GAINS
    for k, f in enumerate(data["frequencies"][:2]):
        w = f["omega_rad_s"]
        g = plant_response(w)
        c1, c2 = kp1 + ki1 / (1j * w), kp2 + ki2 / (1j * w)
        if k == 0:
            loop = c1 * (g[0, 0] - g[0, 1] * g[1, 0] * c2 / (1 + c2 * g[1, 1]))
        else:
            loop = c2 * (g[1, 1] - g[1, 0] * g[0, 1] * c1 / (1 + c1 * g[0, 0]))
        assert abs(loop) == pytest.approx(1.0, rel=1e-6)  # a gain crossover of the loop, the other closed
        at = data["interaction"]["at_crossover"][k]
        np.testing.assert_allclose(at["rga_magnitude"], np.abs(hand_rga(g)), rtol=1e-10)
    result = invoke("analyze", str(tmp_path / "spec.yaml"))
    assert "design: stored gains" in result.stdout and "(crossover of loop top)" in result.stdout


# ---------------------------------------------------------------------- a single-loop spec
def test_single_loop_spec_runs_the_loop_analysis_with_its_plant_sample_time_and_gains(tmp_path):
    spec = """\
plant:
  fopdt: {K: 2, T: 1 s, L: 0.2 s}
sample_time: 50 ms
controller:
  method: tustin
  loops:
    - {output: 0, structure: pi, gains: {kp: 0.8, ki: 1.1}}
"""
    data = analyze_json(str(write(tmp_path, spec)))
    direct = analyze_json(
        "2*exp(-0.2*s)/(s+1)", "--controller", "pi:kp=0.8,ki=1.1", "--sample-time", "50 ms", "--method", "tustin"
    )
    assert data["controller_source"] == "stored gains"
    for key in ("margins", "closed_loop_step", "stable", "sample_time", "method"):
        assert data[key] == direct[key], key
    text = invoke("analyze", str(tmp_path / "spec.yaml")).stdout
    assert "single loop y <- u; controller: stored gains" in text and "phase margin" in text


# ---------------------------------------------------------------------- bad input
NON_SQUARE = """\
plant:
  state_space: {A: [[-1, 0], [0, -2]], B: [[1], [1]], C: [[1, 0], [0, 1]]}
controller:
  loops:
    - {output: 0, input: 0}
"""
SINGULAR = "plant:\n  state_space: {A: [[-1, 0], [0, -1]], B: [[1, 1], [1, 1]], C: [[1, 0], [0, 1]]}\n"
SISO = "plant:\n  fopdt: {K: 1, T: 1 s, L: 0.1 s}\n"


@pytest.mark.parametrize(
    ("spec", "args", "pattern"),
    [
        (None, (), r"^missing\.yaml: no such file; expected a YAML spec"),
        (PLANT + DIAGONAL, ("--frequency", "5 kg"), r"^pidsynth: error: --frequency: unit 'kg' is a mass"),
        (PLANT + DIAGONAL, ("--frequency", "-1"), r"^pidsynth: error: --frequency: expected a positive frequency"),
        (PLANT + DIAGONAL, ("--frequency", "fast"), r"^pidsynth: error: --frequency: expected a number with a"),
        (PLANT + DIAGONAL, ("--controller", "p:kp=1"), r"^pidsynth: error: --controller: applies to a single loop"),
        (PLANT + DIAGONAL, ("--sample-time", "1 ms"), r"^pidsynth: error: --sample-time: applies to a single loop"),
        (PLANT + DIAGONAL, ("--method", "euler"), r"^pidsynth: error: --method: expected tustin"),
        (SISO, ("--frequency", "1"), r"^pidsynth: error: --frequency: .* has a single-loop plant"),
        (NON_SQUARE, (), r"^pidsynth: error: \S*spec\.yaml: interaction measures need as many inputs as outputs"),
        (SINGULAR, (), r"^pidsynth: error: \S*spec\.yaml: the steady-state gain matrix is singular"),
        ("plant: {fopdt: {K: 1}}\n", (), r"spec\.yaml:\d+:\d+: plant\.fopdt"),
    ],
    ids=[
        "missing-file",
        "frequency-unit",
        "frequency-negative",
        "frequency-text",
        "controller-mimo",
        "sample-time-mimo",
        "bad-method",
        "frequency-siso",
        "non-square",
        "singular",
        "bad-spec",
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, spec, args, pattern):
    target = "missing.yaml" if spec is None else str(write(tmp_path, spec))
    result = invoke("analyze", target, *args)
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in result.stderr + result.stdout


def test_frequency_needs_a_spec():
    result = invoke("analyze", "1/(s+1)", "--frequency", "1")
    assert result.exit_code == 2
    assert result.stderr.strip() == (
        "pidsynth: error: --frequency: the RGA needs a MIMO plant; give a spec file whose plant has several "
        "inputs and outputs"
    )


# ---------------------------------------------------------------------- a continuous loop with dead time
def test_zn_pid_on_the_delay_plant_prints_the_converged_overshoot():
    # the discrete-control textbook chapter's example 5.3.1; the converged overshoot, 87.134 %, comes from an
    # independent method-of-steps simulation in tests/test_loop_analysis.py (which also halves the step)
    result = invoke("analyze", "2*exp(-0.2*s)/(s+1)", "--controller", "pid:kp=3,ti=0.4,td=0.1")
    assert result.exit_code == 0, result.stderr
    match = re.search(r"overshoot \[%\]\s+│ (\S+)", result.stdout)
    assert match is not None, result.stdout
    assert float(match.group(1)) == pytest.approx(87.134, abs=0.05)  # it printed 89.5 before the fix


# ---------------------------------------------------------------------- transmission zeros
def _johansson_zeros(name: str) -> np.ndarray:
    """K. H. Johansson (2000): the zeros solve (1 + s T3)(1 + s T4) = (1 - g1)(1 - g2)/(g1 g2)."""
    found = model_operating_point(load_spec(Path(__file__).resolve().parents[1] / "examples" / name))
    assert found is not None
    model, point = found
    p = dict(zip(model.parameter_names, model.parameter_values))
    h = {n: v * u.factor for n, v, u in zip(model.state_names, point.states, model.state_units)}
    t3 = p["A3"] / p["a3"] * math.sqrt(2 * h["h3"] / p["g"])
    t4 = p["A4"] / p["a4"] * math.sqrt(2 * h["h4"] / p["g"])
    g1, g2 = p["gamma1"], p["gamma2"]
    return np.sort(np.roots([t3 * t4, t3 + t4, 1.0 - (1 - g1) * (1 - g2) / (g1 * g2)]).real)


def test_analyze_lists_the_transmission_zeros_and_warns_of_a_rhp_zero():
    name = "quadruple_tank_nonminimum_phase.pidsynth.yaml"
    expected = _johansson_zeros(name)
    result = runner.invoke(app, ["analyze", f"examples/{name}"])
    assert result.exit_code == 0, result.output
    (line,) = [x for x in result.output.splitlines() if x.startswith("transmission zeros (rad/s): ")]
    shown = np.sort([float(v) for v in line.split(": ")[1].split(", ")])
    np.testing.assert_allclose(shown, expected, rtol=1e-5)
    assert f"warning: non-minimum-phase zero at s = {expected[-1]:.6g} rad/s" in result.output
    data = json.loads(runner.invoke(app, ["analyze", f"examples/{name}", "--json"]).output)
    np.testing.assert_allclose(sorted(z["re"] for z in data["transmission_zeros"]), expected, rtol=1e-10)
    # a dead time in every element does not factor out of det G: no zeros are claimed
    wood_berry = runner.invoke(app, ["analyze", "examples/wood_berry.pidsynth.yaml", "--json"])
    assert json.loads(wood_berry.output)["transmission_zeros"] is None
