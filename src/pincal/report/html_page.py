"""The calibration report as one self-contained HTML page, with figures.

The page needs nothing from the network: the CSS is inline and the figures
are embedded as base64 PNG (drawn by :mod:`pincal.report.figures`). It is
deterministic (same result, same bytes): no dates. It opens with a verdict
line (the held-out error before and after, against the instrument noise)
and every warning of the report, then the figures, the parameters, the
strongest correlations and the run's settings.

Usage::

    from pincal.report.html_page import html_report, save_figures
    report = report_dict(result, inputs, validation)
    page = html_report(result, report, validation)  # str: write it as UTF-8
    save_figures(result, report, validation, "figures/")  # the same figures as PNG files
"""

from __future__ import annotations

import base64

import numpy as np

from pincal.report.figures_fit import strongest_correlations
from pincal.report.html_parts import CSS, angle_text, escape, fixed, length_text, section, small, table
from pincal.report.figures_residuals import norms as _norms
from pincal.report.figures_residuals import validation_label
from pincal.report.figures import RenderedFigure, render_figures, save_figures
from pincal.report.observations import metric_noise, noise_unit

__all__ = ["RenderedFigure", "html_report", "render_figures", "save_figures"]

#: Calibrated error up to this many times the 3D noise (√3 σ) counts as "at the noise".
AT_NOISE = 2.0


def html_report(result, report: dict, validation=None, title: str | None = None) -> str:
    """One self-contained HTML page (no network fetches: figures embedded as base64 PNG, CSS inline).

    Args:
        result: The :class:`pincal.fit.result.CalibrationResult`.
        report: :func:`pincal.report.document.report_dict` of that result.
        validation: The :class:`pincal.fit.validation.Validation`, if held-out rows were asked for.
        title: Page title (default: "pincal calibration: ROBOT").
    """
    title = title or f"pincal calibration: {report['robot']}"
    sections = [
        _header(result, report, title),
        _verdict(result, report, validation),
        _warnings(report),
        section("summary", "Summary", _summary_tables(result, report, validation)),
        section("figures", "Figures", _figures_html(render_figures(result, report, validation))),
        section("parameters", "Parameters", _parameter_table(result)),
        section("identifiability", "Identifiability and uncertainty", _identifiability(result, report)),
        _model_selection(report),
        section("settings", "Settings of the run", _settings(report)),
    ]
    body = "\n".join(s for s in sections if s)
    return (
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
        f"<title>{escape(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n{body}\n</main>\n</body>\n</html>\n"
    )


def _model_selection(report: dict) -> str:
    from pincal.report.model_selection_html import model_selection_html

    content = model_selection_html(report.get("model_selection"))
    return section("model-selection", "Model selection", content) if content else ""


def _noise(result, report: dict) -> str:
    unit, size = noise_unit(result.problem.measurements[0])
    if size == 1e-3:
        return f"{length_text(report['noise_estimate'])} per coordinate"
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
    change = f"RMS position error on {where} {length_text(before)} → {length_text(after)}"
    inliers = _without_outliers(result, validation)
    if inliers is not None:  # judge on the rows the robust loss kept; say what the outliers do to the figure
        before, after, count = inliers
        change += f"; without the {count} outlier rows among them {length_text(before)} → {length_text(after)}"
    source = "the noise estimated from the residuals" if estimated else "the stated noise"
    noise = f"{source} gives {length_text(floor)} (√3 × {length_text(sigma)} per coordinate)"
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
    rows = [[escape(k), escape(v)] for k, v in facts]
    nav = " · ".join(f'<a href="#{a}">{t}</a>' for a, t in _NAV)
    return f"<header>\n<h1>{escape(title)}</h1>\n{table(None, rows, cls='facts')}\n<nav>{nav}</nav>\n</header>"


_KINDS = {"PositionMeasurements": "marker positions", "PoseMeasurements": "poses", "PlaneContacts": "plane contacts",
          "DistanceMeasurements": "distances", "FixedPoints": "fixed points", "BallBar": "ball-bar lengths"}


def _measurement_kinds(result) -> str:
    """What was measured, model by model: "marker positions (60 rows)", ..."""
    from pincal.fit.sessions import SessionModel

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
    return f'<p class="verdict {kind}" id="verdict"><strong>Verdict.</strong> {escape(sentence)}</p>'


