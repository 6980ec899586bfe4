"""How the reports write a number in a table cell (shared by every report module)."""

from __future__ import annotations

import math

__all__ = ["format_number"]


def format_number(value: float | None, digits: int = 4) -> str:
    """A number for a table cell: ``-`` for None/NaN, ``∞`` for infinities, else ``digits`` significant."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    text = f"{value:.{digits}g}"
    return text.replace("-", "−")
