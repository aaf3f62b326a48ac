"""Accuracy figures (``pincal validate``) in the terminal, as JSON and as a self-contained HTML page.

The page follows the calibration report's look (its CSS and figure helpers):
figures are embedded PNG, nothing is fetched from the network, and the same
input gives the same bytes.
"""

from __future__ import annotations

import numpy as np

from pincal.use.accuracy import Accuracy

_ROWS = (("position error (every measured point)", "position_error"), ("AP (position accuracy per target)", "AP"))


def accuracy_dict(result: Accuracy, inputs: dict, lines: np.ndarray) -> dict:
    """The JSON report: inputs, summary figures, and each target point's AP and RP (metres).

    ``lines`` maps the data rows to their file lines (a target is named by its first visit's line).
    """
    return {
        "inputs": dict(inputs),
        **result.as_dict(),
        "per_target": [
            {
                "target": int(t) + 1,
                "line": int(lines[result.first_rows[t]]),
                "marker": int(k) + 1,
                "visits": int(n),
                "AP_nominal": float(a_n),
                "AP_calibrated": float(a_c),
                "RP": None if np.isnan(rp) else float(rp),
            }
            for t, k, n, a_n, a_c, rp in zip(result.points_target, result.markers, result.visits,
                                             result.ap_nominal, result.ap_calibrated, result.rp)
        ],
    }


def accuracy_text(summary: dict, source: str) -> str:
    """A screenful, in mm."""
    lines = [f"{source}: {summary['rows']} rows, {summary['targets']} targets "
             f"({summary['repeated_targets']} visited more than once), {summary['measured_points']} measured points"
             + (f"; refitted per model on this data: {' and '.join(summary['refitted'])}" if summary["registered"]
                else "")]
    lines.append(f"{'[mm]':40s}{'mean':>10s}{'RMS':>10s}{'p95':>10s}{'max':>10s}")
    for label, key in _ROWS:
        lines.append(f"{label}")
        for model in _models(summary[key]):
            lines.append(f"  {_LABELS[model]:38s}" + _figures(summary[key][model]))
    lines.append(f"{'RP (repeatability per repeated target)':40s}" + _figures(summary["RP"]))
    return "\n".join(lines)


#: How each model's row is labelled.
_LABELS = {"nominal": "nominal", "calibrated": "calibrated", "geometry_alone": "geometry alone (the URDF)"}


def _models(figures: dict) -> list[str]:
    return [m for m in _LABELS if m in figures]


def _figures(stats: dict) -> str:
    cells = ("-" if stats[k] is None else f"{stats[k] * 1e3:.4f}" for k in ("mean", "rms", "p95", "max"))
    return "".join(f"{cell:>10s}" for cell in cells)


def accuracy_html(summary: dict, result: Accuracy, title: str) -> str:
    """One self-contained page: the summary table, the per-target table and two figures."""
    from pincal.report.html_parts import CSS, escape, section, table

    header = [escape(h) for h in ("[mm]", "mean", "RMS", "95th percentile", "max")]
    rows = []
    for label, key in _ROWS:
        for model in _models(summary[key]):
            rows.append([escape(f"{label}, {_LABELS[model]}")] + _cells(summary[key][model]))
    rows.append([escape("RP (repeatability per repeated target)")] + _cells(summary["RP"]))
    facts = table(None, [[escape(k), escape(v)] for k, v in (
        ("validation data", summary["inputs"].get("data")), ("calibration", summary["inputs"].get("calibration")),
        ("rows", summary["rows"]), ("targets", summary["targets"]),
        ("targets visited more than once", summary["repeated_targets"]),
        ("refitted per model on this data", ", ".join(summary["refitted"]) if summary["registered"]
         else "nothing: as calibrated"))],
        cls="facts")
    per_target = table(
        [escape(h) for h in ("target", "file line", "marker", "visits", "AP nominal [mm]", "AP calibrated [mm]",
                         "RP [mm]")],
        [[escape(p["target"]), escape(p["line"]), escape(p["marker"]), escape(p["visits"]), _mm(p["AP_nominal"]),
          _mm(p["AP_calibrated"]), _mm(p["RP"])] for p in summary["per_target"]], cls="numbers")
    sections = [
        f"<header>\n<h1>{escape(title)}</h1>\n{facts}\n</header>",
        section("summary", "Accuracy (ISO 9283 style)", table(header, rows, cls="numbers") + _NOTE),
        section("figures", "Figures", _figures_html(result)),
        section("targets", "Per target", per_target),
    ]
    body = "\n".join(sections)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{escape(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n{body}\n</main>\n"
            "</body>\n</html>\n")


_NOTE = ('<p class="note">AP: distance from the barycentre of a target\'s measured positions to the position the '
         "model predicts there. RP: mean distance of the visits to their barycentre plus three standard deviations "
         "of it (the robot's repeatability, the same for both models). Nominal: the URDF with the base and tool "
         "that fit it best on the calibration data.</p>")


def _cells(stats: dict) -> list[str]:
    return [_mm(stats[k]) for k in ("mean", "rms", "p95", "max")]


def _mm(value) -> str:
    return "—" if value is None or not np.isfinite(value) else f"{value * 1e3:.4f}"


def _figures_html(result: Accuracy) -> str:
    import base64

    import matplotlib.style

    from pincal.report.figure_style import RC

    with matplotlib.style.context("default"), matplotlib.rc_context(RC):
        figures = [("Distribution of the position error of every measured point.", _distribution(result)),
                   ("Position accuracy AP per target point, with the repeatability RP.", _per_target(result))]
    items = [f'<figure><img alt="{caption}" src="data:image/png;base64,{base64.b64encode(png).decode()}">'
             f"<figcaption>{caption}</figcaption></figure>" for caption, png in figures]
    return '<div class="figures">' + "".join(items) + "</div>"


def _distribution(result: Accuracy) -> bytes:
    from pincal.report.figure_style import AFTER, BEFORE, new_figure, png

    figure = new_figure(5.6, 3.6)
    axes = figure.add_subplot()
    for errors, label, colour in ((result.errors_nominal, "nominal", BEFORE),
                                  (result.errors_calibrated, "calibrated", AFTER)):
        values = np.sort(errors) * 1e3
        axes.step(values, np.arange(1, values.size + 1) / values.size, where="post", label=label, color=colour)
    axes.set_xscale("log")
    axes.set_xlabel("position error [mm]")
    axes.set_ylabel("fraction of points")
    axes.legend()
    return png(figure)


def _per_target(result: Accuracy) -> bytes:
    from pincal.report.figure_style import AFTER, BEFORE, new_figure, png

    figure = new_figure(5.6, 3.6)
    axes = figure.add_subplot()
    index = np.arange(result.ap_nominal.size)
    axes.plot(index, result.ap_nominal * 1e3, "o", color=BEFORE, label="AP nominal", markersize=4)
    axes.plot(index, result.ap_calibrated * 1e3, "o", color=AFTER, label="AP calibrated", markersize=4)
    repeated = np.isfinite(result.rp)
    if repeated.any():
        axes.plot(index[repeated], result.rp[repeated] * 1e3, "x", color="#555555", label="RP", markersize=5)
    axes.set_yscale("log")
    axes.set_xlabel("target point")
    axes.set_ylabel("[mm]")
    axes.legend()
    return png(figure)
