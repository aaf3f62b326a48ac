"""Figures of the errors that follow the joints: calibrated joint corrections, and residuals against each reading.

Non-geometric errors show up as structure in the residuals plotted against
a joint's reading (a sine over a joint's turn, a sag where gravity loads
it). Kept apart from :mod:`pincal.io.html_report`, which adds these to its
figures: each drawing takes the report's ``new_figure(width, height)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

#: Colour of the calibrated model, as the report's.
AFTER = "#1f77b4"
#: Points of the harmonic curve across a joint's range.
CURVE_POINTS = 200

CAPTIONS = {
    "07_joint_corrections": "Calibrated joint correction [mrad] of each joint at each measured row against the "
    "joint's reading (model angle = reading + offset + correction); the harmonic part, a function of the joint's "
    "own reading, as a curve with its 1-sigma band. Not in the URDF: see the joint-correction file.",
    "08_residuals_by_joint": "Calibrated position error norm of every measured point against each chain joint's "
    "reading: errors that follow a joint's reading are what the model does not hold (a joint error model may).",
}


def joint_error_drawings(result, new_figure: Callable) -> list[tuple[str, bool, Callable, str]]:
    """(name, full width, draw, caption) of the figures for ``result`` (the corrections only with joint errors)."""
    drawings = []
    if result.param.has_joint_errors:
        drawings.append(("07_joint_corrections", True, lambda: _fig_corrections(result, new_figure),
                         CAPTIONS["07_joint_corrections"]))
    drawings.append(("08_residuals_by_joint", True, lambda: _fig_residuals_by_joint(result, new_figure),
                     CAPTIONS["08_residuals_by_joint"]))
    return drawings


def _grid(figure, count: int, columns: int = 4):
    rows = -(-count // columns)
    axes = np.atleast_1d(figure.subplots(rows, columns, squeeze=False).ravel())
    for ax in axes[count:]:
        ax.set_visible(False)
    return axes[:count]


def _fig_corrections(result, new_figure):
    """(7) Each joint's correction at the data rows, and its harmonic curve with the 1-sigma band."""
    param, phi = result.param, result.phi
    readings = _point_readings(result, per_row=True)
    corrections = np.concatenate([result.joint_correction(m.joint_positions, getattr(m, "payload", None))
                                  for m in result.problem.measurements]) * 1e3
    joints = sorted({t.joint for t in param.error_terms})
    figure = new_figure(10.0, 2.4 * -(-len(joints) // 4) + 0.4)
    for ax, k in zip(_grid(figure, len(joints)), joints):
        joint = param.robot.chain[k]
        ax.plot(readings[:, k], corrections[:, k], ".", ms=4, color=AFTER, label="at the data rows")
        harmonic = [i for i, t in enumerate(param.error_terms) if t.joint == k and t.model == "harmonic"]
        if harmonic:
            q = np.linspace(readings[:, k].min(), readings[:, k].max(), CURVE_POINTS)
            curve, band = _harmonic_curve(result, k, harmonic, q)
            ax.plot(q, curve * 1e3, "-", color=AFTER, lw=1.2, label="harmonic part")
            ax.fill_between(q, (curve - band) * 1e3, (curve + band) * 1e3, color=AFTER, alpha=0.2, lw=0)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_title(joint.name, fontsize=9)
        ax.set_xlabel("reading [rad]")
        ax.set_ylabel("correction [mrad]")
    figure.suptitle("Calibrated joint corrections")
    return figure


def _harmonic_curve(result, k: int, terms: list[int], q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The harmonic part of joint ``k``'s correction along readings ``q`` [rad], and its standard deviation."""
    param = result.param
    start = param.error_slice.start
    index = [start + i for i in terms]
    readings = np.zeros((len(q), len(param.robot.chain)))
    readings[:, k] = q
    harmonic = next(m for m in param.error_models if m.name == "harmonic")
    features = harmonic.features(param.robot, tuple(param.error_terms[i] for i in terms), readings)  # (T, M)
    curve = result.phi[index] @ features
    covariance = result.covariance[np.ix_(index, index)]
    band = np.sqrt(np.maximum(np.einsum("tm,ts,sm->m", features, covariance, features), 0.0))
    return curve, band


def _fig_residuals_by_joint(result, new_figure):
    """(8) Calibrated error norm of every measured point against each joint's reading."""
    readings = _point_readings(result)
    after = np.linalg.norm(result.errors_after, axis=-1) * 1e3
    chain = result.param.robot.chain
    figure = new_figure(10.0, 2.4 * -(-len(chain) // 4) + 0.4)
    for k, ax in enumerate(_grid(figure, len(chain))):
        ax.plot(readings[:, k], after, ".", ms=4, color=AFTER)
        ax.set_ylim(bottom=0.0)
        ax.set_title(chain[k].name, fontsize=9)
        ax.set_xlabel(f"reading [{chain[k].unit}]")
        ax.set_ylabel("calibrated error [mm]")
    figure.suptitle("Calibrated residuals against each joint's reading")
    return figure


def _point_readings(result, per_row: bool = False) -> np.ndarray:
    """(R, n) the readings of the row of every measured point (``per_row``: of every data row)."""
    parts = []
    for model in result.problem.measurements:
        rows = np.arange(model.n_rows) if per_row else np.asarray(model.group_rows())
        parts.append(np.atleast_2d(model.joint_positions)[rows])
    return np.concatenate(parts)
