"""``pidsynth sweep``: exit codes, files written, progress, a failing point, the HTML report."""

from __future__ import annotations

import re

import pytest
from run_cases import EXTERNAL

from pidsynth.cli import main
from pidsynth.sweep.table import read_csv

BASE = """\
schema: 1
name: fopdt-pi
plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}
sample_time: 100 ms
controller:
  loops:
    - {output: 0, structure: pi}
horizon: 15 s
requirements:
  - {type: ms, limit: 1.4}
start:
  rules: [amigo]
"""


def _sweep_file(folder, sweep: str):
    (folder / "base.yaml").write_text(BASE, encoding="utf-8")
    path = folder / "ms.sweep.yaml"
    path.write_text(sweep, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def with_failure(tmp_path_factory):
    """A three-point sweep on a 2-process pool: Ms <= 0.5 is not a valid limit, 1.6 and 2.0 run."""
    folder = tmp_path_factory.mktemp("cli")
    path = _sweep_file(
        folder,
        "base: base.yaml\nsweep:\n  requirements.ms.limit: [0.5, 1.6, 2.0]\nreport: {pareto: [[ms, objective]]}\n",
    )
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["sweep", str(path), "--out", str(folder / "out"), "--workers", "2"])
    return code, folder / "out", err.getvalue()


def test_a_failing_point_is_recorded_and_the_others_run(with_failure):
    code, out, _err = with_failure
    assert code == 1
    rows = read_csv(out / "sweep.csv")
    assert [r["requirements.ms.limit"] for r in rows] == ["0.5", "1.6", "2.0"]
    assert rows[0]["status"] == "failed" and "expected a peak |S| >= 1" in rows[0]["error"]
    assert rows[0]["objective"] == "" and rows[0]["ms"] == ""
    assert rows[1]["status"] == "met" and rows[1]["ms.met"] == "true" and float(rows[1]["ms"]) <= 1.6
    assert rows[2]["status"] == "met" and float(rows[2]["ms"]) <= 2.0
    assert rows[1]["error"] == rows[2]["error"] == ""
    # the pool ran them in worker processes, not here
    import json
    import os

    workers = {json.loads(p.read_text())["worker"] for p in (out / "points").glob("*.json")}
    assert len(workers) >= 1 and all(not w.endswith(f":{os.getpid()}") for w in workers)


def test_progress_is_one_line_per_point_on_stderr(with_failure):
    lines = with_failure[2].splitlines()
    points = [line for line in lines if line.startswith("[")]
    assert len(points) == 3
    assert points[0].startswith("[1/3] point 0: failed (invalid spec): requirements[0].limit: expected")
    assert sorted(p[:6] for p in points[1:]) == ["[2/3] ", "[3/3] "]
    assert all(re.search(r"point [12]: met, objective \d.* in \d+\.\d\d s$", p) for p in points[1:])
    assert any(line.endswith("sweep.csv") for line in lines) and any(line.endswith("sweep.html") for line in lines)


def test_html_report_is_self_contained_with_front_and_table(with_failure):
    html = (with_failure[1] / "sweep.html").read_text(encoding="utf-8")
    for pattern in EXTERNAL:
        assert not pattern.search(html), pattern.pattern
    assert html.startswith("<!DOCTYPE html>") and "<script" not in html.lower()
    assert html.count("<svg") == 1 and 'data-x="ms" data-y="objective"' in html
    assert all(f'data-point="{i}"' in html for i in range(3))
    assert "expected a peak |S| &gt;= 1" in html  # the failure, escaped
    assert "rule: amigo" in html  # the classical rule on the same axes
    # a tighter Ms buys a larger IAE: both finished points are on the front
    assert re.search(r"front 1, 2\s+\(2 points shown\)", html)


def test_rerun_resumes_and_still_exits_1_for_the_invalid_point(with_failure, capsys):
    _code, out, _err = with_failure
    path = out.parent / "ms.sweep.yaml"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 1
    assert capsys.readouterr().err == ""
    assert [r["status"] for r in read_csv(out / "sweep.csv")] == ["failed", "met", "met"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--scheduler", "nowhere"], r"--scheduler: expected 'local' or a Dask scheduler address"),
        (["--workers", "0"], r"--workers: expected at least 1 worker, found 0"),
    ],
)
def test_bad_options_exit_2(tmp_path, capsys, args, message):
    path = _sweep_file(tmp_path, "base: base.yaml\nsweep:\n  requirements.ms.limit: [1.6]\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), *args]) == 2
    assert re.search(message, capsys.readouterr().err)


def test_bad_sweep_file_exits_2_with_one_positioned_line(tmp_path, capsys):
    path = _sweep_file(tmp_path, "base: base.yaml\nsweep:\n  requirements.mss.limit: [1.6]\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert re.match(
        r".*ms\.sweep\.yaml:3:3: sweep\.requirements\.mss\.limit: no item of requirements is named "
        r"or typed 'mss'",
        err,
    )
    assert not (tmp_path / "out").exists()


def test_help_documents_the_exit_codes(capsys):
    assert main(["sweep", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "Exit code 0: every point produced a verified design" in text
    assert "1: some point failed" in text and "2: bad sweep file" in text
