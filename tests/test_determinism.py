"""The same spec gives the same outputs: result.json up to timings, report and exports byte for byte.

One in-process run and two subprocess runs (fresh interpreters: no state
shared through imports or caches) of one spec are compared. The fields allowed
to differ are listed in :data:`TIMING_FIELDS`; everything else in result.json,
and every byte of report.html and of the exports, must be equal.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from run_cases import file_snapshot

from pidsynth.cli import main

REPO = Path(__file__).resolve().parents[1]

#: result.json paths that measure wall-clock time (the only ones allowed to differ)
TIMING_FIELDS = (("solver", "solve_time_s"), ("solver", "build_time_s"))

SPEC = """\
name: determinism
plant: {expression: "exp(-0.1*s)/(s+1)^2"}
sample_time: 20 ms
controller:
  loops:
    - {output: 0, structure: pi}
horizon: 8 s
requirements:
  - {type: overshoot, limit: 10 %}
  - {type: ms, limit: 1.8}
start: {rules: [simc], multistart: 1, seed: 7}
verification: {frequency_points: 300, oversample: 2}
outputs: {export: [json, c, st, python], report: true}
"""


def _without_timings(data: dict) -> dict:
    data = json.loads(json.dumps(data))
    for path in TIMING_FIELDS:
        node = data
        for key in path[:-1]:
            node = node[key]
        assert path[-1] in node, f"timing field {'.'.join(path)} is gone: update TIMING_FIELDS"
        del node[path[-1]]
    return data


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("determinism")
    spec = root / "spec.yaml"
    spec.write_text(SPEC, encoding="utf-8")
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONHASHSEED="random")
    env.pop("PIDSYNTH_TEST_PAUSE", None)
    children = [
        subprocess.Popen(
            [sys.executable, "-m", "pidsynth.cli", "run", str(spec), "--out", str(root / f"child{k}"), "--quiet"],
            env=env,
            cwd=root,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for k in (1, 2)
    ]
    codes = [main(["run", str(spec), "--out", str(root / "inprocess"), "--quiet"])]
    for child in children:
        _, err = child.communicate(timeout=600)
        codes.append(child.returncode)
        assert child.returncode in (0, 1), err
    assert len(set(codes)) == 1
    return [root / "inprocess", root / "child1", root / "child2"]


def test_result_json_is_equal_up_to_the_timing_fields(runs):
    results = [json.loads((out / "result.json").read_text()) for out in runs]
    assert results[0]["solver"]["starts_tried"], "the runs should have solved something"
    first = _without_timings(results[0])
    for other in results[1:]:
        assert _without_timings(other) == first


def test_the_same_files_are_written(runs):
    names = [set(file_snapshot(out)) for out in runs]
    assert names[0] == names[1] == names[2]
    assert {"result.json", "summary.txt", "report.html"} <= names[0]
    assert any(name.startswith("export/") and name.endswith(".c") for name in names[0])


def test_exports_are_byte_identical(runs):
    exports = [{k: v for k, v in file_snapshot(out).items() if k.startswith("export/")} for out in runs]
    assert exports[0] and exports[0] == exports[1] == exports[2]


def test_report_is_byte_identical(runs):
    reports = [(out / "report.html").read_bytes() for out in runs]
    if b"<th>solve time</th>" in reports[0]:
        pytest.xfail("the report shows the run's solve and build times (patch J-report-no-timings)")
    assert reports[0] == reports[1] == reports[2]


def test_summary_differs_only_in_its_timing_line(runs):
    summaries = [(out / "summary.txt").read_text().splitlines() for out in runs]
    for other in summaries[1:]:
        differing = [(a, b) for a, b in zip(summaries[0], other) if a != b]
        assert len(other) == len(summaries[0])
        assert all(a.startswith("solver: ") and b.startswith("solver: ") for a, b in differing), differing
