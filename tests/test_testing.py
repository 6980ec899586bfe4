"""pidsynth.testing: check() re-verifies stored controllers; assert_meets() explains failures.

Reference values are independent: python-control on the same loops (continuous
closed loops, or the exact ZOH plant with the delay as whole samples and the
Tustin controller), and closed forms (a damping ratio of 1/sqrt(2) overshoots
exp(-pi)).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from pidsynth.errors import SpecError
from pidsynth.testing import (
    Finding,
    assert_meets,
    check,
    check_design,
    describe_finding,
    findings,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _ct():
    import control as ct

    return ct, ct.tf("s")


def _measured(spec: str, name: str) -> float:
    """The verified value of one requirement of an example, in display units."""
    table = {f.name: f for f in findings(check_design(EXAMPLES / spec))}
    return table[name].measured


# ---------------------------------------------------------------------- independent references
def _overshoot_541() -> float:
    return 100 * math.exp(-math.pi)  # zeta = 1/sqrt(2): exp(-pi zeta / sqrt(1 - zeta^2))


def _settling_541() -> float:
    ct, s = _ct()
    return ct.step_info(ct.feedback(0.1 * 5 / (s * (s + 1)), 1), SettlingTimeThreshold=0.02)["SettlingTime"]


def _overshoot_542() -> float:
    ct, s = _ct()
    return ct.step_info(ct.feedback((1.0 + 3.779548990 / s) * 5 / (s + 1), 1))["Overshoot"]


def _pm_533() -> float:
    ct, s = _ct()
    loop = (2.1875 + 3.125 / s + 0.3126 * s / (1e-6 * s + 1)) * 4 / ((0.1 * s + 1) * (0.2 * s + 1) * (0.5 * s + 1))
    return ct.margin(loop)[1]


def _delay_loop():
    ct, s = _ct()
    dt = 0.01
    plant = ct.c2d(2 / (s + 1), dt, "zoh") * ct.tf([1], [1] + [0] * 20, dt)  # 0.2 s = 20 samples
    return ct.c2d(1.25 + 1.25 / s, dt, "tustin") * plant


def _gm_delay() -> float:
    ct, _ = _ct()
    return 20 * math.log10(ct.margin(_delay_loop())[0])


def _pm_delay() -> float:
    ct, _ = _ct()
    return ct.margin(_delay_loop())[1]


def _ms_delay() -> float:
    loop = _delay_loop()
    w = np.logspace(-2, math.log10(math.pi / 0.01 * 0.999), 20000)
    return float(np.max(np.abs(1 / (1 + loop(np.exp(1j * w * 0.01))))))


def _gm_531() -> float:
    ct, s = _ct()
    dt = 0.01
    plant = ct.c2d(2 / (s + 1), dt, "zoh") * ct.tf([1], [1] + [0] * 20, dt)
    pid = ct.c2d(3.0 + 7.5 / s + 0.3 * s / (0.01 * s + 1), dt, "tustin")  # tf = kd/(kp N), N = 10
    return 20 * math.log10(ct.margin(pid * plant)[0])


@pytest.mark.parametrize(
    ("spec", "name", "reference", "tol"),
    [
        ("textbook_5_4_1_root_locus_p.pidsynth.yaml", "overshoot", _overshoot_541, 0.02),
        ("textbook_5_4_1_root_locus_p.pidsynth.yaml", "settling_time", _settling_541, 0.15),
        ("textbook_5_4_2_root_locus_pi.pidsynth.yaml", "overshoot", _overshoot_542, 0.05),
        ("textbook_5_3_3_frequency_pid.pidsynth.yaml", "phase_margin", _pm_533, 0.05),
        ("delay_process.pidsynth.yaml", "gain_margin", _gm_delay, 0.02),
        ("delay_process.pidsynth.yaml", "phase_margin", _pm_delay, 0.05),
        ("delay_process.pidsynth.yaml", "ms", _ms_delay, 0.002),
        ("textbook_5_3_1_zn_step_pid.pidsynth.yaml", "gain_margin", _gm_531, 0.02),
    ],
)
def test_check_measures_what_python_control_measures(spec, name, reference, tol):
    assert _measured(spec, name) == pytest.approx(reference(), abs=tol)


@pytest.mark.parametrize(
    ("spec", "met", "failing"),
    [
        ("textbook_5_4_1_root_locus_p.pidsynth.yaml", True, set()),
        # the textbook chapter admits ~14.8 % overshoot; python-control gives a 5 % settling time of 1.07 s > 1 s
        ("textbook_5_4_2_root_locus_pi.pidsynth.yaml", False, {"overshoot"}),
        ("textbook_5_3_2_zn_ultimate_pid.pidsynth.yaml", True, set()),
        ("textbook_5_3_3_frequency_pid.pidsynth.yaml", True, set()),
        ("delay_process.pidsynth.yaml", True, set()),
    ],
)
def test_check_verdict_of_the_textbook_examples(spec, met, failing):
    verdict = check(EXAMPLES / spec)
    assert verdict.met is met
    assert {r.name for r in verdict.requirements if not r.met} == failing


# ---------------------------------------------------------------------- assert_meets
def test_assert_meets_lists_every_failure_on_its_own_line():
    with pytest.raises(AssertionError) as info:
        assert_meets(EXAMPLES / "textbook_5_4_2_root_locus_pi.pidsynth.yaml")
    lines = str(info.value).splitlines()
    assert lines[0] == "1 of 3 hard requirements not met (textbook_5_4_2_root_locus_pi.pidsynth.yaml):"
    # the exact root-locus design (K = 5) settles in 0.999 s but overshoots, as the textbook chapter admits
    assert lines[1].startswith("  y: overshoot 15.") and lines[1].endswith(" % > limit 5 % (scenario step)")
    assert not any("settling_time" in line for line in lines)


def test_assert_meets_passes_silently_when_met():
    checked = check_design(EXAMPLES / "textbook_5_4_1_root_locus_p.pidsynth.yaml")
    assert checked.met and checked.source == "stored gains"
    assert_meets(checked)
    assert_meets(checked.verdict)


def _row(**kw):
    row = {
        "name": "overshoot",
        "loop": "x",
        "scenario": "step-x",
        "limit": 0.05,
        "measured": 0.072,
        "met": False,
        "margin": -0.022,
        "hard": True,
        "unit": "%",
        "limit_display": 5.0,
        "measured_display": 7.2,
    }
    row.update(kw)
    return row


def test_assert_meets_on_a_result_json_reads_like_the_issue(tmp_path):
    path = tmp_path / "result.json"
    path.write_text(
        json.dumps(
            {
                "name": "stage",
                "requirements": [
                    _row(),
                    _row(
                        name="phase_margin",
                        scenario=None,
                        unit="deg",
                        limit_display=35.0,
                        measured_display=41.0,
                        met=True,
                        margin=0.1,
                    ),
                ],
            }
        )
    )
    with pytest.raises(
        AssertionError,
        match=r"1 of 2 hard requirements not met .*\n"
        r"  x: overshoot 7\.2 % > limit 5 % \(scenario step-x\)$",
    ):
        assert_meets(path)
    with pytest.raises(AssertionError, match=r"x: overshoot 7\.2 %"):
        assert_meets(tmp_path)  # the directory holding result.json
    passed = [f for f in findings(path) if f.met]
    assert describe_finding(passed[0]) == "x: phase_margin 41 deg >= limit 35 deg"
    assert passed[0].margin == pytest.approx(6.0)


def test_soft_failures_do_not_fail_but_are_mentioned():
    rows = {
        "requirements": [
            _row(),
            _row(name="ms", scenario=None, unit="", hard=False, limit_display=1.4, measured_display=1.6),
        ]
    }
    with pytest.raises(AssertionError, match=r"(?s)1 of 1 hard.*1 soft requirement"):
        assert_meets(rows)
    assert_meets({"requirements": [rows["requirements"][1]]})


def test_assert_meets_with_a_spec_reverifies_instead_of_trusting_the_file(tmp_path):
    # a result.json whose stored verdict says "met" but whose gains are the textbook chapter's 5.4.2 PI
    path = tmp_path / "result.json"
    path.write_text(
        json.dumps(
            {
                "loops": [{"name": "y", "kp": 0.946, "ki": 3.4056, "kd": 0.0, "tf": 0.0, "b": 1.0, "c": 1.0}],
                "requirements": [_row(met=True, measured_display=4.0)],
            }
        )
    )
    assert_meets(path)
    with pytest.raises(AssertionError, match=r"y: overshoot 14\.\d+ % > limit 5 %"):
        assert_meets(path, spec=EXAMPLES / "textbook_5_4_2_root_locus_pi.pidsynth.yaml")


def test_describe_finding_lower_limit_and_unitless():
    f = Finding("gain_margin", "y", None, 2.4, 6.0, "dB", upper=False, met=False, hard=True, margin=-3.6)
    assert describe_finding(f) == "y: gain_margin 2.4 dB < limit 6 dB"
    f = Finding("stability", None, None, -0.5, 0.0, "1/s", upper=False, met=False, hard=True, margin=-0.5)
    assert describe_finding(f) == "all loops: stability -0.5 1/s < limit 0 1/s"


@pytest.mark.parametrize(
    ("value", "error", "match"),
    [
        (42, TypeError, "expected a SynthesisResult"),
        ({"loops": []}, ValueError, "'requirements' list"),
        ("no-such-dir/result.json", FileNotFoundError, "cannot read the result"),
    ],
)
def test_assert_meets_bad_input(value, error, match):
    with pytest.raises(error, match=match):
        assert_meets(value)


# ---------------------------------------------------------------------- check.result and errors
SPEC_541 = """\
schema: 1
plant: {{transfer_function: {{num: [5], den: [1, 1, 0]}}}}
controller:
  loops:
    - {{output: 0, structure: p{gains}}}
