"""Python export: one small dependency-free class per loop.

The generated module runs the step of :mod:`pidsynth.export.reference`
operation for operation (same sums in the same order), so its outputs equal
the reference's bit for bit.
"""

from __future__ import annotations

import math

from pidsynth.export.reference import AntiWindup, ExportLoop


def _lit(value: float) -> str:
    if math.isinf(value):
        return "math.inf" if value > 0 else "-math.inf"
    return repr(float(value))


def class_name(loop: ExportLoop) -> str:
    """The generated class's name: ``Controller_<loop>``."""
    return f"Controller_{loop.name}"


def _class_source(loop: ExportLoop) -> str:
    n = len(loop.br)
    fb = loop.feedback
    nw = len(fb) - 1
    unit_in = f" [{loop.input_unit}]" if loop.input_unit else ""
    unit_out = f" [{loop.output_unit}]" if loop.output_unit else ""
    lines = [
        f"class {class_name(loop)}:",
        (
            f'    """Loop {loop.name}: drives {loop.input_name}{unit_in} from {loop.output_name}{unit_out}, '
            f"dt = {loop.dt!r} s ({loop.method})."
        ),
        "",
        "    Call step(r, y) once per sample; it returns the output u.",
        '    """',
        "",
        f"    DT = {_lit(loop.dt)}",
        f"    BR = ({', '.join(_lit(v) for v in loop.br)},)",
        f"    BY = ({', '.join(_lit(v) for v in loop.by)},)",
        f"    FB = ({', '.join(_lit(v) for v in fb)},)",
        f"    INTEGRAL = {loop.integral}",
        f"    U_MIN = {_lit(loop.u_min)}",
        f"    U_MAX = {_lit(loop.u_max)}",
        f"    RATE_STEP = {_lit(loop.rate_limit * loop.dt)}",
        f"    ANTI_WINDUP = {loop.anti_windup.value!r}",
        f"    TRACKING_GAIN = {_lit(loop.tracking_gain)}",
        "",
        "    def __init__(self):",
        "        self.reset()",
        "",
        "    def reset(self):",
        '        """Zero every state (histories, integrator, last output)."""',
        f"        self.r = [0.0] * {n}",
        f"        self.y = [0.0] * {n}",
        f"        self.w = [0.0] * {nw}",
        "        self.x = 0.0",
        "        self.u = 0.0",
        "",
        "    def _limit(self, v):",
        "        if self.RATE_STEP != math.inf:",
        "            v = min(max(v, self.u - self.RATE_STEP), self.u + self.RATE_STEP)",
        "        return min(max(v, self.U_MIN), self.U_MAX)",
        "",
        "    def step(self, r, y, manual=False, u_manual=0.0):",
        '        """One sample: setpoint r, measurement y; in manual mode the output is u_manual (limited)."""',
        "        self.r = [float(r)] + self.r[:-1]",
        "        self.y = [float(y)] + self.y[:-1]",
        "        acc = 0.0",
        f"        for j in range({n}):",
        "            acc += self.BR[j] * self.r[j]",
        "            acc -= self.BY[j] * self.y[j]",
        f"        for i in range(1, {nw + 1}):",
        "            acc -= self.FB[i] * self.w[i - 1]",
    ]
    if loop.integral:
        lines += [
            "        v = self.x + acc",
            "        if manual:",
            "            u = self._limit(u_manual)",
            "            x = u",
            "        else:",
            "            u = self._limit(v)",
        ]
        if loop.anti_windup is AntiWindup.CLAMPING:
            lines += [
                "            pushes_out = (v > self.U_MAX and acc > 0.0) or (v < self.U_MIN and acc < 0.0)",
                "            x = self.x if pushes_out else v",
            ]
        elif loop.anti_windup is AntiWindup.BACK_CALCULATION:
            lines += ["            x = v + self.TRACKING_GAIN * (u - v)"]
        else:
            lines += ["            x = v"]
        lines += ["        w_new = acc", "        self.x = x"]
    else:
        lines += [
            "        v = acc",
            "        u = self._limit(u_manual if manual else v)",
            "        w_new = v",
        ]
    if nw:
        lines += ["        self.w = [w_new] + self.w[:-1]"]
    lines += ["        self.u = u", "        return u", ""]
    return "\n".join(lines)


def render_python(loops: tuple[ExportLoop, ...] | list[ExportLoop]) -> str:
    """The source of a Python module with one class per loop (standard library only)."""
    header = [
        '"""PID controllers exported by pidsynth.',
        "",
        "u_k = sum_j br_j r_(k-j) - sum_j by_j y_(k-j) - sum_(i>=1) a_i u_(k-i), run in the velocity",
        "form for loops with integral action, with output limits, rate limit and anti-windup.",
        '"""',
        "",
        "import math",
        "",
        "",
    ]
    body = "\n\n".join(_class_source(lp) for lp in loops)
    names = ", ".join(repr(class_name(lp)) for lp in loops)
    return "\n".join(header) + body + f"\n\nCONTROLLERS = ({names},)\n"
