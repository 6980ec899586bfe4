"""The sweep report ``DIR/sweep.html``: Pareto fronts and a table of every point.

One self-contained page in the run report's style (its stylesheet is reused
from :mod:`pidsynth.reports`): for each pair of metrics a scatter of every
point that produced a verified design, the non-dominated ones joined as the
front, dominated ones grey, requirement-violating ones hollow, and each
classical rule's verified design at every point in the rule's colour on the
same axes. Then a table of all points, nothing to click. No URL is referenced.

A metric is ``objective`` or a requirement's key (see
:class:`~pidsynth.sweep.points.RequirementValue`); lower is better except for
gain and phase margins and the stability decay rate.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from importlib.metadata import version as package_version
from importlib.resources import files
from pathlib import Path
from typing import Any, TypeGuard

from pidsynth.reports.html import format_number
from pidsynth.reports.plots import OPTIMUM_COLOUR, baseline_colour, figure, to_svg
from pidsynth.results import write_atomic
from pidsynth.sweep.points import LOWER_LIMIT_TYPES, PointResult, baseline_metric
from pidsynth.sweep.schema import Sweep

__all__ = ["default_pairs", "pareto_mask", "render_sweep_report", "write_sweep_report"]

_DOMINATED = "#b8bec6"
_MAX_DEFAULT_PAIRS = 4


def pareto_mask(
    xs: Sequence[float], ys: Sequence[float], *, maximize_x: bool = False, maximize_y: bool = False
) -> list[bool]:
    """Which points are non-dominated (no other point is at least as good in both and better in one).

    Parameters
    ----------
    xs, ys
        Finite coordinates.
    maximize_x, maximize_y
        Larger is better on that axis (default: smaller is better).
    """
    sx = -1.0 if maximize_x else 1.0
    sy = -1.0 if maximize_y else 1.0
    points = [(sx * x, sy * y) for x, y in zip(xs, ys)]
    mask = []
    for i, (x, y) in enumerate(points):
        dominated = any(ox <= x and oy <= y and (ox < x or oy < y) for j, (ox, oy) in enumerate(points) if j != i)
        mask.append(not dominated)
    return mask


def _maximized(points: Sequence[PointResult], key: str) -> bool:
    for p in points:
        for r in p.requirements:
            if r.key == key:
                return r.type in LOWER_LIMIT_TYPES
    return False


def _unit(points: Sequence[PointResult], key: str) -> str:
    if key == "objective":
        kinds = {p.objective_type for p in points if p.objective_type}
        return "/".join(sorted(kinds))
    for p in points:
        for r in p.requirements:
            if r.key == key:
                return r.unit
    return ""


def default_pairs(sweep: Sweep, points: Sequence[PointResult]) -> list[tuple[str, str]]:
    """The objective against each swept requirement's verified value (every requirement if none is swept)."""
    keys = [r.key for p in points for r in p.requirements]
    keys = list(dict.fromkeys(keys))
    swept_names = set()
    for (_label, spec), fields in zip(sweep.bases, sweep.fields):
        for field_path in fields:
            if (
                len(field_path) >= 2
                and field_path[0] == "requirements"
                and isinstance(field_path[1], int)
                and field_path[1] < len(spec.requirements)
            ):
                swept_names.add(spec.requirements[field_path[1]].label)
    by_name = {r.key: r.name for p in points for r in p.requirements}
    chosen = [k for k in keys if by_name.get(k) in swept_names]
    if not chosen:
        chosen = [k for k in keys if not k.startswith("stability")][:_MAX_DEFAULT_PAIRS]
    return [("objective", key) for key in chosen]


def _finite(value: float | None) -> TypeGuard[float]:
    return value is not None and math.isfinite(value)


