"""The AMIGO batch: rows, AMIGO's gains against the published formulas, the table, the CLI.

AMIGO PI (Åström and Hägglund, J. Process Control 14 (2004) 635–650):
kp = 0.15/K + (0.35 - L T/(L+T)^2) T/(K L), Ti = 0.35 L + 13 L T^2/(T^2 + 12 L T + 7 L^2);
for integrating processes kp = 0.35/(Kv L), Ti = 13.4 L.
"""

from __future__ import annotations

import csv
import io
import json

import pytest

from pidsynth.batches.amigo import (
    AmigoRow,
    amigo_gains,
    format_amigo_table,
    run_amigo_batch,
)
from pidsynth.cli import main
from pidsynth.controller.gains import PIDGains
from pidsynth.plant.batches import batch_plant


def _amigo_pi_fopdt(K: float, T: float, L: float) -> tuple[float, float]:
    kp = 0.15 / K + (0.35 - L * T / (L + T) ** 2) * T / (K * L)
    ti = 0.35 * L + 13 * L * T**2 / (T**2 + 12 * L * T + 7 * L**2)
    return kp, kp / ti


@pytest.fixture(scope="module")
def rows():
    members = (batch_plant("G6", 0.5), batch_plant("G1", 10.0))
    return run_amigo_batch(structure="pi", ms=1.4, plants=members, grid=5)


def test_rows_meet_ms_and_beat_amigo_where_it_meets_ms(rows) -> None:
    assert [r.plant for r in rows] == ["G6 L=0.5", "G1 T=10"]
    for r in rows:
        assert r.met and r.ms <= 1.4 * (1 + 1e-4)
        assert r.structure == "pi" and r.gains.kd == 0.0
        if r.amigo_meets_ms:
            assert r.no_worse is True
            assert r.iae <= r.amigo_iae * 1.01
        else:
            assert r.no_worse is None
        # IE = 1/ki is a lower bound of the IAE (Åström & Hägglund)
        assert r.iae >= (1.0 / r.gains.ki) * (1 - 2e-3)
        assert r.amigo_iae >= (1.0 / r.amigo_gains.ki) * (1 - 2e-3)


def test_amigo_gains_follow_the_published_formulas(rows) -> None:
    g6, g1 = rows
    # G6 L = 0.5: Kv = 1, apparent dead time L + (1 - L) = 1 s
    assert (g6.amigo_gains.kp, g6.amigo_gains.ki) == pytest.approx((0.35, 0.35 / 13.4), rel=1e-9)
    # G1 T = 10: the FOPDT model is the plant itself, K = 1, T = 10, L = 1
    assert (g1.amigo_gains.kp, g1.amigo_gains.ki) == pytest.approx(_amigo_pi_fopdt(1.0, 10.0, 1.0), rel=1e-3)


@pytest.mark.parametrize(
    ("family", "value", "expected"),
    [
        ("G6", 0.1, (0.45 / 1.0, 0.45 / 8.0, 0.45 * 0.5)),  # PID, integrating: kp = 0.45/(Kv L), Ti = 8 L, Td = 0.5 L
        ("G6", 1.0, (0.45, 0.45 / 8.0, 0.225)),
    ],
)
def test_amigo_pid_for_integrating_plants(family: str, value: float, expected: tuple) -> None:
    gains, model = amigo_gains(batch_plant(family, value).plant, "pid")
    assert (gains.kp, gains.ki, gains.kd) == pytest.approx(expected, rel=1e-9)
    assert gains.tf == pytest.approx(gains.kd / gains.kp / 10.0)
    assert model.startswith("integrating")


def _row(amigo_ms: float, no_worse: bool | None, met: bool = True) -> AmigoRow:
    g = PIDGains(1.0, 0.5)
    return AmigoRow(
        "G1 T=1", "G1", "pi", g, 2.0, 1.4, met, g, 3.0, amigo_ms, amigo_ms <= 1.4, no_worse, 1.0, "amigo", "FOPDT"
    )


def test_table_says_where_amigo_exceeds_ms_and_where_the_optimum_is_worse() -> None:
    text = format_amigo_table([_row(1.3, True), _row(1.6, None), _row(1.3, False), _row(1.3, True, met=False)])
    lines = text.splitlines()
    assert lines[2].endswith("ok") and lines[3].endswith("AMIGO Ms>limit") and lines[4].endswith("WORSE")
    assert lines[5].endswith("optimum NOT MET")
    assert "4 plants: optimum meets Ms on 3; AMIGO meets Ms on 3, the optimum is no worse on 2 of those" in text


def test_cli_writes_the_table_csv_and_json(tmp_path, capsys) -> None:
    code = main(["batch", "amigo", "--plants", "G6:0.5", "--grid", "3", "--out", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0
    assert "G6 L=0.5" in out and "1 plants: optimum meets Ms on 1" in out
    rows = list(csv.DictReader(io.StringIO((tmp_path / "amigo.csv").read_text())))
    assert len(rows) == 1 and rows[0]["plant"] == "G6 L=0.5" and rows[0]["met"] == "True"
    doc = json.loads((tmp_path / "amigo.json").read_text())
    assert doc["schema"] == 1 and doc["batch"] == "amigo" and doc["ms"] == 1.4
    assert doc["rows"][0]["amigo"]["gains"]["kp"] == pytest.approx(0.35)
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary files left


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--structure", "pd"], "expected pi or pid"),
        (["--ms", "0.8"], "Ms must be a number > 1"),
        (["--plants", "G7:1"], "unknown test-batch family"),
        (["--plants", "G1"], "FAMILY:VALUE"),
    ],
)
def test_cli_bad_input_exits_2(args: list[str], message: str, capsys) -> None:
    code = main(["batch", "amigo", *args, "--quiet"])
    captured = capsys.readouterr()
    assert code == 2
    assert message in captured.err
