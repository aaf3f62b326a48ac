"""Dynamic identification from recordings: the pipeline, one way, each stage its own module.

    recordings -> held-out split (a separate recording, else each one's last quarter)
      -> signals (resample, zero-phase filter, differentiate; one cut-off for all)    signals.py
      -> checks (gaps, dead or quantised channels, lagging velocities, still joints)  signal_checks.py
      -> torque equations per joint (the regressor, block by block)                  regressor.py, equations.py
      -> weighted least squares on the base parameters, noise per joint              least_squares.py
      -> physically consistent fit, the URDF's inertials as a prior whose weight
         is chosen on a later block of the training rows                            consistent.py
      -> held-out torques of the nominal URDF, least squares, the consistent fit     validation.py
      -> DynamicsResult: predict, parameter_table, write_urdf, report              result.py

Usage::

    robot = pincal.load_robot("tiago", tool_frame="arm_tool_link")
    recording = read_recording("run.csv", Transmission.direct(robot.joint_names))
    result = pincal.identify_dynamics(robot, recording)
"""

from __future__ import annotations

import os
from dataclasses import field

import numpy as np

from pincal.records import dataclass
from pincal.dynamics.base_parameters import STD_FRACTION
from pincal.dynamics.consistent import ConsistentProblem, choose_weight
from pincal.dynamics.equations import Equations
from pincal.dynamics.fit_rows import filtered_predictions, fit_blocks
from pincal.dynamics.least_squares import robust_covariance, weighted_least_squares
from pincal.dynamics.recording import TorqueRecording
from pincal.dynamics.regressor import DriveModel, TorqueRegressor
from pincal.dynamics.result import DynamicsResult, RecordingSummary
from pincal.dynamics.scales import body_lengths, parameter_scales
from pincal.dynamics.signal_checks import SignalChecks, check_signals
from pincal.dynamics.signals import FilterSettings, Processed, process
from pincal.dynamics.transmission import Transmission
from pincal.dynamics.validation import HeldOutPart, validate
from pincal.errors import DataError
from pincal.model.robot import Robot

METHODS = ("consistent", "least-squares")
#: The fit needs at least this many torque rows per parameter.
ROWS_PER_PARAMETER = 2


@dataclass(frozen=True)
class Settings:
    """How to identify.

    Attributes:
        filter: The signal stage's settings.
        drives: The drive terms (friction, offset, rotor inertia).
        method: ``consistent`` (default) or ``least-squares`` (base parameters only; its standard
            parameters need not be physically consistent).
        prior_weight: The URDF prior's weight; None: chosen on a later block of the training rows.
        held_out_fraction: Share of each recording held out when no separate one is given.
        selection_fraction: Share of each training block that chooses the prior's weight.
        identify_gains: Identify a drive-gain correction per joint (needs a recording with a known payload).
        std_fraction: The noise-tied identifiability tolerance (:mod:`pincal.dynamics.base_parameters`).
    """

    filter: FilterSettings = field(default_factory=FilterSettings)
    drives: DriveModel = field(default_factory=DriveModel)
    method: str = "consistent"
    prior_weight: float | None = None
    held_out_fraction: float = 0.25
    selection_fraction: float = 0.25
    identify_gains: bool = False
    std_fraction: float = STD_FRACTION


@dataclass(frozen=True, eq=False)
class _Part:
    recording: TorqueRecording
    processed: Processed
    usable: np.ndarray
    checks: SignalChecks | None = None


