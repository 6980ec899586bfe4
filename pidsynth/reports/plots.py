"""Report figures: matplotlib (Agg) drawn into self-contained inline SVG strings.

Every function takes the numbers to draw and returns one ``<svg>`` element as
text, with no XML prolog, no metadata and no namespace or DTD URL, so it can be
pasted into an HTML page that makes no request at view time. Designs are drawn
as :class:`Trace` objects: the optimum heavy, the classical baselines thin and
lighter, each rule with the same colour in every figure.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TypedDict

import numpy as np

from pidsynth.reports.ticks import merge_ticks, style_ticks

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.typing import LegendLocType

OPTIMUM_COLOUR = "#1b4f9c"
# rule colours, chosen to stay apart from the optimum's blue and from each other
BASELINE_COLOURS = (
    "#d6604d",
    "#4daf4a",
    "#ff9f1c",
    "#984ea3",
    "#a6761d",
    "#e7298a",
    "#17becf",
    "#8c8c8c",
    "#bcbd22",
    "#66c2a5",
    "#7570b3",
    "#fb9a99",
    "#1b9e77",
    "#c51b7d",
    "#b15928",
    "#6a3d9a",
)
LIMIT_COLOUR = "#b2182b"
_MAX_POINTS = 1500


class LineStyle(TypedDict):
    """The line keywords of a design's curves (:attr:`Trace.style`)."""

    color: str
    linewidth: float
    alpha: float
    zorder: int


@dataclass(frozen=True)
class Trace:
    """One design as drawn: its label, colour and whether it is the optimum (drawn heavy)."""

    label: str
    colour: str
    optimum: bool = False

    @property
    def style(self) -> LineStyle:
        if self.optimum:
            return {"color": self.colour, "linewidth": 1.8, "alpha": 1.0, "zorder": 3}
        return {"color": self.colour, "linewidth": 0.9, "alpha": 0.55, "zorder": 2}


@dataclass(frozen=True)
class Band:
    """Limits drawn on one output of a step response (output units; None: not drawn)."""

    target: float | None = None
    overshoot_limit: float | None = None  # the peak the overshoot limit allows
    settling_band: float | None = None  # half-width of the band around the target
    settling_time: float | None = None  # the settling-time limit (s)


@dataclass(frozen=True)
class Series:
    """A sampled signal of one design, ``(t, values)``."""

    trace: Trace
    t: np.ndarray
    values: np.ndarray


def baseline_colour(index: int) -> str:
    """The colour of the ``index``-th classical rule (cycling through the palette)."""
    return BASELINE_COLOURS[index % len(BASELINE_COLOURS)]


# ---------------------------------------------------------------------- SVG plumbing
_PROLOG = re.compile(r"^.*?(?=<svg)", re.DOTALL)
_METADATA = re.compile(r"<metadata>.*?</metadata>\s*", re.DOTALL)
_NAMESPACES = re.compile(r'\s+xmlns(:\w+)?="[^"]*"')


def figure(
    rows: int = 1, cols: int = 1, *, width: float = 9.0, height: float = 3.0, sharex: bool = False
) -> tuple[Figure, np.ndarray]:
    """A new Agg-backed figure and its axes array (2-D), without touching pyplot's state.

    Margins are fixed in inches rather than found by a layout engine, which
    would typeset every label once more (it doubled the report's drawing time).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    axes = fig.subplots(rows, cols, squeeze=False, sharex=sharex)
    fig.subplots_adjust(
        left=0.8 / width,
        right=1 - 0.15 / width,
        bottom=0.5 / height,
        top=1 - 0.45 / height,
        wspace=0.32 if cols > 1 else 0.2,
        hspace=0.55 if rows > 1 else 0.2,
    )
    return fig, axes


def _log_x(ax: Axes) -> None:
    """Log frequency axis with plain decade labels (1e-2 ... 1e3): no mathtext to typeset, much faster."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.xaxis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))


