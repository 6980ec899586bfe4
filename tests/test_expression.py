"""Tests of pidsynth.plant.expression.parse_plant.

Reference polynomials are expanded by hand (or with numpy.polymul, written out
in the table); frequency responses are checked against direct complex
evaluation of the formula as written.
"""

from __future__ import annotations

import cmath

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pidsynth.errors import ExpressionError
from pidsynth.plant.expression import parse_plant
from pidsynth.plant.fopdt import FOPDT

# expression -> (monic numerator, monic denominator, delay), expanded by hand
PARSE_TABLE = [
    # the textbook chapter's example 5.3.1: 2 e^{-0.2 s}/(s+1)
    ("2*exp(-0.2*s)/(s+1)", [2.0], [1.0, 1.0], 0.2),
    # the textbook chapter's example 5.3.2:
    # 1/(s(0.1s+1)(0.2s+1)) = 1/(0.02 s^3 + 0.3 s^2 + s) = 50/(s^3 + 15 s^2 + 50 s)
    ("1/(s*(0.1*s+1)*(0.2*s+1))", [50.0], [1.0, 15.0, 50.0, 0.0], 0.0),
    # the textbook chapter's example 5.3.3: (0.1s+1)(0.2s+1)(0.5s+1) = 0.01 s^3 + 0.17 s^2 + 0.8 s + 1
    ("4/((0.1*s+1)*(0.2*s+1)*(0.5*s+1))", [400.0], [1.0, 17.0, 80.0, 100.0], 0.0),
    ("(s+0.1)/(s^2*(s+1))", [1.0, 0.1], [1.0, 1.0, 0.0, 0.0], 0.0),
    ("(s+0.1)/(s**2*(s+1))", [1.0, 0.1], [1.0, 1.0, 0.0, 0.0], 0.0),
    ("exp(-s)/(1+s)^2", [1.0], [1.0, 2.0, 1.0], 1.0),
    ("(1-2*s)/(s+1)^3", [-2.0, 1.0], [1.0, 3.0, 3.0, 1.0], 0.0),
    # the textbook chapter's example 5.4.1 and 5.4.2 plants
    ("5/(s*(s+1))", [5.0], [1.0, 1.0, 0.0], 0.0),
    ("5/(s+1)", [5.0], [1.0, 1.0], 0.0),
    # delays add under multiplication, any argument spelling
    ("exp(-0.1*s)*exp(-0.2*s)/(s+1)", [1.0], [1.0, 1.0], 0.3),
    ("exp(-s*0.5)/(2*s+4)", [0.5], [1.0, 2.0], 0.5),
    ("exp(-(0.2)*s)/(s+1)", [1.0], [1.0, 1.0], 0.2),
    ("exp(-s/4)/(s+1)", [1.0], [1.0, 1.0], 0.25),
    ("exp(-2*s)/exp(-s)/(s+1)", [1.0], [1.0, 1.0], 1.0),
    ("exp(-0.5*s)^2/(s+1)", [1.0], [1.0, 1.0], 1.0),
    # a common delay inside a sum is fine
    ("exp(-s)/(s+1) + exp(-s)/(s+2)", [2.0, 3.0], [1.0, 3.0, 2.0], 1.0),
    # exp of a constant is a number
    ("exp(0)/(s+1)", [1.0], [1.0, 1.0], 0.0),
    ("exp(-0.3*s + 1)/(s+1)", [np.e], [1.0, 1.0], 0.3),
    # unary minus, nested parentheses, scientific notation, whitespace, leading-coefficient normalisation
    ("-1/(s+1)", [-1.0], [1.0, 1.0], 0.0),
    ("-(s-1)/((s+2)*(s+3))", [-1.0, 1.0], [1.0, 5.0, 6.0], 0.0),
    ("1e-3 / ( 1e-2*s + 1 )", [0.1], [1.0, 100.0], 0.0),
    ("3/(2*s^2 + 4*s + 8)", [1.5], [1.0, 2.0, 4.0], 0.0),
    ("(s+1)/(s+2)", [1.0, 1.0], [1.0, 2.0], 0.0),
    ("2", [2.0], [1.0], 0.0),
    ("s^0/(s+1)", [1.0], [1.0, 1.0], 0.0),
    ("2^3/(s+1)", [8.0], [1.0, 1.0], 0.0),
    ("1/(s+1)^(1+1)", [1.0], [1.0, 2.0, 1.0], 0.0),
    # -s^2 is -(s^2); powers are right-associative: s^2^1 = s^2
    ("-s^2/(s+1)^2", [-1.0, 0.0, 0.0], [1.0, 2.0, 1.0], 0.0),
    ("s^2^1/(s^3+1)", [1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 1.0], 0.0),
    # decimal arithmetic is exact: 0.1 + 0.2 - 0.3 is zero, so the s-term vanishes
    ("(0.1*s + 0.2*s - 0.3*s + 1)/(s+1)", [1.0], [1.0, 1.0], 0.0),
    # nothing is cancelled: s/s keeps its pole and zero at the origin
    ("s/(s*(s+1))", [1.0, 0.0], [1.0, 1.0, 0.0], 0.0),
    # a Unicode minus pasted from a document
    ("\u22122/(s+1)", [-2.0], [1.0, 1.0], 0.0),
]