def identify_dynamics(robot: Robot, recordings, held_out=None, transmission: Transmission | None = None,
                      settings: Settings = Settings()) -> DynamicsResult:
    """Identify the chain's inertial parameters, friction, offsets and rotor inertia.

    Args:
        robot: The chain (:func:`pincal.load_robot`).
        recordings: One or more :class:`~pincal.dynamics.recording.TorqueRecording` (or CSV paths,
            read through ``transmission``), each with its own clock.
        held_out: Recordings to validate on (else each recording's last quarter is held out).
        transmission: Gears, coupling and drive gains (default: none; joint torques recorded).
        settings: See :class:`Settings`.

    Raises:
        DataError: Recordings that do not fit the robot, or too few samples for the parameters.
        SolverFailure: The physically consistent fit did not converge (reported, never replaced).
    """
    if settings.method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, not {settings.method!r}")
    transmission = transmission or Transmission.direct(robot.joint_names)
    training = _recordings(recordings, robot, transmission)
    separate = _recordings(held_out, robot, transmission) if held_out is not None else []
    regressor = _regressor(robot, transmission, settings, training)
    pairs, description = _split(training, separate, settings)
    trains = [train for train, _ in pairs]
    cutoff, bandwidth, train_parts = _training_parts(robot, trains, settings)
    choosing = settings.method == "consistent" and settings.prior_weight is None
    if choosing:  # the training rows in two blocks: the earlier fits, the later chooses the prior's weight
        fit_parts, selection_parts = _selection_parts(train_parts, settings, cutoff)
        fit, selection = _equations(regressor, fit_parts), _equations(regressor, selection_parts)
        train, fitted_parts = fit.combined(selection), fit_parts + selection_parts
    else:
        train, fitted_parts = _equations(regressor, train_parts), train_parts
    _check_rows(train, regressor, trains)
    held_parts = _held_parts(pairs, separate, train_parts, settings.filter, cutoff, robot)
    scales, nominal = parameter_scales(regressor), regressor.nominal()
    ls = weighted_least_squares(train, scales, nominal, regressor.names, std_fraction=settings.std_fraction)
    ls = ls.with_covariance(robust_covariance(ls, _scores(regressor, fitted_parts, ls)))
    choice, consistent = None, None
    if settings.method == "consistent":
        problem = ConsistentProblem(regressor, scales, body_lengths(regressor))
        choice = choose_weight(problem, fit, selection, ls.noise) if choosing else None
        consistent = problem.solve(train, ls.noise, choice.chosen if choosing else settings.prior_weight)
    theta = consistent.theta if consistent is not None else ls.theta
    offsets = _nominal_with_offsets(regressor, train, nominal)
    parts = [_held_out(regressor, part, theta, ls.theta, offsets) for part in held_parts]
    validation = validate(parts, robot.joint_names, tuple("N" if j.prismatic else "N m" for j in robot.chain),
                          description)
    return DynamicsResult(robot=robot, regressor=regressor, settings=settings, theta=theta, nominal=nominal,
                          nominal_with_offsets=offsets, least_squares=ls, consistent=consistent, weight_choice=choice,
                          validation=validation, recordings=_summaries(train_parts, held_parts), cutoff=cutoff,
                          bandwidth=bandwidth, scales=scales, train_rows=int(train.counts.sum()))


def _regressor(robot: Robot, transmission: Transmission, settings: Settings,
               training: list[TorqueRecording]) -> TorqueRegressor:
    """The torque model the recordings call for (an unknown payload's columns, the gains')."""
    if not training:
        raise DataError("no recording to identify from")
    payload_unknown = any(r.payload is not None and not r.payload.known for r in training)
    if settings.identify_gains and not any(r.payload is not None and r.payload.known for r in training):
        raise DataError("identifying the drive gains needs a recording with a known payload (and one without)")
    return TorqueRegressor(robot, transmission, settings.drives, payload_unknown, settings.identify_gains)


def _split(training: list[TorqueRecording], separate: list[TorqueRecording], settings: Settings):
    """(training block, held-out block or None) per recording, and what is held out, in words."""
    if separate:
        names = ", ".join(r.source for r in separate)
        return [(r, None) for r in training], f"separate recording{'s' if len(separate) > 1 else ''} {names}"
    return ([r.split(settings.held_out_fraction) for r in training],
            f"the last {100 * settings.held_out_fraction:.0f}% of each recording (a later time block)")


def _training_parts(robot: Robot, trains: list[TorqueRecording], settings: Settings):
    """The common cut-off, the bandwidth it came from, and each training block's signal stage and checks."""
    cutoff, bandwidth, first = _common_cutoff(trains, settings.filter)
    parts = []
    for recording, processed in zip(trains, first):
        if processed.cutoff != cutoff:
            processed = process(recording, settings.filter, cutoff)
        found = check_signals(recording, processed, tuple(j.prismatic for j in robot.chain))
        parts.append(_Part(recording, processed, ~found.unusable, found))
    return cutoff, bandwidth, parts


def _recordings(given, robot: Robot, transmission: Transmission) -> list[TorqueRecording]:
    from pincal.dynamics.recording_checks import check_recording
    from pincal.dynamics.recording_csv import read_recording

    if given is None:
        return []
    if isinstance(given, (TorqueRecording, str, os.PathLike)):
        given = [given]
    out = []
    for item in given:
        recording = item if isinstance(item, TorqueRecording) else read_recording(item, transmission)
        if recording.joint_names != robot.joint_names:
            raise DataError(f"{recording.source}: its joints ({', '.join(recording.joint_names)}) are not the chain's "
                            f"({', '.join(robot.joint_names)})")
        check_recording(robot, recording)
        out.append(recording)
    return out


def _common_cutoff(recordings: list[TorqueRecording], settings: FilterSettings):
    """One cut-off for every recording (the stated one, or the highest their spectra ask for, below each one's
    Nyquist frequency), the widest motion bandwidth it came from (None when stated), and each recording's
    signal stage at its own cut-off."""
    processed = [process(r, settings) for r in recordings]
    if settings.cutoff is not None:
        return settings.cutoff, None, processed
    widest = max(processed, key=lambda p: p.cutoff)
    return min(widest.cutoff, min(0.4 * p.rate for p in processed)), widest.bandwidth, processed


