"""What every report figure shares: the canvas, the style, colours, units and robust axis limits.

matplotlib is imported inside the functions, never at module import, so that
``pincal --help`` stays instant. Figures are drawn on
``matplotlib.figure.Figure`` objects with the Agg canvas, without pyplot: no
window opens, no global backend is switched, nothing leaks between calls.
"""

from __future__ import annotations

import io

import numpy as np

from pincal.records import dataclass

#: Resolution of the figures [dots per inch].
DPI = 100
#: Figure colours: nominal model (before) and calibrated model (after), outliers; per-axis x, y, z.
BEFORE, AFTER, OUTLIER = "#d95f02", "#1f77b4", "#d62728"
AXIS_COLOURS = ("#e41a1c", "#4daf4a", "#377eb8")
FLOOR = 1e-12  # norms are clipped to this on log axes (an exact zero has no logarithm)
#: Axis limits reach at most this many robust sigmas from the median; points beyond are drawn at the edge.
ROBUST_WIDTH = 6.0
#: Display units are chosen from this quantile of the values' magnitudes.
UNIT_QUANTILE = 0.9

RC = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8,
    "legend.framealpha": 0.9,
    "svg.hashsalt": "pincal",
}


def new_figure(width: float, height: float):
    """A pyplot-free figure on an Agg canvas, laid out by the constrained layout engine."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def png(figure) -> bytes:
    """PNG bytes of ``figure``, without the "Software" stamp (it names matplotlib's version)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    return buffer.getvalue()


@dataclass(frozen=True)
class LengthUnit:
    """A display unit for lengths: its name and how many of it make a metre."""

    name: str
    per_metre: float


def length_unit(metres: np.ndarray) -> LengthUnit:
    """µm for errors of up to 0.1 mm (robustly), else mm."""
    values = np.abs(np.asarray(metres, float))
    values = values[np.isfinite(values)]
    typical = float(np.quantile(values, UNIT_QUANTILE)) if values.size else 0.0
    return LengthUnit("µm", 1e6) if typical < 1e-4 else LengthUnit("mm", 1e3)


def robust_limits(values: np.ndarray, include_zero: bool = True) -> tuple[float, float]:
    """Axis limits holding the bulk of ``values``: at most :data:`ROBUST_WIDTH` robust sigmas from the median.

    The robust sigma is 1.4826 times the median absolute deviation (the
    standard deviation for Gaussian values), so a few outliers cannot
    flatten the rest; they are drawn at the edge by :func:`plot_clipped`
    and counted. Without outliers the limits are the data's range, padded.
    """
    finite = np.asarray(values, float)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return -1.0, 1.0
    centre = float(np.median(finite))
    sigma = 1.4826 * float(np.median(np.abs(finite - centre))) or float(np.std(finite)) or 1e-12
    low = max(float(finite.min()), centre - ROBUST_WIDTH * sigma)
    high = min(float(finite.max()), centre + ROBUST_WIDTH * sigma)
    if include_zero:
        low, high = min(low, 0.0), max(high, 0.0)
    pad = 0.08 * ((high - low) or max(abs(high), 1e-12))
    return low - pad, high + pad


def plot_clipped(ax, x: np.ndarray, values: np.ndarray, limits: tuple[float, float], colour: str,
                 label: str | None = None, size: float = 4.0) -> int:
    """Points inside ``limits`` as dots, those beyond as triangles on the edge (up above, down below); their count."""
    x, values = np.asarray(x, float), np.asarray(values, float)
    above, below = values > limits[1], values < limits[0]
    inside = ~(above | below)
    ax.plot(x[inside], values[inside], ".", ms=size, color=colour, label=label)
    for mask, edge, marker in ((above, limits[1], "^"), (below, limits[0], "v")):
        if mask.any():  # (an empty unclipped line has no extent, and collapses the constrained layout)
            ax.plot(x[mask], np.full(mask.sum(), edge), marker, ms=size + 2, color=colour, clip_on=False)
    return int(above.sum() + below.sum())


def plain_log_ticks(axis) -> None:
    """Tick labels of a log axis as plain numbers (0.5, 2, 30), not powers of ten with factors.

    Minor ticks are labelled only where there is room: all of them within
    one decade, 2 and 5 up to four decades, none beyond (stacked labels
    otherwise hide each other).
    """
    from matplotlib.ticker import FuncFormatter

    def plain(value: float, _position) -> str:
        return f"{value:g}"

    def minor(value: float, _position) -> str:
        low, high = sorted(axis.get_view_interval())
        if not (value > 0 and low > 0):
            return ""
        decades = np.log10(high / low)
        mantissa = round(value / 10.0 ** np.floor(np.log10(value) + 1e-9))
        if decades <= 1.0 or (decades <= 4.0 and mantissa in (2, 5)):
            return f"{value:g}"
        return ""

    axis.set_major_formatter(FuncFormatter(plain))
    axis.set_minor_formatter(FuncFormatter(minor))


def beyond_note(count: int) -> str:
    """The legend text for points drawn at the axis edge."""
    return f"{count} beyond the axis (drawn at its edge)"
