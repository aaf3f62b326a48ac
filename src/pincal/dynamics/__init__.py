"""Dynamic identification: inertial parameters, friction, offsets and rotor inertia from recordings.

One concept per module, data flowing one way (see :mod:`pincal.dynamics.identification`):

- recordings: :mod:`~.recording` (the data), :mod:`~.recording_csv`, :mod:`~.recording_bag`,
  :mod:`~.recording_files` (reading them), :mod:`~.transmission` (gears, coupling, drive gains);
- signals: :mod:`~.signals` (clock, zero-phase filter, derivatives), :mod:`~.signal_checks`;
- the model: :mod:`~.bodies` (chain bodies, standard parameters, pseudo-inertia), :mod:`~.regressor`
  (``TorqueRegressor``: named columns, ``compute_error`` / ``linearize``), :mod:`~.fit_rows`
  (parallel filtering), :mod:`~.equations` (per-joint triangular factors), :mod:`~.scales`;
- estimation: :mod:`~.base_parameters` (pivoted QR, noise-tied tolerance, named combinations),
  :mod:`~.structure` (the base parameters without data, a trajectory's condition number),
  :mod:`~.least_squares`, :mod:`~.consistent` (the LMI fit), :mod:`~.validation`;
- results and files: :mod:`~.result`, :mod:`~.report_file`, :mod:`~.parameter_file`,
  :mod:`~.urdf_inertials`, :mod:`~.replay` (the report's JSON, summary, HTML page and figures are
  :mod:`pincal.report.dynamics_document`, ``dynamics_summary``, ``dynamics_page``, ``dynamics_figures``);
- simulation: :mod:`~.trajectory` (Fourier trajectories), :mod:`~.simulation` (truths, recordings).

Names are imported lazily.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "identify_dynamics": "pincal.dynamics.identification",
    "Settings": "pincal.dynamics.identification",
    "DynamicsResult": "pincal.dynamics.result",
    "TorqueRecording": "pincal.dynamics.recording",
    "Payload": "pincal.dynamics.recording",
    "read_recording": "pincal.dynamics.recording_csv",
    "read_bag_recording": "pincal.dynamics.recording_bag",
    "Transmission": "pincal.dynamics.transmission",
    "parse_transmission": "pincal.dynamics.transmission",
    "FilterSettings": "pincal.dynamics.signals",
    "TorqueRegressor": "pincal.dynamics.regressor",
    "DriveModel": "pincal.dynamics.regressor",
    "Equations": "pincal.dynamics.equations",
    "BaseParameters": "pincal.dynamics.base_parameters",
    "base_parameters": "pincal.dynamics.base_parameters",
    "parameter_scales": "pincal.dynamics.scales",
    "structural_base_parameters": "pincal.dynamics.structure",
    "base_regressor_condition": "pincal.dynamics.structure",
    "fourier_trajectory": "pincal.dynamics.trajectory",
    "perturbed_dynamics": "pincal.dynamics.simulation",
    "simulate_torques": "pincal.dynamics.simulation",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'pincal.dynamics' has no attribute '{name}'")
    return getattr(importlib.import_module(module), name)
