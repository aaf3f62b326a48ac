"""The calibration report as one self-contained HTML page, with figures.

The page needs nothing from the network: the CSS is inline and the figures
are embedded as base64 PNG (drawn by :mod:`pincal.io.report_figures`). It is
deterministic (same result, same bytes): no dates. It opens with a verdict
line (the held-out error before and after, against the instrument noise)
and every warning of the report, then the figures, the parameters, the
strongest correlations and the run's settings.

Usage::

    from pincal.io.html_report import html_report, save_figures
    report = report_dict(result, inputs, validation)
    page = html_report(result, report, validation)  # str: write it as UTF-8
    save_figures(result, report, validation, "figures/")  # the same figures as PNG files
"""

from __future__ import annotations

import base64
import html

import numpy as np

from pincal.io.figures_fit import strongest_correlations
from pincal.io.figures_residuals import norms as _norms
from pincal.io.figures_residuals import validation_label
from pincal.io.report_figures import RenderedFigure, render_figures, save_figures
from pincal.io.observations import metric_noise, noise_unit

__all__ = ["RenderedFigure", "html_report", "render_figures", "save_figures"]

#: Calibrated error up to this many times the 3D noise (√3 σ) counts as "at the noise".
AT_NOISE = 2.0


def html_report(result, report: dict, validation=None, title: str | None = None) -> str:
    """One self-contained HTML page (no network fetches: figures embedded as base64 PNG, CSS inline).

    Args:
        result: The :class:`pincal.result.CalibrationResult`.
        report: :func:`pincal.io.report.report_dict` of that result.
        validation: The :class:`pincal.validation.Validation`, if held-out rows were asked for.
        title: Page title (default: "pincal calibration: ROBOT").
    """
    title = title or f"pincal calibration: {report['robot']}"
    sections = [
        _header(result, report, title),
        _verdict(result, report, validation),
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


def _noise(result, report: dict) -> str:
    unit, size = noise_unit(result.problem.measurements[0])
    if size == 1e-3:
        return f"{_length(report['noise_estimate'])} per coordinate"
    return f"{report['noise_estimate'] / size:.3g} {unit}"


def verdict_text(result, report: dict, validation) -> tuple[str, str]:
    """(kind, sentence): the held-out error before and after, judged against the 3D noise √3 σ.

    ``kind`` is ``"good"`` (at the noise), ``"warning"`` (above it: the
    model misses effects, or no rows were held out) or ``"error"`` (not
    converged, or no better than nominal).
    """
    estimated = result.noise_mode == "estimate"
    sigma = report["noise_estimate"] if estimated else result.problem.measurements[0].sigma
    carried = metric_noise(result, sigma)  # angles and pixels: at their targets' range, across the line of sight
    floor = np.sqrt(3.0) * sigma if carried is None else np.sqrt(carried[1]) * carried[0]
    if validation is not None:
        before, after, where = validation.rms_nominal, validation.rms_calibrated, f"held-out ({validation_label(validation)})"
    else:
        before, after, where = result.rms_before, result.rms_after, "fitted rows (none held out: add --cv 5 to judge)"
    change = f"RMS position error on {where} {_length(before)} → {_length(after)}"
    inliers = _without_outliers(result, validation)
    if inliers is not None:  # judge on the rows the robust loss kept; say what the outliers do to the figure
        before, after, count = inliers
        change += f"; without the {count} outlier rows among them {_length(before)} → {_length(after)}"
    source = "the noise estimated from the residuals" if estimated else "the stated noise"
    noise = f"{source} gives {_length(floor)} (√3 × {_length(sigma)} per coordinate)"
    if not report["converged"]:
        return "error", f"Not usable: the fit did not converge. {change}."
    if after >= before:
        return "error", f"No better than nominal: {change}; keep the nominal model and check the data."
    ratio = after / floor
    if ratio <= AT_NOISE:
        kind = "good" if validation is not None else "warning"
        return kind, f"{change} ({before / after:.1f}× lower): at the instrument noise ({ratio:.2g}×; {noise})."
    return "warning", (f"{change} ({before / after:.1f}× lower), {ratio:.1f}× what {noise}: the noise is larger "
                       "than stated, or effects beyond the joint geometry remain (see the figures against the "
                       "joints and the workspace).")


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
    """A small quantity (change or std) in thousandths of its unit: mm, mrad, mrad/(N m)."""
    value = round(value * 1e3, 4) + 0.0
    text = f"{value:+.4f}" if sign else f"{value:.4f}"
    return f"{text} {'mm' if unit == 'm' else 'm' + unit}"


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
          "DistanceMeasurements": "distances", "FixedPoints": "fixed points", "BallBar": "ball-bar lengths"}


