"""Fixed-point C export (Q15, Q31 or a user Qm.n) with saturating arithmetic and an error bound.

Number formats
--------------
Every signal and state (``r``, ``y``, ``u``, the increments and the
integrator) is a signed ``Qm.n`` integer: ``1 + m + n <= 32`` bits, value
``q * 2^-n``, saturated to ``[-2^(m+n), 2^(m+n) - 1]`` whenever it is stored.
The coefficients share one ``int32`` format with ``fc`` fractional bits, the
most that keeps the largest one below ``2^30``. A product of a coefficient and
a signal is exact in 64 bits and rounded (half away from zero) back to ``n``
fractional bits before it is added, so 64-bit sums cannot overflow.

The step is the reference's (:mod:`pidsynth.export.reference`) in integers;
:func:`simulate_fixed` runs the same integer operations in Python, so the C
code must reproduce it exactly.

Error bound
-----------
For inputs with ``|r| <= R`` and ``|y| <= Y`` and while no limit or
saturation is active, the fixed-point output differs from the reference's
(exact inputs, double arithmetic) by at most :attr:`FixedPointReport.bound`
over ``steps`` samples. Per step the linear part receives an error of at most::

    eta = (sum|br_q| + sum|by_q|) e/2            input quantization, e = 2^-n
        + sum|dbr| R + sum|dby| Y + sum|dg| W   coefficient quantization
        + (2 len(br) + len(g) - 1) e/2           product rounding

(``W`` bounds the double increments: ``||h_g||_1 (sum|br| R + sum|by| Y)``),
filtered by the quantized denominator (gain ``||h_g_q||_1``); with integral
action the velocity form's integrator adds the errors up, so the bound grows
linearly with ``steps``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pidsynth.errors import SpecError
from pidsynth.export.c import CSources
from pidsynth.export.reference import AntiWindup, ExportLoop

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


@dataclass(frozen=True)
class QFormat:
    """A signed fixed-point format: ``m`` integer and ``n`` fractional bits plus the sign bit."""

    m: int
    n: int

    def __post_init__(self) -> None:
        if self.m < 0 or self.n < 1 or 1 + self.m + self.n > 32:
            raise SpecError(
                f"a Qm.n format needs m >= 0, n >= 1 and 1 + m + n <= 32 bits, found Q{self.m}.{self.n}; "
                "try Q15, Q31 or e.g. Q7.24"
            )

    @property
    def name(self) -> str:
        return f"Q{self.m}.{self.n}"

    @property
    def lsb(self) -> float:
        return 2.0**-self.n

    @property
    def q_max(self) -> int:
        return 2 ** (self.m + self.n) - 1

    @property
    def q_min(self) -> int:
        return -(2 ** (self.m + self.n))

    def quantize(self, value: float) -> int:
        """The nearest representable integer (half away from zero), saturated."""
        if math.isinf(value):
            return self.q_max if value > 0 else self.q_min
        q = _round_half_away(value * 2.0**self.n)
        return min(max(q, self.q_min), self.q_max)

    def saturate(self, q: int) -> int:
        return min(max(q, self.q_min), self.q_max)


def parse_qformat(text: str) -> QFormat:
    """``Q15`` (= Q0.15), ``Q31`` (= Q0.31) or ``Qm.n``."""
    m = re.fullmatch(r"[Qq](\d+)(?:\.(\d+))?", text.strip())
    if not m:
        raise SpecError(f"expected a fixed-point format like Q15, Q31 or Q7.24, found {text!r}")
    if m.group(2) is None:
        return QFormat(0, int(m.group(1)))
    return QFormat(int(m.group(1)), int(m.group(2)))


def _round_half_away(x: float) -> int:
    return math.floor(abs(x) + 0.5) * (1 if x >= 0 else -1)


def _rshift_round(p: int, sh: int) -> int:
    # the C helper does exactly this (sign-magnitude, so no implementation-defined shifts)
    half = 1 << (sh - 1)
    return (p + half) >> sh if p >= 0 else -((-p + half) >> sh)


@dataclass(frozen=True)
class FixedLoop:
    """A loop's integer coefficients and limits in a Q format."""

    loop: ExportLoop
    fmt: QFormat
    fc: int
    br: tuple[int, ...]
    by: tuple[int, ...]
    fb: tuple[int, ...]
    u_min: int
    u_max: int
    rate_step: int | None
    tracking_gain: int

    @property
    def has_min(self) -> bool:
        return self.loop.u_min != -math.inf

    @property
    def has_max(self) -> bool:
        return self.loop.u_max != math.inf


