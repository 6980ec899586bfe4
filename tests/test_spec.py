"""Tests of the YAML spec: schema, loader errors (FILE:LINE:COL), plant building, resolution.

Expected error positions are computed from the YAML text in the test itself
(the 1-based column of a marker substring on the given line), never taken
from the loader. Unit conversions are checked against closed forms
(6 dB = 10^(6/20), 45 deg = pi/4, 1 um = 1e-6 m).
"""

from __future__ import annotations

import math
import re
import textwrap

import numpy as np
import pytest
from ruamel.yaml import YAML

from pidsynth.errors import SpecError
from pidsynth.plant.xytheta import xytheta_plant
from pidsynth.spec import (
    Spec,
    build_plant,
    load_spec,
    packaged_spec_path,
    packaged_specs,
    parse_spec,
    resolve,
    spec_error,
)

FULL_SPEC = textwrap.dedent(
    """\
    schema: 1
    name: xytheta-stage
    plant:
      xytheta_stage:
        parameters: {mass: 0.4 kg, stiffness_x: 20 N/mm, lever_theta: 25 mm}
        allocation: [[3, 0, -2.1213], [0, 3, 2.1213], [0.06, -0.06, 0.075]]
        lags: {amplifier: 0.1 ms, sensor: 0 s, computation_delay: 0 s}
      inputs: [u_x, u_y, u_theta]
      outputs: [x, y, theta]
      input_units: [A, A, A]
      output_units: [um, um, mrad]
    sample_time: 0.1 ms
    controller:
      method: tustin
      prewarp: null
      loops:
        - name: x
          output: x
          input: u_x
          structure: pid
          derivative_filter: {ratio: 10}
          setpoint_weights: {b: 0.5, c: 0.0}
          bounds: {kp: [0, 100], ki: [0, 1e6], kd: [0, .inf]}
          fixed: {kp: 1.0}
          gains: {kp: 1, ki: 2, kd: 0.1, tf: 1e-4}
        - {name: y, output: 1, input: u_y, structure: pi}
        - {name: theta, output: theta, derivative_filter: {time_constant: 0.1 ms}}
    scenarios:
      - name: step-x
        type: reference_step
        loop: x
        size: 10 um
      - {type: load_step, input: u_y, size: 100 mA}
      - {loop: theta, size: 1 mrad}
    horizon: 50 ms
    requirements:
      - {type: overshoot, limit: 5 %, loops: all, scenarios: [step-x]}
      - {type: rise_time, limit: 5 ms, levels: [10 %, 90 %]}
      - {type: settling_time, limit: 20 ms, hard: false, weight: 2}
      - {type: steady_state_error, limit: 0.01}
      - {type: gain_margin, limit: 6 dB}
      - {type: phase_margin, limit: 45 deg, loops: [x, y]}
      - {type: ms, limit: 1.6}
      - {type: mt, limit: 1.3}
      - {type: peak_control, limit: 500 mA, inputs: [u_x]}
      - {type: coupling, limit: 10 %}
      - {type: stability, min_decay_rate: 50}
    objective:
      type: itae
      scenarios: {step-x: 1.0, load-u_y: 0.5}
      loops: null
      effort_weight: 0.01
    start:
      rules: all
      multistart: 2
      seed: 7
    solver:
      max_iterations: 200
      time_limit: 2 min
      tolerance: 1e-7
      frequency_points: 150
    verification:
      frequency_points: 3000
      oversample: 4
      tolerance: 1e-4
    outputs:
      export: [json, c, st]
      report: false
    """
)

SISO = 'plant:\n  expression: "2*exp(-0.2*s)/(s+1)"\n'


def dump_yaml(data: object) -> str:
    import io

    stream = io.StringIO()
    YAML(typ="safe", pure=True).dump(data, stream)
    return stream.getvalue()