def _pareto_figure(points: Sequence[PointResult], x: str, y: str) -> dict[str, Any]:
    measured = [(p, p.metric(x), p.metric(y)) for p in points if p.finished]
    plotted = [(p, a, b) for p, a, b in measured if _finite(a) and _finite(b)]
    finished = [p for p, _, _ in plotted]
    max_x, max_y = _maximized(points, x), _maximized(points, y)
    xs = [a for _, a, _ in plotted]
    ys = [b for _, _, b in plotted]
    mask = pareto_mask(xs, ys, maximize_x=max_x, maximize_y=max_y)
    fig, axes = figure(1, 1, width=6.4, height=4.4)
    ax = axes[0][0]
    fig.subplots_adjust(bottom=1.3 / 4.4)
    rules = list(dict.fromkeys(b.rule for p in points for b in p.baselines))
    for j, rule in enumerate(rules):
        pairs = [
            (baseline_metric(b, x), baseline_metric(b, y)) for p in finished for b in p.baselines if b.rule == rule
        ]
        pairs = [(a, b) for a, b in pairs if _finite(a) and _finite(b)]
        if pairs:
            ax.scatter(
                [a for a, _ in pairs],
                [b for _, b in pairs],
                marker="x",
                s=28,
                linewidths=1.1,
                color=baseline_colour(j),
                alpha=0.8,
                zorder=2,
                label=f"rule: {rule}",
            )
    dominated = [(a, b, p) for a, b, p, m in zip(xs, ys, finished, mask) if not m]
    front = sorted(((a, b, p) for a, b, p, m in zip(xs, ys, finished, mask) if m), key=lambda t: t[0])
    if dominated:
        ax.scatter(
            [a for a, _, _ in dominated],
            [b for _, b, _ in dominated],
            s=26,
            color=_DOMINATED,
            zorder=3,
            label="dominated",
        )
    if front:
        ax.plot(
            [a for a, _, _ in front],
            [b for _, b, _ in front],
            color=OPTIMUM_COLOUR,
            linewidth=1.4,
            zorder=4,
            label="Pareto front",
        )
        met = [(a, b) for a, b, p in front if p.status == "met"]
        unmet = [(a, b) for a, b, p in front if p.status != "met"]
        if met:
            ax.scatter([a for a, _ in met], [b for _, b in met], s=34, color=OPTIMUM_COLOUR, zorder=5)
        if unmet:
            ax.scatter(
                [a for a, _ in unmet],
                [b for _, b in unmet],
                s=34,
                facecolors="none",
                edgecolors=OPTIMUM_COLOUR,
                zorder=5,
                label="not met",
            )
    for a, b, p in front:
        ax.annotate(str(p.index), (a, b), textcoords="offset points", xytext=(4, 4), fontsize=7, color=OPTIMUM_COLOUR)

    def label(key: str, maximize: bool) -> str:
        unit = _unit(points, key)
        return f"{key}{f' [{unit}]' if unit else ''} ({'higher' if maximize else 'lower'} is better)"

    ax.set_xlabel(label(x, max_x))
    ax.set_ylabel(label(y, max_y))
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=4, fontsize=7, frameon=False)
    title = f"{y} against {x}"
    svg = to_svg(fig, title)
    return {"x": x, "y": y, "title": title, "svg": svg, "front": [p.index for _, _, p in front], "shown": len(finished)}


def _stylesheet() -> str:
    """The run report's stylesheet (so both reports look alike)."""
    try:
        text = (files("pidsynth.reports") / "templates" / "report.html.j2").read_text(encoding="utf-8")
    except OSError:
        return ""
    match = re.search(r"<style>(.*?)</style>", text, re.DOTALL)
    return match.group(1) if match else ""


_TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{{ title }}</title>
<style>{{ css | safe }}
  td.dominated { color: var(--muted); }
</style>
</head>
<body>
<main>
<header class="top">
  <h1>{{ title }}</h1>
  <p class="muted">pidsynth {{ version }} · {{ points | length }} point{{ "s" if points | length != 1 }} ({{ mode }})
    · {{ finished }} with a verified design, {{ met }} meeting every requirement, {{ failed }} failed.
    Every value is re-measured by the independent verifier of each run.</p>
  <nav aria-label="sections"><ol><li><a href="#pareto">1. Pareto fronts</a></li>
    <li><a href="#points">2. All points</a></li></ol></nav>
