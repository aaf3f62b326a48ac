"""The names of the report's figures: known before the fit (the --figures folder is checked then), drawn after it."""

from __future__ import annotations


def figure_names() -> tuple[str, ...]:
    """Every figure a report may hold, in page order: a run draws these or a part of them (known before the fit)."""
    return ("01_residuals_per_row", "02_error_distribution", "03_axis_residuals", "04_parameter_changes",
            "05_residuals_against_joints", "06_residuals_in_workspace", "07_orientation_residuals", "08_convergence",
            "09_singular_values", "10_correlations", "11_joint_corrections", "12_observation_residuals")
