"""Nonlinear models (pidsynth.plant.model, plant kind ``model``): trim, linearization, errors.

The reference process is the quadruple tank of K. H. Johansson, "The quadruple-tank process: a
multivariable laboratory process with an adjustable zero", IEEE Trans. Control Systems Technology
8(3), 456-465, 2000. The references below are written here, independently of pidsynth: the
closed-form equilibrium (for given pump voltages, h3 = ((1-g2) k2 v2 / a3)^2 / (2 g), then
h1 = ((g1 k1 v1 + a3 sqrt(2 g h3)) / a1)^2 / (2 g), and likewise h4, h2), the right-hand side in
numpy for central finite differences, and the transmission zeros as the roots of the numerator
of det G(s) from numpy's characteristic polynomials.
"""

from __future__ import annotations

import json
import re
import textwrap

import numpy as np
import pytest
from typer.testing import CliRunner

from pidsynth.cli import app
from pidsynth.errors import ModelError, PlantError
from pidsynth.plant.model import InputDefinition, NonlinearModel, OutputDefinition, StateDefinition
from pidsynth.spec import load_spec, parse_spec
from pidsynth.spec.model import build_model, model_description, model_operating_point

runner = CliRunner()

AREAS = {"A1": 28.0, "A2": 32.0, "A3": 28.0, "A4": 32.0, "a1": 0.071, "a2": 0.057, "a3": 0.071, "a4": 0.057}
G, KC = 981.0, 0.50  # cm/s^2, V/cm
#: the paper's two settings: pump gains (cm^3/(V s)), valve ratios, pump voltages (V), rounded levels (cm)
SETTINGS = {
    "P-": {"k": (3.33, 3.35), "gamma": (0.70, 0.60), "v": (3.00, 3.00), "h": (12.4, 12.7, 1.8, 1.4)},
    "P+": {"k": (3.14, 3.29), "gamma": (0.43, 0.34), "v": (3.15, 3.15), "h": (12.6, 13.0, 4.8, 4.9)},
}
EQUATIONS = {
    "h1": "-a1/A1*sqrt(2*g*h1) + a3/A1*sqrt(2*g*h3) + gamma1*k1/A1*v1",
    "h2": "-a2/A2*sqrt(2*g*h2) + a4/A2*sqrt(2*g*h4) + gamma2*k2/A2*v2",
    "h3": "-a3/A3*sqrt(2*g*h3) + (1 - gamma2)*k2/A3*v2",
    "h4": "-a4/A4*sqrt(2*g*h4) + (1 - gamma1)*k1/A4*v1",
}


def tank_parameters(setting: str) -> dict[str, float | str]:
    s = SETTINGS[setting]
    parameters: dict[str, float | str] = {key: f"{value} cm^2" for key, value in AREAS.items()}
    parameters |= {"g": f"{G} cm/s^2", "kc": f"{KC} V/cm"}
    parameters |= {"k1": f"{s['k'][0]} cm^3/(V*s)", "k2": f"{s['k'][1]} cm^3/(V*s)"}
    return parameters | {"gamma1": s["gamma"][0], "gamma2": s["gamma"][1]}


def tank_model(setting: str, *, guesses=None, input_guess=None) -> NonlinearModel:
    guesses = SETTINGS[setting]["h"] if guesses is None else guesses
    return NonlinearModel.from_equations(
        states=[StateDefinition(f"h{i + 1}", "cm", guesses[i], (0.0, 20.0)) for i in range(4)],
        inputs=[InputDefinition(f"v{j + 1}", "V", (0.0, 10.0), input_guess) for j in range(2)],
        outputs=[OutputDefinition("y1", "kc*h1", "V"), OutputDefinition("y2", "kc*h2", "V")],
        equations=EQUATIONS,
        parameters=tank_parameters(setting),
        name=f"quadruple tank {setting}",
    )