</header>
<section id="pareto">
<h2>1. Pareto fronts</h2>
<p class="muted">Blue: the non-dominated points (numbered by point), joined in order; grey: dominated points;
  hollow: a point whose requirements are not all met; crosses: the classical rules' designs at every point,
  verified the same way.</p>
{% for f in figures %}
<figure class="pareto" data-x="{{ f.x }}" data-y="{{ f.y }}">{{ f.svg | safe }}
<figcaption class="muted">{{ f.title }}: front {{ f.front | join(", ") if f.front else "empty" }}
  ({{ f.shown }} point{{ "s" if f.shown != 1 }} shown).</figcaption></figure>
{% else %}
<p>No pair of metrics to draw (no point produced a verified design).</p>
{% endfor %}
</section>
<section id="points">
<h2>2. All points</h2>
<div class="wide"><table class="points">
<thead><tr><th>point</th>{% if several_bases %}<th>spec</th>{% endif %}{% for s in swept %}<th>{{ s }}</th>{% endfor %}
<th>status</th><th>objective{% if objective_kind %} ({{ objective_kind }}){% endif %}</th>
{% for k in keys %}<th>{{ k.key }}{% if k.unit %} [{{ k.unit }}]{% endif %}</th>{% endfor %}
<th>solve time [s]</th><th>error</th></tr></thead>
<tbody>
{% for row in rows %}
<tr class="{{ 'failrow' if row.failed else '' }}" data-point="{{ row.index }}">
<td class="num">{{ row.index }}</td>{% if several_bases %}<td>{{ row.base }}</td>{% endif %}
{% for v in row.swept %}<td class="num">{{ v }}</td>{% endfor %}
<td class="{{ 'pass' if row.status == 'met' else 'fail' }}">{{ row.status }}</td>
<td class="num">{{ row.objective }}</td>
{% for c in row.cells %}<td class="num {{ c.cls }}">{{ c.text }}</td>{% endfor %}
<td class="num">{{ row.solve_time }}</td><td class="muted">{{ row.error }}</td></tr>
{% endfor %}
</tbody></table></div>
<p class="muted">Verified values in display units (%, deg, dB, s); green cells meet their limit, red ones do not.</p>
</section>
</main>
</body>
</html>
"""


def render_sweep_report(sweep: Sweep, points: Sequence[PointResult]) -> str:
    """The sweep report as one self-contained HTML document."""
    import jinja2

    pairs = list(sweep.pareto) or default_pairs(sweep, points)
    figures = [_pareto_figure(points, x, y) for x, y in pairs]
    keys: list[dict[str, str]] = []
    for p in points:
        for r in p.requirements:
            if r.key not in {k["key"] for k in keys}:
                keys.append({"key": r.key, "unit": r.unit})
    rows = []
    for p in sorted(points, key=lambda q: q.index):
        by_key = {r.key: r for r in p.requirements}
        cells = []
        for k in keys:
            value = by_key.get(k["key"])
            cells.append(
                {
                    "text": format_number(value.measured) if value else "–",
                    "cls": "" if value is None else ("cell-pass" if value.met else "cell-fail"),
                }
            )
        rows.append(
            {
                "index": p.index,
                "base": p.base,
                "swept": [str(p.values.get(a.path, "")) for a in sweep.axes],
                "status": p.status,
                "objective": format_number(p.objective),
                "cells": cells,
                "solve_time": format_number(p.solve_time_s, 3),
                "error": p.error or "",
                "failed": not p.finished,
            }
        )
    try:
        version = package_version("pidsynth")
    except Exception:
        version = ""
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    return env.from_string(_TEMPLATE).render(
        title=f"pidsynth sweep: {sweep.name}",
        version=version,
        css=_stylesheet(),
        mode=sweep.mode,
        points=points,
        finished=sum(p.finished for p in points),
        met=sum(p.status == "met" for p in points),
        failed=sum(not p.finished for p in points),
        figures=figures,
        swept=[a.path for a in sweep.axes],
        several_bases=len(sweep.bases) > 1,
        keys=keys,
        rows=rows,
        objective_kind="/".join(sorted({p.objective_type for p in points if p.objective_type})),
    )


def write_sweep_report(sweep: Sweep, points: Sequence[PointResult], out_dir: str | Path) -> Path:
    """Write ``out_dir/sweep.html`` atomically and return its path."""
    path = Path(out_dir) / "sweep.html"
    write_atomic(path, render_sweep_report(sweep, points))
    return path
