"""Tests of the command line (typer's CliRunner, plus one real subprocess).

Reference values: the corrected worked examples 5.3.1 and 5.3.2 of the textbook
chapter, margins and poles computed here with python-control, and
the closed form ``L(s) = exp(-0.1 s)/s`` (PM = 90 - 0.1*180/pi deg at 1 rad/s,
GM = 5*pi at 5*pi rad/s).
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from typer.testing import CliRunner

from pidsynth.cli import app, format_time, main, parse_controller
from pidsynth.errors import ExpressionError

runner = CliRunner()

SPEC = textwrap.dedent(
    """\
    name: stage
    plant:
      xytheta_stage:
        lags: {amplifier: 0.1 ms}
    sample_time: 0.1 ms
    requirements:
      - {type: overshoot, limit: 5 %}
      - {type: phase_margin, limit: 45 deg}
    """
)


def invoke(*args: str):
    return runner.invoke(app, list(args))


def assert_bad_input(result, pattern: str):
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in result.stderr + result.stdout


def write(tmp_path, text: str, name: str = "spec.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# ------------------------------------------------------------------------------ help and entry points
def test_help_lists_all_commands():
    result = invoke("--help")
    assert result.exit_code == 0
    for command in ("validate", "plant", "tune", "analyze"):
        assert command in result.stdout


def test_version():
    result = invoke("--version")
    assert result.exit_code == 0 and result.stdout.startswith("pidsynth ")


def test_python_dash_m_runs_the_same_cli():
    done = subprocess.run(
        [sys.executable, "-m", "pidsynth", "tune", "fopdt:K=2,T=1,L=0.2", "--rule", "zn-step", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["kp"] == pytest.approx(3.0)


def test_main_returns_exit_codes(capsys):
    assert main(["tune", "1/(s+q)", "--rule", "zn-step"]) == 2
    assert "unknown identifier 'q'" in capsys.readouterr().err
    assert main(["--help"]) == 0
    assert main(["no-such-command"]) == 2


# ------------------------------------------------------------------------------ validate and plant
def test_validate_ok(tmp_path):
    path = write(tmp_path, SPEC)
    result = invoke("validate", str(path))
    assert result.exit_code == 0, result.stderr
    assert result.stdout.strip() == (
        f"{path}: ok (plant: 3 inputs, 3 outputs, 9 states; 3 loops, 3 scenarios, 2 requirements; sample time 100 us)"
    )


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (SPEC.replace("sample_time: 0.1 ms", "sample_time: 0.1 parsec"), r"^spec.yaml:5:14: sample_time: unknown unit"),
        (
            SPEC.replace("lags:", "lagz:"),
            r"^spec.yaml:4:5: plant.xytheta_stage.lagz: unknown key 'lagz'; did you mean 'lags'\?",
        ),
        ("plant: [1, 2\n", r"^spec.yaml:2:1: YAML syntax error"),
        ("", r"^spec.yaml:1:1: the spec is empty"),
    ],
    ids=["unit", "unknown-key", "syntax", "empty"],
)
def test_validate_bad_spec(tmp_path, monkeypatch, text, pattern):
    monkeypatch.chdir(tmp_path)
    write(tmp_path, text)
    assert_bad_input(invoke("validate", "spec.yaml"), pattern)


def test_validate_missing_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_bad_input(invoke("validate", "absent.yaml"), r"^absent.yaml: no such file")


def test_plant_json_shape(tmp_path):
    path = write(tmp_path, SPEC)
    result = invoke("plant", str(path), "--json")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    for key in (
        "A",
        "B",
        "C",
        "D",
        "inputs",
        "outputs",
        "input_units",
        "output_units",
        "input_delay",
        "output_delay",
        "sample_time",
        "states",
    ):
        assert key in data
    n = data["states"]
    assert n == 9  # six mechanical states and three amplifier lags
    assert np.shape(data["A"]) == (n, n) and np.shape(data["B"]) == (n, 3)
    assert np.shape(data["C"]) == (3, n) and np.shape(data["D"]) == (3, 3)
    assert data["inputs"] == ["u_x", "u_y", "u_theta"] and data["outputs"] == ["x", "y", "theta"]
    assert data["input_units"] == ["A", "A", "A"] and data["output_units"] == ["um", "um", "mrad"]
    assert data["input_delay"] == [0.0, 0.0, 0.0] and data["sample_time"] == pytest.approx(1e-4)
    # the amplifier lag 1/(1e-4 s + 1) appears as a pole at -1e4 rad/s
    assert np.sort(np.linalg.eigvals(np.array(data["A"])).real)[0] == pytest.approx(-1e4)


def test_plant_json_of_an_expression_with_delay(tmp_path):
    path = write(tmp_path, 'plant:\n  expression: "2*exp(-0.2*s)/(s+1)"\n')
    data = json.loads(invoke("plant", str(path), "--json").stdout)
    assert data["A"] == [[-1.0]] and data["states"] == 1 and data["sample_time"] is None
    assert data["input_delay"] == [pytest.approx(0.2)]
    assert (np.array(data["C"]) @ np.array(data["B"]))[0, 0] == pytest.approx(2.0)


def test_plant_human_output(tmp_path):
    result = invoke("plant", str(write(tmp_path, SPEC)))
    assert result.exit_code == 0
    assert "u_theta" in result.stdout and "mrad" in result.stdout and "A =" in result.stdout


# ------------------------------------------------------------------------------ tune
SEED_TUNING = [
    # the textbook chapter's example 5.3.1 (corrected): Kp = 1.2 T/(k L) = 3.0, Ti = 2L = 0.4, Td = L/2 = 0.1
    ("2*exp(-0.2*s)/(s+1)", "zn-step", {"kp": 3.0, "ti": 0.4, "td": 0.1}, {"K": 2.0, "T": 1.0, "L": 0.2}),
    ("fopdt:K=2,T=1,L=0.2", "zn-step", {"kp": 3.0, "ti": 0.4, "td": 0.1}, {"K": 2.0, "T": 1.0, "L": 0.2}),
    # the textbook chapter's example 5.3.2 (corrected): Ku = 15, Tu = 2 pi/sqrt(50) = 0.8886,
    # Kp = 9, Ti = 0.4443, Td = 0.1111
    (
        "1/(s*(0.1*s+1)*(0.2*s+1))",
        "zn-ultimate",
        {"kp": 9.0, "ti": 0.4443, "td": 0.1111},
        {"ku": 15.0, "tu": 2 * math.pi / math.sqrt(50)},
    ),
]


@pytest.mark.parametrize(("plant", "rule", "gains", "model"), SEED_TUNING)
def test_tune_seed_examples(plant, rule, gains, model):
    result = invoke("tune", plant, "--rule", rule, "--json")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    for key, value in gains.items():
        assert data[key] == pytest.approx(value, abs=5e-5), key  # the chapter rounds to 4 decimals
    for key, value in model.items():
        assert data["model"][key] == pytest.approx(value, rel=1e-6), key
    assert data["ki"] == pytest.approx(data["kp"] / data["ti"])
    assert data["kd"] == pytest.approx(data["kp"] * data["td"])
    assert data["tf"] == pytest.approx(data["td"] / 10)  # default filter ratio N = 10
    assert data["rule"] == rule and data["structure"] == "pid"
    assert data["variant"] and data["source"] and isinstance(data["warnings"], list)


def test_tune_pi_has_nulls_for_absent_terms():
    data = json.loads(invoke("tune", "2*exp(-0.2*s)/(s+1)", "--rule", "zn-step", "--structure", "pi", "--json").stdout)
    # Ziegler-Nichols 1942 PI: Kp = 0.9/a = 0.9/(2*0.2/1) = 2.25, Ti = L/0.3
    assert data["kp"] == pytest.approx(2.25) and data["ti"] == pytest.approx(0.2 / 0.3)
    assert data["kd"] is None and data["td"] is None and data["tf"] is None


def test_tune_rule_options_reach_the_rule():
    # IMC-PID for FOPDT (Rivera et al. 1986): Kp = (2T + L)/(K (2 lambda + L)), Ti = T + L/2, Td = T L/(2T + L)
    K, T, L, lam = 2.0, 1.0, 0.2, 0.3
    data = json.loads(invoke("tune", "fopdt:K=2,T=1,L=0.2", "--rule", "imc", "--lambda", "0.3", "--json").stdout)
    assert data["kp"] == pytest.approx((2 * T + L) / (K * (2 * lam + L)))
    assert data["ti"] == pytest.approx(T + L / 2)
    assert data["td"] == pytest.approx(T * L / (2 * T + L))


def test_tune_human_table():
    result = invoke("tune", "2*exp(-0.2*s)/(s+1)", "--rule", "zn-step")
    assert result.exit_code == 0
    assert "ti [s]" in result.stdout and "source:" in result.stdout


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (
            ("tune", "1/(s+q)", "--rule", "zn-step"),
            r"^pidsynth: error: unknown identifier 'q'.* at character 6 of '1/\(s\+q\)'$",
        ),
        (("tune", "2*exp(-0.2*s)/(s+1)", "--rule", "zn-stepp"), r"^pidsynth: error: unknown tuning rule 'zn-stepp'"),
        (("tune", "2*exp(-0.2*s)/(s+1)", "--rule", "simc", "--lambda", "1"), r"--lambda is the IMC filter"),
        (("tune", "2*exp(-0.2*s)/(s+1)", "--rule", "zn-step", "--structure", "pii"), r"^pidsynth: error: "),
        (("analyze", "1/(s+1", "--json"), r"^pidsynth: error: "),
        (
            ("analyze", "1/(s+1)", "--controller", "pid:kp=3,tii=0.4"),
            r"--controller: unknown key 'tii'; did you mean 'ti'\?",
        ),
        (("analyze", "1/(s+1)", "--sample-time", "5 kg"), r"--sample-time: unit 'kg' is a mass"),
        (("analyze", "1/(s+1)", "--method", "euler", "--sample-time", "0.1"), r"--method: expected tustin"),
    ],
    ids=[
        "bad-plant",
        "unknown-rule",
        "lambda-not-imc",
        "bad-structure",
        "unbalanced",
        "bad-controller",
        "bad-sample-time",
        "bad-method",
    ],
)
def test_bad_input_is_one_line_exit_2(args, pattern):
    assert_bad_input(invoke(*args), pattern)


def test_internal_error_exit_3_and_debug(monkeypatch):
    import pidsynth.cli.analyze as analyze_command

    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(analyze_command, "analyze_loop", broken)
    result = invoke("analyze", "1/(s+1)")
    assert result.exit_code == 3
    assert result.stderr.strip() == (
        "pidsynth: internal error: ZeroDivisionError: boom (rerun with --debug for the traceback)"
    )
    result = invoke("--debug", "analyze", "1/(s+1)")
    assert result.exit_code == 3 and "Traceback" in result.stderr and "ZeroDivisionError" in result.stderr


# ------------------------------------------------------------------------------ controller strings
CONTROLLERS = [
    ("pid:kp=3,ki=7.5,kd=0.3,tf=0.01", (3.0, 7.5, 0.3, 0.01)),
    ("pid:kp=3,ti=0.4,td=0.1", (3.0, 7.5, 0.3, 0.01)),  # tf = td/10 by default
    ("PID: kp = 3, ti = 400 ms, td = 100 ms, n = 5", (3.0, 7.5, 0.3, 0.02)),
    ("pi:kp=2,ki=10", (2.0, 10.0, 0.0, 0.0)),
    ("p:kp=0.1", (0.1, 0.0, 0.0, 0.0)),
    ("pd:kp=1,kd=0.2,tf=0.05", (1.0, 0.0, 0.2, 0.05)),
]


@pytest.mark.parametrize(("text", "expected"), CONTROLLERS)
def test_parse_controller(text, expected):
    gains = parse_controller(text)
    assert (gains.kp, gains.ki, gains.kd, gains.tf) == pytest.approx(expected)


BAD_CONTROLLERS = [
    ("kp=1", 0, r"structure p, pi, pd or pid first"),
    ("pidd:kp=1", 0, r"structure p, pi, pd or pid first"),
    ("pi:kp=1", 7, r"needs ki or ti"),
    ("pi:kp=1,ki=2,kd=3", 13, r"'pi' controller has no derivative"),
    ("p:kp=1,ti=2", 7, r"has no integral"),
    ("pid:kp=1,ki=1,ti=1,kd=1", 14, r"give ki or ti, not both"),
    ("pid:kp=1,ki=x,kd=1", 12, r"ki: expected a number"),
    ("pid:kp=1,ki=1,kd=1,tf=5 kg", 22, r"tf: unit 'kg' is a mass"),
    ("pid:kp=1,,ki=1", 9, r"expected key=value"),
    ("pid:kp=1,ki", 9, r"expected key=value, found 'ki'"),
    ("pi:ki=1", 7, r"kp is required"),
    ("pi:kp=1,ti=-1", 8, r"ti must be > 0"),
    ("pi:kp=1,kp=2,ki=1", 8, r"kp is given twice"),
]


@pytest.mark.parametrize(("text", "position", "pattern"), BAD_CONTROLLERS)
def test_parse_controller_errors(text, position, pattern):
    with pytest.raises(ExpressionError, match=pattern) as info:
        parse_controller(text)
    assert info.value.position == position


# ------------------------------------------------------------------------------ analyze
def _control_loop(num, den, gains):
    import control

    s = control.tf("s")
    plant = control.tf(num, den)
    controller = gains[0] + gains[1] / s + gains[2] * s / (gains[3] * s + 1)
    return controller * plant


ANALYZE_CASES = [
    # (plant expression, controller string, num, den, (kp, ki, kd, tf))
    (
        "1/(s*(0.1*s+1)*(0.2*s+1))",
        "pid:kp=9,ti=0.4443,td=0.1111,n=10",
        [1],
        [0.02, 0.3, 1, 0],
        (9.0, 9.0 / 0.4443, 9.0 * 0.1111, 0.01111),
    ),
    ("4/((0.1*s+1)*(0.2*s+1)*(0.5*s+1))", "pi:kp=1.5,ki=2", [4], [0.01, 0.17, 0.8, 1], (1.5, 2.0, 0.0, 0.0)),
    ("5/(s*(s+1))", "p:kp=0.1", [5], [1, 1, 0], (0.1, 0.0, 0.0, 0.0)),
]


@pytest.mark.parametrize(("plant", "controller", "num", "den", "gains"), ANALYZE_CASES)
def test_analyze_margins_against_python_control(plant, controller, num, den, gains):
    import control

    result = invoke("analyze", plant, "--controller", controller, "--json")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    loop = _control_loop(num, den, gains)
    gm, pm, wcg, wcp = control.margin(loop)
    margins = data["margins"]
    if math.isinf(gm):
        assert margins["gm"] == "inf" and margins["wcg"] is None
    else:
        assert margins["gm"] == pytest.approx(gm, rel=1e-4)
        assert margins["gm_db"] == pytest.approx(20 * math.log10(gm), rel=1e-4)
        assert margins["wcg"] == pytest.approx(wcg, rel=1e-4)
    assert margins["pm"] == pytest.approx(pm, rel=1e-4)
    assert margins["wcp"] == pytest.approx(wcp, rel=1e-4)
    # Ms from a dense grid of |1/(1 + L)| (python-control's frequency response)
    omega = np.logspace(-3, 3, 20_001)
    response = loop(1j * omega)
    assert margins["ms"] == pytest.approx(np.max(1 / np.abs(1 + response)), rel=1e-4)
    poles = np.array([complex(*p) for p in data["closed_loop_poles"]])
    expected = control.feedback(loop, 1).poles()
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(expected), rtol=1e-6, atol=1e-9)
    assert data["stable"] is bool(np.all(expected.real < 0))
    assert data["pole_plane"] == "s"


def test_analyze_closed_loop_step_against_python_control():
    import control

    data = json.loads(invoke("analyze", "5/(s*(s+1))", "--controller", "p:kp=0.1", "--json").stdout)
    closed = control.feedback(_control_loop([5], [1, 1, 0], (0.1, 0, 0, 0)), 1)
    t = np.linspace(0, 40, 40_001)
    reference = control.step_info(control.step_response(closed, t).outputs, t)
    step = data["closed_loop_step"]
    # the textbook chapter's example 5.4.1: overshoot about 4.3 %, 2 % settling about 8.5 s
    assert step["overshoot"] == pytest.approx(reference["Overshoot"], abs=1e-3)
    assert step["rise_time"] == pytest.approx(reference["RiseTime"], abs=1e-3)
    assert step["settling_time"] == pytest.approx(reference["SettlingTime"], abs=1e-3)
    assert step["peak"] == pytest.approx(reference["Peak"], rel=1e-6)
    assert step["steady_state"] == pytest.approx(1.0)
    assert data["open_loop_step"] is None and "integrates" in data["open_loop_step_reason"]


def test_analyze_delay_closed_form():
    # L(s) = exp(-0.1 s)/s: |L| = 1 at 1 rad/s, PM = 90 - 5.7296 deg; phase -180 at 5 pi rad/s, GM = 5 pi
    data = json.loads(invoke("analyze", "exp(-0.1*s)/s", "--json").stdout)
    margins = data["margins"]
    assert margins["pm"] == pytest.approx(90 - 0.1 * 180 / math.pi, rel=1e-6)
    assert margins["wcp"] == pytest.approx(1.0, rel=1e-6)
    assert margins["gm"] == pytest.approx(5 * math.pi, rel=1e-6)
    assert margins["wcg"] == pytest.approx(5 * math.pi, rel=1e-6)
    assert margins["delay_margin"] == pytest.approx((math.pi / 2 - 0.1) / 1.0, rel=1e-6)
    assert data["stable"] is True and data["pole_plane"] == "s-from-fine-sampling"
    # the dominant root of s + exp(-0.1 s) = 0 is real: s = W(-0.1)/0.1 (Lambert W, principal branch)
    from scipy.special import lambertw

    dominant = float(np.real(lambertw(-0.1))) / 0.1
    poles = np.array([complex(*p) for p in data["closed_loop_poles"]])
    # the fine simulation's sample-and-hold adds about h/2 of dead time, which moves the root by ~0.2 %
    assert np.max(poles.real) == pytest.approx(dominant, rel=5e-3)
    assert data["closed_loop_step"]["steady_state"] == pytest.approx(1.0, rel=1e-9)
    assert data["simulation"]["step"] <= 1 / (20 * 5 * math.pi) * (1 + 1e-12)  # documented: 1/(20 w)


def test_analyze_sampled_loop_uses_the_recurrence():
    import control

    # P(s) = 2/(s+1) sampled by ZOH at 0.1 s is 0.1903/(z - 0.9048) (the textbook chapter's example 4.7.1);
    # with the Tustin PI the closed-loop poles are those of python-control's sampled loop
    data = json.loads(
        invoke("analyze", "2/(s+1)", "--controller", "pi:kp=1,ki=2", "--sample-time", "0.1", "--json").stdout
    )
    plant = control.sample_system(control.tf([2], [1, 1]), 0.1, method="zoh")
    # the textbook chapter's Tustin PI: C(z) = ((kp + ki T/2) z + (ki T/2 - kp)) / (z - 1)
    controller = control.tf([1 + 2 * 0.1 / 2, 2 * 0.1 / 2 - 1], [1, -1], 0.1)
    expected = control.feedback(controller * plant, 1).poles()
    poles = np.array([complex(*p) for p in data["closed_loop_poles"]])
    np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(expected), atol=1e-9)
    _gm, pm, _wcg, _wcp = control.margin(controller * plant)
    assert data["margins"]["pm"] == pytest.approx(pm, rel=1e-4)
    assert data["pole_plane"] == "z" and data["sample_time"] == 0.1 and data["method"] == "tustin"


def test_analyze_json_is_strict_json():
    data = invoke("analyze", "1/(s-1)", "--json").stdout
    parsed = json.loads(data, parse_constant=lambda name: pytest.fail(f"non-standard JSON constant {name}"))
    assert parsed["stable"] is False and parsed["closed_loop_step"] is None
    assert "unstable" in parsed["closed_loop_step_reason"]
    assert parsed["margins"]["delay_margin"] == "inf"  # no gain crossover: documented as the string "inf"


def test_analyze_human_output():
    result = invoke("analyze", "2*exp(-0.2*s)/(s+1)", "--controller", "pid:kp=3,ti=0.4,td=0.1")
    assert result.exit_code == 0, result.stderr
    assert "phase margin" in result.stdout and "settling time [s]" in result.stdout


@pytest.mark.parametrize(("seconds", "text"), [(2.5, "2.5 s"), (0.02, "20 ms"), (1e-4, "100 us"), (0.0, "0 s")])
def test_format_time(seconds, text):
    assert format_time(seconds) == text
