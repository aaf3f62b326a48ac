"""How large the corrections of a compensation are: a terminal summary and its JSON twin."""

from __future__ import annotations

import numpy as np

from pincal.use.compensation import Compensation
from pincal.model.robot import Robot

#: Corrections beyond this [rad] / [m] are named: near a singularity small model errors need large joint motions.
LARGE_CORRECTION = 0.05


def compensation_dict(compensation: Compensation, robot: Robot, lines: np.ndarray, kind: str) -> dict:
    """Counts, per-joint corrections, tool errors without and with compensation, unreached rows (m, rad)."""
    reached = compensation.reached
    corrections = compensation.corrections[reached]
    joints = []
    for k, joint in enumerate(robot.chain):
        values = corrections[:, k][np.isfinite(corrections[:, k])]
        joints.append({
            "joint": joint.name, "unit": joint.unit,
            "rms": _rms(values), "max_abs": float(np.max(np.abs(values))) if values.size else None,
        })
    return {
        "targets": kind,
        "rows": compensation.n_rows,
        "reached": int(reached.sum()),
        "corrections": joints,
        "uncompensated": _errors(compensation.uncompensated_position[reached],
                                 compensation.uncompensated_orientation[reached]),
        "residual": _errors(compensation.residual_position[reached], compensation.residual_orientation[reached]),
        "not_reached": [
            {"line": int(lines[i]), "reason": compensation.reasons[i]} for i in np.flatnonzero(~reached)
        ],
        "large_corrections": [int(lines[i]) for i in np.flatnonzero(
            reached & (np.nan_to_num(np.abs(compensation.corrections)).max(axis=1, initial=0.0) > LARGE_CORRECTION))],
    }


def compensation_text(summary: dict, source: str, out: str) -> str:
    """The summary as a screenful (mm and mrad)."""
    lines = [f"compensated {summary['reached']} of {summary['rows']} {summary['targets'][:-1]} targets of "
             f"{source} -> {out}"]
    lines.append(f"{'correction per joint':28s}{'RMS':>12s}{'max':>12s}")
    for joint in summary["corrections"]:
        unit = "mm" if joint["unit"] == "m" else "mrad"
        lines.append(f"  {joint['joint']:26s}{_milli(joint['rms']):>12s}{_milli(joint['max_abs']):>12s} {unit}")
    before, after = summary["uncompensated"], summary["residual"]
    lines.append(f"tool error if sent uncompensated: position RMS {_milli(before['position_rms'])} mm "
                 f"(max {_milli(before['position_max'])}), orientation RMS {_milli(before['orientation_rms'])} mrad "
                 f"(max {_milli(before['orientation_max'])})")
    lines.append(f"predicted tool error after:       position max {_small(after['position_max'])} m, "
                 f"orientation max {_small(after['orientation_max'])} rad")
    if summary["large_corrections"]:
        large = summary["large_corrections"]
        lines.append(f"warning: {len(large)} rows need a correction above {LARGE_CORRECTION * 1e3:g} mrad (lines "
                     f"{', '.join(map(str, large[:10]))}{' ...' if len(large) > 10 else ''}): near a singularity, "
                     "where small model errors need large joint motions; check the path there")
    if summary["not_reached"]:
        shown = ", ".join(str(r["line"]) for r in summary["not_reached"][:10])
        more = " ..." if len(summary["not_reached"]) > 10 else ""
        lines.append(f"not reached: {len(summary['not_reached'])} rows (lines {shown}{more}; reasons on stderr)")
    return "\n".join(lines)


def _errors(position: np.ndarray, orientation: np.ndarray) -> dict:
    position, orientation = position[np.isfinite(position)], orientation[np.isfinite(orientation)]
    return {
        "position_rms": _rms(position), "position_max": _max(position),
        "orientation_rms": _rms(orientation), "orientation_max": _max(orientation),
    }


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values**2))) if values.size else None


def _max(values: np.ndarray) -> float | None:
    return float(np.max(values)) if values.size else None


def _milli(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e3:.4f}"


def _small(value: float | None) -> str:
    return "-" if value is None else f"{value:.2g}"