def _warnings(report: dict) -> str:
    """Every warning of the report, then boxes for no convergence, an unknown scale, outliers."""
    boxes = []
    if report.get("warnings"):
        items = "".join(f"<li>{escape(w)}</li>" for w in report["warnings"])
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
        box if isinstance(box, str) else f'<div class="box {box[0]}"><strong>{escape(box[1])}</strong> {escape(box[2])}</div>'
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
    rows = [[escape(s["name"]), escape(s["rows"]), length_text(s["rms_before"]), length_text(s["rms_after"])] for s in report["sessions"]]
    return table(["session", "rows", "RMS nominal", "RMS calibrated"], rows) + "\n"


def _error_table(result, report: dict, validation) -> str:
    def stats(errors):
        norms = _norms(errors)
        return [float(np.sqrt(np.mean(norms**2))), float(np.mean(norms)), float(np.max(norms))]

    header = ["position error", "nominal (best base and tool)", "calibrated"]
    rows = []
    points = result.errors_after.shape[0]
    for label, b, a in zip(("RMS", "mean", "max"), stats(result.errors_before), stats(result.errors_after)):
        rows.append([f"training {label} ({result.n_rows} rows, {points} points)", length_text(b), length_text(a)])
    if "rms_after_inliers" in report:
        rows.append(["training RMS without outliers", "—", length_text(report["rms_after_inliers"])])
    if validation is not None:
        held = f"({validation_label(validation)}, {validation.errors_calibrated.shape[0]} points)"
        for label, b, a in zip(("RMS", "mean", "max"), stats(validation.errors_nominal),
                               stats(validation.errors_calibrated)):
            rows.append([f"held-out {label} {held}", length_text(b), length_text(a)])
    if "orientation_rms_after" in report:
        rows.append(["orientation RMS (pose rows)", angle_text(report["orientation_rms_before"]),
                     angle_text(report["orientation_rms_after"])])
    return table(header, [[escape(c) for c in r] for r in rows], cls="numbers")


def _fit_table(result, report: dict) -> str:
    accuracy = report["uncertainty"]["predicted_accuracy"]
    converged = "yes" if report["converged"] else '<span class="bad">NO</span>'
    rows = [
        ["iterations", escape(report["iterations"])],
        ["converged", converged],
        ["identifiable parameters", escape(f"{report['identifiable_parameters']} of {result.param.size}")],
        ["condition number (scaled Jacobian)", escape(f"{report['condition_number']:.4g}")],
        ["predicted accuracy over the workspace",
         escape(f"{length_text(accuracy['rms'])} RMS, {length_text(accuracy['max'])} max "
            f"(1σ, {accuracy['configurations']} random configurations)")],
        ["noise estimate", escape(f"{_noise(result, report)} ("
                              + ("estimated from the residuals" if result.noise_mode == "estimate"
                                 else f"{report['noise_scale']:.3g} × the stated noise") + ")")],
        ["overall scale", "observable" if report.get("scale_identifiable", True)
         else '<span class="bad">not observable: nominal scale kept</span>'],
    ]
    if "robust_threshold" in report:
        count = len(report.get("outliers") or [])
        rows.append(["outliers (robust loss)", escape(f"{count}" + (f": {_outlier_text(report)}" if count else ""))])
    return table(["fit", ""], rows, cls="facts")


def _figures_html(figures: list[RenderedFigure]) -> str:
    items = []
    for figure in figures:
        data = base64.b64encode(figure.png).decode("ascii")
        wide = ' class="wide"' if figure.wide else ""
        items.append(
            f'<figure{wide}><img src="data:image/png;base64,{data}" alt="{escape(figure.name)}">'
            f"<figcaption>{escape(figure.caption)}</figcaption></figure>"
        )
    return '<div class="figures">\n' + "\n".join(items) + "\n</div>"


def _parameter_table(result) -> str:
    """Every parameter: nominal, value, change, std, identifiability (grey when not identifiable)."""
    merges = {u.name: u.merges_with for u in result.identifiability.unidentifiable}
    weak = {w.name: w for w in result.identifiability.weak}
    rows, css = [], []
    for p in result.parameter_table():
        nominal = p["nominal"]
        change = "" if nominal is None else small(p["value"] - nominal, p["unit"], sign=True)
        if p["identifiable"]:
            status = "yes"
        elif merges.get(p["name"]):
            status = "no: merges with " + ", ".join(merges[p["name"]])
        elif p["name"] in weak:
            status = f"no: the data pin it down only to {weak[p['name']].ratio:.2g} times its tolerance"
        else:
            status = "no: moves nothing measured" if p["name"] in merges else "no: not freed in the last stage"
        rows.append([
            f"<code>{escape(p['name'])}</code>", escape(p["unit"]),
            "—" if nominal is None else fixed(nominal), fixed(p["value"]),
            escape(change) if change else "—", escape(small(p["std"], p["unit"])) if p["identifiable"] else "—",
            escape(status),
        ])
        css.append("" if p["identifiable"] else "fixed")
    note = ("<p class=\"note\">Nominal and value in the parameter's unit; change (value − nominal) "
            "and std (1σ) in thousandths of it (mm, mrad, mrad/(N m)). Base and tool parameters have no nominal "
            "value: they are estimated from the data. Grey rows are not identified by the data: they stay at "
            "their start value, or, where the data pin them down less well than their tolerance, the prior "
            "holds them near nominal (no std from the data).</p>")
    header = ["name", "unit", "nominal", "value", "change", "std", "identifiable"]
    return note + table(header, rows, css, cls="parameters")


