"""The equation parser (pidsynth.plant.equations): CasADi expressions from text, units, errors with positions.

Reference values are numpy evaluations of the same formulas, written out in the tests, at random
points drawn here; unit factors are the SI definitions (1 cm = 0.01 m, 1 V = 1 kg m^2 s^-3 A^-1).
"""

from __future__ import annotations

import math
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest

from pidsynth.errors import ExpressionError
from pidsynth.plant.equations import (
    DIMENSIONLESS,
    FUNCTIONS,
    RESERVED_NAMES,
    Dimension,
    Symbol,
    parse_equation,
    parse_unit,
    parse_value,
)

X, Y, U, A, B = (ca.SX.sym(name) for name in ("x", "y", "u", "a", "b"))
SYMBOLS = {
    "x": Symbol(X, "state"),
    "y": Symbol(Y, "state"),
    "u": Symbol(U, "input"),
    "a": Symbol(A, "parameter"),
    "b": Symbol(B, "parameter"),
}


def evaluate(text: str, point: dict[str, float]) -> float:
    parsed = parse_equation(text, SYMBOLS, check_units=False)
    function = ca.Function("e", [X, Y, U, A, B], [parsed.value])
    return float(function(*(point[k] for k in ("x", "y", "u", "a", "b"))))


VALID = [
    ("x", lambda x, y, u, a, b: x),
    ("-x", lambda x, y, u, a, b: -x),
    ("--x", lambda x, y, u, a, b: x),
    ("+x - -y", lambda x, y, u, a, b: x + y),
    ("x + y*u - a/b", lambda x, y, u, a, b: x + y * u - a / b),
    ("x - y - u", lambda x, y, u, a, b: (x - y) - u),
    ("x/y/u", lambda x, y, u, a, b: (x / y) / u),
    ("x^2", lambda x, y, u, a, b: x**2),
    ("x**3", lambda x, y, u, a, b: x**3),
    ("-x^2", lambda x, y, u, a, b: -(x**2)),
    ("2^3^2*x", lambda x, y, u, a, b: 2 ** (3**2) * x),
    ("x^-1", lambda x, y, u, a, b: 1 / x),
    ("x^0.5", lambda x, y, u, a, b: np.sqrt(x)),
    ("a^x", lambda x, y, u, a, b: a**x),
    ("(x + y)*(u - a)", lambda x, y, u, a, b: (x + y) * (u - a)),
    ("2*x + 0.5*y - 1e-3*u + .25*a", lambda x, y, u, a, b: 2 * x + 0.5 * y - 1e-3 * u + 0.25 * a),
    ("sqrt(2*a*x)", lambda x, y, u, a, b: np.sqrt(2 * a * x)),
    ("exp(-x/b)", lambda x, y, u, a, b: np.exp(-x / b)),
    ("log(x*y)", lambda x, y, u, a, b: np.log(x * y)),
    ("sin(x) + cos(y)", lambda x, y, u, a, b: np.sin(x) + np.cos(y)),
    ("tanh(u - a)", lambda x, y, u, a, b: np.tanh(u - a)),
    ("abs(u - 2*a)", lambda x, y, u, a, b: abs(u - 2 * a)),
    ("min(x, y)", lambda x, y, u, a, b: min(x, y)),
    ("max(x - u, y*a)", lambda x, y, u, a, b: max(x - u, y * a)),
    ("pi*x^2", lambda x, y, u, a, b: math.pi * x**2),
    ("-a/b*sqrt(2*9.81*x) + u/b", lambda x, y, u, a, b: -a / b * np.sqrt(2 * 9.81 * x) + u / b),
    ("x \u2212 y \u00d7 u \u00b7 a", lambda x, y, u, a, b: x - y * u * a),
    ("exp(sin(x)*cos(y))/(1 + x^2)", lambda x, y, u, a, b: np.exp(np.sin(x) * np.cos(y)) / (1 + x**2)),
    ("3", lambda x, y, u, a, b: 3.0),
    ("2*3 + sqrt(16)", lambda x, y, u, a, b: 10.0),
]