GAIN_BITS = 30  # fractional bits of the back-calculation gain T/Tt <= 1


def fix_loop(loop: ExportLoop, fmt: QFormat) -> FixedLoop:
    """Quantize a loop's coefficients (common format ``fc``) and limits."""
    coefs = [abs(c) for c in (*loop.br, *loop.by, *loop.feedback[1:])]
    largest = max(coefs) if coefs else 1.0
    e = max(0, math.floor(math.log2(largest)) + 1) if largest > 0 else 0
    fc = 30 - e
    if fc < 1:
        raise SpecError(
            f"loop {loop.name}: a coefficient of {largest:.3g} does not fit a 32-bit fixed-point "
            "coefficient; scale the signals (other units) or use the float export"
        )
    if loop.integral and loop.anti_windup is AntiWindup.BACK_CALCULATION and loop.tracking_gain > 1.0:
        raise SpecError(
            f"loop {loop.name}: fixed point needs a tracking time >= dt (found dt/Tt = "
            f"{loop.tracking_gain:.3g}); use a longer tracking time"
        )

    def q(c):
        return _round_half_away(c * 2.0**fc)

    step = None
    if loop.rate_limit != math.inf:
        step = max(1, fmt.quantize(loop.rate_limit * loop.dt))
    return FixedLoop(
        loop,
        fmt,
        fc,
        tuple(q(c) for c in loop.br),
        tuple(q(c) for c in loop.by),
        tuple(q(c) for c in loop.feedback[1:]),
        fmt.quantize(loop.u_min),
        fmt.quantize(loop.u_max),
        step,
        _round_half_away(loop.tracking_gain * 2.0**GAIN_BITS),
    )


def _limit(fl: FixedLoop, v: int, u_prev: int) -> int:
    if fl.rate_step is not None:
        v = min(max(v, u_prev - fl.rate_step), u_prev + fl.rate_step)
    if fl.has_min:
        v = max(v, fl.u_min)
    if fl.has_max:
        v = min(v, fl.u_max)
    return fl.fmt.saturate(v)


def simulate_fixed(
    fl: FixedLoop,
    r: ArrayLike,
    y: ArrayLike,
    *,
    manual: ArrayLike | None = None,
    u_manual: ArrayLike | None = None,
    reset: ArrayLike | None = None,
) -> np.ndarray:
    """The integer outputs (in LSB of the Q format) for real input sequences, quantized on entry."""
    fmt = fl.fmt
    r_arr = np.asarray(r, dtype=float).ravel()
    y_arr = np.asarray(y, dtype=float).ravel()
    n = r_arr.size
    man = np.zeros(n, bool) if manual is None else np.asarray(manual, dtype=bool).ravel()
    um = np.zeros(n) if u_manual is None else np.asarray(u_manual, dtype=float).ravel()
    rst = np.zeros(n, bool) if reset is None else np.asarray(reset, dtype=bool).ravel()
    nb, nw = len(fl.br), len(fl.fb)
    integral = fl.loop.integral
    mode = fl.loop.anti_windup

    def zero():
        return [0] * nb, [0] * nb, [0] * nw, 0, 0

    rh, yh, wh, x, u_prev = zero()
    out = np.empty(n, dtype=np.int64)
    for k in range(n):
        if rst[k]:
            rh, yh, wh, x, u_prev = zero()
        rh = [fmt.quantize(float(r_arr[k]))] + rh[:-1]
        yh = [fmt.quantize(float(y_arr[k]))] + yh[:-1]
        acc = 0
        for j in range(nb):
            acc += _rshift_round(fl.br[j] * rh[j], fl.fc)
            acc -= _rshift_round(fl.by[j] * yh[j], fl.fc)
        for i in range(nw):
            acc -= _rshift_round(fl.fb[i] * wh[i], fl.fc)
        acc = fmt.saturate(acc)
        umq = fmt.quantize(float(um[k]))
        if integral:
            v = fmt.saturate(x + acc)
            if man[k]:
                u = _limit(fl, umq, u_prev)
                x = u
            else:
                u = _limit(fl, v, u_prev)
                if mode is AntiWindup.CLAMPING:
                    pushes = (fl.has_max and v > fl.u_max and acc > 0) or (fl.has_min and v < fl.u_min and acc < 0)
                    x = x if pushes else v
                elif mode is AntiWindup.BACK_CALCULATION:
                    x = fmt.saturate(v + _rshift_round(fl.tracking_gain * (u - v), GAIN_BITS))
                else:
                    x = v
            new = acc
        else:
            v = acc
            u = _limit(fl, umq if man[k] else v, u_prev)
            new = v
        if nw:
            wh = [new] + wh[:-1]
        u_prev = u
        out[k] = u
    return out