def _held_parts(pairs, separate, train_parts, settings, cutoff, robot) -> list[_Part]:
    parts = []
    if separate:
        for recording in separate:
            processed = process(recording, settings, cutoff)
            found = check_signals(recording, processed, tuple(j.prismatic for j in robot.chain))
            parts.append(_Part(recording, processed, ~found.unusable, found))
        return parts
    for (_, held), train in zip(pairs, train_parts):
        processed = process(held, settings, cutoff)
        parts.append(_Part(held, processed, train.usable & held.measured_joints))
    return parts


def _summaries(train_parts: list[_Part], held_parts: list[_Part]) -> tuple[RecordingSummary, ...]:
    return tuple(RecordingSummary(part.recording.source, role, part.processed, part.checks, part.usable)
                 for role, parts in (("training", train_parts), ("held-out", held_parts)) for part in parts)


def _equations(regressor: TorqueRegressor, parts: list[_Part]) -> Equations:
    total = None
    for part in parts:
        blocks = fit_blocks(regressor, part.processed, part.recording.payload)
        built = Equations.from_blocks(regressor, blocks, part.usable)
        total = built if total is None else total.combined(built)
    return total


def _check_rows(equations: Equations, regressor: TorqueRegressor, recordings: list[TorqueRecording]) -> None:
    rows = int(equations.counts.sum())
    needed = ROWS_PER_PARAMETER * regressor.n_parameters
    if rows < needed:
        sources = ", ".join(r.source for r in recordings)
        raise DataError(f"{sources}: too few samples for the parameters: {rows} torque rows after filtering and "
                        f"decimation for {regressor.n_parameters} parameters (at least {needed} needed): record "
                        "longer, or move more joints")


def _selection_parts(train_parts: list[_Part], settings: Settings, cutoff: float):
    """Each training block's first part (fit) and its later part (chooses the prior's weight)."""
    fits, selections = [], []
    for part in train_parts:
        first, later = part.recording.split(settings.selection_fraction)
        try:
            fits.append(_Part(first, process(first, settings.filter, cutoff), part.usable))
            selections.append(_Part(later, process(later, settings.filter, cutoff), part.usable))
        except DataError as exc:
            raise DataError(f"{exc}: too few samples to choose the prior's weight on a later block (state it with "
                            "--prior-weight, or record longer)") from None
    return fits, selections


def _scores(regressor: TorqueRegressor, parts: list[_Part], ls) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per training recording, its fit rows in time order: (M, n, r) the noise-weighted base columns and
    (M, n) the weighted residuals."""
    base = ls.base.base
    out = []
    for part in parts:
        weights = np.where(part.usable & np.isfinite(ls.noise), 1.0 / np.where(np.isfinite(ls.noise), ls.noise, 1.0),
                           0.0)
        design, residuals = [], []
        for block, target in fit_blocks(regressor, part.processed, part.recording.payload):
            residuals.append(np.nan_to_num((block @ ls.theta - target) * weights))
            design.append(block[:, :, base] * weights[None, :, None])
        out.append((np.concatenate(design), np.concatenate(residuals)))
    return out


def _nominal_with_offsets(regressor: TorqueRegressor, equations: Equations, nominal: np.ndarray) -> np.ndarray:
    """The URDF's parameters with each drive's torque offset fitted on the training rows (nothing else)."""
    theta = nominal.copy()
    offsets = regressor.indices("offset")
    if not len(offsets):
        return theta
    used = equations.counts > 0
    system, target = equations.system(np.where(used, 1.0, 0.0))
    columns = system[:, offsets]
    keep = np.linalg.norm(columns, axis=0) > 0
    solution = np.linalg.lstsq(columns[:, keep], target - system @ nominal, rcond=None)[0]
    theta[offsets[keep]] += solution
    return theta


def _held_out(regressor: TorqueRegressor, part: _Part, theta: np.ndarray, ls_theta: np.ndarray,
              nominal: np.ndarray) -> HeldOutPart:
    motion = part.processed.scored
    payload = part.recording.payload
    names = ("nominal", "least_squares", "identified")
    predictions = dict(zip(names, regressor.predict_many([nominal, ls_theta, theta], motion, payload)))
    smoothed = dict(zip(names, filtered_predictions(regressor, [nominal, ls_theta, theta], part.processed, payload)))
    if motion.model_torques is not None:
        predictions["controller"] = motion.model_torques
    measured = regressor.corrected(theta, motion.torques)
    filtered = regressor.corrected(theta, motion.filtered_torques)
    return HeldOutPart(part.recording.source, motion, measured, filtered, predictions, part.usable.copy(), smoothed)
