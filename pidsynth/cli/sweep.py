"""``pidsynth sweep``: many runs from one sweep file, locally or on a Dask cluster.

Registered on :data:`pidsynth.cli.common.app` by :mod:`pidsynth.cli`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pidsynth.cli.common import EXIT_NOT_MET, handle_errors
from pidsynth.sweep import load_sweep, run_sweep


@handle_errors
def sweep(
    sweep_file: Annotated[
        Path, typer.Argument(help="The sweep file (YAML).", show_default=False, metavar="SWEEP.yaml")
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output directory (re-running it resumes).")] = Path(
        "pidsynth-sweep"
    ),
    workers: Annotated[
        int,
        typer.Option("--workers", "-j", help="Worker processes (local pool; with --scheduler local the Dask workers)."),
    ] = 1,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="Run on Dask: 'local' for a LocalCluster, or an existing scheduler's address tcp://HOST:PORT.",
            show_default=False,
        ),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress lines.")] = False,
) -> None:
    """Run every point of a sweep; write DIR/sweep.csv, DIR/sweep.html (and sweep.parquet with pyarrow).

    Each point is an ordinary run of the base spec with the swept values set.
    Points already done in DIR (same spec hash) are skipped. Progress: one line
    per point on stderr.

    Exit code 0: every point produced a verified design (met or not -- the
    table says which); 1: some point failed (an invalid value or a solver
    failure; recorded in the table, the other points ran); 2: bad sweep file or
    option; 3: internal failure.
    """

    def say(line: str) -> None:
        if not quiet:
            typer.echo(line, err=True)

    loaded = load_sweep(sweep_file)
    result = run_sweep(loaded, out, workers=workers, scheduler=scheduler, progress=say)
    finished = len(result.points) - len(result.failed)
    met = sum(p.status == "met" for p in result.points)
    say(
        f"{len(result.points)} points ({result.skipped} resumed): {finished} verified, {met} met every "
        f"requirement, {len(result.failed)} failed"
    )
    for path in (result.csv, result.parquet, result.html):
        if path is not None:
            say(f"wrote {path}")
    if result.failed:
        raise typer.Exit(EXIT_NOT_MET)


__all__ = ["sweep"]
