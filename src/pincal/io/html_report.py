"""The calibration report as one self-contained HTML page, with figures.

The page needs nothing from the network: the CSS is inline and the figures
are embedded as base64 PNG. It is deterministic (same result, same bytes):
no dates, matplotlib's default style whatever the user's ``matplotlibrc``,
and PNG files without a ``Software`` stamp.

matplotlib is imported inside the functions, never at module import, so
that ``pincal --help`` stays instant. The figures are drawn on
``matplotlib.figure.Figure`` objects with the Agg canvas, without pyplot:
no window opens, no global backend is switched, and nothing leaks between
calls.

Usage::

    from pincal.io.html_report import html_report, save_figures
    report = report_dict(result, inputs, validation)
    page = html_report(result, report, validation)  # str: write it as UTF-8
    save_figures(result, report, validation, "figures/")  # the same figures as PNG files
"""

from __future__ import annotations

import base64
import html
import io
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Resolution of the figures [dots per inch].
DPI = 100
#: Above this many identifiable parameters the correlation image has no labels.
MAX_LABELLED_PARAMETERS = 40
#: Figure colours: nominal model (before) and calibrated model (after).
BEFORE, AFTER, OUTLIER = "#d95f02", "#1f77b4", "#d62728"
_FLOOR = 1e-12  # [m] norms are clipped to this on log axes (an exact zero has no logarithm)


@dataclass(frozen=True)
class RenderedFigure:
    """One rendered figure: file stem, caption and PNG bytes."""

    name: str
    caption: str
    png: bytes
    wide: bool = False


# ----------------------------------------------------------------------------- public API


def html_report(result, report: dict, validation=None, title: str | None = None) -> str:
    """One self-contained HTML page (no network fetches: figures embedded as base64 PNG, CSS inline).

    Args:
        result: The :class:`pincal.result.CalibrationResult`.
        report: :func:`pincal.io.report.report_dict` of that result.
        validation: The :class:`pincal.validation.Validation`, if cross-validation ran.
        title: Page title (default: "pincal calibration: ROBOT").
    """
    title = title or f"pincal calibration: {report['robot']}"
    sections = [
        _header(result, report, title),
        _warnings(report),
        _section("summary", "Summary", _summary_tables(result, report, validation)),
        _section("figures", "Figures", _figures_html(render_figures(result, report, validation))),
        _section("parameters", "Parameters", _parameter_table(result)),
        _section("identifiability", "Identifiability and uncertainty", _identifiability(result, report)),
        _section("settings", "Settings of the run", _settings(report)),
    ]
    body = "\n".join(s for s in sections if s)
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{_e(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n<main>\n{body}\n</main>\n</body>\n</html>\n"
    )


def save_figures(result, report: dict, validation, directory: str | os.PathLike) -> list[Path]:
    """Write the report's figures as PNG files into ``directory`` (created if needed); return their paths."""
    from pincal.errors import OutputError
    from pincal.io.files import write_atomically

    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{directory}: cannot create the figure folder: {exc.strerror or exc}") from None
    paths = []
    for figure in render_figures(result, report, validation):
        path = directory / f"{figure.name}.png"
        write_atomically(path, figure.png)
        paths.append(path)
    return paths


def render_figures(result, report: dict, validation=None) -> list[RenderedFigure]:
    """The report's figures, in page order, as PNG bytes."""
    import matplotlib.style

    drawings: list[tuple[str, bool, Callable]] = [  # (name, full width, draw)
        ("01_residuals_per_row", True, lambda: _fig_residuals(result)),
        ("02_error_distribution", False, lambda: _fig_distribution(result, validation)),
        ("03_axis_residuals", False, lambda: _fig_axes(result)),
        ("04_convergence", False, lambda: _fig_convergence(result)),
        ("05_singular_values", False, lambda: _fig_singular_values(result, report)),
        ("06_correlations", True, lambda: _fig_correlations(result)),
    ]
    from pincal.io.joint_error_figures import joint_error_drawings

    with matplotlib.style.context("default"), matplotlib.rc_context(_RC):
        figures = [RenderedFigure(name, _CAPTIONS[name], _png(draw()), wide) for name, wide, draw in drawings]
        return figures + [RenderedFigure(name, caption, _png(draw()), wide)
                          for name, wide, draw, caption in joint_error_drawings(result, _new_figure)]


# ----------------------------------------------------------------------------- figures


_CAPTIONS = {
    "01_residuals_per_row": "Position error norm of every measured point, nominal (best base and tool) and "
    "calibrated; outliers circled.",
    "02_error_distribution": "Empirical distribution of the position error norms: training rows, and held-out "
    "rows when cross-validation ran.",
    "03_axis_residuals": "Calibrated residual components (measured - predicted) per row and per axis.",
    "04_convergence": "Cost (half the squared weighted residual) at each iteration of each stage.",
    "05_singular_values": "Singular values of the identification Jacobian (unit-norm columns), identifiable "
    "parameters of the last stage, with the observability indices.",
    "06_correlations": "Correlation matrix of the identifiable parameters' estimates.",
}

_RC = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8,
    "legend.framealpha": 0.9,
    "svg.hashsalt": "pincal",
}