# ------------------------------------------------------------------------------ valid specs
def test_full_spec_values():
    spec = parse_spec(FULL_SPEC, source="full.yaml")
    assert spec.name == "xytheta-stage"
    assert spec.sample_time == pytest.approx(1e-4)
    assert spec.horizon == pytest.approx(0.05)
    assert spec.plant.kind == "xytheta_stage"
    stage = spec.plant.xytheta_stage
    assert stage.parameters["stiffness_x"] == pytest.approx(2.0e4)  # 20 N/mm
    assert stage.parameters["lever_theta"] == pytest.approx(0.025)
    assert stage.lags.amplifier == pytest.approx((1e-4,))
    loop = spec.controller.loops[0]
    assert loop.bounds.kd == (0.0, math.inf)
    assert loop.setpoint_weights.b == 0.5 and loop.setpoint_weights.c == 0.0
    assert spec.controller.loops[2].derivative_filter.time_constant == pytest.approx(1e-4)
    assert spec.controller.loops[2].derivative_filter.ratio is None
    req = {r.type: r for r in spec.requirements}
    assert req["overshoot"].limit == pytest.approx(0.05)
    assert req["rise_time"].levels == pytest.approx((0.1, 0.9))
    assert req["settling_time"].band == pytest.approx(0.02)  # documented default
    assert req["settling_time"].hard is False and req["settling_time"].weight == 2.0
    assert req["gain_margin"].limit == pytest.approx(10 ** (6 / 20))
    assert req["gain_margin"].limit_db == pytest.approx(6.0)
    assert req["phase_margin"].limit == pytest.approx(math.pi / 4)
    assert req["phase_margin"].loops == ("x", "y")
    assert req["stability"].min_decay_rate == 50.0 and req["stability"].limit is None
    assert spec.objective.type == "itae" and spec.objective.scenarios == {"step-x": 1.0, "load-u_y": 0.5}
    assert spec.solver.time_limit == pytest.approx(120.0)
    assert spec.outputs.export == ("json", "c", "st") and spec.outputs.report is False


def test_full_spec_round_trips_through_yaml():
    spec = parse_spec(FULL_SPEC)
    data = spec.to_data()
    again = parse_spec(dump_yaml(data))
    assert again.to_data() == data
    assert again.model_dump() == spec.model_dump()
    # sizes and current limits written with units mean the same after the round trip
    first, second = resolve(spec), resolve(again)
    assert [sc.size for sc in second.scenarios] == [sc.size for sc in first.scenarios]
    assert [r.limit for r in second.requirements] == [r.limit for r in first.requirements]


def test_units_are_kept_for_specs_built_in_python():
    spec = Spec.model_validate(
        {
            "plant": {"expression": "1/(s+1)", "output_units": ["um"], "input_units": ["A"]},
            "scenarios": [{"size": "10 um"}, {"type": "load_step", "input": 0, "size": "250 mA"}],
            "requirements": [{"type": "peak_control", "limit": "1500 mA"}],
        }
    )
    resolved = resolve(spec)
    assert [sc.size for sc in resolved.scenarios] == [pytest.approx(10.0), pytest.approx(0.25)]
    assert resolved.requirements[0].limit == pytest.approx(1.5)


def test_full_spec_resolves():
    resolved = resolve(parse_spec(FULL_SPEC))
    plant = resolved.plant
    assert plant.input_names == ("u_x", "u_y", "u_theta")
    assert plant.output_units == ("um", "um", "mrad")
    assert [(lp.name, lp.output, lp.input) for lp in resolved.loops] == [("x", 0, 0), ("y", 1, 1), ("theta", 2, 2)]
    gains = resolved.loops[0].stored_gains
    assert (gains.kp, gains.ki, gains.kd, gains.tf, gains.b, gains.c) == (1.0, 2.0, 0.1, 1e-4, 0.5, 0.0)
    sizes = {sc.name: (sc.type, sc.size, sc.loop, sc.input) for sc in resolved.scenarios}
    # 10 um on an output in um is 10; 100 mA on an input in A is 0.1; 1 mrad in mrad is 1
    assert sizes["step-x"] == ("reference_step", pytest.approx(10.0), 0, None)
    assert sizes["load-u_y"] == ("load_step", pytest.approx(0.1), None, 1)
    assert sizes["step-theta"] == ("reference_step", pytest.approx(1.0), 2, None)
    by_type = {r.spec.type: r for r in resolved.requirements}
    assert by_type["peak_control"].limit == pytest.approx(0.5) and by_type["peak_control"].inputs == (0,)
    assert by_type["phase_margin"].loops == (0, 1)
    assert by_type["overshoot"].scenarios == ("step-x",)
    assert by_type["stability"].limit == 50.0
    assert resolved.objective_weights == {"step-x": 1.0, "load-u_y": 0.5}
    assert resolved.start_rules is None


