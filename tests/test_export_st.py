"""Structured Text export: parsed by blark (an independent IEC 61131-3 parser from PyPI) and run by
a small interpreter of the emitted subset, compared with the Python reference."""

from __future__ import annotations

import re

import numpy as np
import pytest
from export_cases import all_loops, make_loop

from pidsynth.export import simulate_controller, standard_excitation
from pidsynth.export.st import block_name, render_st, st_real

LOOPS = all_loops()
EXC = standard_excitation(300)


# ----------------------------------------------------------------- a tiny interpreter of the subset
class FunctionBlock:
    """One FUNCTION_BLOCK: declarations become a namespace, the body becomes Python statements."""

    def __init__(self, source: str):
        decl, body = self._split(source)
        self.ns: dict[str, object] = {}
        for name, typ, init in decl:
            self.ns[name] = self._initial(typ, init)
        self.code = compile(self._translate(body), "<st>", "exec")

    @staticmethod
    def _split(source: str):
        decl, body, section = [], [], None
        for raw in source.splitlines():
            line = re.sub(r"\(\*.*?\*\)", "", raw).strip()
            if not line or line.startswith("FUNCTION_BLOCK") or line == "END_FUNCTION_BLOCK":
                continue
            if line.startswith("VAR"):
                section = line
                continue
            if line == "END_VAR":
                section = None
                continue
            if section:
                m = re.fullmatch(r"(\w+) : ([^:]+?)(?: := (.+))?;", line)
                assert m, f"unexpected declaration {line!r}"
                decl.append(m.groups())
            else:
                body.append(line)
        return decl, body

    @staticmethod
    def _initial(typ: str, init: str | None):
        m = re.fullmatch(r"ARRAY\[0\.\.(\d+)\] OF LREAL", typ)
        if m:
            values = [float(v) for v in init.strip("[]").split(",")] if init else [0.0] * (int(m.group(1)) + 1)
            assert len(values) == int(m.group(1)) + 1
            return values
        if typ == "BOOL":
            return False
        if typ == "INT":
            return 0
        assert typ == "LREAL", typ
        return float(init) if init else 0.0

    @staticmethod
    def _expr(text: str) -> str:
        text = re.sub(r"\bAND\b", "and", text)
        text = re.sub(r"\bOR\b", "or", text)
        text = re.sub(r"\bNOT\b", "not", text)
        assert re.search(r"[^<>:]=", text) is None, f"equality outside the subset: {text!r}"
        return text

    def _translate(self, body: list[str]) -> str:
        out, depth = [], 0
        for line in body:
            pad = "    " * depth
            if m := re.fullmatch(r"FOR (\w+) := (-?\d+) TO (-?\d+)(?: BY (-?\d+))? DO", line):
                var, lo, hi, by = m.group(1), int(m.group(2)), int(m.group(3)), int(m.group(4) or 1)
                out.append(f"{pad}for {var} in range({lo}, {hi + (1 if by > 0 else -1)}, {by}):")
                depth += 1
            elif m := re.fullmatch(r"IF (.+) THEN", line):
                out.append(f"{pad}if {self._expr(m.group(1))}:")
                depth += 1
            elif line == "ELSE":
                out.append("    " * (depth - 1) + "else:")
            elif line in ("END_IF;", "END_FOR;"):
                out.append(f"{pad}pass")
                depth -= 1
            elif m := re.fullmatch(r"([\w\[\] \-]+?) := (.+);", line):
                out.append(f"{pad}{m.group(1)} = {self._expr(m.group(2))}")
            else:
                raise AssertionError(f"statement outside the emitted subset: {line!r}")
        assert depth == 0
        return "\n".join(out)

    def call(self, **inputs):
        self.ns.update(inputs)
        exec(self.code, {}, self.ns)
        return self.ns["u"]


def _blocks(source: str) -> dict[str, str]:
    return {
        m.group(1): m.group(0) for m in re.finditer(r"FUNCTION_BLOCK (\w+)\n.*?END_FUNCTION_BLOCK", source, re.DOTALL)
    }


# ----------------------------------------------------------------- tests
# blark takes about a second per block: parse one block of every emitted shape
# (integral with two-sided clamping, back-calculation, one-sided clamping with rate limit,
# no integral with rate limit, and the memoryless P loop)
PARSED = [
    "pid_tustin-clamp",
    "pid_2dof_backward-backcalc",
    "pi_tustin-clamp_rate",
    "pd_tustin-none_rate",
    "p_only-linear",
]


def test_blark_parses_every_shape():
    blark = pytest.importorskip("blark", reason="blark (IEC 61131-3 parser) is not installed: pip install blark")
    loops = [lp for cid, lp in LOOPS if cid in PARSED]
    assert len(loops) == len(PARSED)
    source = render_st(loops)
    result = blark.parse_source_code(source)
    assert result.exception is None, result.exception
    names = [str(t) for t in result.tree.scan_values(lambda v: getattr(v, "type", None) == "IDENTIFIER")]
    for lp in loops:
        assert block_name(lp) in names


def test_blark_rejects_broken_text():
    """The parser check can fail: a missing END_IF is reported."""
    blark = pytest.importorskip("blark", reason="blark (IEC 61131-3 parser) is not installed: pip install blark")
    source = render_st([make_loop("pi_tustin", u_max=1.0)]).replace("END_IF;", "", 1)
    assert blark.parse_source_code(source).exception is not None


@pytest.mark.parametrize("case_id, loop", LOOPS, ids=[c for c, _ in LOOPS])
def test_interpreted_block_equals_reference(case_id, loop):
    fb = FunctionBlock(_blocks(render_st([loop]))[block_name(loop)])
    out = [
        fb.call(
            r=float(EXC.r[k]),
            y=float(EXC.y[k]),
            manual=bool(EXC.manual[k]),
            u_manual=float(EXC.u_manual[k]),
            reset=bool(EXC.reset[k]),
        )
        for k in range(EXC.n)
    ]
    ref = simulate_controller(loop, EXC.r, EXC.y, manual=EXC.manual, u_manual=EXC.u_manual, reset=EXC.reset)
    np.testing.assert_array_equal(np.array(out), ref)


@pytest.mark.parametrize(
    "value, text", [(1e-05, "1.0E-05"), (2.0, "2.0"), (-0.5, "-0.5"), (1.5e20, "1.5E+20"), (3.0e-7, "3.0E-07")]
)
def test_real_literals(value, text):
    assert st_real(value) == text and float(text) == value


def test_no_literal_for_infinity():
    with pytest.raises(ValueError, match="no literal"):
        st_real(float("inf"))