def _new_figure(width: float, height: float):
    """A pyplot-free figure on an Agg canvas, laid out by the constrained layout engine."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=DPI, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def _png(figure) -> bytes:
    """PNG bytes of ``figure``, without the "Software" stamp (it names matplotlib's version)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    return buffer.getvalue()


def _fig_residuals(result):
    """(1) Error norm per row before and after, log scale, outliers marked."""
    rows, outliers = _point_rows(result), _outlier_mask(result)
    before = _norms(result.errors_before)
    after = _norms(result.errors_after)
    figure = _new_figure(10.0, 3.6)
    ax = figure.add_subplot()
    ax.semilogy(rows, np.maximum(before, _FLOOR) * 1e3, "o", ms=3.5, color=BEFORE, label="nominal (best base/tool)")
    ax.semilogy(rows, np.maximum(after, _FLOOR) * 1e3, "s", ms=3.5, color=AFTER, label="calibrated")
    ax.axhline(result.rms_before * 1e3, color=BEFORE, ls=":", lw=1, label=f"RMS nominal {_length(result.rms_before)}")
    if outliers.any():
        inliers = result.rms_after_inliers
        ax.axhline(inliers * 1e3, color=AFTER, ls=":", lw=1, label=f"RMS calibrated, inliers {_length(inliers)}")
        ax.semilogy(rows[outliers], np.maximum(after[outliers], _FLOOR) * 1e3, "o", ms=9, mfc="none", mew=1.5,
                    color=OUTLIER, label=f"outliers ({len(np.unique(rows[outliers]))} rows)")
    else:
        ax.axhline(result.rms_after * 1e3, color=AFTER, ls=":", lw=1, label=f"RMS calibrated {_length(result.rms_after)}")
    ax.set_xlabel("data row")
    ax.set_ylabel("position error norm [mm]")
    ax.set_title("Residual norm per row")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return figure


def _fig_distribution(result, validation):
    """(2) Empirical CDF of the error norms, training and held-out, on a log axis."""
    figure = _new_figure(6.0, 4.0)
    ax = figure.add_subplot()
    series = [("training, nominal", result.errors_before, BEFORE, "-"),
              ("training, calibrated", result.errors_after, AFTER, "-")]
    if validation is not None:
        series += [(f"held-out ({validation.folds}-fold), nominal", validation.errors_nominal, BEFORE, "--"),
                   (f"held-out ({validation.folds}-fold), calibrated", validation.errors_calibrated, AFTER, "--")]
    for label, errors, colour, style in series:
        norms = np.sort(np.maximum(_norms(errors), _FLOOR)) * 1e3
        fraction = np.arange(1, norms.size + 1) / norms.size
        ax.step(norms, fraction, where="post", color=colour, ls=style, lw=1.5, label=label)
    ax.set_xscale("log")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel("position error norm [mm]")
    ax.set_ylabel("fraction of points below")
    ax.set_title("Error distribution")
    ax.legend(loc="lower right")
    return figure


def _fig_axes(result):
    """(3) Calibrated residual components per row (left) and their spread per axis (right)."""
    rows, errors = _point_rows(result), result.errors_after * 1e6
    figure = _new_figure(6.0, 4.0)
    row_axes, box_axes = figure.subplots(1, 2, sharey=True, width_ratios=[3, 1])
    for k, (axis, colour) in enumerate(zip("xyz", ("#e41a1c", "#4daf4a", "#377eb8"))):
        row_axes.plot(rows, errors[:, k], ".", ms=4, color=colour, label=axis)
    row_axes.axhline(0.0, color="k", lw=0.8)
    row_axes.set_xlabel("data row")
    row_axes.set_ylabel("calibrated residual [µm]")
    row_axes.set_title("Per-axis residuals after calibration")
    row_axes.legend(loc="upper right", ncols=3)
    box_axes.boxplot([errors[:, k] for k in range(3)], widths=0.6, flierprops={"marker": ".", "ms": 3})
    box_axes.set_xticks([1, 2, 3], list("xyz"))
    box_axes.set_title("per axis")
    return figure


def _fig_convergence(result):
    """(4) Cost per iteration of each stage, one after the other, log scale."""
    from matplotlib.ticker import MaxNLocator

    figure = _new_figure(6.0, 4.0)
    ax = figure.add_subplot()
    start = 0
    for k, stage in enumerate(result.stages):
        costs = np.maximum(np.asarray(stage.solver.costs), 1e-300)
        steps = np.arange(start, start + costs.size)
        mark = "" if stage.solver.converged else " (NOT converged)"
        ax.semilogy(steps, costs, "o-", ms=4, color=f"C{k}", label=f"{stage.name}{mark}")
        start += costs.size - 1
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("iteration (stages in sequence)")
    ax.set_ylabel("cost")
    ax.set_title("Convergence")
    ax.legend(loc="best")
    return figure


def _fig_singular_values(result, report):
    """(5) Singular values of the scaled Jacobian, log scale, with O1-O5 beside."""
    s = result.identifiability.singular_values
    figure = _new_figure(6.0, 4.0)
    plot_area, text_area = figure.subplots(1, 2, width_ratios=[2.2, 1])
    if s.size:
        plot_area.semilogy(np.arange(1, s.size + 1), s, "o-", ms=4, color=AFTER)
    plot_area.set_xlabel("index (largest first)")
    plot_area.set_ylabel("singular value")
    plot_area.set_title("Singular values, scaled Jacobian")
    indices = report["uncertainty"]["observability"]
    lines = [f"{name} = {value:.3g}" for name, value in indices.items()]
    lines += ["", f"condition\nnumber = {result.identifiability.condition_number:.4g}",
              f"{result.identifiability.n_identifiable} of {result.param.size}\nidentifiable"]
    text_area.axis("off")
    text_area.text(0.0, 1.0, "\n".join(lines), va="top", ha="left", family="monospace", fontsize=8.5,
                   transform=text_area.transAxes)
    return figure


def _fig_correlations(result):
    """(6) Correlation matrix of the identifiable parameters, with a colour bar."""
    names, correlation = _correlation_matrix(result)
    labelled = len(names) <= MAX_LABELLED_PARAMETERS
    size = 8.0 if labelled else 6.5
    figure = _new_figure(size + 1.0, size)
    ax = figure.add_subplot()
    image = ax.imshow(correlation, cmap="RdBu_r", vmin=-1.0, vmax=1.0, interpolation="nearest")
    ax.grid(False)
    if labelled:
        ticks, fontsize = np.arange(len(names)), min(8.0, max(5.0, 200.0 / max(len(names), 1)))
        ax.set_xticks(ticks, names, rotation=90, fontsize=fontsize)
        ax.set_yticks(ticks, names, fontsize=fontsize)
    else:
        ax.set_xlabel(f"{len(names)} identifiable parameters (names omitted above {MAX_LABELLED_PARAMETERS})")
    ax.set_title("Correlations of the identifiable parameters")
    figure.colorbar(image, ax=ax, shrink=0.8, label="correlation")
    return figure


# ----------------------------------------------------------------------------- data helpers


def _norms(errors: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(errors, float).reshape(-1, 3), axis=1)


def _point_rows(result) -> np.ndarray:
    """Data row of each measured point (with several measurement models, their rows follow one another)."""
    parts, offset = [], 0
    for model in result.problem.measurements:
        parts.append(np.asarray(model.group_rows()) + offset)
        offset += model.n_rows
    return np.concatenate(parts) if parts else np.zeros(0, int)


def _outlier_mask(result) -> np.ndarray:
    """True for each measured point whose row a robust loss named an outlier."""
    masks = []
    outliers = result.outliers or [()] * len(result.problem.measurements)
    for model, rows in zip(result.problem.measurements, outliers):
        masks.append(np.isin(model.group_rows(), np.asarray(rows, int)))
    return np.concatenate(masks) if masks else np.zeros(0, bool)


def _correlation_matrix(result) -> tuple[list[str], np.ndarray]:
    """Names and correlation matrix of the identifiable parameters' estimates."""
    free = result.identifiability.free
    covariance = result.covariance[np.ix_(free, free)]
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    scale = np.where(std > 0, std, 1.0)
    correlation = covariance / np.outer(scale, scale)
    return [n for n, f in zip(result.param.names, free) if f], correlation


# ----------------------------------------------------------------------------- formatting


def _e(value) -> str:
    """HTML-escaped text."""
    return html.escape(str(value), quote=True)


def _length(metres: float | None) -> str:
    """A length in mm, or in µm below 0.1 mm, with four significant digits."""
    if metres is None or not np.isfinite(metres):
        return "—"
    if abs(metres) < 1e-4:
        return f"{metres * 1e6:.4g} µm"
    return f"{metres * 1e3:.4g} mm"


def _angle(radians: float | None) -> str:
    """An orientation error in mrad (and degrees)."""
    if radians is None:
        return "—"
    return f"{radians * 1e3:.4g} mrad ({np.degrees(radians):.3g}°)"


def _fixed(value: float, decimals: int = 6) -> str:
    """``value`` with ``decimals`` decimals, never as "-0.000000"."""
    return f"{round(value, decimals) + 0.0:.{decimals}f}"


def _small(value: float, unit: str, sign: bool = False) -> str:
    """A small quantity (change or std) in mm or mrad."""
    value = round(value * 1e3, 4) + 0.0
    text = f"{value:+.4f}" if sign else f"{value:.4f}"
    return f"{text} {'mm' if unit == 'm' else 'mrad'}"


def _table(header: list[str] | None, rows: list[list[str]], css: list[str] | None = None, cls: str = "") -> str:
    """An HTML table; cells are HTML already (escape before), ``css`` gives a class per row."""
    head = "<thead><tr>" + "".join(f"<th>{h}</th>" for h in header) + "</tr></thead>" if header else ""
    body = []
    for k, row in enumerate(rows):
        attr = f' class="{css[k]}"' if css and css[k] else ""
        body.append(f"<tr{attr}>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>")
    klass = f' class="{cls}"' if cls else ""
    return f"<table{klass}>{head}<tbody>{''.join(body)}</tbody></table>"


def _section(anchor: str, heading: str, content: str) -> str:
    return f'<section id="{anchor}">\n<h2>{_e(heading)}</h2>\n{content}\n</section>'


# ----------------------------------------------------------------------------- page parts


def _header(result, report: dict, title: str) -> str:
    """Title and what was calibrated (no date: the page is deterministic)."""
    parts = []
    if report["markers"]:
        parts.append(f"{report['markers']} marker point{'s' if report['markers'] != 1 else ''}")
    if report["measurement"] in ("pose", "mixed"):
        parts.append("a measured frame (position and orientation)")
    tool = " and ".join(parts)
    if report.get("planes"):
        tool += f"; planes {', '.join(p['name'] for p in report['planes'])}"
    facts = [
        ("robot", report["robot"]),
        ("tool frame", report["tool_frame"]),
        ("chain", f"{len(report['chain'])} joints: {', '.join(report['chain'])}"),
        ("measurement", _measurement_kinds(result)),
        ("tool", tool),
        ("rows", report["rows"]),
        ("pincal", report["pincal_version"]),
    ]
    rows = [[_e(k), _e(v)] for k, v in facts]
    nav = " · ".join(f'<a href="#{a}">{t}</a>' for a, t in _NAV)
    return f"<header>\n<h1>{_e(title)}</h1>\n{_table(None, rows, cls='facts')}\n<nav>{nav}</nav>\n</header>"


_KINDS = {"PositionMeasurements": "marker positions", "PoseMeasurements": "poses", "PlaneContacts": "plane contacts",
          "DistanceMeasurements": "distances"}


def _measurement_kinds(result) -> str:
    """What was measured, model by model: "marker positions (60 rows)", ..."""
    return "; ".join(
        f"{_KINDS.get(type(m).__name__, type(m).__name__)} ({m.n_rows} rows)" for m in result.problem.measurements
    )


_NAV = [("summary", "Summary"), ("figures", "Figures"), ("parameters", "Parameters"),
        ("identifiability", "Identifiability"), ("settings", "Settings")]


def _warnings(report: dict) -> str:
    """Boxes for what a reader must not miss: no convergence, unknown scale, outliers."""
    boxes = []
    if not report["converged"]:
        stages = "; ".join(f"{s['name']}: {s['message']}" for s in report["stages"] if not s["converged"])
        advice = "The parameters below are the last iterate, not a solution; raise the iteration cap or check the data."
        boxes.append(("error", "The fit did not converge.", f"{stages}. {advice}"))
    if not report.get("scale_identifiable", True):
        boxes.append(("warning", "The overall scale is not observable.", report.get("scale_note", "")))
    if report.get("outliers"):
        boxes.append(("warning", f"{len(report['outliers'])} outlier rows.", _outlier_text(report)
                      + ". They count less in the fit (robust loss) and are circled in the first figure."))
    return "\n".join(
        f'<div class="box {kind}"><strong>{_e(head)}</strong> {_e(text)}</div>' for kind, head, text in boxes
    )


def _outlier_text(report: dict, shown: int = 30) -> str:
    outliers = report.get("outliers") or []
    rows = ", ".join(str(o["row"]) for o in outliers[:shown]) + (" …" if len(outliers) > shown else "")
    text = f"rows {rows}"
    if outliers and "line" in outliers[0]:
        lines = ", ".join(str(o["line"]) for o in outliers[:shown]) + (" …" if len(outliers) > shown else "")
        text += f" (file lines {lines})"
    return text


def _summary_tables(result, report: dict, validation) -> str:
    """Error statistics before/after, then the fit's key numbers."""
    return _error_table(result, report, validation) + "\n" + _fit_table(result, report)


def _error_table(result, report: dict, validation) -> str:
    def stats(errors):
        norms = _norms(errors)
        return [float(np.sqrt(np.mean(norms**2))), float(np.mean(norms)), float(np.max(norms))]

    header = ["position error", "nominal (best base and tool)", "calibrated"]
    rows = []
    points = result.errors_after.shape[0]
    for label, b, a in zip(("RMS", "mean", "max"), stats(result.errors_before), stats(result.errors_after)):
        rows.append([f"training {label} ({result.n_rows} rows, {points} points)", _length(b), _length(a)])
    if "rms_after_inliers" in report:
        rows.append(["training RMS without outliers", "—", _length(report["rms_after_inliers"])])
    if validation is not None:
        held = f"({validation.folds}-fold, {validation.errors_calibrated.shape[0]} points)"
        for label, b, a in zip(("RMS", "mean", "max"), stats(validation.errors_nominal),
                               stats(validation.errors_calibrated)):
            rows.append([f"held-out {label} {held}", _length(b), _length(a)])
    if "orientation_rms_after" in report:
        rows.append(["orientation RMS (pose rows)", _angle(report["orientation_rms_before"]),
                     _angle(report["orientation_rms_after"])])
    return _table(header, [[_e(c) for c in r] for r in rows], cls="numbers")


def _fit_table(result, report: dict) -> str:
    accuracy = report["uncertainty"]["predicted_accuracy"]
    converged = "yes" if report["converged"] else '<span class="bad">NO</span>'
    rows = [
        ["iterations", _e(report["iterations"])],
        ["converged", converged],
        ["identifiable parameters", _e(f"{report['identifiable_parameters']} of {result.param.size}")],
        ["condition number (scaled Jacobian)", _e(f"{report['condition_number']:.4g}")],
        ["predicted accuracy over the workspace",
         _e(f"{_length(accuracy['rms'])} RMS, {_length(accuracy['max'])} max "
            f"(1σ, {accuracy['configurations']} random configurations)")],
        ["noise estimate", _e(f"{_length(report['noise_estimate'])} per coordinate "
                              f"({report['noise_scale']:.3g} × the stated noise)")],
        ["overall scale", "observable" if report.get("scale_identifiable", True)
         else '<span class="bad">not observable: nominal scale kept</span>'],
    ]
    if "robust_threshold" in report:
        count = len(report.get("outliers") or [])
        rows.append(["outliers (robust loss)", _e(f"{count}" + (f": {_outlier_text(report)}" if count else ""))])
    return _table(["fit", ""], rows, cls="facts")


def _figures_html(figures: list[RenderedFigure]) -> str:
    items = []
    for figure in figures:
        data = base64.b64encode(figure.png).decode("ascii")
        wide = ' class="wide"' if figure.wide else ""
        items.append(
            f'<figure{wide}><img src="data:image/png;base64,{data}" alt="{_e(figure.name)}">'
            f"<figcaption>{_e(figure.caption)}</figcaption></figure>"
        )
    return '<div class="figures">\n' + "\n".join(items) + "\n</div>"


def _parameter_table(result) -> str:
    """Every parameter: nominal, value, change, std, identifiability (grey when not identifiable)."""
    merges = {u.name: u.merges_with for u in result.identifiability.unidentifiable}
    rows, css = [], []
    for p in result.parameter_table():
        nominal = p["nominal"]
        change = "" if nominal is None else _small(p["value"] - nominal, p["unit"], sign=True)
        if p["identifiable"]:
            status = "yes"
        elif merges.get(p["name"]):
            status = "no: merges with " + ", ".join(merges[p["name"]])
        else:
            status = "no: moves nothing measured" if p["name"] in merges else "no: not freed in the last stage"
        rows.append([
            f"<code>{_e(p['name'])}</code>", _e(p["unit"]),
            "—" if nominal is None else _fixed(nominal), _fixed(p["value"]),
            _e(change) if change else "—", _e(_small(p["std"], p["unit"])) if p["identifiable"] else "—",
            _e(status),
        ])
        css.append("" if p["identifiable"] else "fixed")
    note = ("<p class=\"note\">Nominal and value in the parameter's unit (m or rad); change (value − nominal) "
            "and std (1σ) in mm or mrad. Base and tool parameters have no nominal value: they are "
            "estimated from the data. Grey rows are not identifiable: they stay at their start value.</p>")
    header = ["name", "unit", "nominal", "value", "change", "std", "identifiable"]
    return note + _table(header, rows, css, cls="parameters")


def _identifiability(result, report: dict) -> str:
    """Parameters that merge with others, the observability indices, the strong correlations."""
    parts = []
    unidentifiable = report["not_identifiable"]
    if unidentifiable:
        rows = [[f"<code>{_e(u['name'])}</code>",
                 _e(", ".join(u["merges_with"]) if u["merges_with"] else "nothing measured (moves no point)")]
                for u in unidentifiable]
        parts.append("<h3>Not identifiable</h3>" + _table(["parameter", "merges with"], rows))
    else:
        parts.append("<h3>Not identifiable</h3><p>Every parameter of the last stage is identifiable.</p>")
    indices = report["uncertainty"]["observability"]
    meaning = {"O1": "(∏σ)^(1/L) / √m, D-optimality", "O2": "σmin / σmax, inverse condition number",
               "O3": "σmin", "O4": "σmin² / σmax", "O5": "1 / Σ(1/σ)"}
    rows = [[_e(k), _e(f"{v:.4g}"), _e(meaning.get(k, ""))] for k, v in indices.items()]
    parts.append("<h3>Observability indices</h3>"
                 "<p class=\"note\">Of the identification Jacobian with unit-norm columns; larger is better.</p>"
                 + _table(["index", "value", "definition"], rows))
    pairs = report["uncertainty"]["correlations_above_0.95"]
    if pairs:
        rows = [[f"<code>{_e(c['a'])}</code>", f"<code>{_e(c['b'])}</code>", _e(f"{c['correlation']:+.4f}")]
                for c in pairs]
        parts.append("<h3>Correlations above 0.95</h3>" + _table(["parameter", "parameter", "correlation"], rows))
    else:
        parts.append("<h3>Correlations above 0.95</h3><p>None.</p>")
    return "\n".join(parts)


def _settings(report: dict) -> str:
    """The run's inputs, prior, robust threshold and stages with their stopping messages."""
    inputs = report.get("inputs") or {}
    rows = [[_e(k), _e("—" if v is None else v)] for k, v in inputs.items()]
    prior = report.get("prior")
    rows.append(["prior", _e("none (data alone)") if prior is None else _e(
        f"lengths {prior['length'] * 1e3:g} mm, angles {prior['angle'] * 1e3:g} mrad, "
        f"encoder offsets {prior['offset'] * 1e3:g} mrad (1σ around nominal)")])
    threshold = report.get("robust_threshold")
    rows.append(["robust threshold", "least squares (no robust loss)" if threshold is None
                 else _e(f"{threshold:.4g} × the stated noise (group norm)")])
    stage_rows = [
        [_e(s["name"]), _e(s["free_parameters"]), _e(s["iterations"]), _e(f"{s['cost']:.6g}"),
         "yes" if s["converged"] else '<span class="bad">no</span>', _e(s["message"])]
        for s in report["stages"]
    ]
    stages = _table(["stage", "free parameters", "iterations", "final cost", "converged", "stopped because"],
                    stage_rows)
    return _table(["setting", "value"], rows, cls="facts") + "\n<h3>Stages</h3>\n" + stages


_CSS = """
body{margin:0;background:#f4f5f7;color:#222;font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,
"DejaVu Sans",sans-serif}
main{max-width:1180px;margin:0 auto;padding:16px 28px 40px;background:#fff;min-height:100vh}
h1{font-size:24px;margin:10px 0 12px}
h2{font-size:19px;border-bottom:2px solid #d0d4da;padding-bottom:4px;margin:30px 0 12px}
h3{font-size:15px;margin:18px 0 6px}
nav{margin:10px 0 0;font-size:13px}
nav a{color:#1f5fa8;text-decoration:none}
table{border-collapse:collapse;margin:6px 0 14px;font-size:13px}
th,td{padding:4px 10px;text-align:left;vertical-align:top;border-bottom:1px solid #e3e6ea}
th{background:#e9edf2;font-weight:600}
tbody tr:nth-child(even){background:#f7f8fa}
table.numbers :is(td,th):not(:first-child){font-variant-numeric:tabular-nums;text-align:right}
table.facts td:first-child{font-weight:600;white-space:nowrap}
table.parameters :is(td,th):nth-child(n+3):nth-child(-n+6){font-variant-numeric:tabular-nums;text-align:right;
white-space:nowrap}
table.parameters tr.fixed td{color:#8a8f96;background:#eceef0}
code{font:12px ui-monospace,"DejaVu Sans Mono",monospace}
.box{padding:10px 14px;margin:12px 0;border-radius:4px;border-left:6px solid}
.box.error{background:#fdecea;border-color:#c62828}
.box.warning{background:#fff6e0;border-color:#e0a800}
.bad{color:#c62828;font-weight:600}
.note{color:#555;font-size:13px;margin:4px 0 8px}
.figures{display:grid;grid-template-columns:repeat(2,minmax(0,1fr));gap:18px}
figure{margin:0}
figure.wide{grid-column:1/-1}
figure img{display:block;max-width:100%;height:auto;margin:0 auto;border:1px solid #e3e6ea}
figcaption{font-size:12.5px;color:#555;margin-top:4px}
"""