def test_minimal_spec_defaults():
    spec = parse_spec(SISO)
    assert spec.schema_version == 1 and spec.name is None and spec.sample_time is None
    assert spec.controller.method == "tustin" and spec.controller.prewarp is None and spec.controller.loops is None
    assert spec.scenarios is None and spec.horizon is None and spec.requirements == ()
    assert (spec.objective.type, spec.objective.scenarios, spec.objective.loops, spec.objective.effort_weight) == (
        "iae",
        None,
        None,
        0.0,
    )
    assert (spec.start.rules, spec.start.multistart, spec.start.seed) == ("all", 0, 0)
    assert (
        spec.solver.max_iterations,
        spec.solver.time_limit,
        spec.solver.tolerance,
        spec.solver.frequency_points,
        spec.solver.compile,
    ) == (300, 60.0, 1e-8, 120, "auto")
    assert (spec.verification.frequency_points, spec.verification.oversample, spec.verification.tolerance) == (
        4000,
        8,
        1e-3,
    )
    assert spec.outputs.export == ("json",) and spec.outputs.report is True
    resolved = resolve(spec)
    assert [(lp.name, lp.output, lp.input, lp.spec.structure) for lp in resolved.loops] == [("y", 0, 0, "pid")]
    assert resolved.loops[0].spec.derivative_filter.ratio == 10.0
    assert [(sc.name, sc.type, sc.size, sc.loop) for sc in resolved.scenarios] == [("step-y", "reference_step", 1.0, 0)]


def test_requirement_defaults_by_type():
    spec = parse_spec(
        SISO + "requirements:\n  - {type: settling_time, limit: 1 s}\n  - {type: rise_time, limit: 1}\n"
        "  - {type: phase_margin, limit: 60}\n  - {type: peak_control, limit: 3}\n"
    )
    settling, rise, pm, peak = spec.requirements
    assert settling.band == pytest.approx(0.02) and settling.levels is None
    assert rise.levels == pytest.approx((0.1, 0.9)) and rise.band is None
    assert pm.limit == pytest.approx(math.pi / 3)  # a bare phase margin is in degrees
    assert peak.inputs == "all" and peak.hard is True and peak.weight == 1.0


def test_spec_is_frozen():
    spec = parse_spec(SISO)
    with pytest.raises(Exception, match="frozen"):
        spec.sample_time = 1.0  # type: ignore[misc]


