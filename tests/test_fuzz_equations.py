"""Fuzzing the equation and unit parsers: an expression or an ExpressionError, nothing else, quickly.

Derandomized hypothesis (fixed examples in CI); ``PIDSYNTH_FUZZ_EXAMPLES`` asks for more.
Random token strings, including fragments of Python, must end in an
:class:`~pidsynth.errors.ExpressionError` whose position lies inside the text, or in a
CasADi expression; nothing is ever evaluated as Python (``eval``, ``exec`` and ``compile``
are replaced by traps while parsing). Generated valid expressions must give the value
numpy computes for the same tree.
"""

from __future__ import annotations

import math
import os
import time
from unittest import mock

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pidsynth.cli import error_line
from pidsynth.errors import ExpressionError
from pidsynth.plant.equations import Dimension, Symbol, parse_equation, parse_unit, parse_value

FUZZ = settings(
    derandomize=True,
    max_examples=int(os.environ.get("PIDSYNTH_FUZZ_EXAMPLES", 60)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)
SECONDS = 5.0

X, Y, U, K = (ca.SX.sym(name) for name in ("x", "y", "u", "k"))
LENGTH, TIME = Dimension.of(m=1), Dimension.of(s=1)
SYMBOLS = {
    "x": Symbol(X, "state", LENGTH),
    "y": Symbol(Y, "state", LENGTH),
    "u": Symbol(U, "input"),
    "k": Symbol(K, "parameter", LENGTH / TIME),
}

TOKENS = st.sampled_from(
    [
        "x",
        "y",
        "u",
        "k",
        "h5",
        "pi",
        "e",
        "nan",
        "inf",
        "sqrt",
        "exp",
        "log",
        "sin",
        "cos",
        "tanh",
        "abs",
        "min",
        "max",
        "foo",
        "__import__",
        "eval",
        "os",
        ".system",
        "lambda",
        "'",
        '"',
        "[",
        "]",
        "{",
        "}",
        ":",
        ";",
        "=",
        "==",
        "@",
        "#",
        "\\",
        "(",
        ")",
        ",",
        "+",
        "-",
        "*",
        "/",
        "^",
        "**",
        " ",
        ".",
        "0",
        "1",
        "2",
        "0.5",
        "1e3",
        "1e-3",
        "1e308",
        "1e400",
        "1e-400",
        "\u2212",
        "\u00d7",
        "\t",
        "\n",
        "_",
    ]
)


def _trapped(*args, **kwargs):
    raise AssertionError("the parser evaluated Python code")


def _check(text: str, *, check_units: bool) -> None:
    start = time.perf_counter()
    with (
        mock.patch("builtins.eval", _trapped),
        mock.patch("builtins.exec", _trapped),
        mock.patch("builtins.compile", _trapped),
    ):
        try:
            parsed = parse_equation(text, SYMBOLS, check_units=check_units)
        except ExpressionError as exc:
            assert 0 <= exc.position <= len(text), (exc.position, text)
            code, line = error_line(exc)
            assert code == 2 and "\n" not in line, line
        else:
            assert isinstance(parsed.value, ca.SX)
            assert parsed.names <= set(SYMBOLS)
    assert time.perf_counter() - start < SECONDS, f"parsing {text[:60]!r} took too long"


@FUZZ
@given(st.lists(TOKENS, max_size=30).map("".join), st.booleans())
def test_random_tokens(text, check_units):
    _check(text, check_units=check_units)


@FUZZ
@given(st.text(max_size=60))
def test_random_text(text):
    _check(text, check_units=True)


@FUZZ
@given(st.text(alphabet="xyuk()+-*/^,.0123456789e ", min_size=1, max_size=80))
def test_random_arithmetic(text):
    _check(text, check_units=False)


UNIT_TOKENS = st.sampled_from(
    ["m", "cm", "s", "kg", "V", "A", "K", "mol", "%", "deg", "µ", "x", "degC", "(", ")", "*", "/", "^", "-", "2", "3"]
)


@FUZZ
@given(st.lists(UNIT_TOKENS, max_size=20).map("".join))
def test_random_units(text):
    start = time.perf_counter()
    try:
        unit = parse_unit(text)
    except ExpressionError as exc:
        assert 0 <= exc.position <= len(text), (exc.position, text)
    else:
        assert math.isfinite(unit.factor) and unit.factor > 0
    try:
        value, _ = parse_value(f"1.5 {text}")
    except ExpressionError as exc:
        assert 0 <= exc.position <= len(text) + 4
    else:
        assert math.isfinite(value)
    assert time.perf_counter() - start < SECONDS


# ------------------------------------------------------------------------------ valid expressions
def _leaf():
    return st.sampled_from([("x", lambda p: p["x"]), ("y", lambda p: p["y"]), ("u", lambda p: p["u"])]) | st.floats(
        min_value=0.1, max_value=10.0
    ).map(lambda c: (repr(c), lambda p, c=c: c))


def _combine(children):
    def binary(op):
        return st.tuples(children, children).map(lambda ab, op=op: _binary(op, ab[0], ab[1]))

    def unary(name, function):
        return children.map(lambda a, n=name, f=function: (f"{n}({a[0]})", lambda p, a=a, f=f: f(a[1](p))))

    return st.one_of(
        binary("+"),
        binary("-"),
        binary("*"),
        # divisors kept away from zero, arguments of sqrt and log positive, exp bounded
        st.tuples(children, children).map(
            lambda ab: (f"({ab[0][0]})/(1 + ({ab[1][0]})^2)", lambda p, ab=ab: ab[0][1](p) / (1 + ab[1][1](p) ** 2))
        ),
        unary("sin", np.sin),
        unary("cos", np.cos),
        unary("tanh", np.tanh),
        unary("abs", abs),
        children.map(lambda a: (f"sqrt(1 + ({a[0]})^2)", lambda p, a=a: np.sqrt(1 + a[1](p) ** 2))),
        children.map(lambda a: (f"exp(tanh({a[0]}))", lambda p, a=a: np.exp(np.tanh(a[1](p))))),
        children.map(lambda a: (f"log(2 + sin({a[0]}))", lambda p, a=a: np.log(2 + np.sin(a[1](p))))),
        children.map(lambda a: (f"-({a[0]})", lambda p, a=a: -a[1](p))),
        st.tuples(children, children).map(
            lambda ab: (f"min({ab[0][0]}, {ab[1][0]})", lambda p, ab=ab: min(ab[0][1](p), ab[1][1](p)))
        ),
        st.tuples(children, children).map(
            lambda ab: (f"max({ab[0][0]}, {ab[1][0]})", lambda p, ab=ab: max(ab[0][1](p), ab[1][1](p)))
        ),
    )


def _binary(op, a, b):
    functions = {"+": lambda p: a[1](p) + b[1](p), "-": lambda p: a[1](p) - b[1](p), "*": lambda p: a[1](p) * b[1](p)}
    return f"({a[0]}) {op} ({b[0]})", functions[op]


TREES = st.recursive(_leaf(), _combine, max_leaves=25)


@FUZZ
@given(TREES, st.floats(0.2, 3.0), st.floats(0.2, 3.0), st.floats(-2.0, 2.0))
def test_generated_expressions_match_numpy(tree, x, y, u):
    text, reference = tree
    parsed = parse_equation(text, SYMBOLS, check_units=False)
    value = float(ca.Function("e", [X, Y, U], [parsed.value])(x, y, u))
    expected = float(reference({"x": x, "y": y, "u": u}))
    assert value == pytest.approx(expected, rel=1e-10, abs=1e-12), text


# ------------------------------------------------------------------------------ limits
@pytest.mark.parametrize(
    "text, message",
    [
        ("(" * 150 + "x" + ")" * 150, r"nests more than 100 levels"),
        ("-" * 500 + "x", r"nests more than 100 levels"),
        ("x^" * 200 + "2", r"nests more than 100 levels"),
        ("sqrt(" * 150 + "x" + ")" * 150, r"nests more than 100 levels"),
        ("x" * 10_001, r"more than 10000"),
        ("1" * 100 + "*x", r"more than 64 digits"),
        ("1e-99999999*x", r"underflows double precision"),
        ("1e99999999*x", r"overflows double precision"),
        ("exp(1000)*x", r"exp\(1000\) is not a finite number"),
        ("1e300*1e300*x", r"not a finite number"),
    ],
)
def test_limits(text, message):
    start = time.perf_counter()
    with pytest.raises(ExpressionError, match=message):
        parse_equation(text, SYMBOLS, check_units=False)
    assert time.perf_counter() - start < SECONDS


def test_long_but_flat_expressions_stay_fast():
    """A sum of 2000 terms is within the limits: parsed in bounded time, to the right value."""
    text = "+".join(["x*y"] * 2000)
    start = time.perf_counter()
    parsed = parse_equation(text, SYMBOLS, check_units=False)
    assert time.perf_counter() - start < SECONDS
    assert float(ca.Function("e", [X, Y], [parsed.value])(2.0, 3.0)) == pytest.approx(12_000.0)


def test_depth_100_is_still_accepted():
    """The limit is not off by one: 99 nested parentheses parse."""
    parsed = parse_equation("(" * 99 + "x" + ")" * 99, SYMBOLS)
    assert parsed.names == {"x"}