# ------------------------------------------------------------------------------ the bound
def _impulse_l1(den: list[float], limit: int = 200000) -> float:
    """``||h||_1`` of ``1/den(z^-1)`` (den[0] = 1), summed until the tail is negligible."""
    if len(den) == 1:
        return 1.0
    roots = np.roots(den)
    if np.any(np.abs(roots) >= 1.0):
        raise SpecError("the controller's filter is not stable, so no error bound exists; check the method/filter")
    hist = [0.0] * (len(den) - 1)
    total, h = 0.0, 1.0
    for k in range(limit):
        h = (1.0 if k == 0 else 0.0) - sum(den[i + 1] * hist[i] for i in range(len(den) - 1))
        hist = [h] + hist[:-1]
        total += abs(h)
        if k > 10 and max(abs(v) for v in hist) < 1e-17 * total:
            break
    return total


@dataclass(frozen=True)
class FixedPointReport:
    """The worst-case quantization error of one loop in the linear regime.

    Attributes
    ----------
    loop, format
        The loop's name and the Q format's name.
    coefficient_bits
        Fractional bits ``fc`` of the coefficients.
    r_range, y_range, steps
        The ranges and horizon the bound holds for.
    per_step
        Bound of the error injected into the linear part per sample (``eta``).
    bound
        Bound of ``|u_fixed - u_reference|`` over ``steps`` samples, in the output's unit.
    """

    loop: str
    format: str
    coefficient_bits: int
    r_range: float
    y_range: float
    steps: int
    per_step: float
    bound: float

    def describe(self) -> str:
        return (
            f"loop {self.loop}: {self.format}, coefficients with {self.coefficient_bits} fractional bits; "
            f"|u_fixed - u_float| <= {self.bound:.3g} over {self.steps} samples for |r| <= {self.r_range:g}, "
            f"|y| <= {self.y_range:g} while no limit is active"
        )


def error_bound(fl: FixedLoop, r_range: float, y_range: float, steps: int) -> FixedPointReport:
    """The worst-case output error of the fixed-point loop against the reference (see the module docstring)."""
    loop = fl.loop
    scale = 2.0**-fl.fc
    e = fl.fmt.lsb
    br_q = [c * scale for c in fl.br]
    by_q = [c * scale for c in fl.by]
    fb_q = [c * scale for c in fl.fb]
    den = [1.0, *loop.feedback[1:]]
    den_q = [1.0, *fb_q]
    w_bound = _impulse_l1(den) * (sum(map(abs, loop.br)) * r_range + sum(map(abs, loop.by)) * y_range)
    eta = (
        (sum(map(abs, br_q)) + sum(map(abs, by_q))) * e / 2
        + sum(abs(a - b) for a, b in zip(br_q, loop.br)) * r_range
        + sum(abs(a - b) for a, b in zip(by_q, loop.by)) * y_range
        + sum(abs(a - b) for a, b in zip(fb_q, loop.feedback[1:])) * w_bound
        + (2 * len(fl.br) + len(fl.fb)) * e / 2
    )
    gain = _impulse_l1(den_q)
    growth = steps if loop.integral else 1
    # a little slack for the double rounding of the reference itself
    bound = eta * gain * growth * (1 + 1e-9) + 1e-12 * (w_bound * growth + 1.0)
    return FixedPointReport(loop.name, fl.fmt.name, fl.fc, r_range, y_range, steps, eta, bound)