def _measurement_kinds(result) -> str:
    """What was measured, model by model: "marker positions (60 rows)", ..."""
    from pincal.sessions import SessionModel

    def kind(m) -> str:
        inner = m.model if isinstance(m, SessionModel) else m
        name = _KINDS.get(type(inner).__name__, type(inner).__name__)
        return f"{name}, session {m.session}" if isinstance(m, SessionModel) else name

    return "; ".join(f"{kind(m)} ({m.n_rows} rows)" for m in result.problem.measurements)


_NAV = [("summary", "Summary"), ("figures", "Figures"), ("parameters", "Parameters"),
        ("identifiability", "Identifiability"), ("settings", "Settings")]


def _without_outliers(result, validation) -> tuple[float, float, int] | None:
    """(nominal RMS, calibrated RMS, outlier rows left out) of the judged rows less the robust loss's outliers.

    None without outliers among them, or with several measurement models
    (whose held-out points cannot be told apart by row here).
    """
    if not result.outliers or len(result.problem.measurements) != 1 or not len(result.outliers[0]):
        return None
    model, outliers = result.problem.measurements[0], np.asarray(result.outliers[0])
    if validation is None:
        rows, nominal, calibrated = np.asarray(model.group_rows()), result.errors_before, result.errors_after
    else:
        held = np.asarray(validation.held_out_rows)
        rows = held[np.asarray(model.subset(held).group_rows())]
        nominal, calibrated = validation.errors_nominal, validation.errors_calibrated
    keep = ~np.isin(rows, outliers)
    count = len(np.unique(rows[~keep]))
    if not count or not keep.any():
        return None
    def rms(errors) -> float:
        return float(np.sqrt(np.mean(np.sum(np.asarray(errors)[keep] ** 2, axis=1))))

    return rms(nominal), rms(calibrated), count


def _verdict(result, report: dict, validation) -> str:
    kind, sentence = verdict_text(result, report, validation)
    return f'<p class="verdict {kind}" id="verdict"><strong>Verdict.</strong> {_e(sentence)}</p>'


def _warnings(report: dict) -> str:
    """Every warning of the report, then boxes for no convergence, an unknown scale, outliers."""
    boxes = []
    if report.get("warnings"):
        items = "".join(f"<li>{_e(w)}</li>" for w in report["warnings"])
        count = len(report["warnings"])
        boxes.append(f'<div class="box warning" id="warnings"><strong>{count} warning{"s" if count > 1 else ""}'
                     f'</strong><ul>{items}</ul></div>')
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
        box if isinstance(box, str) else f'<div class="box {box[0]}"><strong>{_e(box[1])}</strong> {_e(box[2])}</div>'
        for box in boxes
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
    return _error_table(result, report, validation) + "\n" + _sessions_table(report) + _fit_table(result, report)


