"""Convex design against the NLP on the test batch, and ``pidsynth batch convex``.

The run on two plants of the subset (G4 n=4 and G6 L=0.5, AMIGO test batch of
Åström & Hägglund) goes through the command line; its JSON is checked against
an independent numpy computation of Ms from the closed-form plants and the
stored gains, and the two methods must agree on the optimum (ki within 2 %):
both solve the same problem "maximize ki subject to Ms <= 1.4".
"""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from pidsynth.batches.convex_vs_nlp import (
    ComparisonRow,
    comparison_csv,
    comparison_json,
    comparison_problem,
    format_comparison_table,
)
from pidsynth.cli import main
from pidsynth.controller.gains import PIDGains
from pidsynth.plant.lti import Plant

W = np.logspace(-4, 2, 100_001)


def closed_form(label: str, w: np.ndarray) -> np.ndarray:
    s = 1j * w
    if label == "G4 n=4":
        return 1.0 / (s + 1) ** 4
    if label == "G6 L=0.5":
        return np.exp(-0.5 * s) / (s * (1 + 0.5 * s))
    raise KeyError(label)


@pytest.fixture(scope="module")
def batch_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("convex")
    code = main(["batch", "convex", "--subset", "--family", "G4,G6", "--out", str(out), "--quiet"])
    return code, out


def test_cli_writes_both_tables(batch_run, capsys):
    code, out = batch_run
    assert code == 0
    doc = json.loads((out / "convex.json").read_text())
    assert doc["schema"] == 1 and doc["batch"] == "convex" and doc["ms"] == 1.4
    assert [r["plant"] for r in doc["rows"]] == ["G4 n=4", "G6 L=0.5"]
    rows = list(csv.DictReader(io.StringIO((out / "convex.csv").read_text())))
    assert [r["plant"] for r in rows] == ["G4 n=4", "G6 L=0.5"]
    for r, j in zip(rows, doc["rows"]):
        assert float(r["convex_ki"]) == j["convex"]["gains"]["ki"]
        assert float(r["nlp_ki"]) == j["nlp"]["gains"]["ki"]


@pytest.mark.parametrize("index", [0, 1])
def test_both_methods_meet_ms_and_agree_on_the_optimum(batch_run, index):
    _, out = batch_run
    row = json.loads((out / "convex.json").read_text())["rows"][index]
    p = closed_form(row["plant"], W)
    for method in ("convex", "nlp"):
        g = row[method]["gains"]
        c = g["kp"] + g["ki"] / (1j * W)
        ms = float(np.max(np.abs(1.0 / (1.0 + p * c))))
        assert ms <= 1.4 * (1 + 1e-4), method
        assert row[method]["ms"] == pytest.approx(ms, rel=1e-3)
        assert row[method]["met"] is True
        assert row[method]["iterations"] >= 1
    assert row["convex"]["gains"]["ki"] == pytest.approx(row["nlp"]["gains"]["ki"], rel=0.02)
    # same ki, same Ms: the load-step IAE is close too (IAE ~ 1/ki for a well-damped loop)
    assert row["convex"]["iae"] == pytest.approx(row["nlp"]["iae"], rel=0.05)
    assert row["convex"]["iae"] >= 1.0 / row["convex"]["gains"]["ki"] * (1 - 1e-3)  # IAE >= IE = 1/ki


def _row(label: str, ki_convex: float, ki_nlp: float, met: bool = True) -> ComparisonRow:
    return ComparisonRow(
        label,
        "pi",
        PIDGains(0.5, ki_convex),
        7,
        0.2,
        1.4,
        2.0,
        met,
        PIDGains(0.5, ki_nlp),
        40,
        1.0,
        3.0,
        1.399,
        2.01,
        True,
        "amigo",
    )


def test_table_and_files_from_rows():
    rows = (_row("G1 T=1", 0.373, 0.372), _row("G6 L=0.5", 0.0445, 0.0443, met=False))
    text = format_comparison_table(rows)
    lines = text.splitlines()
    assert lines[0].split()[:3] == ["plant", "ctrl", "cvx"]
    assert "G1 T=1" in lines[2] and "both met" in lines[2]
    assert "convex NOT MET" in lines[3]
    assert "2 plants: convex meets Ms on 1, NLP on 2" in text
    assert f"{0.373 / 0.372:.4f}" in lines[2]
    doc = json.loads(comparison_json(rows, ms=1.4))
    assert doc["rows"][1]["ki_ratio"] == pytest.approx(0.0445 / 0.0443)
    table = list(csv.DictReader(io.StringIO(comparison_csv(rows))))
    assert float(table[0]["ki_ratio"]) == pytest.approx(0.373 / 0.372) and table[1]["convex_met"] == "False"


def test_comparison_problem_is_the_max_ki_problem():
    problem = comparison_problem(Plant.from_tf([1.0], [1.0, 1.0], delay=1.0), structure="pid", ms=1.3)
    assert problem.objective.kind.value == "max_integral_gain" and problem.dt is None
    assert [r.kind for r in problem.requirements] == ["ms"] and problem.requirements[0].limit == 1.3
    (scenario,) = problem.scenarios
    assert scenario.kind.value == "load_step" and scenario.size == 1.0 and scenario.input == 0
    assert problem.loops[0].filter_ratio == 10.0 and problem.loops[0].structure.value == "pid"


@pytest.mark.parametrize(
    "args, match",
    [
        (["--structure", "pd"], "--structure must be pi or pid"),
        (["--ms", "0.9"], "--ms must be a sensitivity peak"),
        (["--family", "G7"], "unknown test-batch families G7"),
        (["--subset", "--family", "G2,G3", "--limit", "0"], ""),
    ],
)
def test_cli_bad_input(args, match, capsys, tmp_path):
    code = main(["batch", "convex", "--out", str(tmp_path), *args])
    assert code == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "convex.json").exists()


def test_table_flags_a_convex_filter_off_the_ratio():
    on = ComparisonRow(
        "a",
        "pid",
        PIDGains(1.0, 1.0, 0.5, 0.05),
        9,
        0.4,
        1.4,
        5.5,
        True,
        PIDGains(1.0, 1.0, 0.5, 0.05),
        40,
        1.0,
        2.0,
        1.4,
        5.6,
        True,
        "amigo",
    )
    off = ComparisonRow(
        "b",
        "pid",
        PIDGains(1.0, 1.0, 0.5, 0.1),
        9,
        0.4,
        1.4,
        5.5,
        True,
        PIDGains(1.0, 1.0, 0.5, 0.05),
        40,
        1.0,
        2.0,
        1.4,
        5.6,
        True,
        "amigo",
    )
    assert on.convex_on_ratio and not off.convex_on_ratio  # N = 10: tf = kd/(10 kp) = 0.05 s
    lines = format_comparison_table((on, off)).splitlines()
    assert "not kd/(kp N)" not in lines[2] and "convex tf 0.1 s is not kd/(kp N)" in lines[3]
    assert json.loads(comparison_json((off,), ms=1.4))["rows"][0]["convex_filter_on_ratio"] is False
