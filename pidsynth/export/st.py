"""IEC 61131-3 Structured Text export: one FUNCTION_BLOCK per loop (LREAL arithmetic).

Inputs ``r``, ``y``, ``manual``, ``u_manual``, ``reset`` (reset zeroes the
state before this cycle's step); output ``u``; the coefficients, limits and
sample time are ``VAR CONSTANT`` parameters. Call the block once per sample
time (a cyclic task with that period). The step is the one of
:mod:`pidsynth.export.reference`, operation for operation.

The emitted subset is deliberately small (one statement per line,
assignments, ``IF``/``ELSE``, counted ``FOR`` loops, ``+ - *``, comparisons,
``AND``/``OR``/``NOT``), so it loads in any IEC 61131-3 environment.
"""

from __future__ import annotations

import math

from pidsynth.export.reference import AntiWindup, ExportLoop


def st_real(value: float) -> str:
    """An IEC 61131-3 real literal (the mantissa always has a decimal point)."""
    text = repr(float(value))
    if not math.isfinite(value):
        raise ValueError(f"Structured Text has no literal for {value!r}")
    mantissa, sep, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + ("E" + exponent if sep else "")


def block_name(loop: ExportLoop) -> str:
    """The FUNCTION_BLOCK's name: ``FB_PID_<loop>``."""
    return f"FB_PID_{loop.name}"


def _limit(loop: ExportLoop, src: str, indent: str) -> list[str]:
    lines = [f"{indent}un := {src};"]
    if loop.rate_limit != math.inf:
        lines += [
            f"{indent}IF un < u_prev - RATE_STEP THEN",
            f"{indent}    un := u_prev - RATE_STEP;",
            f"{indent}END_IF;",
            f"{indent}IF un > u_prev + RATE_STEP THEN",
            f"{indent}    un := u_prev + RATE_STEP;",
            f"{indent}END_IF;",
        ]
    if loop.u_min != -math.inf:
        lines += [f"{indent}IF un < U_MIN THEN", f"{indent}    un := U_MIN;", f"{indent}END_IF;"]
    if loop.u_max != math.inf:
        lines += [f"{indent}IF un > U_MAX THEN", f"{indent}    un := U_MAX;", f"{indent}END_IF;"]
    return lines


