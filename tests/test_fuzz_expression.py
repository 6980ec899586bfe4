"""Fuzzing the plant-expression parser: a Plant or an ExpressionError, nothing else, quickly.

Derandomized hypothesis (fixed examples in CI); ``PIDSYNTH_FUZZ_EXAMPLES`` asks for more.
Random token strings must end in an :class:`~pidsynth.errors.ExpressionError` whose
position lies inside the text, or in a plant with finite coefficients; generated
valid expressions must give the poles, zeros, gain and delay they were built from
(checked against numpy's roots of the independently expanded polynomials).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pidsynth.cli import error_line
from pidsynth.errors import ExpressionError
from pidsynth.plant.expression import parse_plant

FUZZ = settings(
    derandomize=True,
    max_examples=int(os.environ.get("PIDSYNTH_FUZZ_EXAMPLES", 60)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)
SECONDS = 5.0

TOKENS = st.sampled_from(
    [
        "s",
        "S",
        "exp",
        "e",
        "x",
        "pi",
        "nan",
        "inf",
        "(",
        ")",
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
        "10",
        "64",
        "65",
        ",",
        "=",
        "fopdt:",
        "K=",
        "T=",
        "L=",
        "ms",
        "\u2212",
        "\u00d7",
        "\t",
        "\n",
        "'",
        "#",
        "_",
    ]
)


def _check(text: str) -> None:
    start = time.perf_counter()
    try:
        plant = parse_plant(text)
    except ExpressionError as exc:
        assert 0 <= exc.position <= len(text), (exc.position, text)
        code, line = error_line(exc)
        assert code == 2 and "\n" not in line, line
    else:
        num, den = plant.tf()[:2] if isinstance(plant.tf(), tuple) else (None, None)
        assert num is not None and np.all(np.isfinite(num)) and np.all(np.isfinite(den))
        assert np.any(num != 0), "an identically zero plant was accepted"
        assert all(math.isfinite(d) and d >= 0 for d in plant.input_delay)
    assert time.perf_counter() - start < SECONDS, f"parsing {text[:60]!r} took too long"


@FUZZ
@given(st.lists(TOKENS, max_size=30).map("".join))
def test_random_tokens(text):
    _check(text)


@FUZZ
@given(st.text(max_size=60))
def test_random_text(text):
    _check(text)


@FUZZ
@given(st.text(alphabet="s()+-*/^0123456789.e", min_size=1, max_size=80))
def test_random_arithmetic(text):
    _check(text)


@FUZZ
@given(
    st.lists(
        st.sampled_from(["(s+1)", "(2*s+3)", "s", "(0.1*s+1)^3", "exp(-0.1*s)", "1e-3", "1e3"]), min_size=1, max_size=40
    ),
    st.lists(st.sampled_from(["*", "/", "+", "-"]), min_size=39, max_size=39),
)
def test_long_combinations_stay_bounded(factors, operators):
    """Products, quotients and sums of many factors: a plant or a degree/size refusal, in bounded time."""
    text = factors[0] + "".join(op + f for op, f in zip(operators, factors[1:]))
    _check(text)


# ------------------------------------------------------------------------------ valid expressions
ROOTS = st.floats(min_value=0.01, max_value=100.0)


@FUZZ
@given(
    poles=st.lists(ROOTS, min_size=1, max_size=5),
    zeros=st.lists(ROOTS, max_size=4),
    gain=st.floats(min_value=1e-3, max_value=1e3),
    delay=st.floats(min_value=0.0, max_value=10.0),
)
def test_factored_expressions_give_their_poles_zeros_gain_and_delay(poles, zeros, gain, delay):
    """``K*(s+z1)...*exp(-L*s)/((s+p1)...)``: numpy's poly/roots of the same factors are the reference."""
    if len(zeros) >= len(poles):
        zeros = zeros[: len(poles) - 1]
    num = "*".join(f"(s+{z!r})" for z in zeros) or "1"
    den = "*".join(f"(s+{p!r})" for p in poles)
    text = f"{gain!r}*{num}*exp(-{delay!r}*s)/({den})"
    plant = parse_plant(text)
    b, a = plant.tf()[:2]
    expected_num = gain * np.poly([-z for z in zeros]) if zeros else np.array([gain])
    expected_den = np.poly([-p for p in poles])
    np.testing.assert_allclose(np.trim_zeros(np.ravel(b), "f"), expected_num, rtol=1e-9)
    np.testing.assert_allclose(np.ravel(a), expected_den, rtol=1e-9)
    assert plant.input_delay[0] + plant.output_delay[0] == pytest.approx(delay, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize(
    "text, message",
    [
        ("(" * 150 + "s" + ")" * 150, r"nests more than 100 levels"),
        ("-" * 500 + "1", r"nests more than 100 levels"),
        ("2^" * 200 + "1", r"nests more than 100 levels"),
        ("1/(s+1)^65", r"exponent 65 is larger than 64"),
        ("1/((s+1)^8)^9", r"degree 72, more than 64"),
        ("(s+1)^40/(s+2)^40*(s+3)^40", r"degree 80, more than 64"),
        ("+".join(f"1/(s+{k})" for k in range(1, 71)), r"degree 65, more than 64"),
        ("((1.234567891^64)^64)^64", r"grow beyond double precision"),
        ("1e-99999999/(s+1)", r"underflows double precision"),
        ("1e400/(s+1)", r"overflows double precision"),
        ("1e-400/(s+1)", r"underflows double precision"),
        ("1" * 100 + "/(s+1)", r"more than 64 digits"),
        ("x" * 10_001, r"more than 10000"),
        ("exp(1000)/(s+1)", r"overflows double precision"),
        ("0*s/(s+1)", r"identically zero"),
        ("s/s^0", r"improper"),
        ("nan/(s+1)", r"not a finite number"),
    ],
)
def test_limits(text, message):
    start = time.perf_counter()
    with pytest.raises(ExpressionError, match=message):
        parse_plant(text)
    assert time.perf_counter() - start < SECONDS


def test_degree_64_is_still_accepted():
    """The limit is not off by one: 1/(s+1)^64 is a valid (if ill-conditioned) model."""
    plant = parse_plant("1/(s+1)^64")
    assert plant.nstates == 64
