r"""ISO 9283-style accuracy figures of a calibrated robot against its nominal model, from a validation file.

A validation file is a measurement file (joint readings and measured marker
positions in the measurement frame) in which the same target may be visited
several times. Rows whose joint readings all agree within a tolerance with
a target's first row are visits of that target. For each target ``j`` and
marker, with the ``n`` measured positions :math:`x_i` and the position the
model predicts there, :math:`x_c` (the mean of its predictions over the
visits):

* position accuracy :math:`AP_j = |\bar x - x_c|`, :math:`\bar x` the
  barycentre of the measured positions;
* position repeatability :math:`RP_j = \bar l + 3 S_l`, with
  :math:`l_i = |x_i - \bar x|`, :math:`\bar l` their mean and
  :math:`S_l = \sqrt{\sum (l_i - \bar l)^2 / (n - 1)}` (targets visited at
  least twice; RP is the robot's, the same for both models).

Besides, every measured point's error ``|x_i - prediction|``. Each is
summarised by its mean, RMS, maximum and 95th percentile (linear
interpolation between order statistics), for the nominal model (its best
base and tool fit from the calibration) and for the calibrated one.
"""

from __future__ import annotations

import numpy as np

from pincal.records import dataclass
from pincal.use.calibrated import CalibratedRobot, ModelFit, frame_poses
from pincal.errors import DataError
from pincal.transforms import kabsch

#: Rows whose readings are all within this of a target's first row [rad] / [m] visit that target.
SAME_TARGET = 1e-4


@dataclass(frozen=True, eq=False, repr=False)  # arrays: neither compared nor printed
class Accuracy:
    """Position accuracy and repeatability per target, and the error of every measured point.

    Attributes:
        targets: (R,) target index of each row.
        first_rows: (T,) first row of each target.
        markers: (P,) marker of each target point (a target point is a target and a marker).
        points_target: (P,) target of each target point.
        visits: (P,) measured visits of each target point.
        ap_nominal: (P,) position accuracy of the nominal model [m].
        ap_calibrated: (P,) position accuracy of the calibrated model [m].
        rp: (P,) position repeatability [m] (NaN where visited once).
        errors_nominal: (M,) error norm of every measured point, nominal model [m].
        errors_calibrated: (M,) the same, calibrated model [m].
        registered: True if each model's measurement-frame placement was refitted on the data.
        refitted: What was refitted on the data before judging (``"base"``, ``"tool"``), per model.
        errors_alone: (M,) the error of every measured point for the calibration's geometry
            alone (what its URDF holds), where that is not the calibrated model; else None.
    """

    targets: np.ndarray
    first_rows: np.ndarray
    markers: np.ndarray
    points_target: np.ndarray
    visits: np.ndarray
    ap_nominal: np.ndarray
    ap_calibrated: np.ndarray
    rp: np.ndarray
    errors_nominal: np.ndarray
    errors_calibrated: np.ndarray
    registered: bool = False
    refitted: tuple[str, ...] = ()
    errors_alone: np.ndarray | None = None

    def as_dict(self) -> dict:
        """Summary figures (metres) for both models (and the geometry alone, where it differs)."""
        repeated = self.visits >= 2
        errors = {"nominal": statistics(self.errors_nominal), "calibrated": statistics(self.errors_calibrated)}
        if self.errors_alone is not None:
            errors["geometry_alone"] = statistics(self.errors_alone)
        refitted = self.refitted or (("base",) if self.registered else ())
        return {
            "rows": int(self.targets.size),
            "targets": int(self.first_rows.size),
            "repeated_targets": int(len(np.unique(self.points_target[repeated]))),
            "measured_points": int(self.errors_calibrated.size),
            "registered": bool(refitted),
            "refitted": [{"base": "measurement frame placement", "tool": "marker points"}[p] for p in refitted],
            "position_error": errors,
            "AP": {"nominal": statistics(self.ap_nominal), "calibrated": statistics(self.ap_calibrated)},
            "RP": statistics(self.rp[repeated]),
        }


def statistics(values: np.ndarray) -> dict:
    """Mean, RMS, max and 95th percentile of ``values`` (None for each if empty)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {"mean": None, "rms": None, "max": None, "p95": None}
    return {
        "mean": float(np.mean(values)),
        "rms": float(np.sqrt(np.mean(values**2))),
        "max": float(np.max(values)),
        "p95": float(np.percentile(values, 95.0)),
    }


def group_targets(joint_positions: np.ndarray, tolerance: float = SAME_TARGET) -> np.ndarray:
    """(R,) target index of each row: rows within ``tolerance`` of a target's first row, in file order."""
    targets = np.full(len(joint_positions), -1)
    count = 0
    for i, row in enumerate(joint_positions):
        if targets[i] >= 0:
            continue
        same = (targets < 0) & np.all(np.abs(joint_positions - row) <= tolerance, axis=1)
        targets[same] = count
        count += 1
    return targets


