"""``pidsynth batch convex``: the convex–concave design against the NLP on the AMIGO test batch."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pidsynth.batches.convex_vs_nlp import (
    compare_convex_nlp,
    comparison_csv,
    comparison_json,
    format_comparison_table,
)
from pidsynth.cli.common import EXIT_NOT_MET, handle_errors
from pidsynth.errors import SpecError
from pidsynth.plant.batches import amigo_test_batch
from pidsynth.results import write_atomic


@handle_errors
def convex(
    structure: Annotated[str, typer.Option("--structure", help="Controller structure: pi or pid (N = 10).")] = "pi",
    ms: Annotated[float, typer.Option("--ms", help="Sensitivity-peak limit Ms.")] = 1.4,
    subset: Annotated[bool, typer.Option("--subset", help="Only the representative subset of the batch.")] = False,
    family: Annotated[
        str | None, typer.Option("--family", help="Only these families, comma separated (G1,G6).")
    ] = None,
    limit: Annotated[
        int | None, typer.Option("--limit", min=1, help="Only the first N plants of the selection.")
    ] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output directory for convex.csv and convex.json.")] = Path(
        "pidsynth-batch"
    ),
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress lines.")] = False,
) -> None:
    """Maximize ki subject to Ms by the convex design and by the NLP on every plant; verify and tabulate both.

    Writes DIR/convex.csv and DIR/convex.json and prints the table. Exit code 0
    when both designs meet Ms on every plant, 1 otherwise, 2 for bad input.
    """
    if structure not in ("pi", "pid"):
        raise SpecError(f"--structure must be pi or pid, found {structure!r}")
    if not ms > 1:
        raise SpecError(f"--ms must be a sensitivity peak > 1 (e.g. 1.4), found {ms:g}")
    plants = amigo_test_batch(subset=subset)
    if family is not None:
        wanted = {f.strip().upper() for f in family.split(",") if f.strip()}
        unknown = wanted - {p.family for p in amigo_test_batch()}
        if unknown:
            raise SpecError(
                f"--family: unknown test-batch families {', '.join(sorted(unknown))}; "
                "expected some of G1, G2, G3, G4, G5, G6, G8, G9"
            )
        plants = tuple(p for p in plants if p.family in wanted)
    if not plants:
        raise SpecError("the selection holds no plant; drop --family or --subset")
    if limit is not None:
        plants = plants[:limit]
    say = (lambda _msg: None) if quiet else (lambda msg: typer.echo(msg, err=True))
    rows = compare_convex_nlp(plants, structure=structure, ms=ms, progress=say)
    write_atomic(out / "convex.csv", comparison_csv(rows))
    write_atomic(out / "convex.json", comparison_json(rows, ms=ms))
    typer.echo(format_comparison_table(rows), nl=False)
    say(f"wrote {out / 'convex.csv'} and {out / 'convex.json'}")
    if not all(r.convex_met and r.nlp_met for r in rows):
        raise typer.Exit(EXIT_NOT_MET)


__all__ = ["convex"]
