"""The X–Y–θ stage written as equations (the packaged ``xytheta-stage-model`` spec) against the built-in stage.

The reference is :func:`pidsynth.plant.xytheta.xytheta_plant`, called here with
``XYThetaParameters`` and ``XYThetaLags`` built directly (not through the
built-in spec); the model file's parameters are the chapter's symbols
(``XYThetaParameters.symbols()``: ``M``, ``k_x``, ``d_theta``, ...) plus the
amplifier time constant ``tau_a``. Both plants have the states
``(x, x', y, y', θ, θ')``, then the amplifier lags, then the sensor lags, so
their matrices are compared entry by entry; frequency responses, DC gains and
delays too. ``pidsynth demo`` and ``pidsynth demo --model`` run once each.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from pidsynth.cli import app
from pidsynth.plant.xytheta import XYThetaLags, XYThetaParameters, xytheta_plant
from pidsynth.spec import load_spec, packaged_spec_path, packaged_specs
from pidsynth.spec.model import ModelOutputSpec, ModelStateSpec, build_model, model_plant
from pidsynth.spec.plant import build_plant

runner = CliRunner()
RTOL = 1e-12
OMEGA = np.logspace(0, 5, 400)  # 0.16 Hz to 16 kHz: the three resonances near 50-60 Hz and the amplifier lag
SYMBOLS = XYThetaParameters.symbols()  # field name -> the chapter's symbol, the model file's parameter name
DEMO_PARAMETERS = XYThetaParameters().replace(lever_x=0.002, lever_y=0.002)  # the demo's stage
DEMO_LAGS = XYThetaLags(amplifier_time_constant=1e-4, computation_delay=1e-4)


@pytest.fixture(scope="module")
def spec():
    return load_spec(packaged_spec_path("xytheta-stage-model"))


def assert_same_plant(model, reference) -> None:
    """Matrices entry by entry (exact zeros stay zeros), then responses, DC gains, delays, names and units."""
    for name in "ABCD":
        got, want = getattr(model, name), getattr(reference, name)
        assert got.shape == want.shape, name
        np.testing.assert_allclose(got, want, rtol=RTOL, atol=0, err_msg=name)
    np.testing.assert_allclose(model.frequency_response(OMEGA), reference.frequency_response(OMEGA), rtol=RTOL)
    np.testing.assert_allclose(model.dc_gain(), reference.dc_gain(), rtol=RTOL, atol=0)
    assert model.input_delay == reference.input_delay and model.output_delay == reference.output_delay
    assert model.input_names == reference.input_names and model.output_names == reference.output_names
    assert model.input_units == reference.input_units and model.output_units == reference.output_units


def test_the_model_file_is_packaged_next_to_the_stage(spec):
    assert {"xytheta-stage", "xytheta-stage-model"} <= set(packaged_specs())
    assert spec.plant.kind == "model"
    # every physical parameter of the stage under its symbol, plus the amplifier time constant
    assert set(spec.plant.model.parameters) == {*SYMBOLS.values(), "tau_a"}


def test_the_model_file_has_the_demo_problem(spec):
    stage = load_spec(packaged_spec_path("xytheta-stage"))
    for key in ("sample_time", "controller", "scenarios", "horizon", "requirements", "objective", "start", "solver"):
        assert getattr(spec, key) == getattr(stage, key), key
    assert spec.outputs == stage.outputs


def test_the_linearization_is_the_builtin_stage(spec):
    plant = build_plant(spec)
    assert plant.nstates == 9
    assert_same_plant(plant, xytheta_plant(DEMO_PARAMETERS, lags=DEMO_LAGS))
    # and the plant the built-in demo spec builds, names, units and all
    assert_same_plant(plant, build_plant(load_spec(packaged_spec_path("xytheta-stage"))))


@pytest.mark.parametrize(
    "changes",
    [
        {"mass": 0.55, "inertia": 3.1e-4, "lever_x": 0.02, "lever_y": 0.02},  # the default 20 mm levers
        {"stiffness_x": 1.5e4, "stiffness_y": 2.9e4, "stiffness_theta": 41.0, "damping_theta": 2e-2},
        {"damping_x": 7.0, "damping_y": 1.0, "force_constant_x": 2.2, "force_constant_y": 4.1},
        {"force_constant_theta": 5.0, "lever_theta": 0.04, "lever_x": 0.0, "lever_y": 0.011},  # a zero lever
    ],
)
def test_changed_parameters_linearize_to_the_builtin_stage(spec, changes):
    model = build_model(spec)
    assert model is not None
    # SI numbers: with_parameters takes a bare number as the SI value
    changed = model.with_parameters(**{SYMBOLS[name]: value for name, value in changes.items()}, tau_a=2.5e-4)
    point = changed.trim(inputs={"u_x": 0.0, "u_y": 0.0, "u_theta": 0.0})
    expected = xytheta_plant(
        DEMO_PARAMETERS.replace(**changes),
        lags=XYThetaLags(amplifier_time_constant=2.5e-4, computation_delay=1e-4),
    )
    assert_same_plant(changed.linearize(point), expected)


def test_a_sensor_lag_is_one_more_state_per_output(spec):
    """The form the model file's comment gives for a sensor: ``x_m`` in um, ``(x - x_m)/tau_s``, output ``x_m``."""
    section = spec.plant.model
    sensors = {"x": ("x_m", "um"), "y": ("y_m", "um"), "theta": ("theta_m", "mrad")}
    sensed = section.model_copy(
        update={
            "parameters": {**section.parameters, "tau_s": "50 us"},
            "states": {**section.states, **{name: ModelStateSpec(unit=unit) for name, unit in sensors.values()}},
            "equations": {**section.equations, **{m: f"({out} - {m})/tau_s" for out, (m, _) in sensors.items()}},
            "outputs": {out: ModelOutputSpec(expression=m, unit=unit) for out, (m, unit) in sensors.items()},
        }
    )
    plant = model_plant(spec, sensed, ("plant", "model"))
    lags = XYThetaLags(amplifier_time_constant=1e-4, sensor_time_constant=5e-5, computation_delay=1e-4)
    assert plant.nstates == 12
    assert_same_plant(plant, xytheta_plant(DEMO_PARAMETERS, lags=lags))