def closed_form(setting: str, v: tuple[float, float], *, k1: float | None = None, gamma1: float | None = None):
    """The equilibrium levels (cm) for pump voltages v (V); k1, gamma1 override the setting's."""
    s = SETTINGS[setting]
    (k1_, k2), (g1_, g2), a = s["k"], s["gamma"], AREAS
    k1, g1 = k1 if k1 is not None else k1_, gamma1 if gamma1 is not None else g1_
    h3 = ((1 - g2) * k2 * v[1] / a["a3"]) ** 2 / (2 * G)
    h4 = ((1 - g1) * k1 * v[0] / a["a4"]) ** 2 / (2 * G)
    h1 = ((g1 * k1 * v[0] + a["a3"] * np.sqrt(2 * G * h3)) / a["a1"]) ** 2 / (2 * G)
    h2 = ((g2 * k2 * v[1] + a["a4"] * np.sqrt(2 * G * h4)) / a["a2"]) ** 2 / (2 * G)
    return np.array([h1, h2, h3, h4])


def rhs(setting: str, h: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The paper's equations in cm and s, in numpy."""
    s = SETTINGS[setting]
    (k1, k2), (g1, g2), a = s["k"], s["gamma"], AREAS
    q = {i: a[f"a{i}"] * np.sqrt(2 * G * h[i - 1]) for i in range(1, 5)}
    return np.array(
        [
            (-q[1] + q[3] + g1 * k1 * v[0]) / a["A1"],
            (-q[2] + q[4] + g2 * k2 * v[1]) / a["A2"],
            (-q[3] + (1 - g2) * k2 * v[1]) / a["A3"],
            (-q[4] + (1 - g1) * k1 * v[0]) / a["A4"],
        ]
    )


@pytest.fixture(scope="module", params=["P-", "P+"])
def setting(request):
    return request.param


@pytest.fixture(scope="module")
def model(setting):
    return tank_model(setting)


# ------------------------------------------------------------------------------ trim
def test_trim_with_given_inputs_is_the_closed_form_equilibrium(setting, model):
    v = SETTINGS[setting]["v"]
    point = model.trim(inputs={"v1": v[0], "v2": v[1]})
    np.testing.assert_allclose(point.states, closed_form(setting, v), rtol=1e-10)
    np.testing.assert_allclose(point.inputs, v, rtol=0)
    np.testing.assert_allclose(point.outputs, KC * closed_form(setting, v)[:2], rtol=1e-10)
    assert point.residual < 1e-12
    assert point.stable and not point.notes
    # the paper's rounded levels are within 0.2 cm of the exact equilibrium
    np.testing.assert_allclose(point.states, SETTINGS[setting]["h"], atol=0.2)


def test_trim_with_given_outputs_solves_for_the_inputs(setting, model):
    v = (2.7, 3.4)
    y = KC * closed_form(setting, v)[:2]
    point = model.trim(outputs={"y1": y[0], "y2": y[1]})
    np.testing.assert_allclose(point.inputs, v, rtol=1e-9)
    np.testing.assert_allclose(point.states, closed_form(setting, v), rtol=1e-9)


def test_trim_with_one_input_and_one_output(model, setting):
    v = (3.1, 2.9)
    y2 = KC * closed_form(setting, v)[1]
    point = model.trim(inputs={"v1": "3100 mV"}, outputs={"y2": f"{y2} V"})
    np.testing.assert_allclose(point.inputs, v, rtol=1e-9)


def test_trim_from_poor_guesses(setting):
    """Guesses far from the equilibrium (levels of 1 cm, pumps at 0.5 V) still converge."""
    model = tank_model(setting, guesses=(1.0, 1.0, 1.0, 1.0), input_guess=0.5)
    v = (3.0, 3.2)
    y = KC * closed_form(setting, v)[:2]
    point = model.trim(outputs={"y1": y[0], "y2": y[1]})
    np.testing.assert_allclose(point.inputs, v, rtol=1e-8)


# ------------------------------------------------------------------------------ linearization
def test_linearization_matches_central_finite_differences(setting, model):
    v = np.array(SETTINGS[setting]["v"])
    point = model.trim(inputs={"v1": v[0], "v2": v[1]})
    plant = model.linearize(point)
    h0 = np.array(point.states)
    step = 1e-5
    A = np.column_stack(
        [(rhs(setting, h0 + step * e, v) - rhs(setting, h0 - step * e, v)) / (2 * step) for e in np.eye(4)]
    )
    B = np.column_stack(
        [(rhs(setting, h0, v + step * e) - rhs(setting, h0, v - step * e)) / (2 * step) for e in np.eye(2)]
    )
    np.testing.assert_allclose(plant.A, A, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(plant.B, B, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(plant.C, [[KC, 0, 0, 0], [0, KC, 0, 0]], rtol=1e-14)
    np.testing.assert_array_equal(plant.D, np.zeros((2, 2)))
    assert plant.input_names == ("v1", "v2") and plant.output_names == ("y1", "y2")
    assert plant.input_units == ("V", "V") and plant.output_units == ("V", "V")
    # the paper's time constants T_i = A_i/a_i sqrt(2 h_i / g): the diagonal of A is -1/T_i
    T = np.array([AREAS[f"A{i}"] / AREAS[f"a{i}"] for i in range(1, 5)]) * np.sqrt(2 * h0 / G)
    np.testing.assert_allclose(np.diag(plant.A), -1 / T, rtol=1e-12)


def test_deviation_variables_static_gain(setting, model):
    """The plant's input and output are deviations: G(0) du is the change of the equilibrium's output."""
    v = np.array(SETTINGS[setting]["v"])
    plant = model.linearize(model.trim(inputs={"v1": v[0], "v2": v[1]}))
    du = np.array([1e-4, -2e-4])
    dy = KC * (closed_form(setting, tuple(v + du)) - closed_form(setting, tuple(v - du)))[:2] / 2
    np.testing.assert_allclose(plant.dc_gain() @ du, dy, rtol=1e-6)


def transmission_zeros(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Roots of det G(s) for a 2x2 strictly proper plant, from characteristic polynomials.

    G_ij(s) = n_ij(s)/d(s) with d = det(sI - A) and n_ij = det(sI - A + B_j C_i) - d; the zeros are
    the roots of n11 n22 - n12 n21 that do not cancel with roots of d.
    """
    d = np.poly(A)
    n = [[np.polysub(np.poly(A - np.outer(B[:, j], C[i])), d) for j in range(2)] for i in range(2)]
    numerator = np.polysub(np.polymul(n[0][0], n[1][1]), np.polymul(n[0][1], n[1][0]))
    numerator = np.trim_zeros(np.where(np.abs(numerator) < 1e-14 * np.max(np.abs(numerator)), 0, numerator), "f")
    roots = np.roots(numerator)
    poles = np.roots(d)
    return np.sort(np.array([r for r in roots if np.min(np.abs(poles - r)) > 1e-6 * max(1.0, abs(r))]).real)


def test_transmission_zero_moves_into_the_right_half_plane(setting, model):
    v = SETTINGS[setting]["v"]
    plant = model.linearize(model.trim(inputs={"v1": v[0], "v2": v[1]}))
    zeros = transmission_zeros(plant.A, plant.B, plant.C)
    assert zeros.size == 2
    if setting == "P-":
        assert np.all(zeros < 0)
        np.testing.assert_allclose(zeros, [-0.0597, -0.0175], atol=5e-4)  # the paper: -0.060, -0.018
    else:
        assert zeros[1] > 0 and zeros[0] < 0
        np.testing.assert_allclose(zeros, [-0.0562, 0.0128], atol=5e-4)  # the paper: -0.057, 0.013


def test_rga_sign_matches_the_valve_settings(setting, model):
    """The steady-state relative gain lambda11 = g1 g2 / (g1 + g2 - 1) (Johansson's eq. for the RGA)."""
    v = SETTINGS[setting]["v"]
    G0 = model.linearize(model.trim(inputs={"v1": v[0], "v2": v[1]})).dc_gain()
    g1, g2 = SETTINGS[setting]["gamma"]
    lam = G0[0, 0] * G0[1, 1] / np.linalg.det(G0)
    assert lam == pytest.approx(g1 * g2 / (g1 + g2 - 1), rel=1e-9)


# ------------------------------------------------------------------------------ model API
def test_with_parameters_changes_the_equilibrium_not_the_functions(model, setting):
    changed = model.with_parameters(gamma1=0.65, k1="3.5 cm^3/(V*s)")
    assert changed.f is model.f and changed.h is model.h
    v = SETTINGS[setting]["v"]
    expected = closed_form(setting, v, k1=3.5, gamma1=0.65)
    np.testing.assert_allclose(changed.trim(inputs={"v1": v[0], "v2": v[1]}).states, expected, rtol=1e-10)
    np.testing.assert_allclose(model.trim(inputs={"v1": v[0], "v2": v[1]}).states, closed_form(setting, v), rtol=1e-10)
    with pytest.raises(ModelError, match=r"no parameter named 'gama1'; did you mean 'gamma1'\?"):
        model.with_parameters(gama1=0.5)
    with pytest.raises(ModelError, match=r"does not match"):
        model.with_parameters(g="3 s")


def test_numeric_evaluation_of_f_and_h(model, setting):
    h, v = np.array([10.0, 11.0, 3.0, 2.0]), np.array([2.5, 3.5])
    np.testing.assert_allclose(model.derivative(h, v), rhs(setting, h, v), rtol=1e-13)
    np.testing.assert_allclose(model.output(h, v), KC * h[:2], rtol=1e-14)


def simple(equations, *, inputs=("v",), outputs=None, unit="", **extra):
    states = [StateDefinition(name, unit, 1.0) for name in equations]
    return NonlinearModel.from_equations(
        states=states,
        inputs=[InputDefinition(name, unit, (-10.0, 10.0)) for name in inputs],
        outputs=outputs or [OutputDefinition("y", next(iter(equations)))],
        equations=equations,
        **extra,
    )


def test_unstable_equilibrium_is_a_note_not_an_error():
    point = simple({"x": "x - v"}).trim(inputs={"v": 2.0})
    assert point.states == pytest.approx((2.0,)) and not point.stable
    assert len(point.notes) == 1 and "unstable" in point.notes[0] and "1 1/s" in point.notes[0]


def test_model_errors():
    with pytest.raises(
        ModelError, match=r"no equilibrium found: the residual is 2 \(in dx/dt of x\) at x = 1;"
    ) as info:
        simple({"x": "-x^2 - 1 + 0*v"}).trim(inputs={"v": 0.0})
    assert info.value.part == ("operating_point",)
    with pytest.raises(ModelError, match=r"Jacobian of the trim equations is singular"):
        simple({"x": "v - 1"}).trim(inputs={"v": 1.0})
    with pytest.raises(ModelError, match=r"needs input v = 20 , outside its limits|needs input v = 20, outside"):
        simple({"x": "-x + v"}).trim(outputs={"y": 20.0})
    with pytest.raises(ModelError, match=r"expected 1 operating-point value in total"):
        simple({"x": "-x + v"}).trim(inputs={"v": 1.0}, outputs={"y": 1.0})
    with pytest.raises(ModelError, match=r"no input named 'w'; the inputs are v"):
        simple({"x": "-x + v"}).trim(inputs={"w": 1.0})
    with pytest.raises(ModelError, match=r"state 'z' has no equation") as info:
        NonlinearModel.from_equations(
            states=[StateDefinition("x"), StateDefinition("z")],
            inputs=[InputDefinition("v")],
            outputs=[OutputDefinition("y", "x")],
            equations={"x": "-x + v"},
        )
    assert info.value.part == ("states", "z") and info.value.at_key
    with pytest.raises(ModelError, match=r"equation for an unknown state 'x2'; did you mean 'x'\?"):
        NonlinearModel.from_equations(
            states=[StateDefinition("x")],
            inputs=[InputDefinition("v")],
            outputs=[OutputDefinition("y", "x")],
            equations={"x": "-x + v", "x2": "-x2"},
        )
    with pytest.raises(ModelError, match=r"'sqrt' is a function or constant"):
        simple({"sqrt": "-sqrt + v"})
    with pytest.raises(ModelError, match=r"'v' is both one of the parameters and one of the inputs"):
        simple({"x": "-x + v"}, parameters={"v": 1.0})
    with pytest.raises(ModelError, match=r"undefined symbol 'q'") as info:
        simple({"x": "-x + q"})
    assert info.value.part == ("equations", "x") and info.value.position == 5
    with pytest.raises(ModelError, match=r"unknown unit 'furlong'") as info:
        simple({"x": "-x/T + v"}, parameters={"T": "3 furlong"})
    assert info.value.part == ("parameters", "T") and info.value.position == 2
    with pytest.raises(ModelError, match=r"the right-hand side is in m, but dx/dt is in m/s \(cm/s\)"):
        simple({"x": "-x + v"}, unit="cm")
    # the same model is accepted without the unit checks, or with the rate in the equation
    simple({"x": "-x + v"}, unit="cm", check_units=False)
    simple({"x": "(-x + v)/T"}, unit="cm", parameters={"T": "2 s"})
    # without any units, a rate is a plain number (per second implied)
    simple({"x": "-x + v"})


def test_plant_error_family():
    assert issubclass(ModelError, PlantError) and issubclass(ModelError, ValueError)


# ------------------------------------------------------------------------------ spec and CLI
EXAMPLES = (
    "examples/quadruple_tank_minimum_phase.pidsynth.yaml",
    "examples/quadruple_tank_nonminimum_phase.pidsynth.yaml",
)


@pytest.mark.parametrize("path", EXAMPLES)
def test_examples_validate_and_keep_the_model(path):
    result = runner.invoke(app, ["validate", path])
    assert result.exit_code == 0, result.stderr
    assert "2 inputs, 2 outputs, 4 states" in result.stdout
    spec = load_spec(path)
    model = build_model(spec)
    assert model is not None and model.state_names == ("h1", "h2", "h3", "h4")
    found = model_operating_point(spec)
    assert found is not None
    _, point = found
    if "nonminimum" in path:  # outputs given: y = kc h at the paper's levels 12.6 and 13.0 cm
        np.testing.assert_allclose(point.states[:2], [12.6, 13.0], rtol=1e-10)
    else:
        np.testing.assert_allclose(point.states, closed_form("P-", (3.0, 3.0)), rtol=1e-10)
    parameters, operating_point = model_description(spec)
    rows = {name: (value, unit) for name, value, unit in parameters}
    assert rows["A1"] == (pytest.approx(28.0), "cm^2") and rows["kc"] == (pytest.approx(0.5), "V/cm")
    at = {name: (value, unit) for name, value, unit in operating_point}
    assert at["h1"] == (pytest.approx(point.states[0]), "cm")


def test_other_plant_kinds_have_no_model():
    spec = parse_spec("plant: {expression: '1/(s+1)'}\n")
    assert build_model(spec) is None and model_operating_point(spec) is None and model_description(spec) == ((), ())


BASE = textwrap.dedent(
    """\
    plant:
      model:
        parameters:
          T: 20 s
          K: 2 cm/V
        states:
          h: {unit: cm, guess: 5}
        inputs:
          v: {unit: V, limits: [0, 10]}
        outputs:
          y: {expression: h, unit: cm}
        equations:
          h: "(-h + K*v)/T"
        operating_point:
          inputs: {v: 2}
    requirements:
      - {type: stability, min_decay_rate: 0}
    """
)


def check_bad(tmp_path, text: str, pattern: str, *, line: int, column: int, command: str = "validate"):
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    result = runner.invoke(app, [command, str(path)])
    assert result.exit_code == 2, (result.exit_code, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{path}:{line}:{column}: "), lines[0]
    assert re.search(pattern, lines[0]), lines[0]
    assert "Traceback" not in result.stderr + result.stdout


def test_base_spec_is_valid(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text(BASE, encoding="utf-8")
    result = runner.invoke(app, ["plant", str(path), "--json"])
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    # dh/dt = (-h + K v)/T with T = 20 s, K = 2 cm/V: A = -1/T, B = K/T in cm/(V s), C = 1
    np.testing.assert_allclose(data["A"], [[-0.05]], rtol=1e-14)
    np.testing.assert_allclose(data["B"], [[0.1]], rtol=1e-14)
    np.testing.assert_allclose(data["C"], [[1.0]], rtol=1e-14)


# positions in BASE: line 4 is "      T: 20 s" (value at column 10), line 7 the state h, line 13 the
# equation of h (its text starts at column 11, after the quote), line 14 the operating_point key
BAD = [
    (
        '"(-h + K*v)/T"',
        '"(-h + K*h5)/T"',
        r"equations\.h: undefined symbol 'h5' \(the states are h; the inputs are v;",
        13,
        19,
    ),
    ("T: 20 s", "T: 20 furlong", r"parameters\.T: unknown unit 'furlong'", 4, 13),
    ("T: 20 s", "T: 20 s^", r"parameters\.T: expected an integer exponent", 4, 15),
    ("{unit: cm, guess: 5}", "{unit: cm^, guess: 5}", r"states\.h\.unit: expected an integer exponent", 7, 20),
    (
        '"(-h + K*v)/T"',
        '"(-h + K*v)"',
        r"equations\.h: the right-hand side is in m, but dh/dt is in m/s \(cm/s\)",
        13,
        11,
    ),
    ('"(-h + K*v)/T"', '"(-h + T*v)/T"', r"equations\.h: cannot add m and kg\*m\^2/\(s\^2\*A\)", 13, 15),
    ('      h: "(-h + K*v)/T"\n', '      x: "-x"\n', r"equations\.x: equation for an unknown state 'x'", 13, 7),
    (
        "inputs: {v: 2}",
        "inputs: {v: 20}",
        r"operating_point: the operating point needs input v = 20 V, outside its limits \[0, 10\] V",
        14,
        5,
    ),
    ("inputs: {v: 2}", "outputs: {y: 30}", r"operating_point: the operating point needs input v = 15 V", 14, 5),
    ("inputs: {v: 2}", "inputs: {w: 2}", r"operating_point\.inputs\.w: no input named 'w'; the inputs are v", 15, 16),
    (
        "inputs: {v: 2}",
        "inputs: {v: 2 s}",
        r"operating_point\.inputs\.v: the unit 's' \(s\) does not match 'V'",
        15,
        21,
    ),
    ("inputs: {v: 2}", "inputs: {}", r"operating_point: expected 1 operating-point value in total", 14, 5),
    ("guess: 5}", "guess: 5 s}", r"states\.h\.guess: the unit 's' \(s\) does not match 'cm'", 7, 30),
    (
        "      K: 2 cm/V\n",
        "      K: 2 cm/V\n      sqrt: 2\n",
        r"parameters\.sqrt: 'sqrt' is a function or constant",
        6,
        7,
    ),
]


@pytest.mark.parametrize("old, new, pattern, line, column", BAD)
def test_bad_models_are_one_line_at_the_field(tmp_path, old, new, pattern, line, column):
    assert old in BASE
    check_bad(tmp_path, BASE.replace(old, new), pattern, line=line, column=column)


def test_no_equilibrium_and_singular_jacobian_via_cli(tmp_path):
    no_root = BASE.replace('h: "(-h + K*v)/T"', 'h: "(-h^2/(1 cm) - 1 cm + 0*K*v)/T"')
    # '1 cm' is no number of the grammar: the parser says so at the character
    check_bad(tmp_path, no_root, r"expected an operator .* before 'cm'", line=13, column=20)
    no_root = BASE.replace('h: "(-h + K*v)/T"', 'h: "(-h*h/K/v - K*v)/T"')
    check_bad(
        tmp_path,
        no_root,
        r"operating_point: no equilibrium found: the residual is 0.512 \(in dx/dt of h\) at h = 5 cm",
        line=14,
        column=5,
    )
    # with v = 2 V, dh/dt = 0 whatever h is: every level is an equilibrium
    singular = BASE.replace('h: "(-h + K*v)/T"', 'h: "K*(v - 2*w)/T"')
    singular = singular.replace("    parameters:\n", "    parameters:\n      w: 1 V\n")
    check_bad(tmp_path, singular, r"operating_point: the Jacobian of the trim equations is singular", line=15, column=5)


def test_affine_equations_without_limits_are_linear():
    # the nonlinear verification is skipped for these: the linearization is the model
    assert NonlinearModel.from_equations(
        states=[StateDefinition("x", "", 1.0)],
        inputs=[InputDefinition("v", "", None)],
        outputs=[OutputDefinition("y", "x")],
        equations={"x": "-2*x + 3*v + 1"},
    ).is_linear
    assert not simple({"x": "-2*x + 3*v"}).is_linear  # its input is limited to [-10, 10]
    assert not NonlinearModel.from_equations(
        states=[StateDefinition("x", "", 1.0)],
        inputs=[InputDefinition("v", "", None)],
        outputs=[OutputDefinition("y", "x")],
        equations={"x": "-sqrt(x) + v"},
    ).is_linear
