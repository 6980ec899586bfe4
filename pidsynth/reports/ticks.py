"""Tick marks, grid lines and tick labels of the report's figures, drawn as few artists.

matplotlib draws every tick as a Tick object of its own (a marker line, a grid
line and a label, each with its own transform and properties); the report's 19
figures held about 1,200 of them, and drawing them was most of the report's
time. :func:`merge_ticks` asks matplotlib's own locators, formatters and tick
parameters where the ticks go and what they say, and draws each axis' ticks as
one marker line, its grid as one line and its labels as plain texts at the
positions matplotlib would give them; the axis label is moved as far out as
matplotlib would have moved it. A figure with anything it does not handle
(ticks on top or on the right, an offset text, other projections or scales)
keeps matplotlib's own ticks.
"""

from __future__ import annotations

import functools
import re
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.axis import Axis
    from matplotlib.backend_bases import RendererBase
    from matplotlib.figure import Figure
    from matplotlib.text import Text

__all__ = ["merge_ticks", "style_ticks"]


@dataclass(frozen=True)
class _TickStyle:
    labelsize: float
    grid: Literal["major", "both"]
    grid_alpha: float


# the tick style each axes asked for, applied when its figure is saved (see style_ticks)
_TICK_STYLES: weakref.WeakKeyDictionary[Axes, _TickStyle] = weakref.WeakKeyDictionary()


def style_ticks(
    ax: Axes, *, labelsize: float = 7, grid: Literal["major", "both"] = "major", grid_alpha: float = 0.3
) -> None:
    """Tick labels of ``labelsize`` points and a light grid (``"major"`` or ``"both"``) on ``ax``.

    The same as ``ax.tick_params(labelsize=...)`` and ``ax.grid(True, which=grid, alpha=...)``,
    except that nothing is built now: matplotlib's own calls create Tick objects
    at once, which :func:`merge_ticks` then does not need.
    """
    _TICK_STYLES[ax] = _TickStyle(labelsize, grid, grid_alpha)


def _apply_tick_style(ax: Axes) -> None:
    """Hand the recorded style to matplotlib (for a figure that keeps its own ticks)."""
    style = _TICK_STYLES.pop(ax, None)
    if style is not None:
        ax.tick_params(labelsize=style.labelsize)
        ax.grid(True, which=style.grid, alpha=style.grid_alpha)


# Axis kinds this file draws: (axis, matplotlib's tick name, marker of an outward tick).
_TICK_SIDES = {"x": ("xtick", "bottom", "labelbottom"), "y": ("ytick", "left", "labelleft")}
# tick parameters merge_ticks knows how to draw; any other (top ticks, rotation, ...) keeps matplotlib's ticks
_MERGEABLE = {
    "bottom",
    "top",
    "left",
    "right",
    "labelbottom",
    "labeltop",
    "labelleft",
    "labelright",
    "gridOn",
    "grid_alpha",
    "grid_color",
    "grid_linewidth",
    "grid_linestyle",
    "labelsize",
    "labelcolor",
    "size",
    "width",
    "color",
    "pad",
}


@dataclass
class _TickGroup:
    """The major or minor ticks of one axis in view, with their labels and how matplotlib would style them."""

    locs: np.ndarray
    labels: list[str]
    size: float
    width: float
    pad: float
    color: Any
    labelcolor: Any
    labelsize: Any
    marks: bool
    show_labels: bool
    grid: bool
    grid_color: Any
    grid_alpha: float
    grid_linewidth: float
    grid_linestyle: Any


