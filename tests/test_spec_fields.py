"""Tests of pidsynth.spec.fields: the converters behind every spec leaf.

Reference conversions are the SI definitions (1 ms = 1e-3 s, 50 Hz = 100 pi
rad/s, 1 um = 1e-6 m, 5 % = 0.05).
"""

from __future__ import annotations

import math
import re

import pytest
from pydantic_core import PydanticCustomError

from pidsynth.errors import did_you_mean
from pidsynth.spec.fields import any_quantity, article, matrix, to_number, to_quantity


@pytest.mark.parametrize(("value", "expected"), [(3, 3.0), (2.5, 2.5), ("1e-3", 1e-3), (" -4 ", -4.0)])
def test_to_number(value, expected):
    assert to_number(value) == expected


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (True, r"found the boolean true"),
        (None, r"found null"),
        ("abc", r"found the string 'abc'"),
        ([1], r"found a list"),
        (math.nan, r"finite"),
        (math.inf, r"finite"),
    ],
)
def test_to_number_refuses(value, message):
    with pytest.raises(ValueError, match=message):
        to_number(value)


def test_to_number_may_allow_infinity():
    assert to_number(-math.inf, allow_inf=True) == -math.inf


@pytest.mark.parametrize(
    ("value", "dimension", "expected"),
    [
        ("20 ms", "time", 0.02),
        (0.5, "time", 0.5),
        ("50 Hz", "frequency", 100 * math.pi),
        ("10 um", "length", 1e-5),
        ("5 %", "ratio", 0.05),
        ("45 deg", "angle", math.pi / 4),
    ],
)
def test_to_quantity(value, dimension, expected):
    assert to_quantity(value, dimension) == pytest.approx(expected, rel=1e-15)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (None, r"expected a time .* found null"),
        (True, r"expected a time, found the boolean true"),
        ("2 kg", r"'kg' is a mass"),
        ({"a": 1}, r"found a mapping"),
        (math.nan, r"finite"),
    ],
)
def test_to_quantity_refuses(value, message):
    with pytest.raises(ValueError, match=message):
        to_quantity(value, "time")


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (2, (2.0, None)),
        ("2", (2.0, None)),
        ("10 um", (1e-5, "length")),
        ("500 mA", (0.5, "current")),
        ("5 %", (0.05, "ratio")),
        ("1 mrad", (1e-3, "angle")),
    ],
)
def test_any_quantity(value, expected):
    number, dimension = any_quantity(value)
    assert number == pytest.approx(expected[0], rel=1e-15) and dimension == expected[1]


def test_any_quantity_unknown_unit():
    with pytest.raises(ValueError, match=r"unknown unit 'parsecs' in '5 parsecs'"):
        any_quantity("5 parsecs")


def test_matrix_reads_rows_and_scalars():
    assert matrix([[1, 2], [3, 4]], name="A") == ((1.0, 2.0), (3.0, 4.0))
    assert matrix(5, name="D") == ((5.0,),)


@pytest.mark.parametrize(
    ("value", "subpath", "message"),
    [
        ([[1, 2], [3]], (1,), r"every row of A needs 2 entries like row 0, row 1 has 1"),
        ([[1, "x"]], (0, 1), r"A\[0\]\[1\]: expected a number"),
        ([1, 2], (), r"flat list"),
        ("abc", (), r"list of rows"),
        ([[1], 2], (1,), r"row 1 of A to be a list"),
    ],
)
def test_matrix_errors_point_inside(value, subpath, message):
    with pytest.raises(PydanticCustomError) as info:
        matrix(value, name="A")
    assert info.value.context["subpath"] == subpath
    assert re.search(message, info.value.context["message"])


@pytest.mark.parametrize(
    ("word", "options", "hint"),
    [
        ("plnat", ["plant", "controller"], "; did you mean 'plant'?"),
        ("PID", ["p", "pid"], "; did you mean 'pid'?"),
        ("zzz", ["plant"], ""),
    ],
)
def test_did_you_mean(word, options, hint):
    assert did_you_mean(word, options) == hint


def test_article():
    assert (article("angle"), article("time")) == ("an", "a")
