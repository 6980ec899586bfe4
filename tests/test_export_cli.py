"""``pidsynth export`` from a spec that stores gains (no result.json)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pidsynth.cli import main
from pidsynth.controller.discretize import discretize_pid
from pidsynth.controller.gains import PIDGains


def test_export_from_a_spec_with_stored_gains(tmp_path):
    """A gains spec (no result.json): the coefficients are discretize_pid's of the stored gains."""
    spec = tmp_path / "gains.yaml"
    spec.write_text(
        "plant:\n  fopdt: {K: 2, T: 1 s, L: 0.2 s}\nsample_time: 10 ms\n"
        "controller:\n  method: backward\n  loops:\n"
        "    - {output: 0, structure: pid, gains: {kp: 3, ki: 7.5, kd: 0.3, tf: 0.03}}\n"
    )
    code = main(["export", str(spec), "--target", "json", "--out", str(tmp_path / "out")])
    assert code == 0
    data = json.loads(Path(tmp_path / "out" / "controllers.json").read_text())
    rec = discretize_pid(PIDGains(kp=3, ki=7.5, kd=0.3, tf=0.03), 0.01, "backward")
    loop = data["loops"][0]
    assert loop["method"] == "backward" and loop["sample_time"] == 0.01
    assert loop["by"] == pytest.approx(list(rec.by), rel=1e-12)
    assert loop["a"] == pytest.approx(list(rec.a), rel=1e-12)


def test_export_from_a_spec_without_gains_is_bad_input(tmp_path, capsys):
    spec = tmp_path / "nogains.yaml"
    spec.write_text("plant:\n  fopdt: {K: 2, T: 1 s, L: 0.2 s}\nsample_time: 10 ms\n")
    assert main(["export", str(spec), "--target", "json", "--out", str(tmp_path / "out")]) == 2
    assert "stores no gains" in capsys.readouterr().err
