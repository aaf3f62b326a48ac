"""Report figures of the fit: parameter changes with their sigma, convergence, singular values, correlations."""

from __future__ import annotations

import numpy as np

from pincal.report.figure_style import AFTER, new_figure, plain_log_ticks

#: Up to this many identifiable parameters the correlation matrix is drawn with readable labels;
#: beyond, the page lists the strongest correlations instead.
MAX_MATRIX_PARAMETERS = 30


def parameter_changes(result):
    """Change from nominal of every joint parameter with its 1-sigma bar: lengths [mm], angles [mrad]."""
    rows = [p for p in result.parameter_table() if p["nominal"] is not None]
    lengths = [p for p in rows if p["unit"] == "m"]
    angles = [p for p in rows if p["unit"] != "m"]
    height = 1.2 + 0.16 * max(len(lengths), len(angles), 1)
    figure = new_figure(10.0, height)
    panels = figure.subplots(1, 2)
    for ax, group, unit in ((panels[0], lengths, "mm"), (panels[1], angles, "mrad")):
        _change_panel(ax, group, unit)
    figure.suptitle("Joint parameter changes from nominal, with 1σ (grey ×: not identifiable, kept at nominal)")
    return figure


def _change_panel(ax, group: list[dict], unit: str) -> None:
    if not group:
        ax.axis("off")
        return
    y = np.arange(len(group))[::-1]
    change = np.array([(p["value"] - p["nominal"]) * 1e3 for p in group])
    known = np.array([p["identifiable"] for p in group])
    sigma = np.array([p["std"] * 1e3 if p["identifiable"] else 0.0 for p in group])
    ax.errorbar(change[known], y[known], xerr=sigma[known], fmt="o", ms=3.5, color=AFTER, ecolor=AFTER,
                elinewidth=1.2, capsize=2.5, label="change ± 1σ")
    ax.plot(change[~known], y[~known], "x", ms=5, color="#8a8f96", label="not identifiable")
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(y, [p["name"] for p in group], fontsize=7)
    ax.set_ylim(-0.7, len(group) - 0.3)
    ax.set_xlabel(f"value − nominal [{unit}]")
    ax.set_title("lengths" if unit == "mm" else "angles and encoder offsets")


def convergence(result):
    """RMS of the weighted residual at each iteration of each stage, in multiples of the stated noise."""
    from matplotlib.ticker import MaxNLocator

    figure = new_figure(6.0, 4.0)
    ax = figure.add_subplot()
    count = max(result.problem.n_residuals, 1)
    start = 0
    for k, stage in enumerate(result.stages):
        costs = np.maximum(np.asarray(stage.solver.costs, float), 1e-300)
        steps = np.arange(start, start + costs.size)
        mark = "" if stage.solver.converged else " (NOT converged)"
        ax.semilogy(steps, np.sqrt(2.0 * costs / count), "o-", ms=4, color=f"C{k}", label=f"{stage.name}{mark}")
        start += costs.size - 1
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    plain_log_ticks(ax.yaxis)
    ax.set_xlabel("iteration [count, stages in sequence]")
    ax.set_ylabel("RMS weighted residual [× stated noise]")
    ax.set_title("Convergence (prior terms included)")
    ax.legend(loc="best")
    return figure


def singular_values(result, report: dict):
    """Singular values of the scaled Jacobian, log scale, with O1-O5 beside."""
    s = result.identifiability.singular_values
    figure = new_figure(6.0, 4.0)
    plot_area, text_area = figure.subplots(1, 2, width_ratios=[2.2, 1])
    if s.size:
        plot_area.semilogy(np.arange(1, s.size + 1), s, "o-", ms=4, color=AFTER)
    plot_area.set_xlabel("index [largest first]")
    plot_area.set_ylabel("singular value [-, unit-norm columns]")
    plot_area.set_title("Singular values, scaled Jacobian")
    indices = report["uncertainty"]["observability"]
    lines = [f"{name} = {value:.3g}" for name, value in indices.items()]
    lines += ["", f"condition\nnumber = {result.identifiability.condition_number:.4g}",
              f"{result.identifiability.n_identifiable} of {result.param.size}\nidentifiable"]
    text_area.axis("off")
    text_area.text(0.0, 1.0, "\n".join(lines), va="top", ha="left", family="monospace", fontsize=8.5,
                   transform=text_area.transAxes)
    return figure


def correlation_matrix(result) -> tuple[list[str], np.ndarray]:
    """Names and correlation matrix of the identifiable parameters' estimates."""
    free = result.identifiability.free
    covariance = result.covariance[np.ix_(free, free)]
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    scale = np.where(std > 0, std, 1.0)
    return [n for n, f in zip(result.param.names, free) if f], covariance / np.outer(scale, scale)


def strongest_correlations(result, count: int = 12) -> list[tuple[str, str, float]]:
    """The ``count`` pairs of identifiable parameters with the largest |correlation|, strongest first."""
    names, correlation = correlation_matrix(result)
    upper = np.triu_indices(len(names), 1)
    order = np.argsort(-np.abs(correlation[upper]), kind="stable")[:count]
    return [(names[upper[0][k]], names[upper[1][k]], float(correlation[upper][k])) for k in order]


def correlations(result):
    """Correlation matrix of the identifiable parameters, labelled (only drawn up to MAX_MATRIX_PARAMETERS)."""
    names, correlation = correlation_matrix(result)
    figure = new_figure(9.0, 8.0)
    ax = figure.add_subplot()
    image = ax.imshow(correlation, cmap="RdBu_r", vmin=-1.0, vmax=1.0, interpolation="nearest")
    ax.grid(False)
    ticks = np.arange(len(names))
    ax.set_xticks(ticks, names, rotation=90, fontsize=8)
    ax.set_yticks(ticks, names, fontsize=8)
    ax.set_title("Correlations of the identifiable parameters")
    figure.colorbar(image, ax=ax, shrink=0.8, label="correlation [-1, 1]")
    return figure
