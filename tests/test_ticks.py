"""The report figures' merged ticks: the same labels, grid and axis-label places as matplotlib's own ticks.

:func:`pidsynth.reports.ticks.merge_ticks` replaces matplotlib's Tick objects
by a few artists when a figure is saved. Each figure here is drawn twice, once
through :func:`~pidsynth.reports.plots.to_svg` and once by matplotlib with
the same tick style, and the texts of the two SVGs (every tick label and axis
label, with its position) are compared.
"""

from __future__ import annotations

import io
import re
from collections.abc import Callable

import matplotlib
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from pidsynth.reports.plots import figure, to_svg
from pidsynth.reports.ticks import style_ticks

_TEXT = re.compile(r'<text\b[^>]*?\bx="([-\d.]+)" y="([-\d.]+)"[^>]*>([^<]*)</text>')


def _texts(svg: str) -> list[tuple[str, float, float]]:
    """Every ``<text>`` of an SVG as (text, x, y), sorted."""
    return sorted((text, float(x), float(y)) for x, y, text in _TEXT.findall(svg))


def _matplotlib_svg(fig: Figure) -> str:
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "pidsynth"}):
        fig.savefig(buf, format="svg")
    return buf.getvalue()


def _linear(ax: Axes) -> None:
    t = np.linspace(0.0, 0.04, 200)
    ax.plot(t, 10 * (1 - np.exp(-t / 0.004)))
    ax.set_ylabel("x [um]")
    ax.set_xlabel("time t [s]")


def _log(ax: Axes) -> None:
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    w = np.logspace(0, 4, 200)
    ax.plot(w, -20 * np.log10(w))
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
    ax.set_ylabel("|L| [dB]")
    ax.set_xlabel("frequency ω [rad/s]")


def _negative(ax: Axes) -> None:
    ax.plot([0.0, 1.0], [-0.015, 0.012])
    ax.set_ylabel("theta [mrad]")


def _pair(draw: Callable[[Axes], None], grid: str, labelsize: float) -> tuple[str, str]:
    """The same two-row, shared-x figure through to_svg and through matplotlib's own ticks."""
    svgs = []
    for merged in (True, False):
        fig, axes = figure(2, 1, width=5.0, height=4.0, sharex=True)
        for ax in axes[:, 0]:
            draw(ax)
            if merged:
                style_ticks(ax, labelsize=labelsize, grid="both" if grid == "both" else "major")
            else:
                ax.tick_params(labelsize=labelsize)
                ax.grid(True, which="both" if grid == "both" else "major", alpha=0.3)
        svgs.append(to_svg(fig, "merged") if merged else _matplotlib_svg(fig))
    return svgs[0], svgs[1]


@pytest.mark.parametrize(
    ("draw", "grid", "labelsize"),
    [(_linear, "major", 7), (_log, "both", 7), (_negative, "major", 6)],
    ids=["linear", "log", "negative"],
)
def test_merged_ticks_show_what_matplotlib_shows(draw, grid, labelsize):
    merged, own = _pair(draw, grid, labelsize)
    ours, theirs = _texts(merged), _texts(own)
    assert [t for t, _, _ in ours if t != "merged"] == [t for t, _, _ in theirs]
    # the same places, axis labels included (matplotlib moves those clear of the tick labels)
    for (_, x1, y1), (_, x2, y2) in zip(ours, theirs):
        assert x1 == pytest.approx(x2, abs=0.05) and y1 == pytest.approx(y2, abs=0.05)
    # no Tick objects were drawn, the grid and the tick marks were
    assert 'id="xtick_' not in merged and 'id="xtick_' in own
    assert merged.count("stroke-opacity: 0.3") > 0
    assert f"font-size: {labelsize}px" in merged


def test_hidden_labels_of_shared_axes_stay_hidden():
    merged, _ = _pair(_linear, "major", 7)
    # two rows share x (0 to 0.04 s): only the bottom row labels its ticks, each time once
    x_labels = [(t, y) for t, _, y in _texts(merged) if t.startswith("0.0")]
    assert len(x_labels) >= 4
    assert len({t for t, _ in x_labels}) == len(x_labels)
    assert len({y for _, y in x_labels}) == 1


def test_log_labels_are_plain_text_superscripts():
    fig, axes = figure(1, 1, width=4.0, height=3.0)
    ax = axes[0, 0]
    ax.semilogy([0, 1, 2], [1.0, 1e-6, 1e-12])
    style_ticks(ax)
    texts = [t for t, _, _ in _texts(to_svg(fig, "log"))]
    assert "10⁻¹²" in texts and "10⁰" in texts
    assert not any("mathdefault" in t or "$" in t for t in texts)


def test_unmergeable_figure_keeps_matplotlib_ticks_and_the_style():
    fig, axes = figure(1, 1, width=4.0, height=3.0)
    ax = axes[0, 0]
    ax.plot([0, 1], [0, 1])
    ax.tick_params(top=True)  # ticks on top: merge_ticks leaves the figure to matplotlib
    style_ticks(ax, labelsize=6)
    svg = to_svg(fig, "top ticks")
    assert 'id="xtick_' in svg
    assert "font-size: 6px" in svg
