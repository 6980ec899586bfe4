"""Standard problem sets run end to end, with comparison tables."""

from __future__ import annotations

from pidsynth.batches.amigo import (
    AmigoRow,
    amigo_gains,
    format_amigo_table,
    rows_csv,
    rows_json,
    run_amigo_batch,
)

__all__ = ["AmigoRow", "amigo_gains", "format_amigo_table", "rows_csv", "rows_json", "run_amigo_batch"]