# ------------------------------------------------------------------------------ C
_HELPERS = """\
static int64_t pidsynth_sat(int64_t v, int64_t lo, int64_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* p * 2^-sh rounded half away from zero (sign-magnitude: no implementation-defined shift) */
static int64_t pidsynth_rshift(int64_t p, int sh)
{
    const int64_t half = (int64_t)1 << (sh - 1);
    return p >= 0 ? (p + half) >> sh : -((-p + half) >> sh);
}
"""


def _c_loop(fl: FixedLoop) -> tuple[list[str], list[str]]:
    p = f"pidsynth_{fl.loop.name}_q"
    nb, nw = len(fl.br), len(fl.fb)
    hdr = [
        f"/* Loop {fl.loop.name} in {fl.fmt.name} (value = integer * 2^-{fl.fmt.n}); dt = {fl.loop.dt!r} s. */",
        "typedef struct {",
        f"    int32_t r[{nb}];",
        f"    int32_t y[{nb}];",
    ]
    if nw:
        hdr.append(f"    int32_t w[{nw}];")
    hdr += [
        "    int32_t x;",
        "    int32_t u;",
        f"}} {p}_state;",
        "",
        f"void {p}_reset({p}_state *s);",
        f"/* r, y, u_manual and the result in {fl.fmt.name} integers */",
        f"int32_t {p}_step({p}_state *s, int32_t r, int32_t y, int manual, int32_t u_manual);",
        "",
    ]
    lo, hi = f"{fl.fmt.q_min}LL", f"{fl.fmt.q_max}LL"

    def limit(src: str, indent: str) -> list[str]:
        lines = [f"{indent}u = {src};"]
        if fl.rate_step is not None:
            lines += [
                f"{indent}if (u < (int64_t)s->u - {fl.rate_step}LL) u = (int64_t)s->u - {fl.rate_step}LL;",
                f"{indent}if (u > (int64_t)s->u + {fl.rate_step}LL) u = (int64_t)s->u + {fl.rate_step}LL;",
            ]
        if fl.has_min:
            lines.append(f"{indent}if (u < {fl.u_min}LL) u = {fl.u_min}LL;")
        if fl.has_max:
            lines.append(f"{indent}if (u > {fl.u_max}LL) u = {fl.u_max}LL;")
        lines.append(f"{indent}u = pidsynth_sat(u, {lo}, {hi});")
        return lines

    src = [
        f"static const int32_t {p}_br[{nb}] = {{{', '.join(f'{c}L' for c in fl.br)}}};",
        f"static const int32_t {p}_by[{nb}] = {{{', '.join(f'{c}L' for c in fl.by)}}};",
    ]
    if nw:
        src.append(f"static const int32_t {p}_fb[{nw}] = {{{', '.join(f'{c}L' for c in fl.fb)}}};")
    src += [
        "",
        f"void {p}_reset({p}_state *s)",
        "{",
        "    int j;",
        f"    for (j = 0; j < {nb}; ++j) {{ s->r[j] = 0; s->y[j] = 0; }}",
    ]
    if nw:
        src.append(f"    for (j = 0; j < {nw}; ++j) s->w[j] = 0;")
    src += [
        "    s->x = 0;",
        "    s->u = 0;",
        "}",
        "",
        f"int32_t {p}_step({p}_state *s, int32_t r, int32_t y, int manual, int32_t u_manual)",
        "{",
        "    int j;",
        "    int64_t acc = 0;",
        "    int64_t v;",
        "    int64_t u;",
        f"    for (j = {nb - 1}; j > 0; --j) {{ s->r[j] = s->r[j - 1]; s->y[j] = s->y[j - 1]; }}",
        f"    s->r[0] = (int32_t)pidsynth_sat(r, {lo}, {hi});",
        f"    s->y[0] = (int32_t)pidsynth_sat(y, {lo}, {hi});",
        f"    u_manual = (int32_t)pidsynth_sat(u_manual, {lo}, {hi});",
        f"    for (j = 0; j < {nb}; ++j) {{",
        f"        acc += pidsynth_rshift((int64_t){p}_br[j] * s->r[j], {fl.fc});",
        f"        acc -= pidsynth_rshift((int64_t){p}_by[j] * s->y[j], {fl.fc});",
        "    }",
    ]
    if nw:
        src.append(f"    for (j = 0; j < {nw}; ++j) acc -= pidsynth_rshift((int64_t){p}_fb[j] * s->w[j], {fl.fc});")
    src.append(f"    acc = pidsynth_sat(acc, {lo}, {hi});")
    if fl.loop.integral:
        src += [f"    v = pidsynth_sat((int64_t)s->x + acc, {lo}, {hi});", "    if (manual) {"]
        src += limit("u_manual", "        ")
        src += ["        s->x = (int32_t)u;", "    } else {"]
        src += limit("v", "        ")
        mode = fl.loop.anti_windup
        if mode is AntiWindup.CLAMPING:
            conds = []
            if fl.has_max:
                conds.append(f"(v > {fl.u_max}LL && acc > 0)")
            if fl.has_min:
                conds.append(f"(v < {fl.u_min}LL && acc < 0)")
            src.append(
                f"        if (!({' || '.join(conds)})) s->x = (int32_t)v;" if conds else "        s->x = (int32_t)v;"
            )
        elif mode is AntiWindup.BACK_CALCULATION:
            src.append(
                f"        s->x = (int32_t)pidsynth_sat(v + pidsynth_rshift({fl.tracking_gain}LL * (u - v), "
                f"{GAIN_BITS}), {lo}, {hi});"
            )
        else:
            src.append("        s->x = (int32_t)v;")
        src.append("    }")
        new = "acc"
    else:
        src.append("    v = acc;")
        src += limit("manual ? (int64_t)u_manual : v", "    ")
        new = "v"
    if nw:
        if nw > 1:
            src.append(f"    for (j = {nw - 1}; j > 0; --j) s->w[j] = s->w[j - 1];")
        src.append(f"    s->w[0] = (int32_t){new};")
    src += ["    s->u = (int32_t)u;", "    return (int32_t)u;", "}", ""]
    return hdr, src


