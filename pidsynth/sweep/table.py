"""The sweep table: one row per point, stable columns, CSV and (with pyarrow) Parquet.

Columns, in this order:

``point``, ``spec``, ``spec_hash``
    The point's index, its base spec and the hash that resuming matches.
one column per swept path
    The value written into the spec (as in the sweep file).
``status``, ``objective_type``, ``objective``
    ``met`` / ``not_met`` / a solver status / ``failed``; the verified objective.
``<key>``, ``<key>.met``, ``<key>.limit`` per requirement
    The verified value (display units, see :mod:`pidsynth.sweep.points`), whether it is met, the limit.
``gain.<loop>.kp`` ... ``gain.<loop>.tf``
    The synthesized gains.
``rule.<rule>.objective``, ``rule.<rule>.met``, ``rule.<rule>.<key>``
    Each classical baseline, verified the same way.
``solve_time_s``, ``time_s``, ``error``
    Timings (the only columns that differ between two runs) and the failure message.

Requirement, gain and rule columns appear in the order the points first show
them. Empty cells are values a point does not have (a failed point's
measurements).
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pidsynth.results import write_atomic
from pidsynth.sweep.points import PointResult

__all__ = ["TIMING_COLUMNS", "pyarrow_available", "table_columns", "table_rows", "write_csv", "write_parquet"]

TIMING_COLUMNS = ("solve_time_s", "time_s")


def _unique(items: list[str]) -> list[str]:
    seen: dict[str, None] = {}
    for item in items:
        seen.setdefault(item, None)
    return list(seen)


def table_columns(points: Sequence[PointResult], swept: Sequence[str]) -> list[str]:
    """The column names for these points (``swept``: the swept paths in sweep order)."""
    ordered = sorted(points, key=lambda p: p.index)
    requirements = _unique([r.key for p in ordered for r in p.requirements])
    loops = _unique([g.loop for p in ordered for g in p.gains])
    rules = _unique([b.rule for p in ordered for b in p.baselines])
    rule_keys = {
        rule: _unique([r.key for p in ordered for b in p.baselines if b.rule == rule for r in b.requirements])
        for rule in rules
    }
    columns = ["point", "spec", "spec_hash", *swept, "status", "objective_type", "objective"]
    for key in requirements:
        columns += [key, f"{key}.met", f"{key}.limit"]
    for loop in loops:
        columns += [f"gain.{loop}.{name}" for name in ("kp", "ki", "kd", "tf")]
    for rule in rules:
        columns += [f"rule.{rule}.objective", f"rule.{rule}.met", *(f"rule.{rule}.{key}" for key in rule_keys[rule])]
    return [*columns, *TIMING_COLUMNS, "error"]


def _row(point: PointResult) -> dict[str, Any]:
    row: dict[str, Any] = {
        "point": point.index,
        "spec": point.base,
        "spec_hash": point.spec_hash,
        **point.values,
        "status": point.status,
        "objective_type": point.objective_type,
        "objective": point.objective,
    }
    for r in point.requirements:
        row[r.key], row[f"{r.key}.met"], row[f"{r.key}.limit"] = r.measured, r.met, r.limit
    for g in point.gains:
        for name in ("kp", "ki", "kd", "tf"):
            row[f"gain.{g.loop}.{name}"] = getattr(g, name)
    for b in point.baselines:
        row[f"rule.{b.rule}.objective"], row[f"rule.{b.rule}.met"] = b.objective, b.met
        for r in b.requirements:
            row[f"rule.{b.rule}.{r.key}"] = r.measured
    row.update({"solve_time_s": point.solve_time_s, "time_s": point.time_s, "error": point.error})
    return row


def table_rows(points: Sequence[PointResult], columns: Sequence[str]) -> list[dict[str, Any]]:
    """One dict per point (sorted by index) with every column (None where a point has no value)."""
    rows = []
    for point in sorted(points, key=lambda p: p.index):
        row = _row(point)
        rows.append({column: row.get(column) for column in columns})
    return rows


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    return str(value)


def csv_text(rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> str:
    """The rows as CSV text (header first; ``true``/``false``, ``inf``, empty for none)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row[c]) for c in columns])
    return buffer.getvalue()


def write_csv(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path:
    """Write the table as CSV atomically; returns the path."""
    write_atomic(Path(path), csv_text(rows, columns))
    return Path(path)


def pyarrow_available() -> bool:
    """Whether pyarrow can be imported (Parquet output)."""
    try:
        import pyarrow
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_parquet(path: Path, rows: Sequence[dict[str, Any]], columns: Sequence[str]) -> Path | None:
    """Write the table as Parquet when pyarrow is importable; None (nothing written) otherwise.

    A column whose values mix types (a swept list of numbers and strings) is stored as text.
    """
    if not pyarrow_available():
        return None

    import pyarrow as pa
    import pyarrow.parquet as pq

    data = {}
    for column in columns:
        values = [row[column] for row in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds == {int, float}:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else _cell(v) for v in values]
        data[column] = values
    table = pa.table(data)
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def read_csv(path: Path) -> list[dict[str, str]]:
    """The rows of a written sweep table, as text cells."""
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))
