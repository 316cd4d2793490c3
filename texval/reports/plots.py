"""Plots of a sweep for the HTML report, rendered to PNG bytes.

Matplotlib is imported lazily inside each function and used through
:class:`matplotlib.figure.Figure` with the Agg canvas, so no global pyplot
state or backend switch is involved. Every ``*_png`` function returns the
PNG encoding (bytes) of one figure, 7.2 x 3.5 inches at 100 dpi, with the
legend in a column right of the axes; ``*_figure`` returns the figure.

The inputs are plain Python structures (see :mod:`texval.reports.html`):

- a *series* is ``(label, colour, xs, ys)`` or similar, documented per function;
- missing values are ``None`` or NaN and are left out of curves.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence

#: Figure size (inches) and resolution of every report plot. The legend
#: sits in a column right of the axes (LEGEND_WIDTH of the figure), outside
#: the data.
FIGSIZE = (7.2, 3.5)
DPI = 100
LEGEND_WIDTH = 0.22

#: The least room (pixels) left of the y axis's label, from the figure's edge (:func:`fit_left_margin`).
EDGE_PX = 3.0
#: The least gap (pixels) between two neighbouring tick labels of an axis (:func:`thin_tick_labels`).
TICK_LABEL_GAP_PX = 2.0
#: The minor ticks of a decimal log axis that keep their labels when all of them would overlap.
MINOR_LABEL_MANTISSAS = (2, 5)

#: Rates (acne, leak) are shown on a symmetric-log axis, linear below this.
RATE_LINTHRESH = 1e-4



def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def pareto_front(times: Sequence[float], errors: Sequence[float]) -> list[int]:
    """Indices of the points on the Pareto front of (time, error), both minimised.

    A point is on the front when no other point has a time <= and an error <=
    with at least one of them strictly smaller. Of several identical points
    only the first (lowest index) is kept. Points with a missing (None) or
    non-finite time or error are ignored.

    Parameters
    ----------
    times, errors : sequences of float, same length

    Returns
    -------
    list of int
        Indices into the inputs, ordered by increasing time (and so by
        strictly decreasing error): the front as a connected line from its
        fastest point to its most accurate one.
    """
    if len(times) != len(errors):
        raise ValueError(f"pareto_front: {len(times)} times but {len(errors)} errors")
    pts = [
        (float(t), float(e), i)
        for i, (t, e) in enumerate(zip(times, errors))
        if _finite(t) and _finite(e)
    ]
    pts.sort()
    front: list[int] = []
    best_err = math.inf
    for t, e, i in pts:
        if e < best_err:
            front.append(i)
            best_err = e
    return front


def _new_figure(title: str, xlabel: str, ylabel: str):
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE, dpi=DPI)
    # fixed margins: constrained layout would double the drawing time
    fig.subplots_adjust(left=0.1, right=0.985 - LEGEND_WIDTH, bottom=0.135, top=0.915)
    ax = fig.add_subplot()
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel, fontsize=9)
    ax.set_ylabel(ylabel, fontsize=9)
    ax.tick_params(which="both", labelsize=8)  # minor labels too (a log axis of about a decade labels them)
    ax.grid(True, which="major", alpha=0.3)
    return fig, ax


def legend_outside(ax, handles=None) -> None:
    """The legend in the column right of the axes (never over the data)."""
    kw = {"handles": handles} if handles is not None else {}
    ax.legend(**kw, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, framealpha=0.9)


def fit_left_margin(fig) -> None:
    """Widen the figure's fixed left margin just enough that the y axis's label and tick labels lie inside it.

    The margin of :func:`_new_figure` suits plain tick labels; a log axis spanning less than a decade labels its
    minor ticks (``5×10⁻²``), which pushed the axis label off the figure's left edge. Only the first axes are
    measured (a plot of this module has one). Idempotent: once everything fits, nothing moves, so
    :func:`point_positions` and the PNG see the same layout whichever is called first.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not fig.axes:
        return
    box = fig.axes[0].yaxis.get_tightbbox(FigureCanvasAgg(fig).get_renderer())
    if box is None or box.x0 >= EDGE_PX:
        return
    sp = fig.subplotpars
    fig.subplots_adjust(left=sp.left + (EDGE_PX - box.x0) / (fig.get_figwidth() * fig.dpi))


