"""Write a :class:`~pincal.io.recordings.Recording` as a ROS bag (ROS 1, or ROS 2 with sqlite3 or MCAP storage).

For trying a recording pipeline without a robot (see
:func:`pincal.campaigns.simulate_recording.simulate_recording`) and for tests: the
files are real bags, written with ``rosbags``, that ROS tools read.

Joints go to one ``sensor_msgs/JointState`` topic (every joint in every
message, so the joints must share their sample times); each measured
series goes to the topic named by its ``source``: ``PointStamped`` for a
point, ``PoseStamped`` (or ``TransformStamped``) for a frame, and a
``tf:PARENT->CHILD`` source to ``/tf`` as ``tf2_msgs/TFMessage``. Header
stamps and receive times are both ``start_ns`` plus the sample time.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from pincal.errors import OutputError
from pincal.io.bags import POINT, POSE, TF, TF_TOPIC, TRANSFORM, MeasureSource
from pincal.io.recordings import Recording

STORAGES = ("ros1", "sqlite3", "mcap")
#: Default time of the recording's start [ns since the epoch]: 2023-11-14 22:13:20 UTC.
START_NS = 1_700_000_000_000_000_000
_TF_MSG = "geometry_msgs/TransformStamped[] transforms"


def write_bag(
    path: str | os.PathLike,
    recording: Recording,
    storage: str = "mcap",
    joints_topic: str = "/joint_states",
    pose_type: str = POSE,
    start_ns: int = START_NS,
) -> None:
    """Write ``recording`` as a bag at ``path`` (a ``.bag`` file for ROS 1, else a ROS 2 folder).

    Args:
        path: Where to write; must not exist. Written beside it first, then
            renamed into place, so that a failure leaves nothing behind.
        recording: Joint samples sharing one time vector, and the measured series.
        storage: ``"ros1"``, ``"sqlite3"`` or ``"mcap"``.
        joints_topic: The JointState topic.
        pose_type: ``geometry_msgs/msg/PoseStamped`` or ``.../TransformStamped`` for measured frames.
        start_ns: Time of the recording's zero [ns since the epoch].

    Raises:
        OutputError: ``path`` exists or cannot be written.
        ValueError: Unknown storage or pose type, or joints with different times.
    """
    if storage not in STORAGES:
        raise ValueError(f"storage must be one of {STORAGES}, not {storage!r}")
    if pose_type not in (POSE, TRANSFORM):
        raise ValueError(f"pose_type must be {POSE} or {TRANSFORM}, not {pose_type!r}")
    times = recording.joints[0].times
    if any(not np.array_equal(j.times, times) for j in recording.joints):
        raise ValueError("the joints must share one time vector (one JointState message per sample)")
    path = Path(path)
    if (storage == "ros1") != (path.suffix == ".bag"):
        raise ValueError(f"{path}: ROS 1 bags are .bag files, ROS 2 bags folders not named .bag")
    if path.exists():
        raise OutputError(f"{path}: exists already; a bag is never overwritten")
    if not path.resolve().parent.is_dir():
        raise OutputError(f"{path}: cannot write, directory {path.resolve().parent} does not exist")
    try:
        # The bag gets its final name inside a scratch folder (a ROS 2 bag's metadata names its files).
        scratch = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.resolve().parent))
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None
    try:
        _write(scratch / path.name, recording, storage, joints_topic, pose_type, start_ns)
        os.replace(scratch / path.name, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _write(path: Path, recording: Recording, storage: str, joints_topic: str, pose_type: str, start_ns: int) -> None:
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    ros1 = storage == "ros1"
    typestore = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if TF not in typestore.fielddefs:
        typestore.register(get_types_from_msg(_TF_MSG, TF))
    serialize = typestore.serialize_ros1 if ros1 else typestore.serialize_cdr
    messages = _messages(recording, typestore, ros1, joints_topic, pose_type, start_ns)
    with _writer(path, storage) as writer:
        connections = {}
        for topic, msgtype in dict.fromkeys((topic, msgtype) for _, topic, msgtype, _ in messages):
            connections[topic] = writer.add_connection(topic, msgtype, typestore=typestore)
        for stamp, topic, msgtype, message in sorted(messages, key=lambda m: m[0]):
            writer.write(connections[topic], stamp, serialize(message, msgtype))


def _writer(path: Path, storage: str):
    if storage == "ros1":
        from rosbags.rosbag1 import Writer

        return Writer(path)
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    return Writer(path, version=9, storage_plugin=plugin)


def _messages(recording: Recording, typestore, ros1: bool, joints_topic: str, pose_type: str, start_ns: int):
    """(stamp [ns], topic, msgtype, message) of every sample."""
    types = typestore.types
    sequence = iter(range(1 << 31))

    def header(stamp: int, frame: str):
        time = types["builtin_interfaces/msg/Time"](sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
        fields = {"seq": next(sequence)} if ros1 else {}
        return types["std_msgs/msg/Header"](**fields, stamp=time, frame_id=frame)

    def stamp_of(t: float) -> int:
        return start_ns + int(round(t * 1e9))

    messages = []
    names = list(recording.joint_names)
    readings = np.stack([j.values for j in recording.joints], axis=1)
    empty = np.zeros(0)
    for t, row in zip(recording.joints[0].times, readings):
        stamp = stamp_of(t)
        state = types["sensor_msgs/msg/JointState"](header=header(stamp, ""), name=names, position=row.copy(),
                                                    velocity=empty, effort=empty)
        messages.append((stamp, joints_topic, "sensor_msgs/msg/JointState", state))
    for measured in recording.measured:
        source = MeasureSource.parse(measured.source)
        for k, t in enumerate(measured.times):
            stamp = stamp_of(t)
            p = types["geometry_msgs/msg/Point"](*measured.positions[k])
            if not measured.is_pose:
                message = types[POINT](header=header(stamp, measured.frame), point=p)
                messages.append((stamp, source.topic, POINT, message))
                continue
            q = types["geometry_msgs/msg/Quaternion"](*measured.quaternions[k])
            if source.is_tf or pose_type == TRANSFORM:
                v = types["geometry_msgs/msg/Vector3"](*measured.positions[k])
                child = source.child if source.is_tf else f"{source.topic.strip('/')}_frame"
                message = types[TRANSFORM](header=header(stamp, measured.frame), child_frame_id=child,
                                           transform=types["geometry_msgs/msg/Transform"](translation=v, rotation=q))
                if source.is_tf:
                    messages.append((stamp, TF_TOPIC, TF, types[TF](transforms=[message])))
                else:
                    messages.append((stamp, source.topic, TRANSFORM, message))
                continue
            message = types[POSE](header=header(stamp, measured.frame), pose=types["geometry_msgs/msg/Pose"](p, q))
            messages.append((stamp, source.topic, POSE, message))
    return messages
