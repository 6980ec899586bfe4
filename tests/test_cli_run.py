"""``pidsynth demo`` and ``pidsynth run`` end to end: exit codes, result.json, atomic outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pidsynth.analysis.closedloop import discrete_closed_loop
from pidsynth.cli import main
from pidsynth.controller.discretize import Recurrence
from pidsynth.spec import load_spec, packaged_spec_path
from pidsynth.spec.plant import build_plant

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    code = main(["demo", "--out", str(out), "--quiet"])
    return code, json.loads((out / "result.json").read_text()), out


def test_demo_meets_every_requirement_verified(demo):
    code, result, out = demo
    assert code == 0
    assert result["schema"] == 1 and result["status"] == "met"
    assert result["requirements"] and all(r["met"] for r in result["requirements"])
    kinds = {r["name"] for r in result["requirements"]}
    assert {
        "overshoot",
        "settling_time",
        "phase_margin",
        "gain_margin",
        "ms",
        "peak_control",
        "coupling",
        "stability",
    } <= kinds
    assert (out / "summary.txt").read_text().startswith("pidsynth result:")


def test_demo_records_the_exports_it_wrote(demo):
    _, result, out = demo
    assert result["exports"] == {
        "requested": ["json", "c", "st", "python"],
        "written": ["json", "c", "st", "python"],
        "skipped": None,
    }
    assert (out / "export").is_dir() and any((out / "export").iterdir())
    assert "code exports: json, c, st, python" in (out / "summary.txt").read_text()


def test_every_classical_baseline_fails_a_requirement(demo):
    _, result, _ = demo
    assert len(result["baselines"]) >= 8
    for baseline in result["baselines"]:
        assert baseline["met"] is False, baseline["rule"]
        assert any(not r["met"] for r in baseline["requirements"])


def test_exported_coefficients_reproduce_the_verified_overshoot(demo):
    """Rebuild the closed loop from result.json alone (python-control-free path) and re-measure."""
    _, result, _ = demo
    spec = load_spec(packaged_spec_path())
    plant = build_plant(spec)
    dt = result["discrete"]["sample_time"]
    recs = [
        Recurrence(tuple(lp["br"]), tuple(lp["by"]), tuple(lp["a"]), dt, result["discrete"]["method"])
        for lp in result["discrete"]["loops"]
    ]
    pairing = [(plant.output_names.index(lp["output"]), plant.input_names.index(lp["input"])) for lp in result["loops"]]
    cl = discrete_closed_loop(plant.discretize(dt), recs, pairing)
    assert cl.spectral_radius() < 1
    r = np.zeros((3, int(result["horizon"] / dt) + 1))
    r[0] = 10.0  # the spec's 10 um step on x
    y = cl.simulate(r).y
    overshoot = (y[0].max() - 10.0) / 10.0
    measured = next(q for q in result["requirements"] if q["name"] == "overshoot" and q["loop"] == "x")
    assert overshoot <= 0.05
    # the verifier also sees the intersample response: never below the sampled value
    assert measured["measured"] >= overshoot - 1e-9


def test_demo_spec_is_the_example(demo):
    assert (REPO / "examples" / "xytheta_stage.yaml").read_text() == packaged_spec_path().read_text()


SISO_SPEC = """
name: fopdt
plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}
sample_time: 50 ms
controller:
  loops: [{output: 0, input: 0, structure: pi}]
horizon: 20 s
requirements:
  - {type: overshoot, limit: 1 %}
  - {type: settling_time, limit: 0.8 s}
  - {type: ms, limit: 1.4}
start:
  rules: [amigo]