def drawn_tick_label_boxes(axis, renderer) -> list:
    """The window extents of ``axis``'s tick labels that are drawn: major and minor, inside the view, not empty."""
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-9 * max(abs(lo), abs(hi), 1e-300)
    boxes = []
    for locs, ticks in ((axis.get_majorticklocs(), axis.get_major_ticks), (axis.get_minorticklocs(), axis.get_minor_ticks)):
        for loc, tick in zip(locs, ticks(len(locs))):
            label = tick.label1
            if lo - tol <= loc <= hi + tol and label.get_visible() and label.get_text():
                boxes.append(label.get_window_extent(renderer))
    return boxes


def thin_tick_labels(fig) -> None:
    """Label fewer minor ticks of an axis where two of its drawn tick labels would overlap.

    A log axis spanning about a decade labels its minor ticks too (``3×10⁻²``, ``4×10⁻²``), and neighbours of
    those wide labels ran into each other. Such an axis keeps the labels of the minor ticks at 2 and 5 times a
    power of ten, in matplotlib's notation, and none if those still overlap (any other axis goes straight to
    none); the major labels and every tick mark stay. Idempotent, like :func:`fit_left_margin`, which runs after
    it.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.ticker import NullFormatter

    renderer = FigureCanvasAgg(fig).get_renderer()

    def overlapping(axis, lo, hi) -> bool:
        axis.get_tightbbox(renderer)  # lays out the axis's ticks and labels as the PNG will draw them
        boxes = sorted(drawn_tick_label_boxes(axis, renderer), key=lambda b: getattr(b, lo))
        return any(getattr(a, hi) + TICK_LABEL_GAP_PX > getattr(b, lo) for a, b in zip(boxes, boxes[1:]))

    for ax in fig.axes:
        for axis, lo, hi in ((ax.xaxis, "x0", "x1"), (ax.yaxis, "y0", "y1")):
            decimal_log = axis.get_scale() == "log" and getattr(axis.get_transform(), "base", None) == 10
            steps = ([_mantissa_formatter(MINOR_LABEL_MANTISSAS)] if decimal_log else []) + [NullFormatter()]
            for formatter in steps:
                if isinstance(axis.get_minor_formatter(), NullFormatter) or not overlapping(axis, lo, hi):
                    break
                axis.set_minor_formatter(formatter)


def _mantissa_formatter(mantissas):
    """Labels ``m×10ᵉ`` (matplotlib's mathtext, as its log formatter writes them) of the ticks whose mantissa m is
    one of ``mantissas``; the others get none."""
    from matplotlib.ticker import FuncFormatter

    def label(x, pos=None):
        if not (math.isfinite(x) and x > 0):
            return ""
        e = math.floor(math.log10(x) + 1e-9)
        m = x / 10.0**e
        hit = [k for k in mantissas if abs(m - k) < 1e-6 * k]
        return f"$\\mathdefault{{{hit[0]:g}\\times10^{{{e}}}}}$" if hit else ""

    return FuncFormatter(label)


def _png(fig) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    thin_tick_labels(fig)
    fit_left_margin(fig)
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    return buf.getvalue()


def figure_png(fig) -> bytes:
    """PNG of a figure of this module (the ``*_figure`` functions)."""
    return _png(fig)


def point_positions(fig, xs: Sequence[float], ys: Sequence[float]) -> list[tuple[float, float] | None]:
    """Where the data points (x, y) of the figure's first axes lie in its PNG, as fractions of its width and height
    from the top left (None for a point outside the axes or not finite): the sweep page's plots are clickable.

    The figures have fixed margins (no tight bounding box; :func:`fit_left_margin` widens the left one where a
    label needs it, before the positions are read), so the PNG is the figure at :data:`DPI`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    thin_tick_labels(fig)
    fit_left_margin(fig)
    FigureCanvasAgg(fig)
    ax = fig.axes[0]
    ax.get_xlim(), ax.get_ylim()  # brings a pending autoscale up to date before the transform is read
    w, h = fig.get_size_inches() * fig.dpi
    box = ax.get_window_extent()
    out = []
    for x, y in zip(xs, ys):
        if not (_finite(x) and _finite(y)):
            out.append(None)
            continue
        px, py = ax.transData.transform((x, y))
        inside = box.x0 - 1 <= px <= box.x1 + 1 and box.y0 - 1 <= py <= box.y1 + 1
        out.append((float(px / w), float(1 - py / h)) if inside and math.isfinite(px) and math.isfinite(py) else None)
    return out


def _auto_scale(ax, axis: str, values: Sequence[float], linthresh: float) -> None:
    """Log scale when values span more than a factor 20, symlog when some are 0."""
    vals = [v for v in values if _finite(v)]
    setter = ax.set_xscale if axis == "x" else ax.set_yscale
    if not vals:
        return
    if min(vals) < 0:
        return
    pos = [v for v in vals if v > 0]
    if len(pos) == len(vals) and max(pos) / min(pos) > 20:
        setter("log")
    elif pos and len(pos) < len(vals) and max(pos) > 20 * linthresh:
        setter("symlog", linthresh=linthresh)


def rate_vs_bias_png(*args, **kwargs) -> bytes:
    """PNG of :func:`rate_vs_bias_figure` (same arguments)."""
    return _png(rate_vs_bias_figure(*args, **kwargs))


def rate_vs_bias_figure(
    title: str,
    ylabel: str,
    curves: Sequence[dict],
    fixed: Sequence[dict] = (),
    markers: Sequence[dict] = (),
    threshold: float | None = None,
    xrange: tuple[float, float] | None = None,
):
    """A rate (acne or leak share) against constant bias, log x (symlog when bias 0 is swept), symlog y.

    A log axis cannot show bias 0, the value of a plain shadow map without
    bias; when the curves hold it the x axis is symmetric-log with its linear
    range up to the smallest positive bias, so 0 sits at the left edge,
    labelled ``0``.

    Parameters
    ----------
    title, ylabel : str
    curves : list of dict
        ``{"label", "color", "bias": [...], "rate": [...], "marker": str}``;
        one curve per resolution (and setting of the further axes).
    fixed : list of dict
        ``{"label", "color", "rate"}``: rows whose bias is not a number
        (pyrender's fixed bias), drawn as dotted horizontal lines.
    markers : list of dict
        ``{"color", "critical": float|None, "predicted": float|None}``:
        vertical lines at the measured (solid) and predicted (dashed)
        critical bias.
    threshold : float, optional
        Draws a grey horizontal line at this rate (the acne threshold).
    xrange : (float, float), optional
        Bias range to show when there are no curves (fixed-bias rows only).
    """
    fig, ax = _new_figure(title, "constant bias (m, light-space depth)", ylabel)
    has_zero = any(_finite(b) and b == 0 for c in curves for b in c["bias"])
    positive = [b for c in curves for b in c["bias"] if _finite(b) and b > 0]
    # bias 0 alone (no positive bias swept): symlog all the same, linear up to the range's low end
    zero_thresh = min(positive) if positive else float((xrange or (1e-5, 1e-1))[0])
    if has_zero:
        ax.set_xscale("symlog", linthresh=zero_thresh, linscale=0.4)
    else:
        ax.set_xscale("log")
    ax.set_yscale("symlog", linthresh=RATE_LINTHRESH)
    handles = _rate_curves(ax, curves, has_zero)
    lo, hi = _bias_xlim(ax, curves, markers, xrange, has_zero, zero_thresh)
    for f in fixed:
        if not _finite(f["rate"]):
            continue
        h = ax.axhline(f["rate"], color=f["color"], linestyle=":", linewidth=1.5, label=f["label"])
        ax.plot([math.sqrt(lo * hi)], [f["rate"]], color=f["color"], marker="D", markersize=5)
        handles.append(h)
    handles += _critical_lines(ax, markers, threshold)
    ax.set_ylim(0, 1.0)
    if handles:
        legend_outside(ax, handles)
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center")
    return fig


def _rate_curves(ax, curves, has_zero: bool) -> list:
    """The rate curves (bias 0 kept only on a symlog axis); their legend handles."""
    handles = []
    for c in curves:
        pts = sorted((b, r) for b, r in zip(c["bias"], c["rate"]) if _finite(b) and (b > 0 or has_zero) and b >= 0 and _finite(r))
        if not pts:
            continue
        (h,) = ax.plot([p[0] for p in pts], [p[1] for p in pts], color=c["color"], marker=c.get("marker", "."),
                       markersize=3, linewidth=1.3, label=c["label"])
        handles.append(h)
    return handles


def _bias_xlim(ax, curves, markers, xrange, has_zero: bool, zero_thresh: float) -> tuple[float, float]:
    """Set the bias axis's limits over the curves and the marker lines; the positive range (lo, hi) drawn."""
    xs = [b for c in curves for b in c["bias"] if _finite(b) and b > 0]
    if not xs:
        xs = list(xrange or (1e-5, 1e-1))
    xs += [m[k] for m in markers for k in ("critical", "predicted") if _finite(m.get(k)) and m[k] > 0]
    lo, hi = min(xs), max(xs)
    if lo == hi:
        lo, hi = lo / 2, hi * 2
    if has_zero:
        ax.set_xlim(-0.15 * lo, hi * 1.3)
        lo = zero_thresh
    else:
        ax.set_xlim(lo / 1.3, hi * 1.3)
    return lo, hi


def _critical_lines(ax, markers, threshold) -> list:
    """Vertical lines at the measured (solid) and predicted (dashed) critical biases, the threshold line; legend handles."""
    from matplotlib.lines import Line2D

    handles = []
    any_crit = any_pred = False
    for m in markers:
        if _finite(m.get("critical")) and m["critical"] > 0:
            ax.axvline(m["critical"], color=m["color"], linestyle="-", linewidth=1.0, alpha=0.8)
            any_crit = True
        if _finite(m.get("predicted")) and m["predicted"] > 0:
            ax.axvline(m["predicted"], color=m["color"], linestyle="--", linewidth=1.0, alpha=0.8)
            any_pred = True
    if threshold is not None:
        handles.append(ax.axhline(threshold, color="0.5", linestyle="-.", linewidth=0.8, label=f"acne {threshold:g}"))
    if any_crit:
        handles.append(Line2D([], [], color="k", linestyle="-", linewidth=1.0, label="critical, measured"))
    if any_pred:
        handles.append(Line2D([], [], color="k", linestyle="--", linewidth=1.0, label="critical, predicted"))
    return handles


def boundary_vs_resolution_png(title: str, series: Sequence[dict]) -> bytes:
    """PNG of :func:`boundary_vs_resolution_figure`."""
    return _png(boundary_vs_resolution_figure(title, series))


def boundary_vs_resolution_figure(title: str, series: Sequence[dict]):
    """Boundary error (px) against shadow-map resolution, log2 x axis.

    Parameters
    ----------
    series : list of dict
        ``{"label", "color", "marker", "linestyle", "markersize", "resolution": [...], "error": [...]}``;
        ``marker``, ``linestyle`` and ``markersize`` are optional.
    """
    from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter

    fig, ax = _new_figure(title, "shadow-map resolution (texels, log2)", "boundary error (px)")
    ax.set_xscale("log", base=2)
    allres: set[float] = set()
    drawn = False
    for s in series:
        pts = sorted((r, e) for r, e in zip(s["resolution"], s["error"]) if _finite(r) and r > 0 and _finite(e))
        if not pts:
            continue
        allres.update(p[0] for p in pts)
        ax.plot(
            [p[0] for p in pts],
            [p[1] for p in pts],
            color=s.get("color"),
            marker=s.get("marker", "o"),
            linestyle=s.get("linestyle", "-"),
            markersize=s.get("markersize", 5),
            linewidth=1.3,
            label=s["label"],
        )
        drawn = True
    if allres:
        ticks = sorted(allres)
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_minor_locator(NullLocator())
        fmt = ScalarFormatter()
        fmt.set_scientific(False)
        ax.xaxis.set_major_formatter(fmt)
        if len(ticks) == 1:
            ax.set_xlim(ticks[0] / 2, ticks[0] * 2)
        else:
            ax.set_xlim(ticks[0] / 1.3, ticks[-1] * 1.3)
    ax.set_ylim(bottom=0)
    if drawn:
        legend_outside(ax)
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center")
    return fig


def speed_vs_error_png(*args, **kwargs) -> bytes:
    """PNG of :func:`speed_vs_error_figure` (same arguments)."""
    return _png(speed_vs_error_figure(*args, **kwargs))


def speed_vs_error_figure(
    title: str,
    xlabel: str,
    groups: Sequence[dict],
    front: Sequence[tuple[float, float]],
    linthresh: float = RATE_LINTHRESH,
):
    """Raster time against an error, one point per setting, Pareto front marked.

    Parameters
    ----------
    title, xlabel : str
    groups : list of dict
        ``{"label", "color", "error": [...], "ms": [...]}``: points, coloured
        by group (resolution).
    front : list of (error, ms)
        The Pareto front in order (from :func:`pareto_front`), drawn as a
        connected black line with highlighted points.
    linthresh : float
        Linear range of the symlog x axis when some errors are 0.
    """
    fig, ax = _new_figure(title, xlabel, "raster time (ms)")
    errs: list[float] = []
    drawn = False
    for g in groups:
        pts = [(e, t) for e, t in zip(g["error"], g["ms"]) if _finite(e) and _finite(t)]
        if not pts:
            continue
        errs += [p[0] for p in pts]
        ax.scatter(
            [p[0] for p in pts], [p[1] for p in pts], s=12, color=g["color"], alpha=0.6, label=g["label"], zorder=2
        )
        drawn = True
    if front:
        ax.plot(
            [p[0] for p in front],
            [p[1] for p in front],
            color="k",
            linewidth=1.4,
            marker="o",
            markersize=7,
            markerfacecolor="none",
            markeredgewidth=1.4,
            label="Pareto front",
            zorder=3,
        )
    _auto_scale(ax, "x", errs, linthresh)
    if drawn:
        legend_outside(ax)
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center")
    return fig


def line_png(title, xlabel, ylabel, series, *, logx=False, logy=False) -> bytes:
    """PNG of :func:`line_figure` (same arguments)."""
    return _png(line_figure(title, xlabel, ylabel, series, logx=logx, logy=logy))


def unit_points(fig, points) -> str:
    """The clickable points of a sweep plot as its ``data-points`` JSON: ``points`` is ``[(x, y, units, text), ...]``
    in data coordinates (``units``: the keys of the sweep units the point opens, space-separated); points outside
    the axes or not finite are left out (:func:`point_positions`)."""
    import json

    where = point_positions(fig, [p[0] for p in points], [p[1] for p in points])
    return json.dumps([{"x": round(w[0], 5), "y": round(w[1], 5), "units": units, "text": text}
                       for (_, _, units, text), w in zip(points, where) if w is not None], separators=(",", ":"))


def line_figure(title, xlabel, ylabel, series, *, logx=False, logy=False):
    """Curves ``series`` = [(label, xs, ys, colour)], markers and dashes differing per curve."""

    fig, ax = _new_figure(title, xlabel, ylabel)
    # markers and dashes differ per series, so that a curve under another one (equal values) still shows
    styles = [("o", "-", 6), ("s", "--", 5), ("^", ":", 5), ("D", "-.", 4)]
    for n, (label, xs, ys, colour) in enumerate(series):
        pts = sorted((x, y) for x, y in zip(xs, ys) if x is not None and y is not None)
        if pts:
            mk, ls, ms = styles[n % len(styles)]
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=mk, linestyle=ls, markersize=ms, label=label,
                    color=colour, markerfacecolor="none" if n % 2 else colour)
    if logx:
        ax.set_xscale("log", base=2)
    if logy:
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    if series:
        legend_outside(ax)
    return fig