def _block(loop: ExportLoop) -> str:
    n = len(loop.br)
    fb = loop.feedback
    nw = len(fb) - 1

    def arr(values):
        return "[" + ", ".join(st_real(v) for v in values) + "]"

    def unit(u):
        return f" [{u}]" if u else ""

    lines = [
        (
            f"(* Loop {loop.name}: drives {loop.input_name}{unit(loop.input_unit)} from "
            f"{loop.output_name}{unit(loop.output_unit)}; call every {loop.dt!r} s ({loop.method}). *)"
        ),
        f"FUNCTION_BLOCK {block_name(loop)}",
        "VAR_INPUT",
        "    r : LREAL;         (* setpoint *)",
        "    y : LREAL;         (* measurement *)",
        "    manual : BOOL;     (* TRUE: output u_manual; back to automatic without a bump *)",
        "    u_manual : LREAL;  (* manual output *)",
        "    reset : BOOL;      (* TRUE: zero the state before this step *)",
        "END_VAR",
        "VAR_OUTPUT",
        "    u : LREAL;         (* controller output *)",
        "END_VAR",
        "VAR CONSTANT",
        f"    DT : LREAL := {st_real(loop.dt)};",
        f"    K_R : ARRAY[0..{n - 1}] OF LREAL := {arr(loop.br)};",
        f"    K_Y : ARRAY[0..{n - 1}] OF LREAL := {arr(loop.by)};",
    ]
    if nw:
        lines.append(f"    K_W : ARRAY[0..{nw - 1}] OF LREAL := {arr(fb[1:])};")
    if loop.u_min != -math.inf:
        lines.append(f"    U_MIN : LREAL := {st_real(loop.u_min)};")
    if loop.u_max != math.inf:
        lines.append(f"    U_MAX : LREAL := {st_real(loop.u_max)};")
    if loop.rate_limit != math.inf:
        lines.append(f"    RATE_STEP : LREAL := {st_real(loop.rate_limit * loop.dt)};")
    if loop.integral and loop.anti_windup is AntiWindup.BACK_CALCULATION:
        lines.append(f"    TRACKING_GAIN : LREAL := {st_real(loop.tracking_gain)};")
    lines += [
        "END_VAR",
        "VAR",
        f"    rh : ARRAY[0..{n - 1}] OF LREAL;",
        f"    yh : ARRAY[0..{n - 1}] OF LREAL;",
    ]
    if nw:
        lines.append(f"    wh : ARRAY[0..{nw - 1}] OF LREAL;")
    lines += [
        "    x : LREAL;",
        "    u_prev : LREAL;",
        "    acc : LREAL;",
        "    v : LREAL;",
        "    un : LREAL;",
        "    j : INT;",
        "END_VAR",
        "",
        "IF reset THEN",
        f"    FOR j := 0 TO {n - 1} DO",
        "        rh[j] := 0.0;",
        "        yh[j] := 0.0;",
        "    END_FOR;",
    ]
    if nw:
        lines += [f"    FOR j := 0 TO {nw - 1} DO", "        wh[j] := 0.0;", "    END_FOR;"]
    lines += ["    x := 0.0;", "    u_prev := 0.0;", "END_IF;"]
    if n > 1:
        lines += [f"FOR j := {n - 1} TO 1 BY -1 DO", "    rh[j] := rh[j - 1];", "    yh[j] := yh[j - 1];", "END_FOR;"]
    lines += [
        "rh[0] := r;",
        "yh[0] := y;",
        "acc := 0.0;",
        f"FOR j := 0 TO {n - 1} DO",
        "    acc := acc + K_R[j] * rh[j];",
        "    acc := acc - K_Y[j] * yh[j];",
        "END_FOR;",
    ]
    if nw:
        lines += [f"FOR j := 0 TO {nw - 1} DO", "    acc := acc - K_W[j] * wh[j];", "END_FOR;"]
    if loop.integral:
        lines += ["v := x + acc;", "IF manual THEN"]
        lines += _limit(loop, "u_manual", "    ")
        lines += ["    x := un;", "ELSE"]
        lines += _limit(loop, "v", "    ")
        if loop.anti_windup is AntiWindup.CLAMPING:
            conds = []
            if loop.u_max != math.inf:
                conds.append("(v > U_MAX AND acc > 0.0)")
            if loop.u_min != -math.inf:
                conds.append("(v < U_MIN AND acc < 0.0)")
            if conds:
                lines += [f"    IF NOT ({' OR '.join(conds)}) THEN", "        x := v;", "    END_IF;"]
            else:
                lines.append("    x := v;")
        elif loop.anti_windup is AntiWindup.BACK_CALCULATION:
            lines.append("    x := v + TRACKING_GAIN * (un - v);")
        else:
            lines.append("    x := v;")
        lines.append("END_IF;")
        new = "acc"
    else:
        lines += ["v := acc;", "IF manual THEN"]
        lines += _limit(loop, "u_manual", "    ")
        lines.append("ELSE")
        lines += _limit(loop, "v", "    ")
        lines.append("END_IF;")
        new = "v"
    if nw:
        if nw > 1:
            lines += [f"FOR j := {nw - 1} TO 1 BY -1 DO", "    wh[j] := wh[j - 1];", "END_FOR;"]
        lines.append(f"wh[0] := {new};")
    lines += ["u_prev := un;", "u := un;", "END_FUNCTION_BLOCK", ""]
    return "\n".join(lines)


def render_st(loops: tuple[ExportLoop, ...] | list[ExportLoop]) -> str:
    """The Structured Text source with one FUNCTION_BLOCK per loop."""
    header = (
        "(* PID controllers exported by pidsynth (IEC 61131-3 Structured Text).\n"
        "   u_k = sum_j br_j r_(k-j) - sum_j by_j y_(k-j) - sum_(i>=1) a_i u_(k-i), run in the velocity\n"
        "   form for loops with integral action, with output limits, rate limit and anti-windup. *)\n\n"
    )
    return header + "\n".join(_block(lp) for lp in loops)
