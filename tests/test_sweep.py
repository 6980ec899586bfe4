"""Sweeps: the sweep file, expansion into points, running, the table, resuming, Dask.

Reference values: expansion values are recomputed here from their definition
(evenly spaced ends included, geometric for log, 10^(dB/20) for gain margins,
degrees for a bare phase margin as in spec files); the verified Ms of each
point is recomputed with python-control (ZOH plant with the dead time as
z^-10, the controller's Tustin recurrence, a dense frequency grid), as in
tests/test_synthesize.py.
"""

from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest

from pidsynth.errors import SpecError
from pidsynth.sweep import (
    TIMING_COLUMNS,
    expand_sweep,
    load_sweep,
    locate_field,
    pareto_mask,
    run_point,
    run_sweep,
)
from pidsynth.sweep.table import pyarrow_available, read_csv

BASE = """\
schema: 1
name: fopdt-pi
plant:
  fopdt: {K: 1, T: 1 s, L: 1 s}
sample_time: 100 ms
controller:
  loops:
    - {name: y, output: 0, structure: pi}
scenarios:
  - {name: step, size: 1}
horizon: 15 s
requirements:
  - {type: ms, limit: 1.4}
start:
  rules: [amigo]
outputs:
  report: false
"""


def _write(folder, sweep_text: str, base: str = BASE):
    (folder / "base.yaml").write_text(base, encoding="utf-8")
    path = folder / "s.sweep.yaml"
    path.write_text(textwrap.dedent(sweep_text), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------ validation
BAD_SWEEPS = [
    ("base: base.yaml\nswep: {x: [1]}\n", r"s\.sweep\.yaml:2:1: swep: unknown key 'swep'; did you mean 'sweep'\?"),
    ("sweep: {horizon: [1]}\n", r":1:1: .*required key 'base' is missing"),
    ("base: base.yaml\nspecs: folder\nsweep: {horizon: [1]}\n", r":2:1: specs: give either 'base'"),
    ("base: base.yaml\n", r"required key 'sweep' is missing"),
    (
        "base: base.yaml\nsweep:\n  requirements.foo.limit: [1.2]\n",
        (
            r":3:3: sweep\.requirements\.foo\.limit: no item of requirements is named or typed 'foo'; "
            r"the items are \[0\] \(ms\)"
        ),
    ),
    (
        "base: base.yaml\nsweep:\n  requirements[3].limit: [1.2]\n",
        r":3:3: .*requirements has 1 item; expected an index 0\.\.0, found \[3\]",
    ),
    ("base: base.yaml\nsweep:\n  plant.fopdt.Q: [1]\n", r":3:3: .*unknown key 'Q'"),
    ("base: base.yaml\nsweep:\n  plant.fopdx.T: [1]\n", r"no key 'fopdx' under plant; did you mean 'fopdt'\?"),
    ("base: base.yaml\nsweep:\n  horizon.x: [1]\n", r"horizon is a value \(the number 15\.0\), it has no field 'x'"),
    ("base: base.yaml\nsweep:\n  horizon: {range: [1 s, 2 s]}\n", r":3:12: .*required key 'samples' is missing"),
    (
        "base: base.yaml\nsweep:\n  horizon: {range: [1 s, 2 kg], samples: 2}\n",
        r":3:26: .*both ends need the same kind of unit",
    ),
    ("base: base.yaml\nsweep:\n  horizon: {range: [3 s, 2 s], samples: 2}\n", r"low <= high"),
    (
        "base: base.yaml\nsweep:\n  horizon: {range: [1 s, 2 s], sample: 2}\n",
        r"unknown key 'sample'; did you mean 'samples'",
    ),
    ("base: base.yaml\nsweep:\n  horizon: []\n", r":3:12: .*expected at least one value"),
    ("base: base.yaml\nsweep:\n  horizon: 5\n", r"expected a list of values or \{range"),
    (
        "base: base.yaml\nsweep:\n  horizon: [5, 6]\n  plant.fopdt.T: [1, 2, 3]\nmode: zip\n",
        r":4:3: .*zip mode pairs the i-th values: plant\.fopdt\.T has 3 values but horizon has 2",
    ),
    ("base: base.yaml\nsweep: {horizon: [5]}\nmode: random\n", r"random mode needs its samples"),
    ("base: base.yaml\nsweep: {horizon: [5]}\nmode: grit\n", r"did you mean 'grid'"),
    ("base: base.yaml\nsweep: {horizon: [5]}\nmode: {random: {seed: 1}}\n", r"required key 'samples' is missing"),
    (
        "base: base.yaml\nsweep:\n  horizon: {range: [1, 2], samples: 3}\nmode: {random: {samples: 4}}\n",
        r"in random mode a range is sampled uniformly",
    ),
    ("base: missing.yaml\nsweep: {horizon: [5]}\n", r"missing\.yaml: no such file"),
    ("specs: nowhere\n", r":1:8: specs: expected a folder of spec files"),
    ("base: base.yaml\nsweep: {horizon: [5]}\nreport: {pareto: [[objective]]}\n", r"expected a pair \[x, y\]"),
    ("schema: 2\nbase: base.yaml\nsweep: {horizon: [5]}\n", r"expected schema 1"),
]


@pytest.mark.parametrize("text, message", BAD_SWEEPS)
def test_bad_sweep_files_are_refused_with_position(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(SpecError) as info:
        load_sweep(path)
    assert info.value.line is not None or "no such file" in str(info.value)
    assert __import__("re").search(message, info.value.one_line()), info.value.one_line()


def test_ambiguous_requirement_type_names_both_items(tmp_path):
    base = BASE.replace("  - {type: ms, limit: 1.4}\n", "  - {type: ms, limit: 1.4}\n  - {type: ms, limit: 1.6}\n")
    path = _write(tmp_path, "base: base.yaml\nsweep:\n  requirements.ms.limit: [1.2]\n", base)
    with pytest.raises(
        SpecError,
        match=r"requirements\.ms is ambiguous: 2 items have type 'ms' "
        r"\(requirements\[0\], requirements\[1\]\)",
    ):
        load_sweep(path)


def test_locate_field_by_index_name_and_type():
    data = {
        "requirements": [{"type": "ms", "limit": 1.4}, {"type": "overshoot", "name": "os", "limit": 0.05}],
        "controller": {"loops": [{"name": "x"}, {"name": "y"}]},
    }
    assert locate_field(data, "requirements[1].limit") == ("requirements", 1, "limit")
    assert locate_field(data, "requirements.ms.limit") == ("requirements", 0, "limit")
    assert locate_field(data, "requirements.os.limit") == ("requirements", 1, "limit")
    assert locate_field(data, "controller.loops.y.structure") == ("controller", "loops", 1, "structure")
    with pytest.raises(ValueError, match=r"the spec is a mapping|no key 'requirement' under the spec"):
        locate_field(data, "requirement.ms.limit")


# ------------------------------------------------------------------------------ expansion
def _limits(points):
    return [json.loads(p.text)["requirements"][0]["limit"] for p in points]


def test_grid_is_the_cartesian_product_first_key_slowest(tmp_path):
    path = _write(
        tmp_path,
        """\
        base: base.yaml
        sweep:
          requirements.ms.limit: [1.3, 1.6, 2.0]
          horizon: [10 s, 12 s]
        """,
    )
    points = expand_sweep(load_sweep(path))
    assert len(points) == 6
    assert [p.values["requirements.ms.limit"] for p in points] == [1.3, 1.3, 1.6, 1.6, 2.0, 2.0]
    assert [p.values["horizon"] for p in points] == ["10 s", "12 s"] * 3
    assert [p.index for p in points] == list(range(6))
    assert len({p.spec_hash for p in points}) == 6


def test_zip_pairs_the_values(tmp_path):
    path = _write(
        tmp_path,
        """\
        base: base.yaml
        sweep:
          requirements.ms.limit: [1.3, 1.6, 2.0]
          horizon: [10, 11, 12]
        mode: zip
        """,
    )
    points = expand_sweep(load_sweep(path))
    assert [(p.values["requirements.ms.limit"], p.values["horizon"]) for p in points] == [
        (1.3, 10),
        (1.6, 11),
        (2.0, 12),
    ]
    assert [json.loads(p.text)["horizon"] for p in points] == [10.0, 11.0, 12.0]


def test_ranges_with_units_and_scales_give_si_values(tmp_path):
    path = _write(
        tmp_path,
        """\
        base: base.yaml
        sweep:
          plant.fopdt.T: {range: [500 ms, 1.5 s], samples: 3}
          requirements.ms.limit: {range: [1.2, 1.8], samples: 4}
        """,
    )
    points = expand_sweep(load_sweep(path))
    assert len(points) == 12
    from pidsynth.spec import parse_spec

    taus = sorted({parse_spec(p.text).plant.fopdt.T for p in points})
    assert taus == pytest.approx([0.5, 1.0, 1.5], rel=1e-12)
    assert sorted(set(_limits(points))) == pytest.approx(list(np.linspace(1.2, 1.8, 4)), rel=1e-12)

    path = _write(tmp_path, "base: base.yaml\nsweep:\n  horizon: {range: [1, 100], samples: 3, scale: log}\n")
    assert [json.loads(p.text)["horizon"] for p in expand_sweep(load_sweep(path))] == pytest.approx(
        [1.0, 10.0, 100.0], rel=1e-12
    )


def test_values_follow_spec_conventions_degrees_and_decibels(tmp_path):
    base = BASE.replace(
        "  - {type: ms, limit: 1.4}\n", "  - {type: phase_margin, limit: 45}\n  - {type: gain_margin, limit: 6 dB}\n"
    )
    path = _write(
        tmp_path,
        """\
        base: base.yaml
        sweep:
          requirements.phase_margin.limit: [40, 60 deg]
          requirements.gain_margin.limit: {range: [6 dB, 12 dB], samples: 2}
        mode: zip
        """,
        base,
    )
    from pidsynth.spec import parse_spec

    specs = [parse_spec(p.text) for p in expand_sweep(load_sweep(path))]
    assert [s.requirements[0].limit for s in specs] == pytest.approx([math.radians(40), math.radians(60)])
    assert [s.requirements[1].limit for s in specs] == pytest.approx([10 ** (6 / 20), 10 ** (12 / 20)], rel=1e-12)


def test_random_mode_is_reproducible_and_in_range(tmp_path):
    text = """\
        base: base.yaml
        sweep:
          plant.fopdt.L: {range: [0.5 s, 1.5 s]}
          requirements.ms.limit: [1.4, 1.6]
        mode: {random: {samples: 7, seed: SEED}}
        """
    from pidsynth.spec import parse_spec

    draws = {}
    for seed in (3, 3, 4):
        points = expand_sweep(load_sweep(_write(tmp_path, text.replace("SEED", str(seed)))))
        assert len(points) == 7
        delays = [parse_spec(p.text).plant.fopdt.L for p in points]
        assert all(0.5 <= d <= 1.5 for d in delays)
        assert set(_limits(points)) <= {1.4, 1.6}
        draws.setdefault(seed, []).append(delays)
    assert draws[3][0] == draws[3][1]
    assert draws[3][0] != draws[4][0]


def test_hash_depends_on_the_problem_not_on_how_it_is_written(tmp_path):
    path = _write(tmp_path, "base: base.yaml\nsweep:\n  plant.fopdt.T: [1, 1000 ms, 2 s]\n")
    points = expand_sweep(load_sweep(path))
    assert points[0].spec_hash == points[1].spec_hash != points[2].spec_hash


def test_an_invalid_value_makes_an_invalid_point_not_an_error(tmp_path):
    path = _write(tmp_path, "base: base.yaml\nsweep:\n  requirements.ms.limit: [0.5, 1.6]\n")
    bad, good = expand_sweep(load_sweep(path))
    assert bad.text is None and bad.error.startswith("requirements[0].limit: expected a peak |S| >= 1")
    assert good.error is None and good.text is not None


def test_folder_of_specs_runs_each_spec_with_each_point(tmp_path):
    folder = tmp_path / "specs"
    folder.mkdir()
    (folder / "a.yaml").write_text(BASE, encoding="utf-8")
    (folder / "b.yaml").write_text(BASE.replace("L: 1 s", "L: 0.5 s"), encoding="utf-8")
    (folder / "notes.txt").write_text("not a spec", encoding="utf-8")
    path = tmp_path / "s.sweep.yaml"
    path.write_text("specs: specs\nsweep:\n  requirements.ms.limit: [1.3, 1.6]\n", encoding="utf-8")
    points = expand_sweep(load_sweep(path))
    assert [(p.base, p.values["requirements.ms.limit"]) for p in points] == [
        ("specs/a.yaml", 1.3),
        ("specs/a.yaml", 1.6),
        ("specs/b.yaml", 1.3),
        ("specs/b.yaml", 1.6),
    ]


@pytest.mark.parametrize("name, count", [("ms_tradeoff.sweep.yaml", 6), ("delay_spread.sweep.yaml", 8)])
def test_example_sweeps_load_and_expand(name, count):
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "examples" / "sweeps" / name
    points = expand_sweep(load_sweep(path))
    assert len(points) == count and all(p.error is None for p in points)


# ------------------------------------------------------------------------------ Pareto
@pytest.mark.parametrize(
    "xs, ys, max_x, max_y, front",
    [
        # (3, 4) is dominated by (2, 3); equal points do not dominate each other
        ([1, 2, 3, 4, 2], [5, 3, 4, 1, 3], False, False, [True, True, False, True, True]),
        # larger y is better: (1, 5) dominates everything with x >= 1 and y <= 5 except itself
        ([1, 2, 3, 4, 2], [5, 3, 4, 1, 3], False, True, [True, False, False, False, False]),
        ([0.0], [0.0], False, False, [True]),
        ([1, 1], [2, 1], False, False, [False, True]),
    ],
)
def test_pareto_mask(xs, ys, max_x, max_y, front):
    assert pareto_mask(xs, ys, maximize_x=max_x, maximize_y=max_y) == front


# ------------------------------------------------------------------------------ running
def test_run_point_records_a_failure_instead_of_raising():
    from pidsynth.spec import parse_spec

    spec = parse_spec(BASE.replace("{name: y, output: 0,", "{name: y, output: nope,"), source="bad.yaml")
    point = run_point(spec, index=4, values={"x": 1})
    assert point.status == "failed" and not point.finished
    assert point.error.startswith("controller.loops[0].output:") and "nope" in point.error
    assert point.index == 4 and point.values == {"x": 1} and point.requirements == ()


def _independent_ms(gains_row, dt=0.1):
    """Ms of the Tustin PI recurrence with the ZOH FOPDT (L = 10 samples), python-control and a dense grid."""
    import control

    from pidsynth.controller.discretize import discretize_pid
    from pidsynth.controller.gains import PIDGains

    g = control.sample_system(control.tf([1.0], [1.0, 1.0]), dt, "zoh") * control.tf([1], [1] + [0] * 10, dt)
    rec = discretize_pid(PIDGains(kp=gains_row.kp, ki=gains_row.ki, kd=gains_row.kd, tf=gains_row.tf), dt, "tustin")
    c = control.tf(list(rec.by), list(rec.a), dt)
    w = np.linspace(1e-4, np.pi / dt, 100_001)
    z = np.exp(1j * w * dt)
    return float(np.max(np.abs(1.0 / (1.0 + np.squeeze(g(z)) * np.squeeze(c(z))))))


SISO_SWEEP = "base: base.yaml\nsweep:\n  requirements.ms.limit: [1.3, 1.6, 2.0]\n"


@pytest.fixture(scope="module")
def siso(tmp_path_factory):
    folder = tmp_path_factory.mktemp("siso")
    sweep = load_sweep(_write(folder, SISO_SWEEP))
    lines = []
    result = run_sweep(sweep, folder / "out", progress=lines.append)
    return sweep, result, folder / "out", lines


def test_siso_sweep_meets_each_ms_limit_independently(siso):
    _sweep, result, _out, _lines = siso
    assert [p.status for p in result.points] == ["met"] * 3
    for point, limit in zip(result.points, (1.3, 1.6, 2.0)):
        (ms,) = [r for r in point.requirements if r.key == "ms"]
        assert ms.limit == limit and ms.met and ms.measured <= limit * (1 + 1e-9)
        assert _independent_ms(point.gains[0]) == pytest.approx(ms.measured, rel=2e-3)
        assert _independent_ms(point.gains[0]) <= limit * (1 + 2e-3)


def test_iae_does_not_increase_as_the_ms_limit_loosens(siso):
    objectives = [p.objective for p in siso[1].points]
    assert objectives[0] >= objectives[1] * (1 - 1e-6) and objectives[1] >= objectives[2] * (1 - 1e-6)
    # the limit is active at the tight end: loosening it must buy a real improvement there
    assert objectives[0] > objectives[1] * 1.01


def test_amigo_baseline_is_recorded_per_point(siso):
    for point in siso[1].points:
        (amigo,) = point.baselines
        assert amigo.rule == "amigo" and amigo.objective is not None
        # the optimum starts from AMIGO among others, so it can only be better where AMIGO meets the limits
        if amigo.met:
            assert point.objective <= amigo.objective * (1 + 1e-6)


def test_csv_has_one_row_per_point_in_a_stable_column_order(siso):
    _sweep, result, out, lines = siso
    rows = read_csv(out / "sweep.csv")
    assert [r["point"] for r in rows] == ["0", "1", "2"]
    header = list(rows[0])
    assert header[:7] == [
        "point",
        "spec",
        "spec_hash",
        "requirements.ms.limit",
        "status",
        "objective_type",
        "objective",
    ]
    assert header[-3:] == ["solve_time_s", "time_s", "error"]
    assert header.index("ms") < header.index("ms.met") < header.index("ms.limit") < header.index("gain.y.kp")
    assert "rule.amigo.objective" in header and "rule.amigo.ms" in header
    for row, point in zip(rows, result.points):
        assert float(row["objective"]) == point.objective and row["status"] == "met"
        assert row["spec_hash"] == point.spec_hash and row["ms.met"] == "true"
    assert [line.split(":")[0] for line in lines] == ["[1/3] point 0", "[2/3] point 1", "[3/3] point 2"]


def test_parquet_only_with_pyarrow(siso):
    out = siso[2]
    if pyarrow_available():
        pytest.skip("pyarrow is installed: the Parquet test below covers it")
    assert siso[1].parquet is None and not (out / "sweep.parquet").exists()


def test_parquet_table_matches_the_csv(siso):
    pq = pytest.importorskip("pyarrow.parquet")
    table = pq.read_table(siso[2] / "sweep.parquet").to_pylist()
    assert [row["objective"] for row in table] == [p.objective for p in siso[1].points]


def test_resume_skips_points_already_done(siso, monkeypatch, tmp_path):
    import shutil

    import pidsynth.sweep.run as run_module

    sweep, first, out, _lines = siso
    copy = tmp_path / "out"
    shutil.copytree(out, copy)

    def must_not_run(job):
        raise AssertionError(f"point {job[1]} was run again")

    monkeypatch.setattr(run_module, "run_job", must_not_run)
    again = run_sweep(sweep, copy, report=False)
    assert again.skipped == 3 and again.points == first.points

    # remove one record: only that point runs
    (copy / "points" / f"{first.points[1].spec_hash}.json").unlink()
    ran = []
    real = __import__("pidsynth.sweep.points", fromlist=["run_job"]).run_job
    monkeypatch.setattr(run_module, "run_job", lambda job: ran.append(job[1]) or real(job))
    third = run_sweep(sweep, copy, report=False)
    assert ran == [1] and third.skipped == 2
    assert third.points[1].objective == pytest.approx(first.points[1].objective, rel=1e-9)


def _comparable(rows):
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


_DASK_RUN = """
import json, os, sys
import distributed
from pidsynth.sweep import load_sweep, run_sweep

cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
try:
    result = run_sweep(load_sweep(sys.argv[1]), sys.argv[2], scheduler=cluster.scheduler_address, report=False)
finally:
    cluster.close()
print(json.dumps({"skipped": result.skipped, "status": [p.status for p in result.points],
                  "workers": [p.worker for p in result.points], "here": os.getpid()}))
"""


def test_dask_local_cluster_gives_the_serial_table(siso, tmp_path):
    import subprocess
    import sys

    pytest.importorskip("distributed")
    _sweep, _serial, out, _lines = siso
    # in a child process: Dask leaves a thread running in the process that used it, and a process with
    # another thread does not fork, so the worker tests run after this one in the same process would skip
    child = subprocess.run(
        [sys.executable, "-c", _DASK_RUN, str(out.parent / "s.sweep.yaml"), str(tmp_path / "dask")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert child.returncode == 0, child.stderr[-2000:]
    result = json.loads(child.stdout.strip().splitlines()[-1])
    assert result["skipped"] == 0 and result["status"] == ["met"] * 3
    # every point ran in a Dask worker process, not in the process that drove the sweep
    assert all(w is not None and int(w.rsplit(":", 1)[1]) != result["here"] for w in result["workers"])
    serial_rows = read_csv(out / "sweep.csv")
    dask_rows = read_csv(tmp_path / "dask" / "sweep.csv")
    assert list(serial_rows[0]) == list(dask_rows[0])
    assert _comparable(dask_rows) == _comparable(serial_rows)


# ------------------------------------------------------------------------------ warm start
def test_warm_start_starts_each_point_from_the_previous_design(tmp_path, monkeypatch, siso):
    import pidsynth.pipeline as pipeline

    starts = []
    original = pipeline.synthesize

    def recording(problem, **kwargs):
        starts.append(problem.start_gains)
        return original(problem, **kwargs)

    monkeypatch.setattr(pipeline, "synthesize", recording)
    sweep = load_sweep(_write(tmp_path, SISO_SWEEP + "warm_start: true\n"))
    assert sweep.warm_start
    result = run_sweep(sweep, tmp_path / "out")
    assert starts[0] is None and len(starts) == 3
    for before, start in zip(result.points, starts[1:]):
        assert (start[0].kp, start[0].ki) == pytest.approx((before.gains[0].kp, before.gains[0].ki), rel=1e-12)
    # the start is not part of the problem: same hashes as the cold sweep, and each point still meets its limit
    _cold, cold_result, _out, _lines = siso
    assert [p.spec_hash for p in result.points] == [p.spec_hash for p in cold_result.points]
    for point, limit in zip(result.points, (1.3, 1.6, 2.0)):
        (_ms,) = [r for r in point.requirements if r.key == "ms"]
        assert point.status == "met" and _independent_ms(point.gains[0]) <= limit * (1 + 2e-3)


def test_warm_start_is_off_on_workers(tmp_path):
    sweep = load_sweep(_write(tmp_path, SISO_SWEEP.replace("[1.3, 1.6, 2.0]", "[1.4]") + "warm_start: true\n"))
    lines = []
    run_sweep(sweep, tmp_path / "out", workers=2, progress=lines.append)
    assert any("warm start applies to serial runs only" in line for line in lines)
