"""Report figures of the residuals: per row, their distribution, per axis, against the joints and the workspace.

Every function takes the :class:`~pincal.fit.result.CalibrationResult` (and the
validation where it matters) and returns a matplotlib figure. Position
residuals are measured minus predicted, in the measurement frame (the
instrument's); orientation residuals are rotation vectors in the measured
frame as predicted. Each axis says its unit, each per-axis plot its frame.
"""

from __future__ import annotations

import numpy as np

from pincal.report.figure_style import (
    AFTER,
    AXIS_COLOURS,
    BEFORE,
    FLOOR,
    OUTLIER,
    beyond_note,
    plain_log_ticks,
    plot_clipped,
    length_unit,
    new_figure,
    robust_limits,
)

FRAME = "measurement frame"


# ----------------------------------------------------------------------------- data per measured point


def norms(errors: np.ndarray) -> np.ndarray:
    """(R,) norms of (R, 3) errors."""
    return np.linalg.norm(np.asarray(errors, float).reshape(-1, 3), axis=1)


def point_rows(result) -> np.ndarray:
    """Data row of each measured point (with several measurement models, their rows follow one another)."""
    parts, offset = [], 0
    for model in result.problem.measurements:
        parts.append(np.asarray(model.group_rows()) + offset)
        offset += model.n_rows
    return np.concatenate(parts) if parts else np.zeros(0, int)


def outlier_mask(result) -> np.ndarray:
    """True for each measured point whose row a robust loss named an outlier."""
    masks = []
    outliers = result.outliers or [()] * len(result.problem.measurements)
    for model, rows in zip(result.problem.measurements, outliers):
        masks.append(np.isin(model.group_rows(), np.asarray(rows, int)))
    return np.concatenate(masks) if masks else np.zeros(0, bool)


def point_readings(result) -> np.ndarray:
    """(R, n) the joint readings of each measured point's row."""
    return np.concatenate([m.joint_positions[np.asarray(m.group_rows())] for m in result.problem.measurements])


def point_positions_in_root(result) -> np.ndarray:
    """(R, 3) where the calibrated tool (first marker, or the measured frame) is at each point's row, root frame [m]."""
    from pincal.fit.result import predict_points

    in_instrument = predict_points(result.param, result.phi, point_readings(result))[:, 0]
    base = result.base_placement
    return (in_instrument - base.translation) @ base.rotation


def validation_label(validation) -> str:
    """"5-fold" for cross-validation, "12 rows held out" for a single split."""
    if validation.folds > 1:
        return f"{validation.folds}-fold"
    return f"{validation.held_out_rows.size} rows held out"


# ----------------------------------------------------------------------------- figures


def residuals_per_row(result):
    """Error norm per row before and after, log scale, outliers circled."""
    rows, outliers = point_rows(result), outlier_mask(result)
    before, after = norms(result.errors_before), norms(result.errors_after)
    unit = length_unit(np.concatenate([before, after]))
    figure = new_figure(10.0, 3.6)
    ax = figure.add_subplot()
    scale = unit.per_metre
    ax.semilogy(rows, np.maximum(before, FLOOR) * scale, "o", ms=3.5, color=BEFORE, label="nominal (best base/tool)")
    ax.semilogy(rows, np.maximum(after, FLOOR) * scale, "s", ms=3.5, color=AFTER, label="calibrated")
    ax.axhline(result.rms_before * scale, color=BEFORE, ls=":", lw=1, label=f"RMS nominal {_text(result.rms_before)}")
    if outliers.any():
        inliers = result.rms_after_inliers
        ax.axhline(inliers * scale, color=AFTER, ls=":", lw=1, label=f"RMS calibrated, inliers {_text(inliers)}")
        ax.semilogy(rows[outliers], np.maximum(after[outliers], FLOOR) * scale, "o", ms=9, mfc="none", mew=1.5,
                    color=OUTLIER, label=f"outliers ({len(np.unique(rows[outliers]))} rows)")
    else:
        ax.axhline(result.rms_after * scale, color=AFTER, ls=":", lw=1,
                   label=f"RMS calibrated {_text(result.rms_after)}")
    ax.set_xlabel("data row [index, from 0]")
    ax.set_ylabel(f"position error norm [{unit.name}]")
    ax.set_title("Residual norm per row")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return figure


def error_distribution(result, validation):
    """Empirical CDF of the error norms, training and held-out, on a log axis."""
    figure = new_figure(6.0, 4.0)
    ax = figure.add_subplot()
    series = [("training, nominal", result.errors_before, BEFORE, "-"),
              ("training, calibrated", result.errors_after, AFTER, "-")]
    if validation is not None:
        label = validation_label(validation)
        series += [(f"held-out ({label}), nominal", validation.errors_nominal, BEFORE, "--"),
                   (f"held-out ({label}), calibrated", validation.errors_calibrated, AFTER, "--")]
    unit = length_unit(np.concatenate([norms(e) for _, e, _, _ in series]))
    for label, errors, colour, style in series:
        values = np.sort(np.maximum(norms(errors), FLOOR)) * unit.per_metre
        fraction = np.arange(1, values.size + 1) / values.size
        ax.step(values, fraction, where="post", color=colour, ls=style, lw=1.5, label=label)
    ax.set_xscale("log")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlabel(f"position error norm [{unit.name}]")
    ax.set_ylabel("fraction of points below [-]")
    ax.set_title("Error distribution")
    ax.legend(loc="lower right")
    return figure