# ------------------------------------------------------------------------------ malformed specs
# (yaml text, line, marker on that line whose first character is the expected column
#  (None: column 1), field path ("" for none), message regex)
BAD_SPECS = [
    pytest.param(
        SISO + "sample_time: abc\n", 3, "abc", "sample_time", r"expected a number with a time unit", id="not-a-time"
    ),
    pytest.param(
        SISO + "sample_time: [1, 2]\n", 3, "[1", "sample_time", r"expected a time .* found a list", id="list-for-time"
    ),
    pytest.param(SISO + "sample_time: true\n", 3, "true", "sample_time", r"found the boolean true", id="bool-for-time"),
    pytest.param(
        SISO + "sampel_time: 1 ms\n",
        3,
        None,
        "sampel_time",
        r"unknown key 'sampel_time'; did you mean 'sample_time'\?",
        id="unknown-key",
    ),
    pytest.param(
        SISO + "controller:\n  lops: []\n",
        4,
        "lops",
        "controller.lops",
        r"did you mean 'loops'\?",
        id="unknown-nested-key",
    ),
    pytest.param(
        "name: demo\nsample_time: 1 ms\n", 1, None, "plant", r"required key 'plant' is missing", id="missing-plant"
    ),
    pytest.param(
        "plant:\n  fopdt: {K: 2}\n", 2, "fopdt", "plant.fopdt.T", r"required key 'T' is missing", id="missing-key"
    ),
    pytest.param(
        SISO + "  fopdt: {K: 2, T: 1}\n",
        3,
        "fopdt",
        "plant.fopdt",
        r"two plant kinds, 'expression' and 'fopdt'",
        id="two-plant-kinds",
    ),
    pytest.param(
        "plant:\n  inputs: [u]\n", 1, None, "plant", r"exactly one plant kind .* found none", id="no-plant-kind"
    ),
    pytest.param(
        SISO + "sample_time: 5 parsecs\n", 3, "5 parsecs", "sample_time", r"unknown unit 'parsecs'", id="bad-unit"
    ),
    pytest.param(
        SISO + "sample_time: 20 kg\n",
        3,
        "20 kg",
        "sample_time",
        r"'kg' is a mass, expected a time",
        id="wrong-dimension",
    ),
    pytest.param(
        "plant:\n  fopdt: {K: 2, T: -1 s}\n",
        2,
        "-1 s",
        "plant.fopdt.T",
        r"expected a time > 0 s, found '-1 s'",
        id="negative-time-constant",
    ),
    pytest.param("plant:\n  fopdt: {K: 2, T: .nan}\n", 2, ".nan", "plant.fopdt.T", r"finite", id="nan"),
    pytest.param(
        'plant:\n  expression: "2*exp(-0.2*s)/(s+q)"\n',
        2,
        "q)",
        "plant.expression",
        r"unknown identifier 'q'",
        id="bad-expression",
    ),
    pytest.param(
        "plant:\n  expression: 2*exp(-0.2*s)/((s+1)\n",
        2,
        "((",
        "plant.expression",
        r"\(",
        id="unbalanced-expression-plain",
    ),
    pytest.param(
        "plant:\n  xytheta_stage:\n    allocation: [[1, 0], [0, 1]]\n",
        3,
        "[[",
        "plant.xytheta_stage.allocation",
        r"3x3 allocation matrix .* found 2x2",
        id="allocation-2x2",
    ),
    pytest.param(
        "plant:\n  xytheta_stage:\n    allocation: [[1, 0, 0], [0, 1], [0, 0, 1]]\n",
        3,
        "[0, 1]",
        "plant.xytheta_stage.allocation[1]",
        r"needs 3 entries",
        id="allocation-ragged",
    ),
    pytest.param(
        SISO + "controller:\n  loops:\n    - output: z\n",
        5,
        "z",
        "controller.loops[0].output",
        r"no output named 'z'; the outputs are y",
        id="missing-output",
    ),
    pytest.param(
        SISO + "controller:\n  loops:\n    - {output: 3}\n",
        5,
        "3",
        "controller.loops[0].output",
        r"output index 3 is out of range",
        id="output-index",
    ),
    pytest.param(
        SISO + "controller:\n  loops:\n    - {name: a, output: 0}\n    - {name: a, output: 0}\n",
        6,
        "a,",
        "controller.loops[1].name",
        r"duplicate loop name 'a'",
        id="duplicate-loop",
    ),
    pytest.param(
        SISO + "requirements:\n  - {type: overshoot, limit: 5 %, loops: [x]}\n",
        4,
        "x]",
        "requirements[0].loops[0]",
        r"no loop named 'x'; the loops are y",
        id="unknown-loop",
    ),
    pytest.param(
        SISO + "requirements:\n  - {type: overshot, limit: 5 %}\n",
        4,
        "overshot",
        "requirements[0].type",
        r"did you mean 'overshoot'\?",
        id="unknown-requirement",
    ),
    pytest.param(
        SISO + "requirements:\n  - {type: overshoot}\n",
        4,
        "{",
        "requirements[0].limit",
        r"required key 'limit' is missing",
        id="missing-limit",
    ),
    pytest.param(
        SISO + "requirements:\n  - {type: overshoot, limit: 5}\n",
        4,
        "5}",
        "requirements[0].limit",
        r"would mean 500 %",
        id="percent-without-sign",
    ),
    pytest.param(
        SISO + "requirements:\n  - {type: stability}\n",
        4,
        "{",
        "requirements[0].min_decay_rate",
        r"min_decay_rate",
        id="stability-needs-rate",
    ),
    pytest.param(
        SISO + "requirements:\n  - {type: gain_margin, limit: 0.5}\n",
        4,
        "0.5",
        "requirements[0].limit",
        r"gain margin >= 1",
        id="gain-margin-below-one",
    ),
    pytest.param(
        SISO + "requirements:\n  - {type: ms, limit: 1.5, scenarios: [step-y]}\n",
        4,
        "[step",
        "requirements[0].scenarios",
        r"time-domain requirements only",
        id="scenarios-on-ms",
    ),
    pytest.param(SISO + "sample_time: [1\n", 4, None, "", r"YAML syntax error: expected ',' or ']'", id="yaml-syntax"),
    pytest.param(SISO + "sample_time:\t1 ms\n", 3, "\t", "", r"tab character; indent with spaces", id="tab"),
    pytest.param("plant:\n\texpression: 1/(s+1)\n", 2, None, "", r"tab character", id="tab-indent"),
    pytest.param(
        SISO + "sample_time: 1 ms\nsample_time: 2 ms\n",
        4,
        None,
        "sample_time",
        r"duplicate key 'sample_time' \(first given on line 3\)",
        id="duplicate-key",
    ),
    pytest.param("", 1, None, "", r"the spec is empty", id="empty-file"),
    pytest.param("# just a comment\n", 1, None, "", r"the spec is empty", id="comment-only"),
    pytest.param(
        "- plant\n- sample_time\n",
        1,
        None,
        "",
        r"must be a mapping of sections .* found a list of 2 items",
        id="top-level-list",
    ),
    pytest.param("plant\n", 1, None, "", r"must be a mapping .* found the string 'plant'", id="top-level-string"),
    pytest.param(SISO + "schema: 2\n", 3, "2", "schema", r"expected schema 1", id="schema-version"),
    pytest.param(
        SISO + "x: !!python/object/apply:os.system [echo hi]\n",
        3,
        "!!python",
        "",
        r"unsupported YAML tag",
        id="python-tag",
    ),
    pytest.param(
        SISO + "controller: {loops: [{output: 0, structure: pi, fixed: {kd: 1}}]}\n",
        3,
        "kd",
        "controller.loops[0].fixed.kd",
        r"'pi' loop has no kd",
        id="gain-not-in-structure",
    ),
    pytest.param(
        SISO + "controller: {loops: [{output: 0, derivative_filter: {time_constant: 1 ms, optimize: true}}]}\n",
        3,
        "optimize",
        "controller.loops[0].derivative_filter.optimize",
        r"set by its ratio N; give 'ratio'",
        id="optimized-filter-with-time-constant",
    ),
    pytest.param(
        SISO + "controller: {loops: [{output: 0, derivative_filter: {ratio: 10, ratio_range: [2, 20]}}]}\n",
        3,
        "ratio_range",
        "controller.loops[0].derivative_filter.ratio_range",
        r"add 'optimize: true'",
        id="ratio-range-without-optimize",
    ),
    pytest.param(
        SISO + "controller: {loops: [{output: 0, derivative_filter: {optimize: true, ratio_range: [20, 2]}}]}\n",
        3,
        "[20",
        "controller.loops[0].derivative_filter.ratio_range",
        r"expected low <= high",
        id="ratio-range-reversed",
    ),
    pytest.param(
        SISO + "controller: {loops: [{output: 0, structure: pi, derivative_filter: {optimize: true}}]}\n",
        3,
        "optimize",
        "controller.loops[0].derivative_filter.optimize",
        r"'pi' loop has no derivative term",
        id="optimized-filter-on-pi",
    ),
    pytest.param(
        SISO + "controller: {loops: [{output: 0, derivative_filter: {ratio: 60, optimize: true}}]}\n",
        3,
        "60",
        "controller.loops[0].derivative_filter.ratio",
        r"start ratio within ratio_range \[2, 50\], found 60",
        id="start-ratio-outside-range",
    ),
    pytest.param(
        SISO + "controller: {loops: [{output: 0, derivative_filter: {optimize: true, ratio_range: [0, 20]}}]}\n",
        3,
        "[0",
        "controller.loops[0].derivative_filter.ratio_range",
        r"0 < low < high < .inf, found \[0, 20\]",
        id="ratio-range-from-zero",
    ),
    pytest.param(
        SISO + "controller: {prewarp: 50 Hz}\n",
        3,
        "50 Hz",
        "controller.prewarp",
        r"needs a sample_time",
        id="prewarp-continuous",
    ),
    pytest.param(
        SISO + "scenarios:\n  - {type: load_step, input: v}\n",
        4,
        "v}",
        "scenarios[0].input",
        r"no input named 'v'",
        id="unknown-input",
    ),
    pytest.param(
        SISO + "start: {multistart: -1}\n",
        3,
        "-1",
        "start.multistart",
        r"expected an integer >= 0, found -1",
        id="negative-integer",
    ),
    pytest.param(
        SISO + "solver: {compile: sometimes}\n",
        3,
        "sometimes",
        "solver.compile",
        r"expected one of 'auto', 'never' or 'always', found 'sometimes'",
        id="compile-mode",
    ),
    pytest.param(
        SISO + "outputs:\n  export: [c]\n",
        4,
        "[c]",
        "outputs.export",
        r"continuous-time design \(no sample_time\) has no recurrence to export",
        id="export-without-sample-time",
    ),
    pytest.param(
        "plant:\n  xytheta_stage: {parameters: {mas: 1 kg}}\n",
        2,
        "mas",
        "plant.xytheta_stage.parameters.mas",
        r"did you mean 'mass'\?",
        id="unknown-parameter",
    ),
    pytest.param(
        "plant:\n  transfer_function: {num: [1, 2, 3], den: [1, 1]}\n",
        2,
        "[1, 2",
        "plant.transfer_function.num",
        r"improper",
        id="improper-tf",
    ),
    pytest.param(
        "plant:\n  xytheta_stage: {}\n  outputs: [a, b]\n",
        3,
        "[a",
        "plant.outputs",
        r"expected 3 entries \(the plant has 3 outputs\), found 2",
        id="names-count",
    ),
    pytest.param(
        SISO + "start: {rules: [imc, zn-stepp]}\n",
        3,
        "zn-stepp",
        "start.rules[1]",
        r"unknown rule 'zn-stepp'; did you mean 'zn-step'\?$",
        id="unknown-rule",
    ),
    pytest.param(
        "plant:\n  xytheta_stage: {}\n  output_units: [um, um, um]\n",
        3,
        "um]",
        "plant.output_units[2]",
        r"expected an angle unit",
        id="unit-of-wrong-dimension",
    ),
    pytest.param(
        "plant:\n  expression: 1/(s+1)\n  output_units: [mm]\nscenarios:\n  - {size: 2 A}\n",
        5,
        "2 A",
        "scenarios[0].size",
        r"expected a length for output 'y' \(in mm\), found '2 A' \(a current\)",
        id="size-of-wrong-dimension",
    ),
]


