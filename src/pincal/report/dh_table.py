"""A DH table as a document (YAML or JSON) and as text, in metres/radians or millimetres/degrees."""

from __future__ import annotations

import math

from pincal.use.dh import DHTable
from pincal.io.urdf_export import rotation_to_rpy

#: Unit systems: name -> (length unit, factor from metres, angle unit, factor from radians).
UNITS = {"m-rad": ("m", 1.0, "rad", 1.0), "mm-deg": ("mm", 1e3, "deg", 180.0 / math.pi)}

FORMULAS = {
    "classic": "T_i = Rz(theta + q) Tz(d) Tx(a) Rx(alpha) for revolute joints, Rz(theta) Tz(d + q) Tx(a) Rx(alpha) "
    "for prismatic ones",
    "modified": "T_i = Rx(alpha) Tx(a) Rz(theta + q) Tz(d) for revolute joints, Rx(alpha) Tx(a) Rz(theta) Tz(d + q) "
    "for prismatic ones; row i holds alpha_(i-1), a_(i-1), theta_i, d_i (Craig)",
}


def dh_document(table: DHTable, units: str, robot: str, tool_frame: str, calibration: str,
                correction_kind: str = "none", geometry: str = "alone") -> dict:
    """Everything a controller or tool needs to rebuild the kinematics from the table.

    ``geometry``: ``"alone"`` (the table holds the geometry best used without
    the joint correction) or ``"whole"`` (the whole model's, exact only with it).
    """
    length, to_length, angle, to_angle = UNITS[units]
    document = {
        "convention": table.convention,
        "formula": FORMULAS[table.convention],
        "joint_variable": "q = joint reading + encoder_offset",
        "tool_in_root": "base * T_1 * ... * T_n * tool (the URDF tool frame in the URDF root frame)",
        "units": {"length": length, "angle": angle},
        "rpy": "base and tool rotations as URDF roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)",
        "robot": robot,
        "tool_frame": tool_frame,
        "calibration": calibration,
        "base": _placement(table.base, "DH frame 0 in the URDF root frame", to_length, to_angle),
        "tool": _placement(table.tool, f"the URDF frame '{tool_frame}' in DH frame n", to_length, to_angle),
        "joints": [
            {
                "name": row.joint,
                "type": "prismatic" if row.prismatic else "revolute",
                "theta": row.theta * to_angle,
                "d": row.d * to_length,
                "a": row.a * to_length,
                "alpha": row.alpha * to_angle,
                "encoder_offset": row.encoder_offset * (to_length if row.prismatic else to_angle),
            }
            for row in table.rows
        ],
        "check": {
            "configurations": "200 random configurations inside the joint limits, against the calibrated model",
            "max_position_error_m": table.check_position,
            "max_orientation_error_rad": table.check_orientation,
        },
    }
    if correction_kind != "none":
        document["geometry"] = geometry
        if geometry == "alone":
            document["note"] = (f"the calibration's configuration-dependent joint correction ({correction_kind}) cannot "
                                "be held by a DH table: this table holds the geometry best used without it (the "
                                "geometric calibration, as the calibrated URDF holds it); do not apply the correction "
                                "to it")
        else:
            document["note"] = (f"this table holds the whole model's geometry: exact only with the calibration's "
                                f"joint correction ({correction_kind}), applied to the readings (the report's model "
                                "section or the joint-correction file); without it, use the default table "
                                "(--geometry alone)")
    return document


def dh_text(document: dict) -> str:
    """The table as a screenful."""
    units = document["units"]
    lines = [f"{document['convention']} DH of {document['robot']} to {document['tool_frame']} "
             f"({units['length']}, {units['angle']}); {document['formula']}"]
    lines.append(f"  {'joint':24s}{'type':>10s}{'theta':>16s}{'d':>16s}{'a':>16s}{'alpha':>16s}{'offset':>16s}")
    for j in document["joints"]:
        lines.append(f"  {j['name']:24s}{j['type']:>10s}" + "".join(
            f"{_fixed(j[k]):>16s}" for k in ("theta", "d", "a", "alpha", "encoder_offset")))
    for key in ("base", "tool"):
        p = document[key]
        lines.append(f"  {key}: xyz {' '.join(map(_fixed, p['xyz']))}, rpy {' '.join(map(_fixed, p['rpy']))}")
    check = document["check"]
    lines.append(f"checked on 200 configurations: within {check['max_position_error_m']:.2g} m and "
                 f"{check['max_orientation_error_rad']:.2g} rad of the calibrated model")
    return "\n".join(lines)


def _fixed(value: float) -> str:
    """Six decimals, never "-0.000000"."""
    return f"{round(value, 6) + 0.0:.6f}"


def _placement(placement, frame: str, to_length: float, to_angle: float) -> dict:
    return {
        "frame": frame,
        "xyz": [float(v) * to_length for v in placement.translation],
        "rpy": [float(v) * to_angle for v in rotation_to_rpy(placement.rotation)],
    }
