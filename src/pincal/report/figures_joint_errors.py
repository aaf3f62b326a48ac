"""The calibrated joint corrections as a figure: each joint's correction against its reading.

Residuals against each reading are in :mod:`pincal.report.figures_residuals`;
this shows what the joint error model takes out of them.
"""

from __future__ import annotations

import numpy as np

from pincal.report.figure_style import AFTER, new_figure

#: Points of the harmonic curve across a joint's range.
CURVE_POINTS = 200
CAPTION = ("Calibrated joint correction of each joint at each measured row against the joint's reading (model angle "
           "= reading + offset + correction); the harmonic part, a function of the joint's own reading, as a curve "
           "with its 1σ band. Not in the URDF: see the joint-correction file.")


def _grid(figure, count: int, columns: int = 4):
    rows = -(-count // columns)
    axes = np.atleast_1d(figure.subplots(rows, columns, squeeze=False).ravel())
    for ax in axes[count:]:
        ax.set_visible(False)
    return axes[:count]


def joint_corrections(result):
    """Each joint's correction at the data rows, and its harmonic curve with the 1-sigma band."""
    param = result.param
    readings = _row_readings(result)
    corrections = np.concatenate([result.joint_correction(np.atleast_2d(m.joint_positions)[: m.n_rows],
                                                          getattr(m, "payload", None))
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


def _row_readings(result) -> np.ndarray:
    """(N, n) the readings of every data row, model after model."""
    return np.concatenate([np.atleast_2d(m.joint_positions)[: m.n_rows] for m in result.problem.measurements])