def _tick_group(
    axis: Axis, which: Literal["major", "minor"], name: str, side: str, label_side: str, style: _TickStyle | None
) -> _TickGroup | None:
    """What matplotlib's Tick objects of ``which`` would draw on ``axis`` (None: not drawn the same way here)."""
    import matplotlib as mpl
    from matplotlib.ticker import NullLocator, ScalarFormatter

    # the settings by computed names ("xtick.major.size"), which matplotlib's stubs type by literal
    rc = cast("dict[str, Any]", mpl.rcParams)
    params = axis.get_tick_params(which=which)
    if style is not None:
        if which == "major":
            params["labelsize"] = style.labelsize
        if which == "major" or style.grid == "both":
            params.update(gridOn=True, grid_alpha=style.grid_alpha)
    if set(params) - _MERGEABLE or params.get("top") or params.get("right"):
        return None
    if params.get("labeltop") or params.get("labelright") or rc[f"{name}.direction"] != "out":
        return None
    ticker = axis.major if which == "major" else axis.minor
    formatter = ticker.formatter
    if isinstance(ticker.locator, NullLocator) or formatter is None:
        locs, labels = np.array([]), []
    else:
        # a locator with nbins="auto" spaces the ticks by the label size: the recorded one, not yet applied
        # (one setting swapped: rc_context copies every setting, a millisecond per axis)
        key, before = f"{name}.labelsize", rc[f"{name}.labelsize"]
        if style is not None:
            rc[key] = style.labelsize
        try:
            locs = np.asarray(axis.get_majorticklocs() if which == "major" else axis.get_minorticklocs(), dtype=float)
        finally:
            rc[key] = before
        labels = [_plain_power(text) for text in formatter.format_ticks(list(locs))]
        if isinstance(formatter, ScalarFormatter) and formatter.get_offset():
            return None  # the offset text is placed from the tick labels: leave it to matplotlib
    # the ticks matplotlib keeps: those inside the view interval (to 1e-10 of its length, in scale space)
    if locs.size:
        transform = axis.get_transform()
        lo, hi = sorted(transform.transform(np.asarray(axis.get_view_interval(), dtype=float)))
        with np.errstate(all="ignore"):
            where = transform.transform(locs)
        tol = (hi - lo) * 1e-10
        keep = np.isfinite(where) & (where >= lo - tol) & (where <= hi + tol)
        locs, labels = locs[keep], [text for text, k in zip(labels, keep) if k]
    level = f"{name}.{which}"
    labelcolor = params.get("labelcolor", rc[f"{name}.labelcolor"])
    if isinstance(labelcolor, str) and labelcolor == "inherit":
        labelcolor = rc[f"{name}.color"]
    grid_default = rc["axes.grid"] and rc["axes.grid.which"] in ("both", which)

    def grid_rc(prop: str) -> Any:
        # matplotlib >= 3.10 has grid.major.* and grid.minor.* settings, None when they defer to grid.*
        value = rc.get(f"grid.{which}.{prop}")
        return rc[f"grid.{prop}"] if value is None else value

    return _TickGroup(
        locs=locs,
        labels=labels,
        size=float(params.get("size", rc[f"{level}.size"])),
        width=float(params.get("width", rc[f"{level}.width"])),
        pad=float(params.get("pad", rc[f"{level}.pad"])),
        color=params.get("color", rc[f"{name}.color"]),
        labelcolor=labelcolor,
        labelsize=params.get("labelsize", rc[f"{name}.labelsize"]),
        marks=bool(params.get(side, True)),
        show_labels=bool(params.get(label_side, True)),
        grid=bool(params.get("gridOn", grid_default)),
        grid_color=params.get("grid_color", grid_rc("color")),
        grid_alpha=float(params.get("grid_alpha", grid_rc("alpha"))),
        grid_linewidth=float(params.get("grid_linewidth", grid_rc("linewidth"))),
        grid_linestyle=params.get("grid_linestyle", grid_rc("linestyle")),
    )


_MATH_POWER = re.compile(r"^\$\\mathdefault\{(-?)(?:([0-9.]+)\\times)?([0-9.]+)\^\{(-?[0-9]+)\}\}\$$")
_MATH_NUMBER = re.compile(r"^\$\\mathdefault\{(-?[0-9.]+)\}\$$")
_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def _plain_power(label: str) -> str:
    """A log axis' mathtext label (``$\\mathdefault{10^{-4}}$``) as plain text with superscripts (10⁻⁴).

    Every figure is saved by a new renderer with its own mathtext parser, so
    each such label was parsed anew, twice; plain text reads the same. Any
    other label is returned as it is.
    """
    power = _MATH_POWER.match(label)
    if power is not None:
        sign, coefficient, base, exponent = power.groups()
        head = f"{coefficient}×" if coefficient else ""
        return f"{'−' if sign else ''}{head}{base}{exponent.translate(_SUPERSCRIPT)}"
    number = _MATH_NUMBER.match(label)
    return number.group(1).replace("-", "−") if number is not None else label


def merge_ticks(fig: Figure) -> None:
    """Draw every axis' ticks, grid lines and tick labels as a few artists instead of one Tick object each.

    matplotlib builds a Tick (three lines and two texts, styled one by one)
    for every tick it draws, which was most of the report's drawing time. Here
    the same marks are one marker line per axis and kind, the grid one
    NaN-separated line, the labels plain texts at matplotlib's own positions,
    and the axis label is moved out as far as matplotlib would move it, so the
    figure looks the same. A figure with anything this does not draw (ticks on
    top or right, rotated labels, an offset text, other projections) keeps
    matplotlib's ticks.
    """
    from matplotlib.ticker import NullLocator

    plans = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        style = _TICK_STYLES.get(ax)
        for key, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            name, side, label_side = _TICK_SIDES[key]
            mergeable = ax.name == "rectilinear" and axis.get_visible() and axis.get_scale() in ("linear", "log")
            groups = (
                [_tick_group(axis, w, name, side, label_side, style) for w in ("major", "minor")] if mergeable else []
            )
            if not mergeable or groups[0] is None or groups[1] is None:
                for other in fig.axes:
                    _apply_tick_style(other)
                return
            plans.append((ax, key, axis, groups))
    # every plan is read before any locator goes: shared axes share their locators
    for ax in fig.axes:
        _TICK_STYLES.pop(ax, None)
    for ax, key, axis, groups in plans:
        axis.set_major_locator(NullLocator())
        axis.set_minor_locator(NullLocator())
        ax.set_xlim(ax.get_xlim()) if key == "x" else ax.set_ylim(ax.get_ylim())
        _add_ticks(ax, key, axis, groups)