@pytest.mark.parametrize("text, reference", VALID)
def test_valid_expressions_match_numpy(text, reference):
    rng = np.random.default_rng(abs(hash(text)) % 2**32)
    for _ in range(5):
        point = dict(zip(("x", "y", "u", "a", "b"), rng.uniform(0.2, 3.0, size=5)))
        expected = reference(**point)
        assert evaluate(text, point) == pytest.approx(expected, rel=1e-12, abs=1e-14), (text, point)


def test_names_used_are_reported():
    parsed = parse_equation("x + a*sqrt(u) + 2*pi", SYMBOLS, check_units=False)
    assert parsed.names == {"x", "a", "u"}


def test_exact_derivatives_through_casadi():
    parsed = parse_equation("-a*sqrt(x) + b*u", SYMBOLS, check_units=False)
    jacobian = ca.Function("j", [X, U, A, B], [ca.jacobian(parsed.value, ca.vertcat(X, U))])
    value = np.asarray(jacobian(4.0, 1.0, 0.5, 2.0)).ravel()
    np.testing.assert_allclose(value, [-0.5 * 0.5 / np.sqrt(4.0), 2.0], rtol=1e-15)


ERRORS = [
    ("h5 + x", r"undefined symbol 'h5' \(the states are x, y; the inputs are u; the parameters are a, b\)", 0),
    ("x + 2*z", r"undefined symbol 'z'", 6),
    ("foo(x)", r"unknown function 'foo'; the functions are sqrt", 0),
    ("x(2)", r"'x' is a state, not a function", 1),
    ("sqrt x", r"sqrt is a function: write sqrt\(\.\.\.\)", 5),
    ("sqrt(x, y)", r"sqrt takes 1 argument, found 2", 0),
    ("min(x)", r"min takes 2 arguments, found 1", 0),
    ("x +", r"the equation ends after '\+'", 2),
    ("(x + y", r"unclosed '\('", 0),
    ("x + y)", r"unmatched '\)'", 5),
    ("()", r"empty parentheses", 0),
    ("2x", r"expected an operator .* before 'x'", 1),
    ("x y", r"expected an operator .* before 'y'", 2),
    ("x, y", r"unexpected ','", 1),
    ("dx/dt = x", r"unexpected character '='.*without 'dx/dt ='", 6),
    ("x = 1", r"unexpected character '='.*without 'dx/dt ='", 2),
    ("x @ y", r"unexpected character '@'", 2),
    ("", r"the equation is empty", 0),
    ("   ", r"the equation is empty", 0),
    ("x/0", r"division by zero", 2),
    ("x/(2 - 2)", r"division by zero", 2),
    ("log(0)*x", r"log\(0\) is not a finite number", 0),
    ("sqrt(-1) + x", r"sqrt\(-1\) is not a finite number", 0),
    ("10^400*x", r"is not a finite number", 2),
    ("1e400*x", r"1e400 overflows double precision", 0),
    ("1e-400*x", r"1e-400 underflows double precision", 0),
    ("nan*x", r"'nan' is not a finite number", 0),
    ("x + * y", r"found the operator '\*'", 4),
    ("x^", r"the equation ends after '\^'", 1),
    ("x + __import__", r"undefined symbol '__import__'", 4),
    ("x.real", r"unexpected character '\.'", 1),
    ("'x'", r"unexpected character \"'\"", 0),
]


@pytest.mark.parametrize("text, message, position", ERRORS)
def test_errors_point_at_the_character(text, message, position):
    with pytest.raises(ExpressionError, match=message) as info:
        parse_equation(text, SYMBOLS, check_units=False)
    assert info.value.position == position, (text, info.value.position)


