"""Tests of pidsynth.analysis.toolbox: the sections behind ``pidsynth analyze``'s classical options.

The numbers are checked against closed forms in tests/test_cli_analyze_classical.py; here the sections'
structure: which loop each test takes, JSON-ready data, and the blocks printed.
"""

from __future__ import annotations

import json

import pytest

from pidsynth.analysis.polyexpr import parse_expression
from pidsynth.analysis.toolbox import (
    TextLine,
    TextTable,
    ToolboxTarget,
    factors_section,
    jury_section,
    locus_section,
    routh_section,
    w_plane_section,
)
from pidsynth.errors import NotApplicableError
from pidsynth.json_numbers import json_value
from pidsynth.plant.lti import Plant


def test_routh_for_the_continuous_and_locus_for_the_sampled_loop():
    target = ToolboxTarget(parse_expression("2/(s+1)"), sample_time=0.1)
    assert target.discrete
    routh = routh_section(target)
    assert routh.key == "routh" and routh.data["coefficients"] == [1.0, 3.0]
    section, report = locus_section(target)
    assert report.domain == "z" and section.data["plane"] == "z"
    assert isinstance(section.blocks[-1], TextLine) and not section.blocks[-1].alarm
    wp = w_plane_section(target, [1.0])
    assert [type(b) for b in wp.blocks] == [TextLine, TextLine, TextTable]
    for s in (routh, section, wp, jury_section(target)):
        json.dumps(json_value(s.data), allow_nan=False)


def test_a_symbolic_table_and_an_alarm():
    section = routh_section(ToolboxTarget(parse_expression("s^4 + s^3 + 2*s^2 + 2*s + K")))
    (table, line) = section.blocks
    assert isinstance(table, TextTable) and table.rows[0][0] == "s^4"
    assert line.alarm and "zero for every K" in line.text
    assert section.data["stable_gains"] == []


def test_factors_of_a_plant():
    section = factors_section(Plant.from_tf([1.0], [1.0, 12.5, 1e5]), "axis")
    assert section.data["stable"] is True
    assert section.data["open_loop_factors"][0]["polynomial"] == "s^2 + 12.5 s + 100000"


def test_each_test_refuses_the_wrong_loop():
    with pytest.raises(NotApplicableError, match="continuous polynomial in s"):
        routh_section(ToolboxTarget(parse_expression("z - 0.5")))
    with pytest.raises(NotApplicableError, match="needs a discrete loop"):
        jury_section(ToolboxTarget(parse_expression("s + 1")))
    with pytest.raises(NotApplicableError, match="needs the sample time"):
        w_plane_section(ToolboxTarget(parse_expression("1/(z - 0.5)")))
