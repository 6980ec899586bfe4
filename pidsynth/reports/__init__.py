"""Self-contained HTML reports of synthesis results (see :mod:`pidsynth.reports.html`)."""

from __future__ import annotations

from pidsynth.reports.html import (
    prepare_report,
    render_html,
    render_report,
    report_context,
    write_report,
)

__all__ = ["prepare_report", "render_html", "render_report", "report_context", "write_report"]
