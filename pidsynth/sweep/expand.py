"""Expanding a sweep into points: each an ordinary spec with its hash.

A point's spec is the base spec's plain data (:meth:`~pidsynth.spec.Spec.to_data`)
with the swept values set, read back by :func:`~pidsynth.spec.parse_spec`, so
every value is validated exactly as in a spec file. Its hash is the SHA-256
of the canonical JSON of the validated spec's data (sorted keys, SI numbers):
two points that describe the same problem have the same hash however they
were written, which is what resuming a sweep relies on.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pidsynth.errors import SpecError
from pidsynth.spec import Spec, parse_spec
from pidsynth.sweep.schema import Axis, Sweep, set_field, spec_text

__all__ = ["SweepPoint", "expand_sweep", "set_field", "spec_hash", "spec_text", "swept_combinations"]


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep.

    Attributes
    ----------
    index
        0-based position in the sweep.
    base
        The base spec's label (its path as written in the sweep file).
    values
        Swept path -> the value as written into the spec.
    text
        The point's spec as JSON text (what a worker parses); None if the point is invalid.
    spec_hash
        SHA-256 of the canonical spec data (of the text for an invalid point).
    error
        Why the point's spec is invalid (``field: message``), else None.
    """

    index: int
    base: str
    values: dict[str, Any]
    text: str | None
    spec_hash: str
    error: str | None = None


def spec_hash(spec: Spec) -> str:
    """SHA-256 (hex) of the canonical data of a validated spec."""
    canonical = json.dumps(spec.to_data(), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def swept_combinations(sweep: Sweep) -> list[tuple[Any, ...]]:
    """The swept values of every point of one base, in order (one tuple per point, one value per axis)."""
    axes = sweep.axes
    if not axes:
        return [()]
    if sweep.mode == "grid":
        return list(itertools.product(*(axis.grid_values() for axis in axes)))
    if sweep.mode == "zip":
        return list(zip(*(axis.grid_values() for axis in axes)))

    rng = np.random.default_rng(sweep.seed)
    return [tuple(_draw(axis, rng) for axis in axes) for _ in range(sweep.samples or 0)]


def _draw(axis: Axis, rng: np.random.Generator) -> Any:
    if axis.values is not None:
        return axis.values[int(rng.integers(len(axis.values)))]
    low, high = axis.ends()
    if axis.scale == "log":
        number = math.exp(rng.uniform(math.log(low), math.log(high)))
    else:
        number = float(rng.uniform(low, high))
    return axis.written(number)


def expand_sweep(sweep: Sweep) -> tuple[SweepPoint, ...]:
    """Every point of the sweep (each base with each combination of swept values).

    Invalid values do not raise: the point carries the spec error and the
    sweep records it as failed without stopping.
    """
    combinations = swept_combinations(sweep)
    points: list[SweepPoint] = []
    for (label, base), fields in zip(sweep.bases, sweep.fields):
        base_data = base.to_data()
        for combination in combinations:
            index = len(points)
            data = copy.deepcopy(base_data)
            for field_path, value in zip(fields, combination):
                set_field(data, field_path, value)
            values = {axis.path: value for axis, value in zip(sweep.axes, combination)}
            text = spec_text(data)
            try:
                spec = parse_spec(text, source=f"{label} (point {index})")
            except SpecError as exc:
                error = f"{exc.field}: {exc.message}" if exc.field else exc.message
                digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
                points.append(SweepPoint(index, label, values, None, digest, error))
                continue
            points.append(SweepPoint(index, label, values, text, spec_hash(spec)))
    return tuple(points)
