"""JSON export: exact round trip, the result.json reader, write_exports, errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from export_cases import all_loops

from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains
from pidsynth.errors import SpecError
from pidsynth.export import (
    ImplementationOptions,
    loop_from_gains,
    loops_from_json,
    loops_from_result,
    render_json,
    simulate_controller,
    standard_excitation,
    write_exports,
)

LOOPS = [lp for _, lp in all_loops()]


def _result(dt: float | None = 0.002):
    """A result.json in the layout of pidsynth.results.result_dict (schema 1)."""
    g = PIDGains(kp=1.2, ki=4.0, kd=0.08, tf=0.02, b=0.7, c=0.0)
    rec = discretize_pid(g, dt or 0.002, "tustin")
    return {
        "schema": 1,
        "plant": {"inputs": ["u_x"], "outputs": ["x"], "input_units": ["A"], "output_units": ["um"]},
        "loops": [
            {
                "name": "x",
                "structure": "pid",
                "kp": g.kp,
                "ki": g.ki,
                "kd": g.kd,
                "tf": g.tf,
                "b": g.b,
                "c": g.c,
                "output": "x",
                "input": "u_x",
            }
        ],
        "discrete": {
            "sample_time": dt,
            "method": "tustin" if dt else None,
            "prewarp": None,
            "loops": [
                {"name": "x", "br": list(rec.br), "by": list(rec.by), "a": list(rec.a), "b": None, "one_dof": False}
            ]
            if dt
            else [],
        },
    }, rec


def test_round_trip_is_exact():
    assert loops_from_json(render_json(LOOPS)) == tuple(LOOPS)


def test_document_fields():
    doc = json.loads(render_json(LOOPS[:2]))
    assert doc["format"] == "pidsynth-controllers" and doc["schema"] == 1
    row = doc["loops"][0]
    assert row["br"] == list(LOOPS[0].br) and row["a"] == list(LOOPS[0].a)
    assert row["u_max"] == "inf" and row["u_min"] == "-inf"
    assert row["sample_time"] == LOOPS[0].dt and row["method"] == "tustin"


def test_from_result_dict_keeps_coefficients_units():
    data, rec = _result()
    opts = ImplementationOptions(
        u_min=-2.0, u_max=2.0, rate_limit=500.0, anti_windup="back_calculation", tracking_time=0.01
    )
    (loop,) = loops_from_result(data, opts)
    assert (loop.br, loop.by, loop.a, loop.dt) == (rec.br, rec.by, rec.a, 0.002)
    assert (loop.input_name, loop.input_unit, loop.output_name, loop.output_unit) == ("u_x", "A", "x", "um")
    assert (loop.u_min, loop.u_max, loop.rate_limit, loop.tracking_time) == (-2.0, 2.0, 500.0, 0.01)
    exc = standard_excitation(200, modes=False)
    np.testing.assert_allclose(
        simulate_controller(loops_from_result(data)[0], exc.r, exc.y),
        rec.simulate(exc.r, exc.y),
        rtol=1e-10,
        atol=1e-12,
    )


def test_write_exports_json_and_python(tmp_path):
    data, _ = _result()
    paths = write_exports(data, tmp_path, ["json", "python"])
    names = sorted(p.name for p in paths)
    assert names == ["controllers.json", "pidsynth_controllers.py"]
    assert all(p.parent == tmp_path / "export" for p in paths)
    assert loops_from_json((tmp_path / "export" / "controllers.json").read_text()) == loops_from_result(data)


@pytest.mark.parametrize(
    "data, match",
    [
        (_result(None)[0], "continuous-time design"),
        ({"schema": 1}, "expected a pidsynth result"),
        ({"discrete": {"sample_time": 0.1, "method": "tustin", "loops": [{"name": "x"}]}, "loops": []}, "missing"),
    ],
)
def test_bad_results(data, match):
    with pytest.raises(SpecError, match=match):
        loops_from_result(data)


@pytest.mark.parametrize(
    "text, match",
    [
        ("{", "does not parse"),
        ('{"format": "other"}', "format"),
        ('{"format": "pidsynth-controllers", "loops": [{"name": "x"}]}', "misses or mangles"),
    ],
)
def test_bad_json(text, match):
    with pytest.raises(SpecError, match=match):
        loops_from_json(text)


def test_unknown_target(tmp_path):
    with pytest.raises(SpecError, match="unknown export target"):
        write_exports(_result()[0], tmp_path, ["rust"])


def test_infinite_strings_read_back():
    doc = json.loads(render_json(LOOPS[:1]))
    assert math.isinf(loops_from_json(json.dumps(doc))[0].u_max)


def test_loop_from_gains_with_prewarp():
    g = PIDGains(kp=1.0, ki=3.0, kd=0.02, tf=0.005, c=0.0)
    loop = loop_from_gains("x", g, 0.001, "tustin", prewarp=200.0, options=ImplementationOptions(u_max=1.0, u_min=-1.0))
    rec = discretize_pid(g, 0.001, "tustin", prewarp=200.0)
    assert (loop.br, loop.by, loop.a, loop.u_max) == (rec.br, rec.by, rec.a, 1.0)
    assert rec.br != discretize_pid(g, 0.001, "tustin").br  # the pre-warp reached the coefficients


def test_loop_from_gains_refuses_bad_discretization():
    with pytest.raises(SpecError, match=r"loop x: .*tf > 0"):
        loop_from_gains("x", PIDGains(kp=1.0, kd=0.1, tf=0.0), 0.01, "tustin")
