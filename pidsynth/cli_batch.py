"""``pidsynth batch ...``: standard problem sets run end to end (tables for comparisons).

The commands live in their own modules; importing them registers them on :data:`batch_app`.
"""

from __future__ import annotations

import typer

from pidsynth.cli import app

batch_app = typer.Typer(help="Run a standard batch of problems and print the comparison table.",
                        no_args_is_help=True)
app.add_typer(batch_app, name="batch")

from pidsynth import cli_batch_amigo as _amigo  # noqa: E402,F401
from pidsynth import cli_batch_convex as _convex  # noqa: E402,F401

__all__ = ["batch_app"]
