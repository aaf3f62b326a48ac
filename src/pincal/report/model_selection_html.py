"""The report page's model-selection section: each joint error model's held-out error, and its prior ladder.

Read from the report's ``model_selection`` section (:meth:`pincal.fit.model_selection.ModelSelection.as_dict`),
so the page shows what the JSON holds: the rule, every candidate with its K-fold held-out RMS, the widths each
prior was tried at and what each gave, and the models that could not be tried.
"""

from __future__ import annotations

from pincal.report.html_parts import escape, length_text, table


def model_selection_html(selection: dict | None) -> str:
    """The section's HTML, or an empty string when no model was chosen (one model fitted as given)."""
    if not selection:
        return ""
    chosen = selection["chosen"]
    rows = []
    for score in selection["candidates"]:
        name = score["model"]
        width = _width(score.get("prior_width"))
        rows.append([escape(name) + (" <strong>(chosen)</strong>" if name == chosen else ""),
                     escape(score["identifiable_parameters"]), length_text(score["rms_fitted"]),
                     length_text(score["rms_held_out"]), escape(width)])
    rule = selection["rule"]
    out = [f"<p>{escape(rule[:1].upper() + rule[1:])}.</p>",
           table(["model", "identifiable parameters", "fitted RMS", f"{selection['folds']}-fold held-out RMS",
                  "prior width"], rows, cls="facts")]
    ladder = selection.get("prior_widths") or []
    if ladder:
        steps = [[escape(s["model"]), escape(_width(s.get("prior_width"))), length_text(s["rms_held_out"])]
                 for s in ladder]
        out += ["<h3>Prior widths tried</h3>",
                table(["model", "prior width", f"{selection['folds']}-fold held-out RMS"], steps, cls="facts")]
    skipped = selection.get("skipped") or []
    if skipped:
        out.append("<p>Not tried: " + "; ".join(f"{escape(s['model'])} ({escape(s['reason'])})" for s in skipped)
                   + ".</p>")
    return "\n".join(out)


def _width(width) -> str:
    if width is None:
        return "—"
    if isinstance(width, list):
        return ", ".join(f"{w * 1e3:g} mrad" for w in width if w is not None) or "—"
    return f"{width * 1e3:g} mrad"
