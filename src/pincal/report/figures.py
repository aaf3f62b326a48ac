"""The report's figures, in page order, as PNG bytes (for the HTML page and for ``--figures DIR``).

Deterministic: matplotlib's default style whatever the user's
``matplotlibrc``, and PNG files without a ``Software`` stamp.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from pincal.records import dataclass
from pincal.report import figures_fit as fit
from pincal.report.figure_names import figure_names  # noqa: F401 (callers take the names from here too)
from pincal.report import figures_residuals as residuals
from pincal.report.figure_style import RC, png


@dataclass(frozen=True)
class RenderedFigure:
    """One rendered figure: file stem, caption and PNG bytes; ``wide`` figures span the page."""

    name: str
    caption: str
    png: bytes
    wide: bool = False


@dataclass(frozen=True)
class _Drawing:
    name: str
    caption: str
    wide: bool
    draw: Callable




def _drawings(result, report: dict, validation) -> list[_Drawing]:
    has_poses = any(m.tool_kind == "pose" for m in result.problem.measurements)
    matrix = result.identifiability.n_identifiable <= fit.MAX_MATRIX_PARAMETERS
    drawings = [
        _Drawing("01_residuals_per_row", "Position error norm of every measured point, nominal (best base and tool) "
                 "and calibrated; outliers circled.", True, lambda: residuals.residuals_per_row(result)),
        _Drawing("02_error_distribution", "Empirical distribution of the position error norms: training rows, and "
                 "held-out rows when they were asked for.", False,
                 lambda: residuals.error_distribution(result, validation)),
        _Drawing("03_axis_residuals", "Calibrated residual components (measured − predicted) per row and per axis, "
                 "in the measurement frame; the axis holds the bulk of the points, the rest are drawn at its edge.",
                 False, lambda: residuals.axis_residuals(result)),
        _Drawing("04_parameter_changes", "Change from nominal of every joint parameter with its 1σ bar; a change "
                 "much larger than its σ is what the data found.", True, lambda: fit.parameter_changes(result)),
        _Drawing("05_residuals_against_joints", "Calibrated residual components (measurement frame) against each "
                 "joint's reading: a trend or a wave means an effect the geometry does not model (compliance, gear "
                 "errors).", True, lambda: residuals.residuals_against_joints(result)),
        _Drawing("06_residuals_in_workspace", "Calibrated error norm against the tool's position in the robot's root "
                 "frame: errors growing with reach or height point to compliance.", True,
                 lambda: residuals.residuals_in_workspace(result)),
    ]
    if has_poses:
        drawings.append(_Drawing("07_orientation_residuals", "Pose rows: orientation error per row, nominal and "
                                 "calibrated, and the calibrated rotation error per axis of the measured frame.", True,
                                 lambda: residuals.orientation_residuals(result)))
    drawings += [
        _Drawing("08_convergence", "RMS of the weighted residual (residual / stated noise, prior terms included) at "
                 "each iteration of each stage.", False, lambda: fit.convergence(result)),
        _Drawing("09_singular_values", "Singular values of the identification Jacobian (unit-norm columns), "
                 "identifiable parameters of the last stage, with the observability indices.", False,
                 lambda: fit.singular_values(result, report)),
    ]
    if matrix:
        drawings.append(_Drawing("10_correlations", "Correlation matrix of the identifiable parameters' estimates.",
                                 True, lambda: fit.correlations(result)))
    if result.param.has_joint_errors:
        from pincal.report import figures_joint_errors as joint_error_figures

        drawings.append(_Drawing("11_joint_corrections", joint_error_figures.CAPTION, True,
                                 lambda: joint_error_figures.joint_corrections(result)))
    if report.get("observations"):
        from pincal.report.observations import observation_residuals

        drawings.append(_Drawing("12_observation_residuals", "Bearing and image rows: calibrated residuals as the "
                                 "instrument saw them, horizontal against vertical angle [arc seconds] or u against "
                                 "v [px], per station or camera.", True, lambda: observation_residuals(result)))
    return drawings


def render_figures(result, report: dict, validation=None) -> list[RenderedFigure]:
    """The report's figures, in page order, as PNG bytes."""
    import matplotlib.style

    with matplotlib.style.context("default"), matplotlib.rc_context(RC):
        return [RenderedFigure(d.name, d.caption, png(d.draw()), d.wide) for d in _drawings(result, report, validation)]


def save_figures(result, report: dict, validation, directory: str | os.PathLike) -> list[Path]:
    """Write the report's figures as PNG files into ``directory`` (created if needed); return their paths."""
    from pincal.errors import OutputError
    from pincal.io.files import write_atomically

    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{directory}: cannot create the figure folder: {exc.strerror or exc}") from None
    paths = []
    for figure in render_figures(result, report, validation):
        path = directory / f"{figure.name}.png"
        write_atomically(path, figure.png)
        paths.append(path)
    return paths