def to_svg(fig: Figure, title: str) -> str:
    """The figure as an inline ``<svg>`` element with an accessible title.

    The prolog, DOCTYPE, metadata and namespace declarations are dropped (an
    HTML parser puts ``<svg>`` in the SVG namespace by itself), and the
    ``xlink:href`` of marker references becomes the SVG 2 ``href``.
    """
    import matplotlib

    merge_ticks(fig)
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "pidsynth"}):
        fig.savefig(buf, format="svg", metadata={"Date": None, "Creator": None, "Format": None, "Type": None})
    text = buf.getvalue()
    text = _PROLOG.sub("", text, count=1)
    text = _METADATA.sub("", text)
    text = _NAMESPACES.sub("", text)
    text = text.replace("xlink:href=", "href=")
    label = _escape(title)
    text = text.replace("<svg ", f'<svg role="img" aria-label="{label}" ', 1)
    return text.replace(">", f"><title>{label}</title>", 1)


def prepare() -> None:
    """Set matplotlib up in this process (its modules, the SVG backend, the font) by one small figure.

    A process that forks workers to draw the figures does this first, where it would wait anyway;
    else every worker pays for it (about a quarter of a second each).
    """
    fig, axes = figure(1, 1, width=2.0, height=1.5)
    axes[0, 0].plot([1.0, 10.0], [0.0, 1.0], label="y")
    _log_x(axes[0, 0])
    axes[0, 0].set_xlabel("ω (rad/s)")
    _legend(axes[0, 0])
    to_svg(fig, "set-up")


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _thin(*arrays: np.ndarray, keep: int | None = None) -> tuple[np.ndarray, ...]:
    """Every k-th sample so a line has at most ``_MAX_POINTS`` points (``keep`` stays in)."""
    n = arrays[0].size
    if n <= _MAX_POINTS:
        return arrays
    idx = np.unique(
        np.concatenate([np.linspace(0, n - 1, _MAX_POINTS).astype(int), [keep] if keep is not None else []]).astype(int)
    )
    return tuple(a[..., idx] for a in arrays)


def _finite_range(values: Sequence[np.ndarray], pad: float = 0.08) -> tuple[float, float] | None:
    flat = np.concatenate([np.ravel(v) for v in values]) if values else np.array([])
    flat = flat[np.isfinite(flat)]
    if flat.size == 0:
        return None
    lo, hi = float(flat.min()), float(flat.max())
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return lo - pad * span, hi + pad * span


_LEGEND_ROOM = 0.9  # inches under the axes for a figure legend


def _figure_legend(fig: Figure, axes: Sequence[Axes], *, height: float, ncol: int = 6) -> None:
    """One legend under the axes with every labelled line of ``axes`` once (designs, then limits)."""
    handles: list[Artist] = []
    labels: list[str] = []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if not handles:
        return
    total = height + _LEGEND_ROOM
    fig.subplots_adjust(bottom=(0.5 + _LEGEND_ROOM) / total)
    fig.legend(
        handles,
        labels,
        loc="lower center",
        ncol=min(len(labels), ncol),
        fontsize=7,
        frameon=False,
        bbox_to_anchor=(0.5, 0.0),
    )


def _legend(ax: Axes, *, loc: LegendLocType = "best") -> None:
    handles, _labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=7, loc=loc, framealpha=0.85)


# ---------------------------------------------------------------------- time domain
def plot_step_responses(
    title: str,
    outputs: Sequence[tuple[str, Sequence[Series], Band]],
    actuators: Sequence[tuple[str, Sequence[Series], float | None]],
) -> str:
    """One scenario: every output (left column) and every actuator (right column).

    Parameters
    ----------
    title
        Figure title (the scenario).
    outputs
        ``(axis label with unit, series per design, limits)`` per plant output.
    actuators
        ``(axis label with unit, series per design, |u| limit or None)`` per plant input.

    The vertical range follows the optimum (and the limits), so an unstable
    baseline cannot flatten the picture: it leaves the axes instead.
    """
    rows = max(len(outputs), len(actuators), 1)
    fig, axes = figure(rows, 2, width=9.5, height=1.9 * rows + 0.6 + _LEGEND_ROOM, sharex=True)
    fig.suptitle(title, fontsize=10)
    for r in range(rows):
        if r < len(outputs):
            label, series, band = outputs[r]
            _draw_signals(axes[r, 0], label, series, _band_values(band))
            _draw_band(axes[r, 0], band, series)
        else:
            axes[r, 0].set_visible(False)
        if r < len(actuators):
            label, series, limit = actuators[r]
            limits = [limit, -limit] if limit is not None else []
            _draw_signals(axes[r, 1], label, series, limits)
            for value in limits:
                axes[r, 1].axhline(
                    value, color=LIMIT_COLOUR, linestyle="--", linewidth=0.9, label="|u| limit" if value > 0 else None
                )
        else:
            axes[r, 1].set_visible(False)
    for c in range(2):
        axes[rows - 1, c].set_xlabel("time t [s]")
    axes[0, 0].set_title("outputs", fontsize=9)
    axes[0, 1].set_title("actuator commands", fontsize=9)
    for ax in axes.ravel():
        if ax.get_visible():
            style_ticks(ax)
    _figure_legend(fig, [axes[0, 0], axes[0, 1], *axes[:, 0]], height=1.9 * rows + 0.6)
    return to_svg(fig, title)