def accuracy(
    calibrated: CalibratedRobot,
    joint_positions: np.ndarray,
    points: np.ndarray,
    tolerance: float = SAME_TARGET,
    register: bool = False,
) -> Accuracy:
    """ISO 9283-style figures of both models on measured positions.

    Args:
        calibrated: The calibrated robot (and its nominal model's fit).
        joint_positions: (R, n) joint readings [rad] / [m].
        points: (R, K, 3) measured marker positions in the measurement frame [m], NaN where not seen.
        tolerance: Readings within this of a target's first row visit that target.
        register: Refit each model's measurement-frame placement on these
            rows (the instrument moved since the calibration); AP then holds
            no base error.

    Raises:
        DataError: The file's markers are not the calibration's, or nothing was measured.
    """
    n_markers = points.shape[1]
    if len(calibrated.calibrated.tool_points) != n_markers:  # (re-mounted markers: refit them first)
        raise DataError(f"the validation data has {n_markers} marker(s), the calibration "
                        f"{len(calibrated.calibrated.tool_points)}")
    seen = ~np.isnan(points).any(axis=2)
    if not seen.any():
        raise DataError("the validation data measures no point")
    robot = calibrated.robot
    predicted_cal = _predicted(frame_poses(robot, calibrated.chain_model(), calibrated.model_angles(joint_positions)),
                               calibrated.calibrated, points, seen, register)
    predicted_nom = _predicted(frame_poses(robot, robot.chain_model, joint_positions),
                               calibrated.nominal, points, seen, register)
    targets = group_targets(joint_positions, tolerance)
    first_rows = np.array([np.flatnonzero(targets == t)[0] for t in range(targets.max() + 1)])
    markers, owners, visits, ap_nom, ap_cal, rp = [], [], [], [], [], []
    for t in range(len(first_rows)):
        rows = targets == t
        for k in range(n_markers):
            measured = rows & seen[:, k]
            if not measured.any():
                continue
            x = points[measured, k]
            centre = x.mean(axis=0)
            ap_nom.append(np.linalg.norm(centre - predicted_nom[measured, k].mean(axis=0)))
            ap_cal.append(np.linalg.norm(centre - predicted_cal[measured, k].mean(axis=0)))
            rp.append(_repeatability(x, centre))
            markers.append(k)
            owners.append(t)
            visits.append(int(measured.sum()))
    return Accuracy(
        targets=targets,
        first_rows=first_rows,
        markers=np.array(markers),
        points_target=np.array(owners),
        visits=np.array(visits),
        ap_nominal=np.array(ap_nom),
        ap_calibrated=np.array(ap_cal),
        rp=np.array(rp),
        errors_nominal=np.linalg.norm(points[seen] - predicted_nom[seen], axis=1),
        errors_calibrated=np.linalg.norm(points[seen] - predicted_cal[seen], axis=1),
        registered=register,
        errors_alone=_alone_errors(calibrated, joint_positions, points, seen, register),
    )


def _alone_errors(calibrated: CalibratedRobot, joint_positions, points, seen, register: bool) -> np.ndarray | None:
    """(M,) the geometry alone's error of every measured point, or None (it is the calibrated model)."""
    alone = calibrated.geometry_alone
    if alone is None:
        return None
    poses = frame_poses(calibrated.robot, alone.chain_model(), joint_positions)
    predicted = _predicted(poses, alone.calibrated, points, seen, register)
    return np.linalg.norm(points[seen] - predicted[seen], axis=1)


def _repeatability(x: np.ndarray, centre: np.ndarray) -> float:
    if len(x) < 2:
        return float("nan")
    distances = np.linalg.norm(x - centre, axis=1)
    return float(distances.mean() + 3.0 * distances.std(ddof=1))


def _predicted(tool_poses: np.ndarray, fit: ModelFit, points: np.ndarray, seen: np.ndarray,
               register: bool) -> np.ndarray:
    """(R, K, 3) predicted marker positions in the measurement frame (the base refitted if ``register``)."""
    in_root = np.einsum("rij,kj->rki", tool_poses[:, :3, :3], fit.tool_points) + tool_poses[:, None, :3, 3]
    base = fit.base_placement
    if register:
        if seen.sum() < 3:
            raise DataError("--register needs at least 3 measured points")
        base = kabsch(in_root[seen], points[seen])
    return in_root @ base.rotation.T + base.translation


__all__ = ["Accuracy", "accuracy", "group_targets", "statistics", "SAME_TARGET"]
