"""The HTML page of a dynamic identification (``pincal dynamics --html``): self-contained, nothing fetched.

Sections: a verdict (held-out RMS of the identified model against the
URDF's) with every warning; the held-out table per joint; measured against
predicted torque per joint over time (held-out); residual spectra; the
signal checks; the base parameters with standard deviations and what each
combines; what is not identifiable; the estimation (solver, prior weight).
"""

from __future__ import annotations

import base64

from pincal.report import dynamics_figures as figures
from pincal.dynamics.result import DynamicsResult
from pincal.report.html_parts import CSS, escape, section, table


def dynamics_html(result: DynamicsResult, document: dict) -> str:
    """The page for ``result`` and its report ``document``."""
    import matplotlib
    import matplotlib.style

    from pincal.report.figure_style import RC

    title = f"pincal dynamics: {result.robot.urdf_path.name} to {result.robot.tool_frame}"
    with matplotlib.style.context("default"), matplotlib.rc_context(RC):
        torque_figures = [(f"{result.robot.joint_names[k]}: recorded and predicted torque on the held-out samples.",
                           figures.held_out_torques(result, k))
                          for k in range(result.robot.n_joints) if any(p.scored[k] for p in result.validation.parts)]
        spectra = figures.residual_spectra(result)
        changes = figures.base_parameter_errors(result)
    sections = [
        f"<header>\n<h1>{escape(title)}</h1>\n{_facts(result, document)}\n</header>",
        _verdict(document),
        section("held-out", "Held-out torques", _validation_table(document) + _figures(torque_figures, wide=True)),
        section("spectra", "Residual spectra", _figures([(
            "Power spectral density of the held-out residual (recorded minus identified) per joint; the dashed line "
            "is the low-pass cut-off. Residual above it is what no model of the filtered signals can follow.",
            spectra)], wide=True)),
        section("signals", "Signals", _signals(document)),
        section("base", "Base parameters", _base_table(document) + _figures([(
            "Change of each identified base parameter from the URDF's value, in standard deviations.", changes)],
            wide=True)),
        section("not-identifiable", "Not identifiable", _not_identifiable(document)),
        section("estimation", "Estimation", _estimation(document)),
    ]
    body = "\n".join(sections)
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{escape(title)}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<main>\n{body}\n</main>\n"
            "</body>\n</html>\n")


def _facts(result: DynamicsResult, document: dict) -> str:
    base = result.least_squares.base
    rows = [
        ("robot", f"{result.robot.source} ({result.robot.n_joints} chain joints to {result.robot.tool_frame})"),
        ("training", ", ".join(r.source for r in result.recordings if r.role == "training")),
        ("held out", result.validation.description),
        ("torque rows fitted", result.train_rows),
        ("low-pass cut-off", result.cutoff_text()),
        ("base parameters", f"{base.n_base} ({base.n_identified} identified), condition number "
                            f"{base.condition_number:.4g}"),
        ("formula", document["formula"]),
    ]
    return table(None, [[escape(k), escape(v)] for k, v in rows], cls="facts")


def _verdict(document: dict) -> str:
    before, after = document["rms_before"], document["rms_after"]
    good = after is not None and before is not None and after < before
    text = (f"Held out, the identified model predicts the torques to {after:.4g} RMS over the scored joints, "
            f"against {before:.4g} for the URDF (with its torque offsets fitted)." if good or after is not None
            else "No held-out figures.")
    warnings = document["warnings"]
    box = "" if not warnings else ('<div class="box warning"><ul>' + "".join(f"<li>{escape(w)}</li>" for w in warnings)
                                   + "</ul></div>")
    return f'<div class="verdict {"good" if good and not warnings else "warning"}">{escape(text)}</div>{box}'


def _validation_table(document: dict) -> str:
    validation = document["validation"]
    models = [m for m in ("nominal", "least_squares", "identified", "controller") if m in validation["models"]]
    header = ["joint", "samples", "signal RMS"] + [f"{m.replace('_', ' ')} RMS (%)" for m in models] + [
        f"{m.replace('_', ' ')} vs filtered" for m in models]
    rows = []
    for row in validation["joints"]:
        unit = row["unit"]
        cells = [escape(row["joint"]), escape(row["samples"]), escape(f"{row['signal_rms']:.4g} {unit}")]
        cells += [escape(f"{row['rms'][m]:.4g} {unit} ({row['percent'][m]:.1f}%)") if m in row["rms"] else "—"
                  for m in models]
        cells += [escape(f"{row['rms_filtered'][m]:.4g} {unit}") if m in row["rms_filtered"] else "—" for m in models]
        rows.append(cells)
    note = (f'<p class="note">{escape(validation["scored_on"])}. ' + "".join(
        escape(f"{r['joint']} is not scored: {r['reason']}. ") for r in validation["not_scored"]) + "</p>")
    return table([escape(h) for h in header], rows, cls="numbers") + note


def _signals(document: dict) -> str:
    items = []
    for recording in document["signals"]["recordings"]:
        checks = recording["checks"] or []
        texts = "".join(f"<li>{escape(c['text'])}</li>" for c in checks) or "<li>its recording's checks apply</li>"
        items.append(f"<h3>{escape(recording['source'])} ({escape(recording['role'])})</h3><ul>{texts}</ul>")
    return "".join(items)


def _base_table(document: dict) -> str:
    rows = []
    for row in document["base_parameters"]:
        std = row["std"]
        rows.append([escape(row["combination"]), escape(row["unit"]), escape(f"{row['value']:.6g}"),
                     escape(f"{row['least_squares']:.6g}"), escape("—" if std is None else f"{std:.3g}"),
                     escape("yes" if row["identified"] else "weak: left to the prior")])
    header = ["base parameter (what it combines)", "unit", "identified", "least squares", "std", "identified"]
    return table([escape(h) for h in header], rows, cls="numbers")


def _not_identifiable(document: dict) -> str:
    rows = []
    for row in document["not_identifiable"]:
        if row["reason"] == "weak":
            text = row["text"]
        elif row["merged_into"]:
            text = "folded into " + ", ".join(row["merged_into"])
        else:
            text = "no effect on any recorded torque"
        rows.append([escape(row["name"]), escape(text)])
    return table([escape("parameter"), escape("why")], rows)


def _estimation(document: dict) -> str:
    estimation = document["estimation"]
    rows = [[escape(k), escape(v)] for k, v in estimation.items() if not isinstance(v, (list, dict))]
    tried = estimation.get("prior_weights_tried")
    extra = ""
    if tried:
        extra = table([escape("prior weight"), escape("selection chi-square per row")],
                      [[escape(f"{t['weight']:g}"), escape("failed" if t["selection_chi2_per_row"] is None
                                                          else f"{t['selection_chi2_per_row']:.4g}")] for t in tried],
                      cls="numbers")
    return table(None, rows, cls="facts") + extra


def _figures(items: list[tuple[str, bytes]], wide: bool = False) -> str:
    klass = ' class="wide"' if wide else ""
    out = [f'<figure{klass}><img alt="{escape(caption)}" src="data:image/png;base64,'
           f'{base64.b64encode(image).decode()}"><figcaption>{escape(caption)}</figcaption></figure>'
           for caption, image in items]
    return '<div class="figures">' + "".join(out) + "</div>"


__all__ = ["dynamics_html"]