def test_did_you_mean_for_a_misspelt_name():
    with pytest.raises(ExpressionError, match=r"did you mean 'sqrt'\?"):
        parse_equation("sqr(x)", SYMBOLS, check_units=False)
    with pytest.raises(ExpressionError, match=r"undefined symbol 'xx'.*did you mean 'x'\?"):
        parse_equation("xx + 1", SYMBOLS, check_units=False)


def test_a_long_list_of_names_is_cut():
    symbols = {f"p{k}": Symbol(A, "parameter") for k in range(40)}
    with pytest.raises(ExpressionError, match=r"the parameters are p0, p1, .*p11, \.\.\.\)") as info:
        parse_equation("q", symbols)
    assert "p39" not in info.value.message


def test_reserved_names():
    assert set(FUNCTIONS) | {"pi"} == RESERVED_NAMES
    assert FUNCTIONS["min"] == FUNCTIONS["max"] == 2


# ------------------------------------------------------------------------------ units
LENGTH, TIME, MASS, CURRENT = Dimension.of(m=1), Dimension.of(s=1), Dimension.of(kg=1), Dimension.of(A=1)
VOLT = Dimension.of(kg=1, m=2, s=-3, A=-1)

UNITS = [
    ("cm", 0.01, LENGTH),
    ("cm^2", 1e-4, LENGTH**2),
    ("cm2", 1e-4, LENGTH**2),
    ("cm**2", 1e-4, LENGTH**2),
    ("cm^3/(V*s)", 1e-6, LENGTH**3 / (VOLT * TIME)),
    ("cm/s^2", 0.01, LENGTH / TIME**2),
    ("V/cm", 100.0, VOLT / LENGTH),
    ("kg*m^2", 1.0, MASS * LENGTH**2),
    ("g*cm^2", 1e-7, MASS * LENGTH**2),
    ("1/s", 1.0, TIME ** (-1)),
    ("s^-1", 1.0, TIME ** (-1)),
    ("m^(1/2)", 1.0, LENGTH ** Fraction(1, 2)),
    ("mm", 1e-3, LENGTH),
    ("um", 1e-6, LENGTH),
    ("\u00b5m", 1e-6, LENGTH),
    ("min", 60.0, TIME),
    ("h", 3600.0, TIME),
    ("ms", 1e-3, TIME),
    ("mA", 1e-3, CURRENT),
    ("kPa", 1e3, MASS / (LENGTH * TIME**2)),
    ("bar", 1e5, MASS / (LENGTH * TIME**2)),
    ("hPa", 100.0, MASS / (LENGTH * TIME**2)),
    ("L/min", 1e-3 / 60, LENGTH**3 / TIME),
    ("mol/L", 1e3, Dimension.of(mol=1) / LENGTH**3),
    ("N*m", 1.0, MASS * LENGTH**2 / TIME**2),
    ("W/(m^2*K)", 1.0, MASS / TIME**3 / Dimension.of(K=1)),
    ("deg", math.pi / 180, DIMENSIONLESS),
    ("rad", 1.0, DIMENSIONLESS),
    ("%", 0.01, DIMENSIONLESS),
    ("", 1.0, DIMENSIONLESS),
    ("1", 1.0, DIMENSIONLESS),
    ("ohm", 1.0, VOLT / CURRENT),
    ("\u03a9", 1.0, VOLT / CURRENT),
]


@pytest.mark.parametrize("text, factor, dimension", UNITS)
def test_units(text, factor, dimension):
    unit = parse_unit(text)
    assert unit.factor == pytest.approx(factor, rel=1e-14)
    assert unit.dimension == dimension, (text, str(unit.dimension), str(dimension))


def test_dimension_text():
    assert str(VOLT) == "kg*m^2/(s^3*A)"
    assert str(LENGTH / TIME) == "m/s"
    assert str(DIMENSIONLESS) == "1"
    assert str(parse_unit("m^(3/2)/s").dimension) == "m^(3/2)/s"