def _band_values(band: Band) -> list[float]:
    out = []
    if band.target is not None:
        out.append(band.target)
    if band.overshoot_limit is not None:
        out.append(band.overshoot_limit)
    return out


def _draw_signals(ax: Axes, label: str, series: Sequence[Series], extra: Sequence[float]) -> None:
    kept = []
    for s in series:
        t, v = _thin(np.asarray(s.t), np.asarray(s.values, dtype=float))
        v = np.where(np.isfinite(v), v, np.nan)
        ax.plot(t, v, label=s.trace.label, **s.trace.style)
        if s.trace.optimum:
            kept.append(v)
    kept.append(np.asarray(list(extra) or [0.0], dtype=float))
    span = _finite_range(kept, pad=0.15)
    if span is not None and span[1] > span[0]:
        ax.set_ylim(*span)
    ax.set_ylabel(label, fontsize=8)


def _draw_band(ax: Axes, band: Band, series: Sequence[Series]) -> None:
    if band.target is None:
        return
    t_end = max((float(np.asarray(s.t)[-1]) for s in series), default=1.0)
    ax.axhline(band.target, color="#444444", linestyle=":", linewidth=1.0, label="target")
    if band.overshoot_limit is not None:
        ax.axhline(
            band.overshoot_limit,
            color=LIMIT_COLOUR,
            linestyle="--",
            linewidth=0.9,
            label="overshoot limit",
        )
    if band.settling_band is not None and band.settling_time is not None:
        start = min(band.settling_time, t_end)
        ax.fill_between(
            [start, t_end],
            band.target - band.settling_band,
            band.target + band.settling_band,
            color="#2ca25f",
            alpha=0.18,
            linewidth=0,
            label="settling band",
        )
        ax.axvline(band.settling_time, color="#2ca25f", linestyle="--", linewidth=0.9)


# ---------------------------------------------------------------------- frequency domain
@dataclass(frozen=True)
class LoopCurves:
    """A design's loop gain ``L_i(j omega)`` for one loop, on ``omega`` (rad/s)."""

    trace: Trace
    omega: np.ndarray
    L: np.ndarray


def crossings(omega: np.ndarray, L: np.ndarray) -> tuple[float | None, float | None, float | None, float | None]:
    """``(wc, pm_deg, w180, gm)`` of a loop gain on a grid, by linear interpolation (for marking plots).

    ``wc`` is the first gain crossover (|L| falls through 1), ``pm_deg`` the
    phase margin there; ``w180`` the first phase crossover (L crosses the
    negative real axis) below 1 in magnitude, ``gm`` = 1/|L| there.
    """
    mag = np.abs(L)
    wc = pm = w180 = gm = None
    with np.errstate(divide="ignore", invalid="ignore"):
        logmag = np.log(mag)
    down = np.nonzero((logmag[:-1] > 0) & (logmag[1:] <= 0))[0]
    if down.size:
        k = int(down[0])
        f = logmag[k] / (logmag[k] - logmag[k + 1])
        wc = float(omega[k] + f * (omega[k + 1] - omega[k]))
        value = L[k] + f * (L[k + 1] - L[k])
        pm = float(180.0 + np.degrees(np.angle(value))) if value != 0 else None
        if pm is not None and pm > 180.0:
            pm -= 360.0
    im = L.imag
    cross = np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (L.real[:-1] < 0))[0]
    for j in cross:
        f = im[j] / (im[j] - im[j + 1])
        re_val = L.real[j] + f * (L.real[j + 1] - L.real[j])
        if re_val < 0 and abs(re_val) < 1:
            w180 = float(omega[j] + f * (omega[j + 1] - omega[j]))
            gm = 1.0 / abs(re_val)
            break
    return wc, pm, w180, gm


