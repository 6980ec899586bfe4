"""The progress callback of ``pidsynth run``: rich on a terminal, plain lines otherwise."""

from __future__ import annotations

import io
import re

from rich.console import Console

from pidsynth.cli.run import progress_printer

MESSAGES = [
    "spec s.yaml loaded",
    "starting points: zn-step, imc",
    "2 classical baselines verified",
    "NLP built: 3 variables, 100 pointwise constraints (0.10 s)",
    "start imc: Solve_Succeeded after 12 iterations (0.20 s)",
    "done in 1.00 s: met",
    "wrote out/result.json",
]


def test_plain_lines_when_not_a_terminal(capsys):
    say = progress_printer(False, console=Console(file=io.StringIO(), force_terminal=False))
    for message in MESSAGES:
        say(message)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == len(MESSAGES)
    for line, message in zip(lines, MESSAGES):
        assert re.fullmatch(r"\[ *\d+\.\d\d s\] " + re.escape(message), line)


def test_quiet_prints_nothing(capsys):
    buffer = io.StringIO()
    say = progress_printer(True, console=Console(file=buffer, force_terminal=True))
    for message in MESSAGES:
        say(message)
    assert capsys.readouterr().err == "" and buffer.getvalue() == ""


def test_terminal_keeps_every_message_and_ends_the_spinner():
    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=True, width=120, color_system=None)
    say = progress_printer(False, console=console)
    for message in MESSAGES[:3]:
        say(message)
    assert console._live_stack, "a live progress display runs during the synthesis"
    for message in MESSAGES[3:]:
        say(message)
    assert not console._live_stack, "the display ends with the synthesis' 'done' message"
    text = buffer.getvalue()
    for message in MESSAGES:
        assert message in text
    assert "building the NLP model" in text  # the phase shown after the baselines
