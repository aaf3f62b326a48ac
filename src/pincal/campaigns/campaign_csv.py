"""Write measurement models of any kind into one CSV that :mod:`pincal.measurements.from_table` reads back."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from pincal.io.csv_write import measurements_bytes
from pincal.io.files import write_atomically
from pincal.measurements.image import ImagePoints
from pincal.transforms import quaternion_xyzw
from pincal.measurements import (
    BallBar, Bearings, DistanceMeasurements, FixedPoints, PlaneContacts, PoseMeasurements, PositionMeasurements,
)


def write_campaign(path: str | os.PathLike, joint_names: Sequence[str], models: Sequence,
                   pose_direction: str = "frame-in-instrument") -> None:
    """Write :func:`campaign_bytes` to ``path`` (atomically)."""
    write_atomically(path, campaign_bytes(joint_names, models, pose_direction))


def campaign_bytes(joint_names: Sequence[str], models: Sequence, pose_direction: str = "frame-in-instrument") -> bytes:
    """One table of the models' rows: markers or poses, contacts, fixed points, ball bars, pairs of rows.

    A ``session`` column is written when the models belong to several
    sessions. With ``pose_direction="instrument-in-frame"`` pose rows are
    written inverted (the instrument's pose in the measured frame).
    """
    blocks = [_rows(m, pose_direction) for m in models]
    width = max(b["points"].shape[1] for b in blocks)
    frames = any(b["orientations"] is not None for b in blocks)
    q = np.vstack([b["q"] for b in blocks])
    points = np.vstack([_pad(b["points"], width, 3) for b in blocks])
    orientations = np.vstack([_pad(b["orientations"], width, 4, len(b["q"])) for b in blocks]) if frames else None
    extra: dict[str, list] = {}
    for name in ("plane", "point", "pair", "distance"):
        if any(name in b for b in blocks):
            extra[name] = [v for b in blocks for v in b.get(name, [None] * len(b["q"]))]
    sessions = [m.session for m in models]
    if len(set(sessions)) > 1:
        extra["session"] = [m.session or "default" for m, b in zip(models, blocks) for _ in range(len(b["q"]))]
    observations = {}
    for kind in ("bearing", "pixel"):
        if any(kind in b for b in blocks):
            if not all(kind in b for b in blocks):
                raise ValueError(f"{kind} rows go in a file of their own (a file holds one kind of observation)")
            observations[kind] = np.vstack([_pad(b[kind], max(b[kind].shape[1] for b in blocks), 2)
                                            for b in blocks])
    return measurements_bytes(joint_names, q, points, orientations, extra, observations)


def _rows(model, pose_direction: str) -> dict:
    """One model's rows: readings, coordinates, orientations and name / length cells."""
    n = model.n_rows
    none = np.full((n, 0, 3), np.nan)
    if isinstance(model, ImagePoints):
        return {"q": model.joint_positions, "points": none, "orientations": None, "pixel": model.pixels}
    if isinstance(model, Bearings):
        return {"q": model.joint_positions, "points": none, "orientations": None, "bearing": model.angles}
    if isinstance(model, PositionMeasurements):
        return {"q": model.joint_positions, "points": model.points, "orientations": None}
    if isinstance(model, PoseMeasurements):
        positions, rotations = np.array(model.frame_positions), np.array(model.frame_rotations)
        quaternions = np.full(positions.shape[:2] + (4,), np.nan)
        for r, k in np.argwhere(model.seen):
            if pose_direction == "instrument-in-frame":
                rotations[r, k] = rotations[r, k].T
                positions[r, k] = -rotations[r, k] @ positions[r, k]
            quaternions[r, k] = quaternion_xyzw(rotations[r, k])
        positions[~model.seen] = np.nan
        return {"q": model.joint_positions, "points": positions, "orientations": quaternions}
    if isinstance(model, PlaneContacts):
        return {"q": model.joint_positions, "points": none, "orientations": None, "plane": list(model.planes)}
    if isinstance(model, FixedPoints):
        return {"q": model.joint_positions, "points": none, "orientations": None, "point": list(model.points)}
    if isinstance(model, BallBar):
        return {"q": model.joint_positions, "points": none, "orientations": None, "point": list(model.points),
                "distance": [float(v) for v in model.lengths]}
    if isinstance(model, DistanceMeasurements):
        q = np.empty((2 * n, model.joint_positions_a.shape[1]))
        q[0::2], q[1::2] = model.joint_positions_a, model.joint_positions_b
        pairs = [f"d{i + 1}" for i in range(n) for _ in (0, 1)]
        lengths = [float(model.lengths[i]) if end == 0 else None for i in range(n) for end in (0, 1)]
        return {"q": q, "points": np.full((2 * n, 0, 3), np.nan), "orientations": None, "pair": pairs,
                "distance": lengths}
    raise ValueError(f"cannot write {type(model).__name__} rows")


def _pad(values: np.ndarray | None, width: int, size: int, rows: int | None = None) -> np.ndarray:
    if values is None:
        return np.full((rows, width, size), np.nan)
    out = np.full((values.shape[0], width, size), np.nan)
    out[:, : values.shape[1]] = values
    return out
