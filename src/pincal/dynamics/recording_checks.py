"""What cannot be a recording of this robot in radians, metres and seconds: refused before any fit, with the place.

A recording in degrees, or with its clock in milliseconds, still gives a
least-squares solution, and one that may even beat the URDF on a block of
the same recording. So the units are judged on the recording itself:

- a limited revolute joint read beyond any turn (more than 2 pi + 0.5 rad, or
  half a radian beyond limits of several turns) is not read in radians;
- where velocities are recorded, the positions' derivative must agree with
  them in scale; a ratio of 180 / pi says the positions are in degrees, one
  of 1000 says the clock counts milliseconds (a gear ratio between a motor-side
  velocity and joint-side positions is left alone: the velocities are never
  used);
- samples more than half a second apart are no recording of a motion's dynamics
  (a clock in milliseconds, or a log of still phases).
"""

from __future__ import annotations

import numpy as np

from pincal.dynamics.recording import TorqueRecording
from pincal.errors import DataError
from pincal.io.units import degree_bound
from pincal.model.robot import Robot

#: Longest median step between samples [s] of a recording dynamics are identified from.
LONGEST_STEP = 0.5
#: How near [ratio] the velocity scale must come to a unit's factor to be named as that unit.
_NEAR = 1.25
_UNIT_SLIPS = ((np.pi / 180.0, "the positions look like degrees: their derivative is {inverse:.4g} times the recorded "
                "velocities (pincal reads radians)"),
               (1000.0, "the clock looks like milliseconds: the recorded velocities are {ratio:.4g} times the "
                "positions' derivative (pincal reads the time in seconds)"),
               (1e-3, "the clock looks like kiloseconds or the positions like milliradians: the positions' derivative "
                "is {inverse:.4g} times the recorded velocities"))


def check_recording(robot: Robot, recording: TorqueRecording) -> None:
    """Refuse ``recording`` if its angles or its clock are not in radians and seconds.

    Raises:
        DataError: With the file, the line (or message) and the column where it shows.
    """
    _angles(robot, recording)
    _clock(recording)
    _velocity_scale(robot, recording)


def _place(recording: TorqueRecording, sample: int) -> str:
    where = "line" if recording.source.lower().endswith(".csv") else "message"
    return f"{recording.source}, {where} {int(recording.lines[sample])}" if recording.lines is not None else \
        f"{recording.source}, sample {sample + 1}"


def _angles(robot: Robot, recording: TorqueRecording) -> None:
    for k, joint in enumerate(robot.chain):
        if joint.prismatic or joint.continuous:
            continue
        readings = np.abs(recording.positions[:, k])
        worst = int(np.argmax(readings))
        if readings[worst] > degree_bound(joint.lower, joint.upper):
            raise DataError(f"{_place(recording, worst)}, column '{joint.name}': {recording.positions[worst, k]:.4g} "
                            f"rad is beyond any turn of this joint (its limits [{joint.lower:.4g}, {joint.upper:.4g}]): "
                            "positions in degrees? a recording gives radians")


def _clock(recording: TorqueRecording) -> None:
    if recording.clock != "recorded" or len(recording.times) < 2:
        return
    step = float(np.median(np.diff(recording.times)))
    if step > LONGEST_STEP:
        raise DataError(f"{recording.source}, column 'time': samples {step:.4g} s apart (median): no recording of a "
                        "motion's dynamics; is the time in milliseconds? a recording gives seconds")


def _velocity_scale(robot: Robot, recording: TorqueRecording) -> None:
    """The recorded velocities' scale against the positions' derivative, named where it is a unit's factor."""
    if recording.velocities is None or len(recording.times) < 3:
        return
    derivative = np.gradient(recording.positions, recording.times, axis=0)
    ratios = []
    for k, joint in enumerate(robot.chain):
        d, v = derivative[:, k], recording.velocities[:, k]
        fine = np.isfinite(d) & np.isfinite(v)
        d, v = d[fine], v[fine]
        if d.size < 3 or np.std(d) == 0.0 or np.std(v) == 0.0 or np.corrcoef(d, v)[0, 1] < 0.9:
            continue  # a still joint, or a velocity that does not follow (the signal checks name it)
        ratios.append(float(v @ d / (d @ d)))
    if not ratios:
        return
    ratio = float(np.median(ratios))
    for factor, text in _UNIT_SLIPS:
        if factor / _NEAR <= ratio <= factor * _NEAR:
            raise DataError(f"{recording.source}: " + text.format(ratio=ratio, inverse=1.0 / ratio))