UNIT_ERRORS = [
    ("furlong", r"unknown unit 'furlong'", 0),
    ("cm^^2", r"expected an integer exponent", 3),
    ("kg m", r"expected '\*' or '/' before 'm'", 3),
    ("cm/", r"the unit ends after '/'", 3),
    ("(cm", r"unclosed '\('", 0),
    ("cm)", r"unmatched '\)'", 2),
    ("degC", r"temperatures are in K", 0),
    ("Ms^2x", r"expected '\*' or '/' before 'x'", 4),
    ("m^99", r"larger than 12", 2),
    ("m#", r"unexpected character '#' in a unit", 1),
    ("mS", r"unknown unit 'mS'", 0),
]


@pytest.mark.parametrize("text, message, position", UNIT_ERRORS)
def test_unit_errors(text, message, position):
    with pytest.raises(ExpressionError, match=message) as info:
        parse_unit(text)
    assert info.value.position == position


def test_values_with_units():
    assert parse_value("28 cm^2")[0] == pytest.approx(28e-4, rel=1e-14)
    assert parse_value("3.33 cm^3/(V*s)")[0] == pytest.approx(3.33e-6, rel=1e-14)
    assert parse_value("981 cm/s^2")[0] == pytest.approx(9.81, rel=1e-14)
    assert parse_value(0.7) == (0.7, parse_unit(""))
    # a bare number is in the signal's unit; a written unit is converted to SI
    cm = parse_unit("cm")
    assert parse_value(12.4, cm)[0] == pytest.approx(0.124, rel=1e-14)
    assert parse_value("124 mm", cm)[0] == pytest.approx(0.124, rel=1e-14)
    with pytest.raises(ExpressionError, match=r"unit 's' \(s\) does not match 'cm' \(m\)") as info:
        parse_value("3 s", cm)
    assert info.value.position == 2
    with pytest.raises(ExpressionError, match=r"unknown unit 'furlong'") as info:
        parse_value("12 furlong")
    assert info.value.position == 3
    with pytest.raises(ExpressionError, match=r"expected a number"):
        parse_value("cm 12")
    with pytest.raises(ExpressionError, match=r"expected a number or a value"):
        parse_value(True)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ dimension checks
H = ca.SX.sym("h")
UNIT_SYMBOLS = {
    "h": Symbol(H * 0.01, "state", LENGTH),
    "v": Symbol(U, "input", VOLT),
    "g": Symbol(A, "parameter", LENGTH / TIME**2),
    "k": Symbol(B, "parameter", LENGTH**3 / (VOLT * TIME)),
    "A1": Symbol(X, "parameter", LENGTH**2),
    "T": Symbol(Y, "parameter", TIME),
}


def test_dimensions_of_a_tank_equation():
    parsed = parse_equation("-A1/A1*sqrt(2*g*h) + k/A1*v", UNIT_SYMBOLS)
    assert parsed.dimension == LENGTH / TIME
    assert parse_equation("exp(-T/T)*h^2", UNIT_SYMBOLS).dimension == LENGTH**2
    assert parse_equation("min(h, 2*h) + abs(h)", UNIT_SYMBOLS).dimension == LENGTH


DIMENSION_ERRORS = [
    ("h + v", r"cannot add m and kg\*m\^2/\(s\^3\*A\)", 2),
    ("h - T", r"cannot subtract m and s", 2),
    ("exp(h)", r"the argument of exp must be dimensionless, this one is in m", 4),
    ("sin(T)", r"argument of sin must be dimensionless", 4),
    ("h^T", r"an exponent must be dimensionless", 2),
    ("h^(T/T)", r"a power of a quantity with a unit needs a number as exponent", 2),
    ("max(h, T)", r"cannot take the max of m and s", 0),
]


@pytest.mark.parametrize("text, message, position", DIMENSION_ERRORS)
def test_dimension_errors(text, message, position):
    with pytest.raises(ExpressionError, match=message) as info:
        parse_equation(text, UNIT_SYMBOLS)
    assert info.value.position == position
    parse_equation(text, UNIT_SYMBOLS, check_units=False)  # accepted without the checks