def plot_loop_bode(title: str, curves: Sequence[LoopCurves]) -> str:
    """Bode magnitude and phase of one loop's ``L_i`` with the optimum's GM and PM marked."""
    fig, axes = figure(2, 1, width=7.0, height=4.6 + _LEGEND_ROOM, sharex=True)
    fig.suptitle(title, fontsize=10)
    mag_ax, ph_ax = axes[0, 0], axes[1, 0]
    for c in curves:
        w, L = _thin(np.asarray(c.omega), np.asarray(c.L))
        with np.errstate(divide="ignore"):
            mag_ax.plot(w, 20 * np.log10(np.abs(L)), label=c.trace.label, **c.trace.style)
        ph_ax.plot(w, np.degrees(np.unwrap(np.angle(L))), **c.trace.style)
    mag_ax.axhline(0.0, color="#444444", linewidth=0.8, linestyle=":")
    ph_ax.axhline(-180.0, color="#444444", linewidth=0.8, linestyle=":")
    opt = next((c for c in curves if c.trace.optimum), None)
    if opt is not None:
        wc, pm, w180, gm = crossings(np.asarray(opt.omega), np.asarray(opt.L))
        if wc is not None and pm is not None:
            ph_ax.axvline(wc, color=OPTIMUM_COLOUR, linewidth=0.8, linestyle="--")
            ph_ax.annotate(
                f"PM {pm:.1f}°",
                (wc, -180.0 + pm),
                fontsize=7,
                color=OPTIMUM_COLOUR,
                xytext=(4, 4),
                textcoords="offset points",
            )
            ph_ax.plot([wc, wc], [-180.0, -180.0 + pm], color=OPTIMUM_COLOUR, linewidth=2.2)
        if w180 is not None and gm is not None:
            mag_ax.axvline(w180, color=OPTIMUM_COLOUR, linewidth=0.8, linestyle="--")
            mag_ax.plot([w180, w180], [-20 * math.log10(gm), 0.0], color=OPTIMUM_COLOUR, linewidth=2.2)
            mag_ax.annotate(
                f"GM {20 * math.log10(gm):.1f} dB",
                (w180, -20 * math.log10(gm)),
                fontsize=7,
                color=OPTIMUM_COLOUR,
                xytext=(4, -10),
                textcoords="offset points",
            )
    span = _finite_range([20 * np.log10(np.abs(opt.L[np.abs(opt.L) > 0]))] if opt is not None else [], pad=0.1)
    if span is not None:
        mag_ax.set_ylim(max(span[0], -120.0), min(span[1], 120.0))
    mag_ax.set_ylabel("|L| [dB]", fontsize=8)
    ph_ax.set_ylabel("arg L [deg]", fontsize=8)
    ph_ax.set_xlabel("frequency ω [rad/s]")
    for ax in (mag_ax, ph_ax):
        _log_x(ax)
        style_ticks(ax, labelsize=7, grid="both")
    _figure_legend(fig, [mag_ax], height=4.6, ncol=3)
    return to_svg(fig, title)