"""


# the same loop designed in continuous time (no sample_time: nothing to export), over a longer horizon: the
# continuous verifier's fine step is a fixed fraction of the horizon, so the 1 s dead time takes fewer
# delay registers (400 instead of 800), and the test half the time
CONTINUOUS_SPEC = (
    SISO_SPEC.replace("sample_time: 50 ms\n", "")
    .replace("horizon: 20 s", "horizon: 40 s")
    .replace(
        "  - {type: overshoot, limit: 1 %}\n  - {type: settling_time, limit: 0.8 s}\n",
        "  - {type: overshoot, limit: 5 %}\n",
    )
)


def test_run_infeasible_exits_1_and_names_the_conflict(tmp_path, capsys):
    spec = tmp_path / "fopdt.yaml"
    spec.write_text(SISO_SPEC)
    code = main(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 1
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert result["status"] == "not_met"
    assert any(c.startswith("settling_time") for c in result["solver"]["conflicting"])


def test_bad_spec_exits_2_with_one_line_and_keeps_the_old_result(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text('{"earlier": "good"}')
    spec = tmp_path / "bad.yaml"
    spec.write_text("plant:\n  expression: 1/(s+1)\nsample_time: -1 ms\n")
    code = main(["run", str(spec), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"{spec}:3:")
    assert json.loads((out / "result.json").read_text()) == {"earlier": "good"}


def test_stage_with_impossible_settling_time_is_a_named_compromise(tmp_path):
    """The demo stage asked to settle in 3 ms (a tenth of its resonance period is 2 ms): exit 1, settling named."""
    text = (
        packaged_spec_path()
        .read_text()
        .replace("{type: settling_time, limit: 30 ms, band: 2 %}", "{type: settling_time, limit: 3 ms, band: 2 %}")
    )
    assert "limit: 3 ms" in text
    spec = tmp_path / "stage-fast.yaml"
    spec.write_text(text)
    code = main(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet"])
    result = json.loads((tmp_path / "out" / "result.json").read_text())
    assert code == 1 and result["status"] == "not_met"
    failed = {r["name"] for r in result["requirements"] if not r["met"]}
    assert "settling_time" in failed
    assert any(c.startswith("settling_time") for c in result["solver"]["conflicting"])
    stability = next(r for r in result["requirements"] if r["name"] == "stability")
    assert stability["met"]


def test_a_continuous_time_design_writes_its_result_without_code(tmp_path, capsys):
    """No sample time: nothing to export, but the run (default outputs: json export, report) still succeeds."""
    spec = tmp_path / "continuous.yaml"
    spec.write_text(CONTINUOUS_SPEC)
    out = tmp_path / "out"
    code = main(["run", str(spec), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "met"
    assert result["discrete"]["sample_time"] is None
    assert (out / "report.html").is_file()
    assert not (out / "export").exists()
    assert "a continuous-time design has no recurrence" in captured.out + captured.err
    assert result["exports"]["requested"] == ["json"] and result["exports"]["written"] == []
    assert result["exports"]["skipped"].startswith("a continuous-time design has no recurrence")
    assert "code exports: none (a continuous-time design has no recurrence" in (out / "summary.txt").read_text()


def test_a_skipped_export_is_in_the_json_printed_under_quiet(tmp_path, capsys):
    """--quiet --json prints no progress line, so the skip must be in the printed result itself."""
    spec = tmp_path / "continuous.yaml"
    spec.write_text(CONTINUOUS_SPEC)
    code = main(["run", str(spec), "--out", str(tmp_path / "out"), "--quiet", "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    printed = json.loads(captured.out)
    assert printed["exports"]["skipped"].startswith("a continuous-time design")
    assert printed["exports"] == json.loads((tmp_path / "out" / "result.json").read_text())["exports"]


def test_bounds_with_no_stable_loop_exit_3_with_one_line_and_keep_an_earlier_result(tmp_path, capsys):
    """ki >= 2 admits no stable PI on this plant (tests/test_starts.py): a solver failure, not a traceback."""
    spec = tmp_path / "bounded.yaml"
    spec.write_text(SISO_SPEC.replace("structure: pi}", "structure: pi, bounds: {ki: [2, 5]}}"))
    out = tmp_path / "out"
    out.mkdir()
    (out / "result.json").write_text('{"earlier": "good"}')
    code = main(["run", str(spec), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(
        "pidsynth: solver failure: no starting point gives a stable closed loop within the gain bounds"
    )
    assert json.loads((out / "result.json").read_text()) == {"earlier": "good"}