def axis_residuals(result):
    """Calibrated residual components per row (left) and their spread per axis (right), robust limits."""
    rows, errors = point_rows(result), np.asarray(result.errors_after, float)
    unit = length_unit(errors)
    values = errors * unit.per_metre
    limits = robust_limits(values)
    figure = new_figure(6.0, 4.0)
    row_axes, box_axes = figure.subplots(1, 2, sharey=True, width_ratios=[3, 1])
    beyond_total = 0
    for k, (axis, colour) in enumerate(zip("xyz", AXIS_COLOURS)):
        beyond_total += plot_clipped(row_axes, rows, values[:, k], limits, colour, axis)
    row_axes.axhline(0.0, color="k", lw=0.8)
    row_axes.set_ylim(*limits)
    row_axes.set_xlabel("data row [index, from 0]")
    row_axes.set_ylabel(f"calibrated residual, {FRAME} [{unit.name}]")
    row_axes.set_title(f"Per-axis residuals after calibration ({FRAME})")
    row_axes.legend(loc="upper right", ncols=3, title=beyond_note(beyond_total) if beyond_total else None,
                    title_fontsize=7)
    box_axes.boxplot([np.clip(values[:, k], *limits) for k in range(3)], widths=0.6,
                     flierprops={"marker": ".", "ms": 3})
    box_axes.set_xticks([1, 2, 3], [f"{a} [{unit.name}]" for a in "xyz"], fontsize=7)
    box_axes.set_title("per axis")
    return figure


def residuals_against_joints(result):
    """Calibrated residual components against each chain joint's reading (compliance, gear errors)."""
    readings, errors = point_readings(result), np.asarray(result.errors_after, float)
    unit = length_unit(errors)
    values = errors * unit.per_metre
    limits = robust_limits(values)
    chain = result.param.robot.chain
    columns = 3 if len(chain) > 4 else len(chain)
    lines = int(np.ceil(len(chain) / columns))
    figure = new_figure(10.0, 1.0 + 2.3 * lines)
    grid = figure.subplots(lines, columns, sharey=True, squeeze=False)
    for k, ax in enumerate(grid.flat):
        if k >= len(chain):
            ax.axis("off")
            continue
        joint = chain[k]
        reading = readings[:, k] * (1.0 if joint.prismatic else np.degrees(1.0))
        for a, (axis, colour) in enumerate(zip("xyz", AXIS_COLOURS)):
            plot_clipped(ax, reading, values[:, a], limits, colour, axis, size=3.0)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylim(*limits)
        ax.set_xlabel(f"{joint.name} [{'m' if joint.prismatic else 'deg'}]", fontsize=8)
        if k % columns == 0:
            ax.set_ylabel(f"residual [{unit.name}]")
    grid.flat[0].legend(loc="upper right", ncols=3, fontsize=7)
    figure.suptitle(f"Calibrated residuals ({FRAME}: x, y, z) against each joint's reading")
    return figure


def residuals_in_workspace(result):
    """Calibrated residual norm against where the tool was, in the robot's root frame."""
    positions, after = point_positions_in_root(result), norms(result.errors_after)
    unit = length_unit(after)
    values = after * unit.per_metre
    limits = robust_limits(values)
    limits = (0.0, limits[1])
    figure = new_figure(10.0, 3.0)
    panels = figure.subplots(1, 3, sharey=True)
    for k, ax in enumerate(panels):
        beyond = plot_clipped(ax, positions[:, k], values, limits, AFTER)
        ax.set_ylim(*limits)
        ax.set_xlabel(f"tool {'xyz'[k]}, robot root frame [m]")
    panels[0].set_ylabel(f"calibrated error norm [{unit.name}]")
    if beyond:
        panels[0].set_title(beyond_note(beyond), fontsize=8)
    figure.suptitle("Calibrated error against the position in the workspace (robot root frame)")
    return figure


def orientation_residuals(result):
    """Pose rows: orientation error norm per row before/after, and the calibrated components."""
    poses = [m for m in result.problem.measurements if m.tool_kind == "pose"]
    before = np.concatenate([m.orientation_errors(result.param, result.stages[0].solver.phi) for m in poses])
    after = np.concatenate([m.orientation_errors(result.param, result.phi) for m in poses])
    rows = np.arange(after.shape[0])
    figure = new_figure(10.0, 3.6)
    norm_axes, axis_axes = figure.subplots(1, 2, width_ratios=[1, 1])
    norm_axes.semilogy(rows, np.maximum(norms(before), FLOOR) * 1e3, "o", ms=3.5, color=BEFORE,
                       label="nominal (best base/tool)")
    norm_axes.semilogy(rows, np.maximum(norms(after), FLOOR) * 1e3, "s", ms=3.5, color=AFTER, label="calibrated")
    plain_log_ticks(norm_axes.yaxis)
    norm_axes.set_xlabel("pose row [index, from 0]")
    norm_axes.set_ylabel("orientation error [mrad]")
    norm_axes.set_title("Orientation error per pose row")
    norm_axes.legend(loc="best")
    values = after * 1e3
    limits = robust_limits(values)
    beyond_total = 0
    for k, (axis, colour) in enumerate(zip("xyz", AXIS_COLOURS)):
        beyond_total += plot_clipped(axis_axes, rows, values[:, k], limits, colour, f"about {axis}")
    axis_axes.axhline(0.0, color="k", lw=0.8)
    axis_axes.set_ylim(*limits)
    axis_axes.set_xlabel("pose row [index, from 0]")
    axis_axes.set_ylabel("calibrated rotation error, measured frame [mrad]")
    axis_axes.set_title("Per-axis orientation residuals (measured frame)")
    axis_axes.legend(loc="upper right", ncols=3, fontsize=7,
                     title=beyond_note(beyond_total) if beyond_total else None, title_fontsize=7)
    return figure


def _text(metres: float) -> str:
    """A length in mm, or in µm below 0.1 mm, four significant digits."""
    if abs(metres) < 1e-4:
        return f"{metres * 1e6:.4g} µm"
    return f"{metres * 1e3:.4g} mm"