def plot_nyquist(title: str, curves: Sequence[LoopCurves], ms_limit: float | None) -> str:
    """Nyquist curve of one loop around -1, with the circle |1 + L| = 1/Ms of the Ms limit."""
    fig, axes = figure(1, 1, width=4.6, height=4.3)
    ax = axes[0, 0]
    ax.set_title(title, fontsize=10)
    for c in curves:
        _, L = _thin(np.asarray(c.omega), np.asarray(c.L))
        keep = np.isfinite(L) & (np.abs(L) < 50)
        # rules are told apart by colour (named in the Bode legend); only the optimum is labelled here
        ax.plot(L.real[keep], L.imag[keep], label=c.trace.label if c.trace.optimum else None, **c.trace.style)
        ax.plot(L.real[keep], -L.imag[keep], **{**c.trace.style, "linewidth": 0.6, "alpha": 0.25})
    ax.plot([-1.0], [0.0], marker="+", color="black", markersize=10, linestyle="none", label="−1")
    if ms_limit is not None and ms_limit > 0:
        theta = np.linspace(0, 2 * math.pi, 200)
        r = 1.0 / ms_limit
        ax.plot(
            -1 + r * np.cos(theta),
            r * np.sin(theta),
            color=LIMIT_COLOUR,
            linestyle="--",
            linewidth=1.0,
            label=f"Ms = {ms_limit:g} circle",
        )
    ax.set_xlim(-3.0, 1.5)
    ax.set_ylim(-2.5, 2.0)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("Re L(jω)")
    ax.set_ylabel("Im L(jω)")
    style_ticks(ax)
    _legend(ax, loc="lower right")
    return to_svg(fig, title)


@dataclass(frozen=True)
class SensitivityCurves:
    """A design's |S| and |T| of one loop (loop at a time) on ``omega``."""

    trace: Trace
    omega: np.ndarray
    S: np.ndarray
    T: np.ndarray


def plot_sensitivities(
    title: str,
    curves: Sequence[SensitivityCurves],
    ms: float | None,
    mt: float | None,
    sigma_max: tuple[np.ndarray, np.ndarray] | None = None,
) -> str:
    """|S| and |T| of one loop against the Ms and Mt limits (and the MIMO σ_max(S_O) if given)."""
    fig, axes = figure(1, 2, width=9.0, height=3.0, sharex=True)
    fig.suptitle(title, fontsize=10)
    for ax, which, limit, name in ((axes[0, 0], "S", ms, "Ms"), (axes[0, 1], "T", mt, "Mt")):
        for c in curves:
            values = np.abs(c.S if which == "S" else c.T)
            keep = int(np.nanargmax(values)) if np.isfinite(values).any() else None
            w, v = _thin(np.asarray(c.omega), values, keep=keep)
            with np.errstate(divide="ignore"):
                ax.plot(w, 20 * np.log10(v), label=c.trace.label if c.trace.optimum else None, **c.trace.style)
        if which == "S" and sigma_max is not None:
            w, v = _thin(*sigma_max)
            ax.plot(w, 20 * np.log10(v), color="#333333", linestyle="-.", linewidth=1.0, label="σmax(S_O), optimum")
        if limit is not None:
            ax.axhline(
                20 * math.log10(limit),
                color=LIMIT_COLOUR,
                linestyle="--",
                linewidth=1.0,
                label=f"{name} limit {limit:g}",
            )
        _log_x(ax)
        ax.set_ylabel(f"|{which}| [dB]", fontsize=8)
        ax.set_xlabel("frequency ω [rad/s]")
        ax.set_ylim(-40.0, 15.0)
        style_ticks(ax, labelsize=7, grid="both")
        _legend(ax, loc="lower right" if which == "S" else "lower left")
    return to_svg(fig, title)


