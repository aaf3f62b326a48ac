"""A calibrated robot as its controller uses it: the calibrated chain, its joint correction, and the nominal one.

Everything that uses a calibration on the robot (compensation, DH tables,
accuracy figures) starts from a :class:`CalibratedRobot`: built from a
:class:`~pincal.fit.result.CalibrationResult` in a session, or read back from
the JSON report that ``pincal calibrate`` writes
(:func:`pincal.use.calibration_file.read_calibration`). Its kinematics are
Pinocchio's, on the calibrated chain model; nothing here re-implements the
calibration's own kinematics.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from pincal.records import dataclass
from pincal.model.joint_correction import JointCorrection, NoCorrection
from pincal.model.robot import Robot
from pincal.transforms import joint_motion


@dataclass(frozen=True, eq=False)
class ModelFit:
    """Where a model puts the instrument and the measured points.

    Attributes:
        base_placement: The URDF root in the measurement frame.
        tool_points: (K, 3) marker points in the tool frame [m] (pose rows: the measured frame's origin).
        tool_placement: The measured frame in the tool frame (pose rows), else None.
    """

    base_placement: pin.SE3
    tool_points: np.ndarray
    tool_placement: pin.SE3 | None = None


@dataclass(frozen=True, eq=False)
class CalibratedRobot:
    """The calibrated kinematics of a robot beside its nominal ones.

    Attributes:
        robot: The nominal robot (URDF) and its chain.
        joint_placements: Calibrated Pinocchio placement of each chain joint
            (parent joint frame -> joint frame), encoder offsets folded in, so
            that the raw readings drive them.
        encoder_offsets: (n,) the encoder offsets folded into them [rad] / [m]
            (model angle = reading + offset in the unfolded geometry).
        correction: The configuration-dependent joint correction ``e``: the
            calibrated model is driven by ``reading + e(reading)``.
        calibrated: Base placement and tool of the calibrated model.
        nominal: Base placement and tool of the nominal model's best fit (what one gets without calibration).
        geometry_alone: With a joint correction, the geometry that is best used
            without it (the geometric fit of the same rows: what the URDF, the
            DH table and UR's file hold), as a calibrated robot without
            correction; None when the correction is none (the geometry is then its own).
    """

    robot: Robot
    joint_placements: tuple[pin.SE3, ...]
    encoder_offsets: np.ndarray
    correction: JointCorrection
    calibrated: ModelFit
    nominal: ModelFit
    geometry_alone: "CalibratedRobot | None" = None

    @classmethod
    def from_result(cls, result) -> "CalibratedRobot":
        """The calibrated robot of a :class:`~pincal.fit.result.CalibrationResult` (whole model, and its geometry alone)."""
        param = result.param
        first = result.stages[0].solver.phi
        alone = None if result.geometric is None else cls.from_result(result.geometric)
        return cls(
            robot=param.robot,
            joint_placements=tuple(param.joint_placements(result.phi)),
            encoder_offsets=np.array(list(param.offsets(result.phi).values())),
            correction=result.joint_errors or NoCorrection(),
            calibrated=ModelFit(result.base_placement, result.tool_points, result.tool_placement),
            nominal=ModelFit(
                param.base_placement(first),
                param.tool_points(first),
                param.tool_placement(first) if param.has_frame else None,
            ),
            geometry_alone=alone,
        )

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    def alone(self) -> "CalibratedRobot":
        """The calibrated robot to use without a joint correction: :attr:`geometry_alone`, or this one if it has none."""
        return self if self.geometry_alone is None else self.geometry_alone

    def chain_model(self) -> pin.Model:
        """A copy of the chain model with the calibrated joint placements."""
        model = pin.Model(self.robot.chain_model)
        for joint, placement in zip(self.robot.chain, self.joint_placements):
            model.jointPlacements[joint.index] = placement
        return model

    def geometric_placements(self) -> list[pin.SE3]:
        """The calibrated joint placements without the encoder offsets (driven by reading + offset)."""
        return [
            placement * joint_motion(j.axis, -offset, j.prismatic)
            for j, placement, offset in zip(self.robot.chain, self.joint_placements, self.encoder_offsets)
        ]

    def model_angles(self, readings: np.ndarray) -> np.ndarray:
        """(N, n) the calibrated model's joint angles for (N, n) readings: ``reading + e(reading)``."""
        readings = np.atleast_2d(np.asarray(readings, dtype=float))
        return readings + self.correction(readings)

    def tool_poses(self, readings: np.ndarray, calibrated: bool = True) -> np.ndarray:
        """(N, 4, 4) tool frame placements in the URDF root frame at (N, n) joint readings.

        ``calibrated=False`` gives the nominal model's (no correction).
        """
        if calibrated:
            return frame_poses(self.robot, self.chain_model(), self.model_angles(readings))
        return frame_poses(self.robot, self.robot.chain_model, readings)


def frame_poses(robot: Robot, model: pin.Model, angles: np.ndarray) -> np.ndarray:
    """(N, 4, 4) the tool frame of a chain model of ``robot`` in its root frame at (N, n) model angles, by Pinocchio."""
    from pincal.use.pose_solver import Chain  # (not for the calibration file: a calibration's report writes one)

    return Chain.of(robot, model).poses(angles)