def _add_ticks(ax: Axes, key: str, axis: Axis, groups: list[_TickGroup | None]) -> None:
    """One axis' ticks as merged artists (see :func:`merge_ticks`), and its axis label moved clear of them."""
    from matplotlib.lines import Line2D
    from matplotlib.markers import TICKDOWN, TICKLEFT, MarkerStyle

    horizontal = key == "x"
    texts: list[Text] = []
    reach: list[float] = []  # points beyond the spine that the ticks and their labels take
    for group in groups:
        if group is None or not group.locs.size:
            continue
        along = np.asarray(group.locs, dtype=float)
        if group.grid:
            ends = np.array([0.0, 1.0, np.nan])
            pos = np.repeat(along, 3)
            pos[2::3] = np.nan
            span = np.tile(ends, along.size)
            grid = Line2D(
                pos if horizontal else span,
                span if horizontal else pos,
                marker="",
                zorder=1.5,
                transform=ax.get_xaxis_transform("grid") if horizontal else ax.get_yaxis_transform("grid"),
                color=group.grid_color,
                alpha=group.grid_alpha,
                linewidth=group.grid_linewidth,
                linestyle=group.grid_linestyle,
            )
            ax.add_artist(grid)
        if group.marks:
            zeros = np.zeros(along.size)
            marks = Line2D(
                along if horizontal else zeros,
                zeros if horizontal else along,
                linestyle="none",
                marker=MarkerStyle(TICKDOWN if horizontal else TICKLEFT),
                markersize=group.size,
                markeredgewidth=group.width,
                color=group.color,
                markeredgecolor=group.color,
                zorder=1.5,
                clip_on=False,
                transform=ax.get_xaxis_transform("tick1") if horizontal else ax.get_yaxis_transform("tick1"),
            )
            ax.add_artist(marks)
            reach.append(group.size)
        if group.show_labels:
            reach.append(group.pad + group.size)
            transform, va, ha = (
                ax.get_xaxis_text1_transform(group.pad + group.size)
                if horizontal
                else ax.get_yaxis_text1_transform(group.pad + group.size)
            )
            for value, text in zip(along, group.labels):
                if text:
                    texts.append(
                        ax.text(
                            float(value) if horizontal else 0.0,
                            0.0 if horizontal else float(value),
                            text,
                            transform=transform,
                            va=va,
                            ha=ha,
                            fontsize=group.labelsize,
                            color=group.labelcolor,
                            clip_on=False,
                            zorder=1.5,
                        )
                    )
    ax.add_artist(_label_pad_class()(axis, horizontal, texts, max(reach, default=0.0)))


# how far a tick label's box reaches past its anchor, in points, by (text, font, alignment, side):
# the same few labels ("0", "10", "−20", ...) recur on most axes, and laying one out costs as much as drawing it
_LABEL_REACH: dict[tuple[object, ...], float] = {}


def _label_far_side(text: Text, renderer: RendererBase, horizontal: bool) -> float:
    """The bottom (``horizontal``) or left edge of a tick label's box, in display units."""
    anchor = text.get_transform().transform(text.get_position())
    along = 1 if horizontal else 0
    key = (
        text.get_text(),
        text.get_fontproperties(),
        text.get_horizontalalignment(),
        text.get_verticalalignment(),
        text.get_rotation(),
        along,
    )
    scale = float(renderer.points_to_pixels(1.0))  # type: ignore[arg-type]
    reach = _LABEL_REACH.get(key)
    if reach is None:
        extent = text.get_window_extent(renderer)
        reach = (anchor[along] - (extent.y0 if horizontal else extent.x0)) / scale
        _LABEL_REACH[key] = reach
    return float(anchor[along] - reach * scale)


@functools.cache
def _label_pad_class() -> Callable[[Axis, bool, list[Text], float], Artist]:
    """The artist that moves an axis label clear of merged tick labels (a class made once matplotlib is loaded)."""
    from matplotlib.artist import Artist

    class LabelPad(Artist):
        """Draws nothing; before the axis draws its label, sets its pad as matplotlib's own ticks would.

        matplotlib puts an axis label ``labelpad`` points beyond the spine or the
        tick labels' boxes, whichever reaches farther; those boxes are only
        known at draw time (fonts, the SVG backend's 72 dpi).
        """

        def __init__(self, axis: Axis, horizontal: bool, texts: list[Text], reach: float) -> None:
            super().__init__()
            self.axis, self.horizontal, self.texts, self.reach = axis, horizontal, texts, reach
            self.base = float(axis.labelpad)
            self.set_zorder(0)
            self.set_in_layout(False)

        def draw(self, renderer: RendererBase) -> None:
            if self.axes is None:
                return
            scale = float(renderer.points_to_pixels(1.0))  # type: ignore[arg-type]
            box = self.axes.bbox
            edge = box.y0 if self.horizontal else box.x0
            far = edge - self.reach * scale
            for text in self.texts:
                far = min(far, _label_far_side(text, renderer, self.horizontal))
            self.axis.labelpad = self.base + (edge - far) / scale

    return LabelPad