# ---------------------------------------------------------------------- poles
def plot_poles(
    title: str,
    poles: Sequence[tuple[Trace, np.ndarray]],
    *,
    discrete: bool,
    locus: tuple[np.ndarray, np.ndarray] | None = None,
) -> str:
    """Closed-loop poles (z-plane with the unit circle when ``discrete``), and optionally a root locus.

    ``locus`` is ``(gain factors, poles)`` with poles shaped (factors, n):
    the optimum's closed-loop poles with its whole controller scaled by each factor.
    """
    fig, axes = figure(1, 1, width=5.2, height=4.8 + _LEGEND_ROOM + 0.4)
    ax = axes[0, 0]
    ax.set_title(title, fontsize=10)
    if locus is not None:
        _, branch = locus
        flat = branch.ravel()
        ax.plot(
            flat.real,
            flat.imag,
            linestyle="none",
            marker=".",
            markersize=1.5,
            color="#9ecae1",
            label="root locus (controller × k)",
            zorder=1,
        )
    markers = "xo^sdv<>p*"
    for k, (trace, z) in enumerate(poles):
        z = np.asarray(z)
        ax.plot(
            z.real,
            z.imag,
            linestyle="none",
            marker="x" if trace.optimum else markers[(k % 9) + 1],
            markersize=7 if trace.optimum else 4,
            color=trace.colour,
            alpha=1.0 if trace.optimum else 0.6,
            markerfacecolor="none",
            label=trace.label,
            zorder=3 if trace.optimum else 2,
        )
    if discrete:
        theta = np.linspace(0, 2 * math.pi, 400)
        ax.plot(np.cos(theta), np.sin(theta), color="#444444", linewidth=0.9, label="unit circle")
        ax.set_xlabel("Re z")
        ax.set_ylabel("Im z")
        ax.set_xlim(-1.15, 1.15)
        ax.set_ylim(-1.15, 1.15)
        ax.set_aspect("equal", adjustable="box")
    else:
        ax.axvline(0.0, color="#444444", linewidth=0.9)
        ax.set_xlabel("Re s [1/s]")
        ax.set_ylabel("Im s [rad/s]")
    style_ticks(ax)
    _figure_legend(fig, [ax], height=4.8 + 0.4, ncol=3)
    return to_svg(fig, title)


# ---------------------------------------------------------------------- plant and solver
def plot_plant_bode(title: str, omega: np.ndarray, G: np.ndarray, outputs: Sequence[str], inputs: Sequence[str]) -> str:
    """The ``p x m`` grid of |G_ij(jω)| in dB (row: output, column: input)."""
    p, m = G.shape[0], G.shape[1]
    fig, axes = figure(p, m, width=min(3.2 * m, 10.0), height=1.9 * p + 0.6, sharex=True)
    fig.suptitle(title, fontsize=10)
    w = np.asarray(omega)
    for i in range(p):
        for j in range(m):
            ax = axes[i, j]
            mag = np.abs(G[i, j])
            if not np.any(mag > 0):
                ax.text(0.5, 0.5, "G = 0 (no coupling)", transform=ax.transAxes, ha="center", va="center", fontsize=8)
            with np.errstate(divide="ignore"):
                ax.plot(w, 20 * np.log10(np.where(mag > 0, mag, np.nan)), color=OPTIMUM_COLOUR, linewidth=1.2)
            _log_x(ax)
            ax.set_title(f"{outputs[i]} ← {inputs[j]}", fontsize=8)
            style_ticks(ax, labelsize=6, grid="both")
            if j == 0:
                ax.set_ylabel("|G| [dB]", fontsize=7)
            if i == p - 1:
                ax.set_xlabel("ω [rad/s]", fontsize=7)
    return to_svg(fig, title)


def plot_convergence(title: str, history: Sequence[tuple[int, float, float]]) -> str:
    """Objective and infeasibility per solver iteration (log scales where positive)."""
    fig, axes = figure(1, 2, width=9.0, height=2.8)
    fig.suptitle(title, fontsize=10)
    it = np.array([h[0] for h in history], dtype=float)
    obj = np.array([h[1] for h in history], dtype=float)
    inf = np.array([h[2] for h in history], dtype=float)
    axes[0, 0].plot(it, obj, color=OPTIMUM_COLOUR, marker=".", markersize=3, linewidth=1.2, label="objective")
    if obj.size and np.all(obj[np.isfinite(obj)] > 0):
        axes[0, 0].set_yscale("log")
    axes[0, 0].set_ylabel("objective", fontsize=8)
    positive = np.where(inf > 0, inf, np.nan)
    axes[0, 1].semilogy(
        it, positive, color=LIMIT_COLOUR, marker=".", markersize=3, linewidth=1.2, label="constraint violation"
    )
    axes[0, 1].set_ylabel("infeasibility", fontsize=8)
    for ax in axes.ravel():
        ax.set_xlabel("iteration")
        style_ticks(ax, labelsize=7, grid="both")
        _legend(ax)
    return to_svg(fig, title)
