"""Figures of a dynamic identification: held-out torques over time, residual spectra, base parameters.

Drawn on pyplot-free Agg figures (:mod:`pincal.report.figure_style`), returned as PNG bytes.
"""

from __future__ import annotations

import numpy as np

from pincal.dynamics.result import DynamicsResult

_MODELS = (("nominal", "nominal URDF", "#d95f02"), ("identified", "identified", "#1f77b4"))


def held_out_torques(result: DynamicsResult, joint: int) -> bytes:
    """Recorded against predicted torque of one joint over the held-out samples."""
    from pincal.report.figure_style import new_figure, png

    figure = new_figure(11.0, 2.6)
    axes = figure.add_subplot()
    offset = 0.0
    for part in result.validation.parts:
        if not part.scored[joint]:
            continue
        times = part.motion.times - part.motion.times[0] + offset
        axes.plot(times, part.measured[:, joint], color="#555555", linewidth=0.6, label="recorded")
        for model, label, colour in _MODELS:
            axes.plot(times, part.predictions[model][:, joint], color=colour, linewidth=0.9, label=label)
        offset = times[-1] + 1.0
    handles, labels = axes.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    axes.legend(unique.values(), unique.keys(), loc="upper right", ncols=3)
    chain = result.robot.chain[joint]
    axes.set_ylabel(f"{chain.name} [{'N' if chain.prismatic else 'N m'}]")
    axes.set_xlabel("time in the held-out samples [s]")
    return png(figure)


def residual_spectra(result: DynamicsResult) -> bytes:
    """Power spectral density of the held-out residual (recorded minus identified) per scored joint."""
    from scipy.signal import welch

    from pincal.report.figure_style import new_figure, png

    figure = new_figure(11.0, 3.4)
    axes = figure.add_subplot()
    names = result.robot.joint_names
    for k, name in enumerate(names):
        pieces = [p for p in result.validation.parts if p.scored[k]]
        if not pieces:
            continue
        part = max(pieces, key=lambda p: p.motion.n_samples)
        residual = part.measured[:, k] - part.predictions["identified"][:, k]
        rate = 1.0 / float(np.median(np.diff(part.motion.times)))
        segment = min(len(residual), 1024)
        frequencies, power = welch(residual, fs=rate, nperseg=segment)
        axes.semilogy(frequencies[1:], power[1:], linewidth=0.9, label=name)
    axes.axvline(result.cutoff, color="#555555", linestyle="--", linewidth=0.8, label=f"cut-off {result.cutoff:.3g} Hz")
    axes.set_xscale("log")
    axes.set_xlabel("frequency [Hz]")
    axes.set_ylabel("residual PSD [(N m)^2/Hz]")
    axes.legend(ncols=4, fontsize=7)
    return png(figure)


def base_parameter_errors(result: DynamicsResult) -> bytes:
    """Each identified base parameter's change from the URDF, in its standard deviations (least squares)."""
    from pincal.report.figure_style import new_figure, png

    ls = result.least_squares
    nominal = ls.base.values(result.nominal)
    with np.errstate(divide="ignore", invalid="ignore"):
        change = (ls.values - nominal) / ls.std
    keep = ls.base.identified
    figure = new_figure(11.0, 3.0)
    axes = figure.add_subplot()
    index = np.arange(int(keep.sum()))
    axes.bar(index, np.clip(change[keep], -50, 50), color="#1f77b4")
    axes.axhline(0.0, color="#555555", linewidth=0.6)
    axes.set_xlabel("identified base parameter (pivot order)")
    axes.set_ylabel("change from the URDF [std]")
    return png(figure)
