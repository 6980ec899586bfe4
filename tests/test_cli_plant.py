"""``pidsynth plant SPEC``: the summary a person reads (poles, stability, DC gains, RGA) and ``--json``.

Reference values are computed here: the stage's resonances from the eigenvalues of the A
matrix the command prints (``|λ|/2π`` and ``−Re λ/|λ|``), the Wood–Berry column's steady-state
RGA from its published gains (Wood and Berry 1973: 12.8, −18.9, 6.6, −19.4, so
``λ11 = 1/(1 − g12 g21/(g11 g22)) = 2.0094``), and the poles of the small expressions by hand.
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

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
runner = CliRunner()

#: the keys ``pidsynth plant --json`` had before the summary; they stay
RECORD_KEYS = (
    "name",
    "inputs",
    "outputs",
    "input_units",
    "output_units",
    "input_delay",
    "output_delay",
    "input_map",
    "element_delays",
    "delay_model",
    "states",
    "A",
    "B",
    "C",
    "D",
    "sample_time",
)
SUMMARY_KEYS = ("poles", "dc_gain", "dc_gain_units", "rga", "rga_inputs", "stable", "stability", "unstable_poles")

WOOD_BERRY_GAIN = np.array([[12.8, -18.9], [6.6, -19.4]])
LAMBDA_11 = 1.0 / (1.0 - (-18.9 * 6.6) / (12.8 * -19.4))


def plant_text(path: Path) -> str:
    result = runner.invoke(app, ["plant", str(path)])
    assert result.exit_code == 0, result.stderr
    return result.stdout


def plant_json(path: Path) -> dict:
    result = runner.invoke(app, ["plant", str(path), "--json"])
    assert result.exit_code == 0, result.stderr
    return json.loads(result.stdout)


def expression_spec(tmp_path: Path, expression: str) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(f'plant:\n  expression: "{expression}"\n', encoding="utf-8")
    return path


def numbers(line: str) -> list[float]:
    return [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?", line)]


# ------------------------------------------------------------------------------ the stage
def test_stage_resonances_in_hz_from_the_eigenvalues_of_a():
    data = plant_json(EXAMPLES / "stage.pidsynth.yaml")
    eig = np.linalg.eigvals(np.array(data["A"]))
    pairs = sorted((lam for lam in eig if lam.imag > 0), key=abs)
    assert len(pairs) == 3  # x, y and theta modes of the flexure stage
    text = plant_text(EXAMPLES / "stage.pidsynth.yaml")
    rows = [line for line in text.splitlines() if "±" in line]
    assert len(rows) == 3
    for lam, row in zip(pairs, rows):
        # │ re ± imj │ count │ frequency [Hz] │ damping │ note │
        re_, im_, count, f_hz, zeta = numbers(row)[:5]
        assert (re_, im_) == pytest.approx((lam.real, lam.imag), rel=1e-5)
        assert count == 2
        assert f_hz == pytest.approx(abs(lam) / (2 * math.pi), rel=1e-5)
        assert zeta == pytest.approx(-lam.real / abs(lam), rel=1e-5)
        assert "resonance" in row  # lightly damped: ζ < 0.1
    # the modes lie at 50 to 60 Hz, far below the amplifier lags at 1/(2π 0.1 ms) = 1.59 kHz
    assert [round(abs(lam) / (2 * math.pi)) for lam in pairs] == [50, 53, 60]
    lags = [line for line in text.splitlines() if line.startswith("│ -10000 ")]
    assert len(lags) == 1 and numbers(lags[0])[1] == 3  # three equal lags, one row
    assert "1591.55" in lags[0] and "τ = 100 us" in lags[0]


def test_stage_summary_stability_dc_gains_and_rga():
    text = plant_text(EXAMPLES / "stage.pidsynth.yaml")
    assert "open loop: stable (all 9 poles in the left half-plane)" in text
    assert "75 um/A" in text and "mrad/A" in text
    assert "RGA at steady state" in text
    data = plant_json(EXAMPLES / "stage.pidsynth.yaml")
    dc = np.array(data["dc_gain"])
    rga = np.array(data["rga"])
    # the RGA of the printed DC gain, computed here: Λ = G ∘ (G⁻¹)ᵀ
    np.testing.assert_allclose(rga, dc * np.linalg.inv(dc).T, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(rga.sum(axis=0), 1.0)
    assert data["stable"] is True and data["stability"] == "stable" and data["unstable_poles"] == 0
    assert data["dc_gain_units"][0] == ["um/A", "um/A", "um/A"] and data["dc_gain_units"][2][0] == "mrad/A"
    # the summary comes first, the matrices as before after it
    assert text.index("open loop:") < text.index("DC gain") < text.index("A =")


# ------------------------------------------------------------------------------ Wood-Berry
def test_wood_berry_rga_and_dc_gains_with_units():
    text = plant_text(EXAMPLES / "wood_berry.pidsynth.yaml")
    assert "12.8 mol%/(lb/min)" in text and "-19.4 mol%/(lb/min)" in text
    assert "3.8 mol%/(lb/min)" in text  # the disturbance's gain is shown too ...
    assert "the disturbance F left out" in text  # ... but not in the RGA
    rga_rows = [line for line in text.splitlines() if line.startswith(("│ XD │", "│ XB │"))]
    assert numbers(rga_rows[0]) == pytest.approx([LAMBDA_11, 1 - LAMBDA_11], abs=5e-4)
    assert "2.009" in rga_rows[0]
    data = plant_json(EXAMPLES / "wood_berry.pidsynth.yaml")
    assert round(LAMBDA_11, 2) == 2.01
    assert data["rga"][0][0] == pytest.approx(LAMBDA_11, rel=1e-9)
    assert data["rga_inputs"] == ["R", "S"]
    np.testing.assert_allclose(np.array(data["dc_gain"])[:, :2], WOOD_BERRY_GAIN, rtol=1e-12)
    np.testing.assert_allclose(np.array(data["dc_gain"])[:, 2], [3.8, 4.9], rtol=1e-12)
    assert data["dc_gain_units"] == [["mol%/(lb/min)"] * 3] * 2


def test_wood_berry_poles_are_the_first_order_lags():
    data = plant_json(EXAMPLES / "wood_berry.pidsynth.yaml")
    # time constants 16.7, 21, 10.9, 14.4 min and the disturbance's 14.9, 13.2 min, in seconds
    taus = sorted(60 * v for v in (16.7, 21.0, 10.9, 14.4, 14.9, 13.2))
    poles = data["poles"]
    assert sorted(-1 / p["re"] for p in poles) == pytest.approx(taus, rel=1e-9)
    assert all(p["im"] == 0 and p["damping"] == 1.0 for p in poles)
    assert [p["frequency_hz"] for p in poles] == pytest.approx([-p["re"] / (2 * math.pi) for p in poles])
    assert "τ = 1260 s" in plant_text(EXAMPLES / "wood_berry.pidsynth.yaml")  # 21 min


# ------------------------------------------------------------------------------ --json and SISO
@pytest.mark.parametrize("example", ["stage", "wood_berry", "delay_process"])
def test_json_keeps_the_record_and_adds_the_summary(example):
    data = plant_json(EXAMPLES / f"{example}.pidsynth.yaml")
    for key in RECORD_KEYS + SUMMARY_KEYS:
        assert key in data, key
    assert len(data["poles"]) == data["states"]
    assert set(data["poles"][0]) == {"re", "im", "frequency_hz", "damping"}
    assert np.shape(data["dc_gain"]) == (len(data["outputs"]), len(data["inputs"]))


def test_siso_fopdt_summary():
    data = plant_json(EXAMPLES / "delay_process.pidsynth.yaml")
    assert data["poles"] == [{"re": -1.0, "im": 0.0, "frequency_hz": pytest.approx(1 / (2 * math.pi)), "damping": 1.0}]
    assert data["dc_gain"] == [[pytest.approx(2.0)]] and data["rga"] is None and data["rga_inputs"] is None
    assert data["stable"] is True
    text = plant_text(EXAMPLES / "delay_process.pidsynth.yaml")
    assert text.startswith("delay-process: 1 input, 1 output, 1 state;")
    assert "open loop: stable (the pole in the left half-plane)" in text and "τ = 1 s" in text
    assert "RGA" not in text


# ------------------------------------------------------------------------------ stability verdicts
@pytest.mark.parametrize(
    ("expression", "stability", "unstable", "phrase"),
    [
        ("1/s", "marginally stable", 0, "marginally stable (1 pole on the imaginary axis: 1 integrator)"),
        ("1/(s*(s+1))", "marginally stable", 0, "1 integrator; the others in the left half-plane"),
        ("1/(s^2+4)", "marginally stable", 0, "2 undamped oscillatory poles"),
        ("1/s^2", "unstable", 0, "repeated in a chain"),
        ("1/((s-1)*(s+2))", "unstable", 1, "unstable (1 pole of 2 in the right half-plane"),
    ],
)
def test_open_loop_stability_verdict(tmp_path, expression, stability, unstable, phrase):
    path = expression_spec(tmp_path, expression)
    data = plant_json(path)
    assert (data["stability"], data["unstable_poles"], data["stable"]) == (stability, unstable, False)
    assert phrase in plant_text(path)


def test_integrator_pole_and_gain(tmp_path):
    path = expression_spec(tmp_path, "2/(s*(0.5*s+1))")
    data = plant_json(path)
    assert [(p["re"], p["im"]) for p in data["poles"]] == [(0.0, 0.0), (-2.0, 0.0)]
    assert data["poles"][0]["damping"] is None and data["poles"][0]["frequency_hz"] == 0.0
    assert data["dc_gain"] == [["inf"]]
    text = plant_text(path)
    assert "integrator" in text and "inf (integrates)" in text


def test_mimo_rga_not_given_for_an_integrating_plant(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(
        'plant:\n  transfer_matrix:\n    elements:\n      - ["1/s", "0.5/(s+1)"]\n      - ["0.2/(s+1)", "1/s"]\n',
        encoding="utf-8",
    )
    assert plant_json(path)["rga"] is None
    assert "RGA at steady state: not given" in plant_text(path)
