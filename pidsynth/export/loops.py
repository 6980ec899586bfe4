"""The loops to export, read from a synthesis result or from ``result.json``."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pidsynth.controller.discretize import discretize_pid
from pidsynth.errors import SpecError
from pidsynth.export.reference import AntiWindup, ExportLoop
from pidsynth.json_numbers import decode_float
from pidsynth.results import result_dict


@dataclass(frozen=True)
class ImplementationOptions:
    """Implementation features applied to every exported loop.

    Attributes
    ----------
    u_min, u_max
        Output limits in the plant input's unit (``-inf``/``inf``: none).
    rate_limit
        Largest output change per second (``inf``: none).
    anti_windup
        ``none``, ``clamping`` or ``back_calculation``.
    tracking_time
        Back-calculation tracking time in seconds (None: the sample time).
    """

    u_min: float = -math.inf
    u_max: float = math.inf
    rate_limit: float = math.inf
    anti_windup: AntiWindup = AntiWindup.CLAMPING
    tracking_time: float | None = None


def loops_from_result(result: Any, options: ImplementationOptions | None = None) -> tuple[ExportLoop, ...]:
    """The loops of a :class:`~pidsynth.synthesis.synthesize.SynthesisResult` or of a ``result.json`` dict.

    Raises
    ------
    SpecError
        When the result is a continuous-time design (nothing to export) or misses fields.
    """
    options = options or ImplementationOptions()
    data = result if isinstance(result, dict) else _result_dict(result)
    try:
        discrete = data["discrete"]
        dt = discrete["sample_time"]
        method = discrete["method"]
        gains_rows = {row["name"]: row for row in data["loops"]}
        plant = data.get("plant", {})
        if dt is None or not discrete["loops"]:
            raise SpecError(
                "this result is a continuous-time design: there is no recurrence to export; "
                "give the spec a sample time (dt) and run it again"
            )
        loops = []
        for row in discrete["loops"]:
            gains = gains_rows.get(row["name"], {})
            inputs = list(plant.get("inputs", []))
            outputs = list(plant.get("outputs", []))
            in_name = gains.get("input", "u")
            out_name = gains.get("output", "y")
            in_unit = plant.get("input_units", [""] * len(inputs))[inputs.index(in_name)] if in_name in inputs else ""
            out_unit = (
                plant.get("output_units", [""] * len(outputs))[outputs.index(out_name)] if out_name in outputs else ""
            )
            loops.append(
                ExportLoop(
                    name=row["name"],
                    br=row["br"],
                    by=row["by"],
                    a=row["a"],
                    dt=decode_float(dt),
                    method=str(method),
                    u_min=options.u_min,
                    u_max=options.u_max,
                    rate_limit=options.rate_limit,
                    anti_windup=options.anti_windup,
                    tracking_time=options.tracking_time,
                    input_name=in_name,
                    output_name=out_name,
                    input_unit=in_unit,
                    output_unit=out_unit,
                )
            )
    except (KeyError, TypeError) as exc:
        raise SpecError(
            f"expected a pidsynth result (schema 1) with 'discrete' and 'loops', but {exc!r} is "
            "missing or malformed; pass the result.json that 'pidsynth run' wrote"
        ) from exc
    return tuple(loops)


def _result_dict(result: Any) -> dict[str, Any]:
    return result_dict(result)


def loop_from_gains(
    name: str,
    gains: Any,
    dt: float,
    method: str = "tustin",
    *,
    prewarp: float | None = None,
    options: ImplementationOptions | None = None,
) -> ExportLoop:
    """A loop to export straight from continuous gains (:class:`~pidsynth.controller.gains.PIDGains`).

    The recurrence is :func:`~pidsynth.controller.discretize.discretize_pid`'s at ``dt`` by ``method``.
    """
    options = options or ImplementationOptions()
    try:
        rec = discretize_pid(gains, dt, method, prewarp=prewarp)
    except ValueError as exc:
        raise SpecError(f"loop {name}: {exc}") from exc
    return ExportLoop(
        name=name,
        br=rec.br,
        by=rec.by,
        a=rec.a,
        dt=rec.dt,
        method=rec.method,
        u_min=options.u_min,
        u_max=options.u_max,
        rate_limit=options.rate_limit,
        anti_windup=options.anti_windup,
        tracking_time=options.tracking_time,
    )
