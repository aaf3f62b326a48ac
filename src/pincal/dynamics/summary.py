"""The terminal summary of a dynamic identification (the same figures as the report)."""

from __future__ import annotations

from pincal.dynamics.result import DynamicsResult

_LABELS = {"nominal": "nominal", "least_squares": "least sq.", "identified": "identified", "controller": "controller"}


def summary_lines(result: DynamicsResult, document: dict) -> list[str]:
    """What ``pincal dynamics`` prints."""
    robot = result.robot
    lines = [f"identified {robot.urdf_path.name} to {robot.tool_frame}: {robot.n_joints} joints, "
             f"{result.train_rows} torque rows fitted from {', '.join(r.source for r in result.recordings if r.role == 'training')}"]
    lines.append(f"signals: zero-phase low-pass at {result.cutoff_text()}")
    lines += _signal_lines(result)
    base = result.least_squares.base
    dependent = len(base.dependent)
    lines.append(f"base parameters: {base.n_base} combinations of the {result.regressor.n_parameters} parameters, "
                 f"{base.n_identified} identified to within their scale (condition number {base.condition_number:.4g}); "
                 f"{dependent} folded into combinations or without effect")
    estimation = document["estimation"]
    if result.consistent is not None:
        chosen = "chosen on a later block of the training rows" if result.weight_choice else "stated"
        consistent = "every link consistent" if all(estimation["consistent_bodies"]) else "NOT consistent"
        lines.append(f"physically consistent fit: Clarabel {result.consistent.status}, URDF prior weight "
                     f"{result.consistent.weight:g} ({chosen}), {consistent}")
    else:
        lines.append("plain weighted least squares (--method least-squares): standard parameters need not be "
                     "physically consistent")
    lines += validation_lines(document["validation"])
    lines += [f"warning: {w}" for w in document["warnings"]]
    return lines


def validation_lines(validation: dict, title: str | None = None) -> list[str]:
    """The held-out table: per joint, RMS per model (and % of the signal's RMS)."""
    models = [m for m in ("nominal", "least_squares", "identified", "controller") if m in validation["models"]]
    head = title or f"held out ({validation['held_out']}), RMS of recorded minus predicted torque:"
    lines = [head, "  " + f"{'joint':22s}" + "".join(f"{_LABELS[m]:>13s}" for m in models) + "   signal RMS"]
    for row in validation["joints"]:
        cells = "".join(f"{row['rms'][m]:9.4g} {row['unit']:>3s}" if m in row["rms"] else " " * 13 for m in models)
        percent = row["percent"].get("identified")
        lines.append(f"  {row['joint']:22s}{cells}   {row['signal_rms']:.4g} {row['unit']}"
                     + (f" (identified {percent:.1f}%)" if percent is not None else ""))
    for row in validation.get("not_scored", []):
        lines.append(f"  not scored: {row['reason']}")
    return lines


def _signal_lines(result: DynamicsResult) -> list[str]:
    lines = []
    for summary in result.recordings:
        if summary.checks is None:
            continue
        for check in summary.checks.checks:
            lines.append(f"  {summary.source}: {check.text}")
    return lines
