"""JSON export: coefficients, sample time, method, limits and units of every loop.

Infinite limits are written as the strings ``"inf"``/``"-inf"`` (JSON has no
infinity), as everywhere in pidsynth's JSON.
"""

from __future__ import annotations

import json
from typing import Any

from pidsynth.errors import SpecError
from pidsynth.export.reference import ExportLoop
from pidsynth.json_numbers import decode_float, encode_float

FORMAT = "pidsynth-controllers"
SCHEMA = 1


def loop_record(loop: ExportLoop) -> dict[str, Any]:
    """The JSON object of one loop."""
    return {
        "name": loop.name,
        "sample_time": loop.dt,
        "method": loop.method,
        "br": list(loop.br),
        "by": list(loop.by),
        "a": list(loop.a),
        "integral": loop.integral,
        "velocity_g": list(loop.g) if loop.integral else None,
        "u_min": encode_float(loop.u_min),
        "u_max": encode_float(loop.u_max),
        "rate_limit": encode_float(loop.rate_limit),
        "anti_windup": loop.anti_windup.value,
        "tracking_time": loop.tracking_time,
        "input": {"name": loop.input_name, "unit": loop.input_unit},
        "output": {"name": loop.output_name, "unit": loop.output_unit},
    }


def render_json(loops: tuple[ExportLoop, ...] | list[ExportLoop]) -> str:
    """The JSON document of all loops (round-trips exactly through :func:`loops_from_json`)."""
    doc = {
        "format": FORMAT,
        "schema": SCHEMA,
        "form": "u_k = sum_j br_j r_(k-j) - sum_j by_j y_(k-j) - sum_(i>=1) a_i u_(k-i)",
        "loops": [loop_record(lp) for lp in loops],
    }
    # repr-precision floats: json writes the shortest string that reads back to the same double
    return json.dumps(doc, indent=2, allow_nan=False) + "\n"


def loops_from_json(text: str) -> tuple[ExportLoop, ...]:
    """Read the loops back from :func:`render_json` output."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SpecError(f"expected a JSON controller export, but it does not parse: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise SpecError(f"expected a JSON document with format {FORMAT!r}; is this the controllers.json export?")
    try:
        return tuple(
            ExportLoop(
                name=row["name"],
                br=row["br"],
                by=row["by"],
                a=row["a"],
                dt=float(row["sample_time"]),
                method=row["method"],
                u_min=decode_float(row["u_min"]),
                u_max=decode_float(row["u_max"]),
                rate_limit=decode_float(row["rate_limit"]),
                anti_windup=row["anti_windup"],
                tracking_time=row["tracking_time"],
                input_name=row["input"]["name"],
                input_unit=row["input"]["unit"],
                output_name=row["output"]["name"],
                output_unit=row["output"]["unit"],
            )
            for row in doc["loops"]
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise SpecError(f"the controller export misses or mangles a field ({exc!r}); re-export it") from exc