def _expected_column(text: str, line: int, marker: str | None) -> int:
    if marker is None:
        return 1
    row = text.splitlines()[line - 1]
    assert marker in row, f"test table error: {marker!r} not on line {line}: {row!r}"
    return row.index(marker) + 1


@pytest.mark.parametrize(("text", "line", "marker", "field", "message"), BAD_SPECS)
def test_malformed_spec(text, line, marker, field, message):
    with pytest.raises(SpecError) as info:
        resolve(parse_spec(text, source="spec.yaml"))
    error = info.value
    column = _expected_column(text, line, marker)
    prefix = f"spec.yaml:{line}:{column}: " + (f"{field}: " if field else "")
    one_line = error.one_line()
    assert one_line.startswith(prefix), one_line
    assert re.search(message, one_line[len(prefix) :]), one_line
    assert "\n" not in one_line
    assert (error.file, error.line, error.column, error.field) == ("spec.yaml", line, column, field or None)


def test_first_error_in_file_order_is_reported():
    text = SISO + "sample_time: -1 s\nhorizon: -2 s\n"
    with pytest.raises(SpecError, match=r"^spec.yaml:3:14: sample_time: ") as info:
        parse_spec(text, source="spec.yaml")
    assert "horizon" not in str(info.value)


def test_python_tag_is_never_executed(tmp_path):
    marker = tmp_path / "pwned"
    text = SISO + f"x: !!python/object/apply:os.system ['touch {marker}']\n"
    with pytest.raises(SpecError):
        parse_spec(text)
    assert not marker.exists()


