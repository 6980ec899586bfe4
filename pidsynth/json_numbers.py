"""Numbers in pidsynth's JSON files: one encoding of infinity and NaN, both ways.

JSON has no infinity or NaN. pidsynth writes an infinite value (the gain
margin of a loop without phase crossover, an unbounded limit) as the string
``"inf"`` (``"-inf"``) and an undefined one as ``null``, so that the two stay
distinguishable; every reader of ``result.json``, the controllers file and
sweep records decodes them with :func:`decode_float`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["decode_float", "encode_float", "json_value"]


def encode_float(value: float | None) -> float | str | None:
    """``inf`` -> ``"inf"``, ``-inf`` -> ``"-inf"``, ``nan`` and ``None`` -> ``None``, any other number unchanged."""
    if value is None or math.isnan(value):
        return None
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def decode_float(value: Any) -> float:
    """The inverse of :func:`encode_float`: ``"inf"`` -> ``inf``, ``None`` -> ``nan``, numbers as floats.

    Raises
    ------
    ValueError, TypeError
        For anything else that :class:`float` does not take.
    """
    if value == "inf":
        return math.inf
    if value == "-inf":
        return -math.inf
    if value is None:
        return math.nan
    return float(value)


def json_value(value: Any) -> Any:
    """Plain JSON data.

    Floats go through :func:`encode_float`, tuples and arrays become lists, numpy scalars Python numbers.
    """
    if isinstance(value, dict):
        return {str(k): json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_value(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return encode_float(float(value))
    return value
