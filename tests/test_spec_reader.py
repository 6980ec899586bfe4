"""Tests of pidsynth.spec.reader: safe YAML to plain data with positions.

Positions are checked against columns computed from the text in the test
(``row.index(marker) + 1``); scalar conversions against the YAML 1.2 core
schema (yaml.org/spec/1.2.2, section 10.3).
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pidsynth.errors import SpecError
from pidsynth.spec.reader import (
    Position,
    describe,
    format_path,
    parse_path,
    read_yaml,
    read_yaml_file,
)


def column(text: str, line: int, marker: str) -> int:
    return text.splitlines()[line - 1].index(marker) + 1


SCALARS = [
    ("a: 12", 12),
    ("a: -0x1F", -31),
    ("a: 0o17", 15),
    ("a: 1e-8", 1e-8),
    ("a: 2.5", 2.5),
    ("a: .inf", math.inf),
    ("a: -.Inf", -math.inf),
    ("a: ~", None),
    ("a: null", None),
    ("a:", None),
    ("a: true", True),
    ("a: False", False),
    ("a: '12'", "12"),
    ("a: 20 ms", "20 ms"),
    ("a: !!str 5", "5"),
    ("a: !!float 1", 1.0),
    ("a: 2001-12-14", "2001-12-14"),  # timestamps have no meaning in a spec: kept as text
]


@pytest.mark.parametrize(("text", "value"), SCALARS)
def test_scalars_follow_the_core_schema(text, value):
    data = read_yaml(text).data["a"]
    assert data == value and type(data) is type(value)


def test_nan_is_read_as_nan():
    assert math.isnan(read_yaml("a: .nan").data["a"])


def test_positions_of_values_and_keys():
    text = "plant:\n  fopdt: {K: 2, T: 1 s}\nloops:\n  - output: x\n  - [1, 2]\nempty:\n"
    doc = read_yaml(text, source="s.yaml")
    assert doc.values[()] == Position(1, 1)
    assert doc.values[("plant", "fopdt", "T")] == (2, column(text, 2, "1 s"))
    assert doc.keys[("plant", "fopdt", "T")] == (2, column(text, 2, "T:"))
    assert doc.values[("loops", 0)] == (4, column(text, 4, "output"))
    assert doc.values[("loops", 1, 1)] == (5, column(text, 5, "2]"))
    assert doc.values[("empty",)] == (6, 1)  # an empty value is placed at its key
    assert doc.position(("loops", 0, "output")) == (4, column(text, 4, "x"))
    assert doc.position(("loops", 0, "input")) is None
    # a missing key is reported at the nearest enclosing key in the file
    assert doc.nearest_position(("plant", "fopdt", "L")) == (2, column(text, 2, "fopdt"))
    assert doc.nearest_position(("loops", 0, "input")) == (4, column(text, 4, "output"))


def test_column_inside_strings():
    text = "a: \"1/(s+q)\"\nb: 1/(s+q)\nc: 'it''s'\n"
    doc = read_yaml(text)
    assert doc.column_in_string(("a",), 5) == (1, column(text, 1, "q"))
    assert doc.column_in_string(("b",), 5) == (2, column(text, 2, "q"))
    assert doc.column_in_string(("c",), 0) is None  # an escaped quote: no character-exact mapping


BAD_YAML = [
    ("a: [1, 2\n", 2, 1, r"YAML syntax error: expected ',' or ']'"),
    ("a: b: c\n", 1, 5, r"mapping values are not allowed here"),
    ("a:\n\tb: 1\n", 2, 1, r"found a tab character"),
    ("a: 1\na: 2\n", 2, 1, r"duplicate key 'a' \(first given on line 1\)"),
    ("{a: 1, a: 2}\n", 1, 8, r"duplicate key 'a'"),
    ("a: &x [*x]\n", 1, 4, r"recursive"),
    ("a: *nowhere\n", 1, 4, r"undefined alias 'nowhere'"),
    ("<<: {a: 1}\n", 1, 1, r"merge keys"),
    ("a: !custom 1\n", 1, 4, r"unsupported YAML tag '!custom'"),
    ("a: !!binary aGk=\n", 1, 4, r"unsupported YAML tag '!!binary'"),
    ("a: !!set {x}\n", 1, 4, r"unsupported YAML tag '!!set' on a mapping"),
    ("? [1, 2]\n: x\n", 1, 3, r"mapping key must be a plain name"),
    ("1.5: x\n", 1, 1, r"mapping key must be a name, found the number 1.5"),
    ("a: 1\n---\nb: 2\n", 2, 1, r"found another document"),
    ("", 1, 1, r"the spec is empty"),
    ("[1, 2]\n", 1, 1, r"must be a mapping of sections"),
]


@pytest.mark.parametrize(("text", "line", "col", "message"), BAD_YAML)
def test_bad_yaml(text, line, col, message):
    with pytest.raises(SpecError, match=message) as info:
        read_yaml(text, source="x.yaml")
    assert (info.value.file, info.value.line, info.value.column) == ("x.yaml", line, col)
    assert info.value.one_line().startswith(f"x.yaml:{line}:{col}: ")


def test_alias_bomb_is_refused():
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 7)]
    with pytest.raises(SpecError, match=r"more than 100000 values"):
        read_yaml("\n".join(lines) + "\n")


def test_aliases_expand_to_plain_copies():
    data = read_yaml("base: &b {kp: 1}\nother: *b\n").data
    assert data == {"base": {"kp": 1}, "other": {"kp": 1}}


def test_read_file_errors(tmp_path):
    with pytest.raises(SpecError, match=r"no such file") as info:
        read_yaml_file(tmp_path / "nope.yaml")
    assert info.value.line is None
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(SpecError, match=r"not UTF-8"):
        read_yaml_file(latin)


PATHS = [
    (("controller", "loops", 1, "output"), "controller.loops[1].output"),
    (("plant",), "plant"),
    (("requirements", 0), "requirements[0]"),
    ((), ""),
]


@pytest.mark.parametrize(("path", "text"), PATHS)
def test_format_and_parse_path(path, text):
    assert format_path(path) == text
    assert parse_path(text) == path


def test_parse_path_accepts_dotted_indices():
    assert parse_path("controller.loops.1.output") == ("controller", "loops", 1, "output")


@given(
    st.lists(
        st.one_of(st.integers(0, 99), st.from_regex(r"[a-z_][a-z0-9_-]{0,8}", fullmatch=True)), min_size=1, max_size=6
    ).filter(lambda p: not isinstance(p[0], int))
)
def test_path_round_trip(path):
    assert parse_path(format_path(path)) == tuple(path)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (None, "null"),
        (True, "the boolean true"),
        (3, "the number 3"),
        ("ab", "the string 'ab'"),
        ([1, 2], "a list of 2 items"),
        ({}, "an empty mapping"),
        ({"a": 1}, "a mapping (keys: a)"),
    ],
)
def test_describe(value, text):
    assert describe(value) == text