# ------------------------------------------------------------------------------ files and positions
def test_load_spec_from_file(tmp_path):
    path = tmp_path / "stage.yaml"
    path.write_text(SISO + "sample_time: 10 ms\n", encoding="utf-8")
    spec = load_spec(path)
    assert spec.sample_time == pytest.approx(0.01)
    assert spec.source == str(path)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p / "missing.yaml", r"no such file"),
        (lambda p: p, r"is a directory"),
    ],
    ids=["missing-file", "directory"],
)
def test_load_spec_unreadable(tmp_path, make, message):
    path = make(tmp_path)
    with pytest.raises(SpecError, match=message) as info:
        load_spec(path)
    assert info.value.one_line().startswith(f"{path}: ")


def test_load_spec_reports_file_name_in_errors(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(SISO + "horizon: 3 kg\n", encoding="utf-8")
    with pytest.raises(SpecError) as info:
        load_spec(path)
    assert info.value.one_line().startswith(f"{path}:3:10: horizon: ")


def test_position_and_spec_error():
    text = SISO + "controller:\n  loops:\n    - output: y\n      input: u\n"
    spec = parse_spec(text, source="s.yaml")
    assert spec.position("controller.loops[0].input") == (6, 14)
    assert spec.position(("controller", "loops", 0, "output")) == (5, 15)
    assert spec.position("controller.loops.0.structure") is None  # a default, not in the file
    error = spec_error(spec, "controller.loops[0].input", "input 'u' saturates")
    assert error.one_line() == "s.yaml:6:14: controller.loops[0].input: input 'u' saturates"
    # a field that took its default is reported at the nearest key written in the file
    error = spec_error(spec, "controller.loops[0].structure", "a PI would do")
    assert error.one_line() == "s.yaml:5:7: controller.loops[0].structure: a PI would do"


def test_spec_built_in_python_has_no_positions():
    spec = Spec.model_validate({"plant": {"fopdt": {"K": 1, "T": 2}}})
    assert spec.position("plant") is None
    assert spec_error(spec, "plant.fopdt", "too slow").one_line() == "<spec>: plant.fopdt: too slow"


# ------------------------------------------------------------------------------ plants
def _response(plant, omega):
    return plant.frequency_response(omega)[:, :, 0]


PLANT_TABLE = [
    # (plant section, s -> closed-form G(s) including the delay)
    ('expression: "2*exp(-0.2*s)/(s+1)"', lambda s: 2 * np.exp(-0.2 * s) / (s + 1)),
    (
        "transfer_function: {num: [4], den: [0.01, 0.17, 0.8, 1], delay: 50 ms}",
        lambda s: 4 * np.exp(-0.05 * s) / ((0.1 * s + 1) * (0.2 * s + 1) * (0.5 * s + 1)),
    ),
    ("fopdt: {K: 2, T: 1 s, L: 200 ms}", lambda s: 2 * np.exp(-0.2 * s) / (s + 1)),
    (
        "state_space: {A: [[0, 1], [-2, -3]], B: [[0], [1]], C: [[1, 0]], input_delay: 0.1}",
        lambda s: np.exp(-0.1 * s) / (s**2 + 3 * s + 2),
    ),
]


@pytest.mark.parametrize(("section", "formula"), PLANT_TABLE)
def test_build_plant_kinds(section, formula):
    plant = build_plant(parse_spec(f"plant:\n  {section}\n"))
    for omega in (0.1, 1.0, 7.0):
        assert _response(plant, [omega])[0, 0] == pytest.approx(formula(1j * omega), rel=1e-10)


def test_build_plant_names_units_and_pade():
    spec = parse_spec(
        'plant:\n  expression: "exp(-0.1*s)/(s+1)"\n  inputs: [valve]\n  outputs: [level]\n'
        "  input_units: ['%']\n  output_units: [m]\n  pade_order: 2\nname: tank\n"
    )
    plant = build_plant(spec)
    assert plant.input_names == ("valve",) and plant.output_names == ("level",)
    assert plant.input_units == ("%",) and plant.output_units == ("m",)
    assert plant.name == "tank" and not plant.has_delay and plant.delay_model == "pade-2"
    # second-order Padé of exp(-0.1 s): (1 - 0.05 s + s^2/1200) / (1 + 0.05 s + s^2/1200)
    s = 2j
    pade = (1 - 0.05 * s + s**2 / 1200) / (1 + 0.05 * s + s**2 / 1200)
    assert _response(plant, [2.0])[0, 0] == pytest.approx(pade / (s + 1), rel=1e-9)


def test_xytheta_units_rescale_outputs_and_inputs():
    spec = parse_spec("plant:\n  xytheta_stage: {}\n  output_units: [mm, nm, rad]\n  input_units: [mA, A, A]\n")
    plant = build_plant(spec)
    reference = xytheta_plant(output_scale=(1e3, 1e9, 1.0))
    omega = [5.0, 300.0]
    got = plant.frequency_response(omega)
    expected = reference.frequency_response(omega)
    expected[:, 0, :] *= 1e-3  # the first input counted in mA
    np.testing.assert_allclose(got, expected, rtol=1e-10)
    assert plant.output_units == ("mm", "nm", "rad") and plant.input_units == ("mA", "A", "A")


def test_xytheta_default_matches_the_model():
    plant = build_plant(parse_spec("plant:\n  xytheta_stage: {lags: {amplifier: [0.1 ms, 0.2 ms, 0.3 ms]}}\n"))
    from pidsynth.plant.xytheta import XYThetaLags

    reference = xytheta_plant(lags=XYThetaLags(amplifier_time_constant=(1e-4, 2e-4, 3e-4)))
    np.testing.assert_allclose(plant.frequency_response([50.0]), reference.frequency_response([50.0]), rtol=1e-12)
    assert plant.output_units == reference.output_units


# ------------------------------------------------------------------------------ resolution
def test_resolve_loops_by_index_and_default_input():
    text = (
        "plant:\n  state_space: {A: [[-1, 0], [0, -2]], B: [[1, 0], [0, 1]], C: [[1, 0], [0, 1]]}\n"
        "  inputs: [a, b]\n  outputs: [p, q]\ncontroller:\n  loops:\n    - {output: 1}\n"
        "    - {name: first, output: p, input: a}\n"
    )
    resolved = resolve(parse_spec(text))
    assert [(lp.name, lp.output, lp.input, lp.path) for lp in resolved.loops] == [
        ("q", 1, 1, "controller.loops[0]"),
        ("first", 0, 0, "controller.loops[1]"),
    ]


def test_resolve_rejects_an_input_paired_twice():
    text = (
        "plant:\n  state_space: {A: [[-1, 0], [0, -2]], B: [[1, 0], [0, 1]], C: [[1, 0], [0, 1]]}\n"
        "controller:\n  loops:\n    - {output: 0, input: 0}\n    - {output: 1, input: 0}\n"
    )
    with pytest.raises(SpecError, match=r"^spec.yaml:6:26: controller.loops\[1\].input: input 'u0' is already driven"):
        resolve(parse_spec(text, source="spec.yaml"))


@pytest.mark.parametrize(
    ("output_unit", "size", "expected"),
    [
        ("um", "10 um", 10.0),
        ("mm", "10 um", 0.01),
        ("um", "2.5", 2.5),
        ("", "10 um", 1e-5),
        ("mrad", "1 deg", math.pi / 0.18),
    ],
)
def test_step_size_in_the_signal_unit(output_unit, size, expected):
    units = f"  output_units: ['{output_unit}']\n" if output_unit else ""
    text = f"plant:\n  expression: 1/(s+1)\n{units}scenarios:\n  - {{size: '{size}'}}\n"
    resolved = resolve(parse_spec(text))
    assert resolved.scenarios[0].size == pytest.approx(expected, rel=1e-12)


# ------------------------------------------------------------------------------ packaged specs
def test_packaged_stage_spec_resolves():
    assert "xytheta-stage" in packaged_specs()
    resolved = resolve(load_spec(packaged_spec_path()))
    assert resolved.plant.input_names == ("u_x", "u_y", "u_theta")
    assert resolved.plant.output_units == ("um", "um", "mrad")
    assert resolved.sample_time == pytest.approx(2e-4)
    assert [lp.name for lp in resolved.loops] == ["x", "y", "theta"]
    assert {sc.name: sc.size for sc in resolved.scenarios} == {"step-x": 10.0, "step-y": 10.0, "step-theta": 0.2}


def test_unknown_packaged_spec():
    with pytest.raises(SpecError, match=r"no packaged spec named 'nope'; available: .*xytheta-stage"):
        packaged_spec_path("nope")