def _sessions_table(report: dict) -> str:
    """Per session (several instrument or fixture placements): rows and RMS error before and after."""
    if not report.get("sessions"):
        return ""
    rows = [[_e(s["name"]), _e(s["rows"]), _length(s["rms_before"]), _length(s["rms_after"])] for s in report["sessions"]]
    return _table(["session", "rows", "RMS nominal", "RMS calibrated"], rows) + "\n"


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
        held = f"({validation_label(validation)}, {validation.errors_calibrated.shape[0]} points)"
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
        ["noise estimate", _e(f"{_noise(result, report)} ("
                              + ("estimated from the residuals" if result.noise_mode == "estimate"
                                 else f"{report['noise_scale']:.3g} × the stated noise") + ")")],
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
    weak = {w.name: w for w in result.identifiability.weak}
    rows, css = [], []
    for p in result.parameter_table():
        nominal = p["nominal"]
        change = "" if nominal is None else _small(p["value"] - nominal, p["unit"], sign=True)
        if p["identifiable"]:
            status = "yes"
        elif merges.get(p["name"]):
            status = "no: merges with " + ", ".join(merges[p["name"]])
        elif p["name"] in weak:
            status = f"no: the data pin it down only to {weak[p['name']].ratio:.2g} times its tolerance"
        else:
            status = "no: moves nothing measured" if p["name"] in merges else "no: not freed in the last stage"
        rows.append([
            f"<code>{_e(p['name'])}</code>", _e(p["unit"]),
            "—" if nominal is None else _fixed(nominal), _fixed(p["value"]),
            _e(change) if change else "—", _e(_small(p["std"], p["unit"])) if p["identifiable"] else "—",
            _e(status),
        ])
        css.append("" if p["identifiable"] else "fixed")
    note = ("<p class=\"note\">Nominal and value in the parameter's unit; change (value − nominal) "
            "and std (1σ) in thousandths of it (mm, mrad, mrad/(N m)). Base and tool parameters have no nominal "
            "value: they are estimated from the data. Grey rows are not identified by the data: they stay at "
            "their start value, or, where the data pin them down less well than their tolerance, the prior "
            "holds them near nominal (no std from the data).</p>")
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
    parts.append(_correlation_list(result, report))
    return "\n".join(parts)


def _correlation_list(result, report: dict) -> str:
    """The strongest correlations as a list, |r| above 0.95 in bold, with a bar for |r|."""
    pairs = strongest_correlations(result)
    if not pairs:
        return "<h3>Strongest correlations</h3><p>Fewer than two identifiable parameters.</p>"
    rows, css = [], []
    for a, b, r in pairs:
        bar = f'<span class="bar" style="width:{abs(r) * 8:.2f}em"></span>'
        rows.append([f"<code>{_e(a)}</code>", f"<code>{_e(b)}</code>", _e(f"{r:+.4f}"), bar])
        css.append("strong" if abs(r) > 0.95 else "")
    above = len(report["uncertainty"]["correlations_above_0.95"])
    strong = (f"{above} pair{'s' if above != 1 else ''} above 0.95 (bold): the data barely tells them apart"
              if above else "none above 0.95")
    note = (f'<p class="note">The {len(pairs)} pairs of identifiable parameters whose estimates trade off most; '
            f"{strong}.</p>")
    return ("<h3>Strongest correlations</h3>" + note
            + _table(["parameter", "parameter", "correlation", "|r|"], rows, css, cls="correlations"))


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
    weighting = report.get("pose_weighting")
    if weighting:
        from pincal.io.summary import weighting_lines

        rows.append(["orientation weight", _e(weighting_lines(weighting)[0].split(": ", 1)[1])])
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
.verdict{font-size:16px;padding:10px 14px;margin:12px 0;border-radius:4px;border-left:6px solid}
.verdict.good{background:#e8f5e9;border-color:#2e7d32}
.verdict.warning{background:#fff6e0;border-color:#e0a800}
.verdict.error{background:#fdecea;border-color:#c62828}
.box ul{margin:6px 0 0;padding-left:22px}
table.correlations tr.strong td{font-weight:600}
table.correlations td:nth-child(3){font-variant-numeric:tabular-nums;text-align:right}
.bar{display:inline-block;height:10px;background:#1f77b4;vertical-align:middle}
.note{color:#555;font-size:13px;margin:4px 0 8px}
.figures{display:grid;grid-template-columns:repeat(2,minmax(0,1fr));gap:18px}
figure{margin:0}
figure.wide{grid-column:1/-1}
figure img{display:block;max-width:100%;height:auto;margin:0 auto;border:1px solid #e3e6ea}
figcaption{font-size:12.5px;color:#555;margin-top:4px}
"""