def test_a_robust_model_of_the_stage_file_is_the_builtin_stage_with_those_parameters():
    """The spec path of robust models: a listed parameter set, written in its units, trimmed and linearized."""
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import parse_spec

    text = packaged_spec_path("xytheta-stage-model").read_text()
    robust = "\nrobust:\n  models:\n    - {M: 480 g, k_theta: '-10 %', d_x: 3 mm, tau_a: 150 us}\n"
    problem = problem_from_spec(parse_spec(text + robust, source="stage-model.yaml"))
    assert problem.model_labels == ("nominal", "M=0.48kg,k_theta-10%,d_x=3mm,tau_a=0.15ms")  # in the units of the file
    expected = xytheta_plant(
        DEMO_PARAMETERS.replace(mass=0.48, stiffness_theta=36.0 * 0.9, lever_x=0.003),
        lags=XYThetaLags(amplifier_time_constant=1.5e-4, computation_delay=1e-4),
    )
    assert_same_plant(problem.models[1], expected)


# ------------------------------------------------------------------------------ the demo both ways
@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """``pidsynth demo`` and ``pidsynth demo --model``, once each: (exit code, result.json) by name."""
    out = {}
    for name, extra in (("builtin", []), ("model", ["--model"])):
        folder = tmp_path_factory.mktemp(f"demo-{name}")
        result = runner.invoke(app, ["demo", *extra, "--out", str(folder), "--quiet"])
        out[name] = (result.exit_code, json.loads((folder / "result.json").read_text()))
    return out


@pytest.mark.slow
def test_demo_from_the_model_file_meets_every_requirement(demos):
    code, result = demos["model"]
    assert code == 0 and result["status"] == "met"
    assert result["name"] == "xytheta-stage-model" and result["plant"]["states"] == 9
    assert result["requirements"] and all(r["met"] for r in result["requirements"])


@pytest.mark.slow
def test_demo_from_the_model_file_finds_the_builtin_gains(demos):
    (code, builtin), (_, model) = demos["builtin"], demos["model"]
    assert code == 0 and builtin["status"] == model["status"] == "met"
    # one linear plant, one NLP: the same optimum (to far below any tolerance of the solver)
    assert [lp["name"] for lp in model["loops"]] == [lp["name"] for lp in builtin["loops"]]
    for mine, theirs in zip(model["loops"], builtin["loops"]):
        for key in ("kp", "ki", "kd", "tf"):
            assert math.isclose(mine[key], theirs[key], rel_tol=1e-9, abs_tol=1e-15), key
    assert model["objective"]["verified"] == pytest.approx(builtin["objective"]["verified"], rel=1e-9)
    assert [(r["name"], r["met"]) for r in model["requirements"]] == [
        (r["name"], r["met"]) for r in builtin["requirements"]
    ]
