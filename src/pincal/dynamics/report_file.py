"""Read a dynamics report (DYN.json) back: the identified model, ready to predict new recordings.

The report names the URDF it was identified on and that file's SHA-256; a
changed file is refused (``--urdf`` names it if it moved, and it must be the
same bytes). The model is rebuilt from the report's transmission, drive
terms and parameters, and predicts with the report's low-pass cut-off.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from pincal.records import dataclass
from pincal.dynamics.regressor import DriveModel, TorqueRegressor
from pincal.dynamics.signals import FilterSettings
from pincal.dynamics.transmission import Transmission
from pincal.errors import DataError
from pincal.model.robot import Robot, load_robot

KIND = "pincal-dynamics"


@dataclass(frozen=True, eq=False)
class StoredModel:
    """An identified model read from its report.

    Attributes:
        path: The report.
        robot: The chain.
        regressor: The torque model.
        theta: (p,) the identified parameters.
        nominal: (p,) the reference: the URDF's with its fitted torque offsets.
        filter: The signal stage's settings, with the report's cut-off.
        document: The report as read.
    """

    path: str
    robot: Robot
    regressor: TorqueRegressor
    theta: np.ndarray
    nominal: np.ndarray
    filter: FilterSettings
    document: dict


def is_dynamics_report(path: str | os.PathLike) -> bool:
    """True if ``path`` is a JSON document of kind ``pincal-dynamics`` (False for anything else, unreadable too)."""
    try:
        with open(path, "rb") as stream:
            head = stream.read(4096)
    except OSError:
        return False
    if b'"kind"' not in head or KIND.encode() not in head:
        return False
    try:
        return _load(path).get("kind") == KIND
    except DataError:
        return False


def read_dynamics_report(path: str | os.PathLike, urdf: str | os.PathLike | None = None) -> StoredModel:
    """The identified model of the report at ``path`` (``urdf``: where its URDF is now, if it moved).

    Raises:
        DataError: Not a dynamics report, malformed, or its URDF changed.
    """
    where = os.fspath(path)
    document = _load(path)
    if document.get("kind") != KIND:
        raise DataError(f"{where}: not a report of pincal dynamics (kind {document.get('kind')!r})")
    try:
        robot_entry, model = document["robot"], document["model"]
        urdf_path = Path(urdf) if urdf is not None else Path(robot_entry["urdf"])
        robot = load_robot(str(urdf_path), robot_entry["tool_frame"])
        if hashlib.sha256(robot.urdf.data).hexdigest() != robot_entry["urdf_sha256"]:
            raise DataError(f"{where}: {urdf_path} is not the URDF the model was identified on (its SHA-256 differs)")
        transmission = Transmission.from_document(model["transmission"], where)
        drives = DriveModel(tuple(model["drive_terms"]), float(model["coulomb_velocity"]))
        regressor = TorqueRegressor(robot, transmission, drives, bool(model["payload_identified"]),
                                    bool(model["gains_identified"]))
        values = {row["name"]: float(row["value"]) for row in document["parameters"]}
        theta = np.array([values[name] for name in regressor.names])
        nominal = regressor.nominal()
        for name, value in document["nominal_offsets"].items():
            nominal[regressor.names.index(name)] = float(value)
        signals = document["signals"]
        settings = FilterSettings(cutoff=float(signals["cutoff"]), order=int(signals["order"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{where}: malformed dynamics report ({type(exc).__name__}: {exc})") from None
    return StoredModel(where, robot, regressor, theta, nominal, settings, document)


def _load(path: str | os.PathLike) -> dict:
    where = os.fspath(path)
    try:
        with open(path, "rb") as stream:
            document = json.loads(stream.read().decode("utf-8"))
    except OSError as exc:
        raise DataError(f"{where}: cannot read: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{where}: not a JSON report ({exc})") from None
    if not isinstance(document, dict):
        raise DataError(f"{where}: not a JSON report (an object is expected)")
    return document