def _identifiability(result, report: dict) -> str:
    """Parameters that merge with others, the observability indices, the strong correlations."""
    parts = []
    unidentifiable = report["not_identifiable"]
    if unidentifiable:
        rows = [[f"<code>{escape(u['name'])}</code>",
                 escape(", ".join(u["merges_with"]) if u["merges_with"] else "nothing measured (moves no point)")]
                for u in unidentifiable]
        parts.append("<h3>Not identifiable</h3>" + table(["parameter", "merges with"], rows))
    else:
        parts.append("<h3>Not identifiable</h3><p>Every parameter of the last stage is identifiable.</p>")
    indices = report["uncertainty"]["observability"]
    meaning = {"O1": "(∏σ)^(1/L) / √m, D-optimality", "O2": "σmin / σmax, inverse condition number",
               "O3": "σmin", "O4": "σmin² / σmax", "O5": "1 / Σ(1/σ)"}
    rows = [[escape(k), escape(f"{v:.4g}"), escape(meaning.get(k, ""))] for k, v in indices.items()]
    parts.append("<h3>Observability indices</h3>"
                 "<p class=\"note\">Of the identification Jacobian with unit-norm columns; larger is better.</p>"
                 + table(["index", "value", "definition"], rows))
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
        rows.append([f"<code>{escape(a)}</code>", f"<code>{escape(b)}</code>", escape(f"{r:+.4f}"), bar])
        css.append("strong" if abs(r) > 0.95 else "")
    above = len(report["uncertainty"]["correlations_above_0.95"])
    strong = (f"{above} pair{'s' if above != 1 else ''} above 0.95 (bold): the data barely tells them apart"
              if above else "none above 0.95")
    note = (f'<p class="note">The {len(pairs)} pairs of identifiable parameters whose estimates trade off most; '
            f"{strong}.</p>")
    return ("<h3>Strongest correlations</h3>" + note
            + table(["parameter", "parameter", "correlation", "|r|"], rows, css, cls="correlations"))


def _settings(report: dict) -> str:
    """The run's inputs, prior, robust threshold and stages with their stopping messages."""
    inputs = report.get("inputs") or {}
    rows = [[escape(k), escape("—" if v is None else v)] for k, v in inputs.items()]
    prior = report.get("prior")
    rows.append(["prior", escape("none (data alone)") if prior is None else escape(
        f"lengths {prior['length'] * 1e3:g} mm, angles {prior['angle'] * 1e3:g} mrad, "
        f"encoder offsets {prior['offset'] * 1e3:g} mrad (1σ around nominal)")])
    threshold = report.get("robust_threshold")
    rows.append(["robust threshold", "least squares (no robust loss)" if threshold is None
                 else escape(f"{threshold:.4g} × the stated noise (group norm)")])
    selection = report.get("model_selection")
    widths = ", ".join(f"{m} {w * 1e3:g} mrad" for m, w in (selection or {}).get("chosen_prior_widths", {}).items())
    models = report["joint_error_model"]
    models = models if isinstance(models, str) else " and ".join(models)
    rows.append(["joint errors", escape(models + (f" (prior widths {widths})" if widths else "")
                                        + f"; the URDF holds {report['geometry_alone']['holds']}")])
    weighting = report.get("pose_weighting")
    if weighting:
        from pincal.report.summary import weighting_text

        rows.append(["orientation weight", escape(weighting_text(weighting))])
    stage_rows = [
        [escape(s["name"]), escape(s["free_parameters"]), escape(s["iterations"]), escape(f"{s['cost']:.6g}"),
         "yes" if s["converged"] else '<span class="bad">no</span>', escape(s["message"])]
        for s in report["stages"]
    ]
    stages = table(["stage", "free parameters", "iterations", "final cost", "converged", "stopped because"],
                    stage_rows)
    return table(["setting", "value"], rows, cls="facts") + "\n<h3>Stages</h3>\n" + stages
