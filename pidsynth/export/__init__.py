"""Export of the verified discrete controllers: C99, IEC 61131-3 Structured Text, Python, JSON.

Every target implements the step of :mod:`pidsynth.export.reference`
(velocity form with output limits, rate limit, anti-windup by clamping or
back-calculation, bumpless manual/auto transfer, reset), so what runs on the
target is what was verified.

>>> from pidsynth.export import ExportLoop, render_python
>>> loop = ExportLoop("x", br=(2.05, -1.95), by=(2.05, -1.95), a=(1.0, -1.0), dt=0.01, u_max=1.0, u_min=-1.0)
>>> "class Controller_x" in render_python([loop])
True
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pidsynth.errors import SpecError
from pidsynth.export.advice import sample_time_advice
from pidsynth.export.c import render_c
from pidsynth.export.excitation import Excitation, standard_excitation
from pidsynth.export.fixed_point import render_fixed_c
from pidsynth.export.json_export import loops_from_json, render_json
from pidsynth.export.loops import (
    ImplementationOptions,
    loop_from_gains,
    loops_from_result,
)
from pidsynth.export.python import render_python
from pidsynth.export.reference import (
    AntiWindup,
    ControllerState,
    ExportLoop,
    StepResult,
    simulate_controller,
    step_controller,
    with_limits,
)
from pidsynth.export.st import render_st
from pidsynth.results import write_atomic

TARGETS = ("c", "st", "python", "json")

__all__ = [
    "TARGETS",
    "AntiWindup",
    "ControllerState",
    "Excitation",
    "ExportFiles",
    "ExportLoop",
    "ImplementationOptions",
    "StepResult",
    "loop_from_gains",
    "loops_from_json",
    "loops_from_result",
    "render_json",
    "render_python",
    "render_targets",
    "simulate_controller",
    "standard_excitation",
    "step_controller",
    "with_limits",
    "write_exports",
    "write_files",
]


@dataclass(frozen=True)
class ExportFiles:
    """Generated files (name -> text) and the fixed-point error bounds, if any."""

    files: dict[str, str]
    fixed_point_reports: tuple = ()


def render_targets(
    loops: tuple[ExportLoop, ...],
    targets: tuple[str, ...] | list[str],
    *,
    precision: str = "double",
    fixed_point: str | None = None,
) -> ExportFiles:
    """The files of the given targets for ``loops`` (nothing is written).

    ``fixed_point`` (a Q format such as ``Q15``) adds a fixed-point C pair to the ``c`` target.
    """
    unknown = [t for t in targets if t not in TARGETS]
    if unknown:
        raise SpecError(f"unknown export target(s) {', '.join(map(repr, unknown))}; choose from {', '.join(TARGETS)}")
    if fixed_point is not None and "c" not in targets:
        raise SpecError("fixed point is a variant of the C export: add the target 'c'")
    files: dict[str, str] = {}
    reports: tuple = ()
    for target in dict.fromkeys(targets):
        if target == "json":
            files["controllers.json"] = render_json(loops)
        elif target == "python":
            files["pidsynth_controllers.py"] = render_python(loops)
        elif target == "c":
            sources = render_c(loops, precision=precision)
            files[sources.header_name] = sources.header
            files[sources.source_name] = sources.source
            if fixed_point is not None:
                fixed = render_fixed_c(loops, fixed_point)
                files[fixed.header_name] = fixed.header
                files[fixed.source_name] = fixed.source
                reports = fixed.reports
        elif target == "st":
            files["pidsynth_controllers.st"] = render_st(loops)
    return ExportFiles(files, reports)


def write_files(directory: Path | str, files: dict[str, str]) -> list[Path]:
    """Write every file into ``directory`` atomically; returns the paths."""
    written = []
    for name, text in files.items():
        path = Path(directory) / name
        write_atomic(path, text)
        written.append(path)
    return written


def write_exports(
    result: Any,
    out_dir: Path | str,
    targets: tuple[str, ...] | list[str] = ("json",),
    *,
    options: ImplementationOptions | None = None,
    precision: str = "double",
    fixed_point: str | None = None,
    advice: bool = False,
) -> list[Path]:
    """Write the exports of ``result`` (a SynthesisResult or a result.json dict) under ``out_dir/export/``.

    Parameters
    ----------
    result
        The synthesis result or its ``result.json`` contents.
    out_dir
        The run's output directory; files go to ``out_dir/export/``.
    targets
        Any of ``c``, ``st``, ``python``, ``json``.
    options
        Limits and anti-windup applied to every loop (None: no limits, clamping).
    precision
        C only: ``double`` or ``float``.
    fixed_point
        C only: a Q format (``Q15``, ``Q31``, ``Q7.8``, ...) for an additional fixed-point source.
    advice
        Also write ``sample_time_advice.txt`` (needs a SynthesisResult: the plant is not in result.json).

    Returns
    -------
    list of Path
        The files written (atomically).
    """
    loops = loops_from_result(result, options)
    rendered = render_targets(loops, targets, precision=precision, fixed_point=fixed_point)
    files = dict(rendered.files)
    if rendered.fixed_point_reports:
        files["fixed_point_bounds.txt"] = "".join(r.describe() + "\n" for r in rendered.fixed_point_reports)
    if advice and not isinstance(result, dict):
        files["sample_time_advice.txt"] = sample_time_advice(result.problem, list(result.gains)).describe() + "\n"
    return write_files(Path(out_dir) / "export", files)
