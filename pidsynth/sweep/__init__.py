"""Sweeps and batches: many ordinary runs from one base spec (or a folder of specs).

``load_sweep(path) -> Sweep``; ``expand_sweep(sweep) -> points``;
``run_point(spec) -> PointResult``; ``run_sweep(sweep, out_dir, workers=, scheduler=)``
writes ``sweep.csv`` (and ``sweep.parquet`` with pyarrow), ``sweep.html`` and
one record per point under ``points/`` (what resuming reads). See
:mod:`pidsynth.sweep.schema` for the file format.
"""

from __future__ import annotations

from pidsynth.sweep.expand import SweepPoint, expand_sweep, spec_hash
from pidsynth.sweep.points import (
    BaselineValue,
    LoopGains,
    PointResult,
    RequirementValue,
    run_point,
)
from pidsynth.sweep.report import pareto_mask, render_sweep_report, write_sweep_report
from pidsynth.sweep.run import SweepResult, read_done, run_sweep
from pidsynth.sweep.schema import Axis, Sweep, load_sweep, locate_field
from pidsynth.sweep.table import TIMING_COLUMNS, table_columns, table_rows

__all__ = [
    "TIMING_COLUMNS",
    "Axis",
    "BaselineValue",
    "LoopGains",
    "PointResult",
    "RequirementValue",
    "Sweep",
    "SweepPoint",
    "SweepResult",
    "expand_sweep",
    "load_sweep",
    "locate_field",
    "pareto_mask",
    "read_done",
    "render_sweep_report",
    "run_point",
    "run_sweep",
    "spec_hash",
    "table_columns",
    "table_rows",
    "write_sweep_report",
]