def render_fixed_c(
    loops: tuple[ExportLoop, ...] | list[ExportLoop],
    fmt: QFormat | str,
    *,
    r_range: float | None = None,
    y_range: float | None = None,
    steps: int = 1000,
    basename: str = "pidsynth_controllers_fixed",
) -> FixedSources:
    """The fixed-point C99 header and source of all loops, with the error bound of each in the header.

    ``r_range``/``y_range`` default to the format's range ``2^m``.
    """
    fmt = parse_qformat(fmt) if isinstance(fmt, str) else fmt
    full = 2.0**fmt.m
    r_range = full if r_range is None else float(r_range)
    y_range = full if y_range is None else float(y_range)
    fixed = [fix_loop(lp, fmt) for lp in loops]
    reports = tuple(error_bound(fl, r_range, y_range, steps) for fl in fixed)
    guard = basename.upper() + "_H"
    header = [
        f"/* PID controllers exported by pidsynth: fixed point {fmt.name}, saturating, no dynamic memory.",
        " * Worst-case quantization error against the verified floating-point controller:",
        *[f" *   {rep.describe()}" for rep in reports],
        " */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#include <stdint.h>",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
    ]
    source = [f'#include "{basename}.h"', "", _HELPERS]
    for fl in fixed:
        h, s = _c_loop(fl)
        header += h
        source += s
    header += ["#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {guard} */", ""]
    return FixedSources(f"{basename}.h", "\n".join(header), f"{basename}.c", "\n".join(source), reports)


@dataclass(frozen=True)
class FixedSources(CSources):
    """Fixed-point C sources and the error bound of each loop."""

    reports: tuple[FixedPointReport, ...] = ()
