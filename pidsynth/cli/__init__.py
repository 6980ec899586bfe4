"""The ``pidsynth`` command line: every command registered here, explicitly.

``pidsynth --help`` lists them. Exit codes are those of
:mod:`pidsynth.cli.common`: 0 met, 1 not met, 2 bad input, 3 solver or
internal failure.
"""

from __future__ import annotations

import typer

from pidsynth.cli import analyze, batch_amigo, batch_convex, export, init, inspect, report, run, sweep
from pidsynth.cli.common import app, error_line, format_time, main
from pidsynth.controller.parse import parse_controller

__all__ = ["app", "error_line", "format_time", "main", "parse_controller"]

app.command("validate")(inspect.validate)
app.command("plant")(inspect.plant_command)
app.command("tune")(inspect.tune)
app.command("analyze")(analyze.analyze)
app.command("run")(run.run)
app.command("demo")(run.demo)
app.command("export")(export.export_command)
app.command("init")(init.init)
app.command("report")(report.report)

batch_app = typer.Typer(help="Run a standard batch of problems and print the comparison table.", no_args_is_help=True)
batch_app.command("amigo")(batch_amigo.amigo)
batch_app.command("convex")(batch_convex.convex)
app.add_typer(batch_app, name="batch")

app.command("sweep")(sweep.sweep)
