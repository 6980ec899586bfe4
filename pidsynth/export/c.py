"""C99 export: one header and one source for all loops, ``double`` or ``float``.

No dynamic memory and no libm: the caller owns one state struct per loop and
calls ``pidsynth_<loop>_step`` once per sample. The step is the one of
:mod:`pidsynth.export.reference`, operation for operation, so the double
version reproduces the reference to rounding (compile without FMA
contraction: ``-ffp-contract=off``, implied by GCC's ``-std=c99``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pidsynth.errors import SpecError
from pidsynth.export.reference import AntiWindup, ExportLoop

PRECISIONS = ("double", "float")


@dataclass(frozen=True)
class CSources:
    """A generated header and source with their file names."""

    header_name: str
    header: str
    source_name: str
    source: str


def _lit(value: float, precision: str) -> str:
    text = repr(float(value))
    return text + "f" if precision == "float" else text


def _prefix(loop: ExportLoop) -> str:
    return f"pidsynth_{loop.name}"


def _state_struct(loop: ExportLoop, real: str) -> list[str]:
    n = len(loop.br)
    nw = len(loop.feedback) - 1
    p = _prefix(loop)
    lines = [
        (
            f"/* State of loop {loop.name}: drives {loop.input_name}"
            f"{' [' + loop.input_unit + ']' if loop.input_unit else ''} from {loop.output_name}"
            f"{' [' + loop.output_unit + ']' if loop.output_unit else ''}; dt = {loop.dt!r} s ({loop.method}). */"
        ),
        "typedef struct {",
        f"    {real} r[{n}];  /* setpoint history, newest first */",
        f"    {real} y[{n}];  /* measurement history */",
    ]
    if nw:
        lines.append(f"    {real} w[{nw}];  /* history of the increments (or outputs) of the linear part */")
    lines += [
        f"    {real} x;     /* integrator state (velocity form) */",
        f"    {real} u;     /* last output */",
        f"}} {p}_state;",
        "",
        f"#define {p.upper()}_DT {_lit(loop.dt, 'double')}",
        "",
        "/* Zero every state. */",
        f"void {p}_reset({p}_state *s);",
        "/* One sample: setpoint r, measurement y; manual != 0 outputs u_manual (limited), bumplessly. */",
        f"{real} {p}_step({p}_state *s, {real} r, {real} y, int manual, {real} u_manual);",
        "",
    ]
    return lines


def _limit_lines(loop: ExportLoop, precision: str, src: str, indent: str) -> list[str]:
    """Statements that set ``u`` to limit(src), as the step of :mod:`pidsynth.controller.runtime` limits it."""
    lines = [f"{indent}u = {src};"]
    if loop.rate_limit != math.inf:
        step = _lit(loop.rate_limit * loop.dt, precision)
        lines += [
            f"{indent}if (u < s->u - {step}) u = s->u - {step};",
            f"{indent}if (u > s->u + {step}) u = s->u + {step};",
        ]
    if loop.u_min != -math.inf:
        lines.append(f"{indent}if (u < {_lit(loop.u_min, precision)}) u = {_lit(loop.u_min, precision)};")
    if loop.u_max != math.inf:
        lines.append(f"{indent}if (u > {_lit(loop.u_max, precision)}) u = {_lit(loop.u_max, precision)};")
    return lines


def _step_source(loop: ExportLoop, precision: str) -> list[str]:
    real = precision
    p = _prefix(loop)
    n = len(loop.br)
    fb = loop.feedback
    nw = len(fb) - 1

    def lit(v):
        return _lit(v, precision)

    lines = [
        f"static const {real} {p}_br[{n}] = {{{', '.join(lit(v) for v in loop.br)}}};",
        f"static const {real} {p}_by[{n}] = {{{', '.join(lit(v) for v in loop.by)}}};",
    ]
    if nw:
        lines.append(f"static const {real} {p}_fb[{nw}] = {{{', '.join(lit(v) for v in fb[1:])}}};")
    lines += [
        "",
        f"void {p}_reset({p}_state *s)",
        "{",
        "    int j;",
        f"    for (j = 0; j < {n}; ++j) {{ s->r[j] = 0; s->y[j] = 0; }}",
    ]
    if nw:
        lines.append(f"    for (j = 0; j < {nw}; ++j) s->w[j] = 0;")
    lines += [
        "    s->x = 0;",
        "    s->u = 0;",
        "}",
        "",
        f"{real} {p}_step({p}_state *s, {real} r, {real} y, int manual, {real} u_manual)",
        "{",
        "    int j;",
        f"    {real} acc = 0;",
        f"    {real} v;",
        f"    {real} u;",
        f"    for (j = {n - 1}; j > 0; --j) {{ s->r[j] = s->r[j - 1]; s->y[j] = s->y[j - 1]; }}",
        "    s->r[0] = r;",
        "    s->y[0] = y;",
        f"    for (j = 0; j < {n}; ++j) {{",
        f"        acc += {p}_br[j] * s->r[j];",
        f"        acc -= {p}_by[j] * s->y[j];",
        "    }",
    ]
    if nw:
        lines += [f"    for (j = 0; j < {nw}; ++j) acc -= {p}_fb[j] * s->w[j];"]
    if loop.integral:
        lines += ["    v = s->x + acc;", "    if (manual) {"]
        lines += _limit_lines(loop, precision, "u_manual", "        ")
        lines += ["        s->x = u;", "    } else {"]
        lines += _limit_lines(loop, precision, "v", "        ")
        if loop.anti_windup is AntiWindup.CLAMPING:
            conds = []
            if loop.u_max != math.inf:
                conds.append(f"(v > {lit(loop.u_max)} && acc > 0)")
            if loop.u_min != -math.inf:
                conds.append(f"(v < {lit(loop.u_min)} && acc < 0)")
            if conds:
                lines.append(f"        if (!({' || '.join(conds)})) s->x = v;  /* conditional integration */")
            else:
                lines.append("        s->x = v;")
        elif loop.anti_windup is AntiWindup.BACK_CALCULATION:
            lines.append(f"        s->x = v + {lit(loop.tracking_gain)} * (u - v);  /* tracking */")
        else:
            lines.append("        s->x = v;")
        lines.append("    }")
        new = "acc"
    else:
        lines += ["    v = acc;"]
        lines += _limit_lines(loop, precision, "manual ? u_manual : v", "    ")
        new = "v"
    if nw:
        if nw > 1:
            lines.append(f"    for (j = {nw - 1}; j > 0; --j) s->w[j] = s->w[j - 1];")
        lines.append(f"    s->w[0] = {new};")
    lines += ["    s->u = u;", "    return u;", "}", ""]
    return lines


def render_c(
    loops: tuple[ExportLoop, ...] | list[ExportLoop], precision: str = "double", basename: str = "pidsynth_controllers"
) -> CSources:
    """The C99 header and source of all loops.

    Parameters
    ----------
    loops
        The loops to export.
    precision
        ``double`` or ``float``.
    basename
        File name stem of the ``.h``/``.c`` pair.
    """
    if precision not in PRECISIONS:
        raise SpecError(f"expected the C precision 'double' or 'float', found {precision!r}")
    guard = basename.upper() + "_H"
    header = [
        "/* PID controllers exported by pidsynth (C99, no dynamic memory, no libm).",
        " * u_k = sum_j br_j r_(k-j) - sum_j by_j y_(k-j) - sum_(i>=1) a_i u_(k-i), run in the velocity",
        " * form for loops with integral action, with output limits, rate limit and anti-windup. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
    ]
    for lp in loops:
        header += _state_struct(lp, precision)
    header += ["#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {guard} */", ""]
    source = [
        f'#include "{basename}.h"',
        "",
        "/* Compile without fused multiply-add contraction (e.g. -ffp-contract=off) to reproduce",
        " * the verified reference to rounding. */",
        "",
    ]
    for lp in loops:
        source += _step_source(lp, precision)
    return CSources(f"{basename}.h", "\n".join(header), f"{basename}.c", "\n".join(source))