@pytest.mark.parametrize(("text", "num", "den", "delay"), PARSE_TABLE)
def test_parse_polynomials_and_delay(text: str, num: list[float], den: list[float], delay: float) -> None:
    plant = parse_plant(text)
    got_num, got_den = plant.tf()
    np.testing.assert_allclose(got_num, num, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(got_den, den, rtol=1e-14, atol=1e-14)
    assert plant.input_delay == pytest.approx((delay,), abs=1e-15)
    assert plant.output_delay == (0.0,)
    assert plant.nstates == len(den) - 1


# expression -> the same formula evaluated directly at complex s
FORMULAS = [
    ("2*exp(-0.2*s)/(s+1)", lambda s: 2 * cmath.exp(-0.2 * s) / (s + 1)),
    ("1/(s*(0.1*s+1)*(0.2*s+1))", lambda s: 1 / (s * (0.1 * s + 1) * (0.2 * s + 1))),
    ("4/((0.1*s+1)*(0.2*s+1)*(0.5*s+1))", lambda s: 4 / ((0.1 * s + 1) * (0.2 * s + 1) * (0.5 * s + 1))),
    ("(s+0.1)/(s^2*(s+1))", lambda s: (s + 0.1) / (s**2 * (s + 1))),
    ("exp(-s)/(1+s)^2", lambda s: cmath.exp(-s) / (1 + s) ** 2),
    ("(1-2*s)/(s+1)^3", lambda s: (1 - 2 * s) / (s + 1) ** 3),
    ("exp(-s)/(s+1) + exp(-s)/(s+2)", lambda s: cmath.exp(-s) / (s + 1) + cmath.exp(-s) / (s + 2)),
    (
        "(s^2 + 0.4*s + 100)/((s^2 + 2*s + 400)*(0.01*s + 1))",
        lambda s: (s**2 + 0.4 * s + 100) / ((s**2 + 2 * s + 400) * (0.01 * s + 1)),
    ),
]


@pytest.mark.parametrize(("text", "formula"), FORMULAS)
def test_frequency_response_matches_formula(text: str, formula) -> None:
    omega = np.array([0.01, 0.3, 1.0, 7.0711, 20.0, 150.0])
    response = parse_plant(text).frequency_response(omega)[0, 0]
    expected = np.array([formula(1j * w) for w in omega])
    np.testing.assert_allclose(response, expected, rtol=1e-11)


def test_state_space_realisation_matches_formula() -> None:
    # Drop tf_data so the frequency response goes through A, B, C, D instead.
    from dataclasses import replace

    plant = replace(parse_plant("(1-2*s)*exp(-0.1*s)/((s+1)^2*(0.5*s+1))"), tf_data=None)
    omega = np.array([0.1, 1.0, 10.0])
    expected = [(1 - 2j * w) * cmath.exp(-0.1j * w) / ((1j * w + 1) ** 2 * (0.5j * w + 1)) for w in omega]
    np.testing.assert_allclose(plant.frequency_response(omega)[0, 0], expected, rtol=1e-11)


def test_labels_and_default_name() -> None:
    plant = parse_plant(" 2/(s+1) ", input_unit="A", output_unit="um")
    assert plant.name == "2/(s+1)"
    assert plant.input_units == ("A",)
    assert plant.output_units == ("um",)
    assert parse_plant("2/(s+1)", name="axis").name == "axis"


# ---------------------------------------------------------------------- model triples
TRIPLES = [
    ("fopdt:K=2,T=1,L=0.2", FOPDT(2.0, 1.0, 0.2)),
    ("fopdt: L=0.2, K=2, T=1", FOPDT(2.0, 1.0, 0.2)),
    ("FOPDT:k=-0.5,t=3,l=0", FOPDT(-0.5, 3.0, 0.0)),
    ("fopdt:K=1.5,T=250 ms,L=20 ms", FOPDT(1.5, 0.25, 0.02)),
]


@pytest.mark.parametrize(("text", "model"), TRIPLES)
def test_fopdt_triple(text: str, model: FOPDT) -> None:
    plant = parse_plant(text)
    expected = model.plant()
    for got, want in zip(plant.tf(), expected.tf()):
        np.testing.assert_allclose(got, want, rtol=1e-15)
    assert plant.input_delay == pytest.approx(expected.input_delay, abs=1e-15)


def test_sopdt_triple() -> None:
    plant = parse_plant("sopdt:K=3,T1=2,T2=0.5,L=0.1")
    omega = np.array([0.1, 1.0, 5.0])
    expected = [3 * cmath.exp(-0.1j * w) / ((2j * w + 1) * (0.5j * w + 1)) for w in omega]
    np.testing.assert_allclose(plant.frequency_response(omega)[0, 0], expected, rtol=1e-13)


# ---------------------------------------------------------------------- bad input
# text -> (message pattern, position of the offending character)
BAD = [
    ("", "empty", 0),
    ("   ", "empty", 0),
    ("x/(s+1)", "unknown identifier 'x'", 0),
    ("2*exp(-0.2*S)/(s+1)", "did you mean 's'", 11),
    ("e^(-s)/(s+1)", "unknown identifier 'e'", 0),
    ("sin(s)/(s+1)", "unknown function 'sin'", 0),
    ("(s+1", "unclosed '\\('", 0),
    ("1/((s+1)*(s+2)", "unclosed '\\('", 2),
    ("s+1)", "unmatched '\\)'", 3),
    ("1/(s+1)+", "ends after '\\+'", 7),
    ("1/(s+1)*", "ends after '\\*'", 7),
    ("1/", "ends after '/'", 1),
    ("1/(s+1)^", "ends after '\\^'", 7),
    ("1/*s", "found the operator '\\*'", 2),
    ("()", "empty parentheses", 0),
    ("s^-1", "non-negative integer, found -1", 2),
    ("1/(s^1.5+1)", "non-negative integer, found 1.5", 5),
    ("1/(s+1)^s", "constant non-negative integer", 8),
    ("1/(s+1)^100", "larger than", 8),
    ("s^2/(s+1)", "improper.*numerator degree 2 > denominator degree 1", 0),
    ("s", "improper", 0),
    ("1/(s-s)", "division by zero", 2),
    ("1/0", "division by zero", 2),
    ("exp(s)/(s+1)", "prediction", 4),
    ("exp(+0.2*s)/(s+1)", "prediction", 4),
    ("exp(-s^2)/(s+1)", "argument of exp", 4),
    ("exp(1/s)/(s+1)", "argument of exp", 4),
    ("exp(exp(-s))/(s+1)", "argument of exp", 4),
    ("exp", "followed by '\\('", 3),
    ("nan/(s+1)", "'nan' is not a finite number", 0),
    ("1/(s+inf)", "'inf' is not a finite number", 5),
    ("1e400/(s+1)", "overflows", 0),
    ("2s/(s+1)", "expected an operator .* before 's'", 1),
    ("(s+1)(s+2)", "expected an operator .* before '\\('", 5),
    ("1/(s+1 s)", "expected an operator .* before 's'", 7),
    ("1/(s+1) + exp(-s)/(s+1)", "different dead times", 8),
    ("exp(-s) - 1", "different dead times", 8),
    ("1/exp(-s)", "negative", 1),
    ("s-s", "identically zero", 0),
    ("0", "identically zero", 0),
    ("1/(s+1) # comment", "unexpected character '#'", 8),
    ("1/(s+1);", "unexpected character ';'", 7),
    ("fopdt:K=2,T=1", "missing L", 13),
    ("fopdt:K=2,T=-1,L=0", "T must be > 0", 12),
    ("fopdt:K=2,T=0,L=0", "T must be > 0", 12),
    ("fopdt:K=0,T=1,L=0", "gain K is zero", 8),
    ("fopdt:K=1,T=1,L=-0.1", "L must be >= 0", 16),
    ("fopdt:K=2, T=1, L=x", "L must be a time", 18),
    ("fopdt:K=nan,T=1,L=0", "K must be finite", 8),
    ("fopdt:K=2,T=1,L=0,M=3", "unknown fopdt parameter 'M'", 18),
    ("fopdt:K=2,K=3,T=1,L=0", "K is given twice", 10),
    ("fopdt:K=2,T=1,,L=0", "empty entry", 14),
    ("fopdt:K=2,T 1,L=0", "expected key=value", 10),
    ("fopdt:K=2,T=1 kg,L=0", "T must be a time", 12),
    ("sopdt:K=2,T1=1,L=0", "missing T2", 18),
]


@pytest.mark.parametrize(("text", "pattern", "position"), BAD)
def test_bad_input(text: str, pattern: str, position: int) -> None:
    with pytest.raises(ExpressionError, match=pattern) as info:
        parse_plant(text)
    assert info.value.position == position
    assert info.value.expression == text


def test_error_message_points_at_character() -> None:
    with pytest.raises(ExpressionError) as info:
        parse_plant("1/(s+x)")
    lines = str(info.value).splitlines()
    assert lines[-2].strip() == "1/(s+x)"
    assert lines[-1].index("^") - lines[-2].index("1") == 5


def test_expression_error_is_value_error() -> None:
    with pytest.raises(ValueError, match="unknown identifier"):
        parse_plant("q")


def test_non_string_input() -> None:
    with pytest.raises(ExpressionError, match="must be a string"):
        parse_plant(2.0)  # type: ignore[arg-type]


# ---------------------------------------------------------------------- random factored plants
_roots = st.lists(st.floats(-50, 50, allow_nan=False).filter(lambda r: abs(r) > 1e-3), max_size=3)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(
    gain=st.floats(0.01, 100).map(lambda g: round(g, 6)),
    zeros=_roots,
    poles=_roots.map(lambda r: r + [-1.0]),
    delay=st.sampled_from([0.0, 0.05, 1.25]),
)
def test_random_factored_expression(gain: float, zeros: list[float], poles: list[float], delay: float) -> None:
    # written the way a user would, with repr() of each float; evaluated directly for the reference
    if len(zeros) > len(poles):
        zeros = zeros[: len(poles)]
    text = f"{gain!r}*exp(-{delay!r}*s)"
    text += "".join(f"*(s - {z!r})" for z in zeros) + "/(" + "*".join(f"(s - {p!r})" for p in poles) + ")"
    omega = np.array([0.1, 2.0, 40.0])
    s = 1j * omega
    expected = gain * np.exp(-delay * s) * np.prod([s - z for z in zeros] or [1.0], axis=0)
    expected = expected / np.prod([s - p for p in poles], axis=0)
    plant = parse_plant(text)
    np.testing.assert_allclose(plant.frequency_response(omega)[0, 0], expected, rtol=1e-9)
    assert plant.input_delay == (delay,)
    assert plant.nstates == len(poles)
