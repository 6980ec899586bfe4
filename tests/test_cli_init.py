"""``pidsynth init``: starter specs that validate, resolve and run.

The reference values of the FOPDT starter come from python-control: the
exact ZOH plant 2/(s+1) with its 0.2 s delay as 20 whole samples of 10 ms and
the Tustin PI (the SIMC rule's kp = ki = 1.25 of the commented gains line).
"""

from __future__ import annotations

import json
import math

import pytest

from pidsynth.cli import main
from pidsynth.cli.init import StarterPlant, starter_spec
from pidsynth.pipeline import problem_from_spec
from pidsynth.spec import load_spec, parse_spec
from pidsynth.testing import check


@pytest.mark.parametrize(
    ("plant", "loops", "dt", "kinds"),
    [
        ("fopdt", 1, 0.01, {"stability", "overshoot", "settling_time", "phase_margin", "gain_margin", "ms"}),
        ("expression", 1, None, {"stability", "overshoot", "settling_time", "phase_margin", "ms"}),
        (
            "xytheta",
            3,
            2e-4,
            {
                "stability",
                "overshoot",
                "settling_time",
                "phase_margin",
                "gain_margin",
                "ms",
                "peak_control",
                "coupling",
            },
        ),
    ],
)
def test_init_writes_a_commented_spec_that_validates_and_resolves(tmp_path, capsys, plant, loops, dt, kinds):
    out = tmp_path / f"{plant}.pidsynth.yaml"
    assert main(["init", "--plant", plant, "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().err
    text = out.read_text()
    assert text.startswith("# pidsynth spec (schema 1).") and text.count("\n#") >= 5
    assert f"pidsynth run {out}" in text
    problem = problem_from_spec(load_spec(out))
    assert len(problem.loops) == loops
    assert problem.dt == (pytest.approx(dt) if dt else None)
    assert {r.kind for r in problem.requirements} == kinds
    assert main(["validate", str(out)]) == 0


def test_init_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "spec.pidsynth.yaml"
    out.write_text("mine\n")
    assert main(["init", "--out", str(out)]) == 2
    assert "exists; choose another --out or pass --force" in capsys.readouterr().err
    assert out.read_text() == "mine\n"
    assert main(["init", "--out", str(out), "--force"]) == 0
    assert "fopdt:" in out.read_text()


def test_init_to_stdout(capsys):
    assert main(["init", "--plant", "expression", "--out", "-"]) == 0
    text = capsys.readouterr().out
    assert parse_spec(text).plant.expression == "4/((0.1*s + 1)*(0.2*s + 1)*(0.5*s + 1))"


def test_init_unknown_plant_is_a_usage_error(tmp_path, capsys):
    assert main(["init", "--plant", "pendulum", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "pendulum" in capsys.readouterr().err
    with pytest.raises(ValueError, match="expected a starter plant among fopdt, expression, xytheta"):
        starter_spec("pendulum")


def test_default_output_name_is_collected_by_the_plugin():
    import fnmatch

    from pidsynth.cli.init import DEFAULT_OUT
    from pidsynth.pytest_plugin import DEFAULT_GLOB

    assert fnmatch.fnmatch(DEFAULT_OUT.name, DEFAULT_GLOB)


def test_fopdt_starter_with_its_commented_gains_passes_check(tmp_path):
    text = starter_spec(StarterPlant.FOPDT).replace("# gains: {kp: 1.25, ki: 1.25}", "gains: {kp: 1.25, ki: 1.25}")
    path = tmp_path / "s.pidsynth.yaml"
    path.write_text(text)
    verdict = check(path)
    assert verdict.met
    import control as ct

    s = ct.tf("s")
    loop = ct.c2d(1.25 + 1.25 / s, 0.01, "tustin") * ct.c2d(2 / (s + 1), 0.01, "zoh") * ct.tf([1], [1] + [0] * 20, 0.01)
    gm, pm, _, _ = ct.margin(loop)
    measured = {r.name: r.measured for r in verdict.requirements}
    assert measured["gain_margin"] == pytest.approx(gm, rel=2e-3)
    assert math.degrees(measured["phase_margin"]) == pytest.approx(pm, abs=0.05)


@pytest.mark.filterwarnings("ignore:stability_margins:UserWarning")  # python-control picks its frd method
def test_fopdt_starter_runs_end_to_end(tmp_path):
    spec = tmp_path / "spec.pidsynth.yaml"
    assert main(["init", "--out", str(spec)]) == 0
    assert main(["run", str(spec), "--out", str(tmp_path / "result"), "--quiet"]) == 0
    result = json.loads((tmp_path / "result" / "result.json").read_text())
    assert result["status"] == "met" and all(r["met"] for r in result["requirements"])
    # the synthesized PI, re-measured with python-control, meets the starter's margins
    import control as ct

    (loop,) = result["loops"]
    s = ct.tf("s")
    L = (
        ct.c2d(loop["kp"] + loop["ki"] / s, 0.01, "tustin")
        * ct.c2d(2 / (s + 1), 0.01, "zoh")
        * ct.tf([1], [1] + [0] * 20, 0.01)
    )
    gm, pm, _, _ = ct.margin(L)
    assert 20 * math.log10(gm) >= 6 - 1e-3 and pm >= 45 - 0.05
