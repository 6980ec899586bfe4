"""``pidsynth batch amigo``: the minimum-IAE load-disturbance design against AMIGO on the test batch."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from pidsynth.batches.amigo import (
    format_amigo_table,
    rows_csv,
    rows_json,
    run_amigo_batch,
)
from pidsynth.cli.common import EXIT_NOT_MET, EXIT_OK, handle_errors
from pidsynth.plant.batches import batch_plant
from pidsynth.results import write_atomic


def _members(text: str):
    """``"G1:0.1,G6:0.5"`` -> batch members (a hidden option for quick runs and tests)."""
    out = []
    for item in text.split(","):
        family, sep, value = item.strip().partition(":")
        if not sep:
            raise typer.BadParameter(
                f"expected FAMILY:VALUE items such as G1:0.1, found {item.strip()!r}", param_hint="--plants"
            )
        try:
            out.append(batch_plant(family.strip(), float(value)))
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--plants") from exc
    return tuple(out)


@handle_errors
def amigo(
    structure: Annotated[str, typer.Option("--structure", help="Controller structure: pi or pid.")] = "pi",
    ms: Annotated[float, typer.Option("--ms", help="Sensitivity-peak limit Ms (> 1).")] = 1.4,
    subset: Annotated[
        bool, typer.Option("--subset", help="A representative handful of plants, not the whole batch.")
    ] = False,
    out: Annotated[Path | None, typer.Option("--out", "-o", help="Write DIR/amigo.csv and DIR/amigo.json.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress lines.")] = False,
    plants: Annotated[
        str | None, typer.Option("--plants", hidden=True, help="FAMILY:VALUE,... instead of the batch.")
    ] = None,
    grid: Annotated[int, typer.Option("--grid", hidden=True, help="Points per gain axis of the start grid.")] = 9,
) -> None:
    """Minimum IAE for a unit load step subject to Ms <= M on the Åström–Hägglund test batch, beside AMIGO.

    Prints the table: plant, gains, IAE, Ms, AMIGO's gains, IAE and Ms, solve time.

    Exit code 0: the optimum meets Ms on every plant and is no worse than AMIGO wherever AMIGO meets Ms.
    1: otherwise. 2: bad input.
    """
    if structure not in ("pi", "pid"):
        raise typer.BadParameter(f"expected pi or pid, found {structure!r}", param_hint="--structure")
    if not (math.isfinite(ms) and ms > 1):
        raise typer.BadParameter(f"Ms must be a number > 1 (e.g. 1.4), found {ms}", param_hint="--ms")
    members = _members(plants) if plants else None
    say = (lambda _m: None) if quiet else (lambda message: typer.echo(message, err=True))
    rows = run_amigo_batch(structure=structure, ms=ms, subset=subset, plants=members, grid=grid, progress=say)
    typer.echo(format_amigo_table(rows), nl=False)
    if out is not None:
        write_atomic(out / "amigo.csv", rows_csv(rows))
        write_atomic(out / "amigo.json", rows_json(rows, ms=ms))
        say(f"wrote {out / 'amigo.csv'} and {out / 'amigo.json'}")
    ok = all(r.met for r in rows) and all(r.no_worse is not False for r in rows)
    raise typer.Exit(EXIT_OK if ok else EXIT_NOT_MET)


__all__ = ["amigo"]