horizon: 30 s
requirements:
  - {{type: overshoot, limit: 5 %}}
{check}"""


def _spec(tmp_path: Path, *, gains: str = "", check_key: str = "") -> Path:
    path = tmp_path / "p.pidsynth.yaml"
    path.write_text(SPEC_541.format(gains=gains, check=check_key))
    return path


def test_check_result_names_a_result_json_next_to_the_spec(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "result.json").write_text(
        json.dumps({"loops": [{"name": "y", "kp": 0.1, "ki": 0.0, "kd": 0.0, "tf": 0.0, "b": 1.0, "c": 1.0}]})
    )
    checked = check_design(_spec(tmp_path, check_key="check: {result: out/result.json}\n"))
    assert checked.source.endswith("result.json") and checked.gains[0].kp == 0.1
    overshoot = next(r for r in checked.verdict.requirements if r.name == "overshoot")
    assert 100 * overshoot.measured == pytest.approx(_overshoot_541(), abs=0.02)


@pytest.mark.parametrize(
    ("gains", "check_key", "result", "match"),
    [
        ("", "", None, r"check mode needs a stored controller: loop\(s\) y have no 'gains'"),
        (
            ", gains: {kp: 0.1}",
            "check: {result: r.json}\n",
            {"loops": []},
            "either 'check.result' or the loops' 'gains'",
        ),
        ("", "check: {result: missing.json}\n", None, r":9:\d+: check.result: cannot read .*missing.json"),
        ("", "check: {result: r.json}\n", {"loops": [{"name": "x", "kp": 1}]}, "no gains for loop 'y' \\(it has x\\)"),
        ("", "check: {result: r.json}\n", "{not json", "is not JSON"),
        ("", "check: {results: r.json}\n", None, "unknown key 'results'"),
    ],
)
def test_check_errors(tmp_path, gains, check_key, result, match):
    if result is not None:
        (tmp_path / "r.json").write_text(result if isinstance(result, str) else json.dumps(result))
    with pytest.raises(SpecError, match=match):
        check(_spec(tmp_path, gains=gains, check_key=check_key))


def test_check_refuses_something_that_is_not_a_spec():
    with pytest.raises(TypeError, match="expected a Spec or the path of a spec file"):
        check(3.5)


def test_heavier_payload_breaks_the_stored_stage_design(tmp_path):
    light = check(EXAMPLES / "stage.pidsynth.yaml")
    heavy = check(EXAMPLES / "stage_heavy_payload.pidsynth.yaml")
    assert light.met and not heavy.met
    assert {(r.name, r.loop) for r in heavy.failed()} >= {("overshoot", "x"), ("overshoot", "y")}
    # the same gains on a copy of the light spec in another directory give the same verdict
    shutil.copy(EXAMPLES / "stage.pidsynth.yaml", tmp_path / "copy.pidsynth.yaml")
    again = check(tmp_path / "copy.pidsynth.yaml")
    assert [r.measured for r in again.requirements] == pytest.approx([r.measured for r in light.requirements])
