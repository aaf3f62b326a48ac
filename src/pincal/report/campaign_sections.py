"""Report sections of campaigns beyond one instrument: sessions, fixed points, gauges, outliers by file."""

from __future__ import annotations

import numpy as np

from pincal.fit.result import CalibrationResult

#: Parameter blocks that place the outside world (measurement frames, planes, fixed points):
#: what the data leaves of them unseen is a choice of frame, a gauge, not a failure.
FRAME_BLOCKS = ("base", "plane", "point")

GAUGE_NOTE = (
    "directions no measurement can see, held where they started: the frame of a session without an "
    "instrument (fixed points, planes or distances only; the first such session's frame is the fixture's), "
    "a two-socket fixture's turn about the line through its sockets. A choice of frame, not a failure: "
    "the calibrated geometry does not depend on it"
)


def gauge_names(result: CalibrationResult) -> list[str]:
    """The unidentifiable parameters that only place the outside world."""
    blocks = {p.name: p.block for p in result.param.parameters}
    return [u.name for u in result.identifiability.unidentifiable if blocks[u.name] in FRAME_BLOCKS]


def sessions_section(result: CalibrationResult) -> list[dict]:
    """Per session: rows, errors before and after, the measurement frame placement and the tool."""
    param, start = result.param, result.stages[0].solver.phi
    out = []
    for session in param.sessions:
        models = [m for m in result.problem.measurements if m.session == session.name]
        before = np.concatenate([m.position_errors(param, start) for m in models])
        after = np.concatenate([m.position_errors(param, result.phi) for m in models])
        residual = np.concatenate([m.compute_error(param, result.phi) for m in models])
        view, local = session.param, session.local(result.phi)
        entry = {
            "name": session.name,
            "rows": int(sum(m.n_rows for m in models)),
            "rms_before": _rms(before),
            "rms_after": _rms(after),
            "noise_scale": float(np.sqrt(np.mean(residual**2))) if residual.size else None,
            "base_placement": view.base_placement(local).homogeneous.tolist(),
            "tool_points": view.tool_points(local).tolist() if view.n_markers else [],
        }
        if view.n_frames:
            entry["tool_placement"] = _frames(view, local)
        out.append(entry)
    return out


def tool_placement_entry(result: CalibrationResult):
    """The measured frame(s) in the tool frame: one 4x4 matrix, or a list of K."""
    return _frames(result.param, result.phi)


def points_section(result: CalibrationResult) -> list[dict]:
    """Each fixed point's place in the measurement frame (the first session's), with its std [m]."""
    param = result.param
    out = []
    for k, name in enumerate(param.points):
        start = param.point_slice.start + 3 * k
        out.append({"name": name, "position": param.point(result.phi, k).tolist(),
                    "std": result.std[start : start + 3].tolist()})
    return out


def outliers_section(result: CalibrationResult, parts=None, row_lines=None) -> list[dict]:
    """The rows a robust loss found beyond its threshold: model row, and file and line when known."""
    out = []
    for k, rows in enumerate(result.outliers):
        for r in rows:
            entry = {"row": int(r)}
            if parts is not None:
                entry.update(file=parts[k].source, line=int(parts[k].lines[r]))
            elif row_lines is not None and k == 0:
                entry["line"] = int(row_lines[r])
            if parts is not None or k == 0:
                out.append(entry)
    return out


def _frames(param, phi):
    frames = [param.tool_placement(phi, k).homogeneous.tolist() for k in range(param.n_frames)]
    return frames[0] if len(frames) == 1 else frames


def _rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=-1)))) if errors.size else 0.0
