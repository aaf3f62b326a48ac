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
                 f"{dependent} folded into combinations or without effect (the report lists them)")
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
    """The held-out table: per joint, RMS per model against the recorded torque, the identified model's
    against the filtered torque, and the signal's RMS (with the identified model's share of it)."""
    models = [m for m in ("nominal", "least_squares", "identified", "controller") if m in validation["models"]]
    head = title or f"held out ({validation['held_out']}), RMS of recorded minus predicted torque:"
    lines = [head, "  " + f"{'joint':20s}" + "".join(f"{_LABELS[m]:>14s}" for m in models)
             + f"{'(filtered)':>14s}{'signal':>14s}"]
    for row in validation["joints"]:
        unit = row["unit"]
        cells = "".join(f"{row['rms'][m]:10.4g} {unit:<3s}" if m in row["rms"] else " " * 14 for m in models)
        filtered = row["rms_filtered"].get("identified")
        cells += f"{filtered:10.4g} {unit:<3s}" if filtered is not None else " " * 14
        percent = row["percent"].get("identified")
        lines.append(f"  {row['joint']:20s}{cells}{row['signal_rms']:10.4g} {unit:<3s}"
                     + (f" (identified: {percent:.1f}%)" if percent is not None else ""))
    for row in validation.get("not_scored", []):
        lines.append(f"  not scored: {row['reason']}")
    return lines


def _signal_lines(result: DynamicsResult) -> list[str]:
    """Each recording's findings; a held-out recording's only where the training ones did not say the same."""
    lines, said = [], set()
    for summary in result.recordings:
        if summary.checks is None:
            continue
        for check in summary.checks.checks:
            if summary.role == "held-out" and (check.kind, check.joint) in said:
                continue
            said.add((check.kind, check.joint))
            lines.append(f"  {summary.source}: {check.text}")
    return lines
