"""ROS bags of ``sensor_msgs/JointState``: read as a recording, and written (for simulated recordings).

Reading (ROS 1 ``.bag`` files, ROS 2 folders with sqlite3 or MCAP storage,
through ``rosbags``, as :mod:`pincal.io.bags` opens them): each message's
``header.stamp`` is its time (the receive time where stamps are unset);
``position``, ``velocity`` and ``effort`` per joint name. Messages must name
every chain joint and carry efforts for the joints whose torque is
recorded; other joints are ignored. Efforts are joint torques [N m, N].

Writing: one JointState message per sample with every chain joint's
position, velocity and effort, stamped ``START_NS`` plus the sample time.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from pincal.dynamics.recording import TorqueRecording
from pincal.dynamics.transmission import Transmission
from pincal.errors import DataError, OutputError
from pincal.io.bag_writer import START_NS
from pincal.io.bags import JOINT_STATE

# How pincal.io.bags finds and opens a bag, and what rosbags raises on a damaged one: shared, so that both
# readers accept the same files and fail the same way.
from pincal.io.bags import bag_path, open_bag, rosbags_errors
from pincal.io.guarded import parsing


def is_bag(path: str | os.PathLike) -> bool:
    """A ROS 1 ``.bag`` file, a ROS 2 bag folder, or a file inside one (not a CSV file)."""
    path = Path(path)
    return path.suffix in (".bag", ".mcap", ".db3") or (path.is_dir() and (path / "metadata.yaml").is_file())


def read_bag_recording(path: str | os.PathLike, transmission: Transmission, topic: str = "/joint_states") -> TorqueRecording:
    """The chain's joint states in the bag at ``path`` as a recording (see the module's docstring).

    Raises:
        DataError: Not a bag, no such topic, a chain joint missing, no efforts, or times out of order.
    """
    if transmission.drive_gains is not None or transmission.motor_positions:
        raise DataError(f"{path}: a bag's JointState holds joint positions and joint torques; drive gains and motor "
                        "positions are for CSV recordings")
    source = os.fspath(path)
    bag = bag_path(Path(path))
    with parsing(source, "bag", rosbags_errors()):  # a damaged bag: its length fields can ask for anything
        reader = open_bag(bag)
        try:
            return _read(reader, source, topic, transmission)
        finally:
            reader.close()


def _read(reader, source: str, topic: str, transmission: Transmission) -> TorqueRecording:
    topics = {c.topic: c.msgtype for c in reader.connections}
    if topics.get(topic) != JOINT_STATE:
        listing = ", ".join(f"{t} ({m.replace('/msg/', '/')})" for t, m in sorted(topics.items())) or "none"
        raise DataError(f"{source}: no {JOINT_STATE.replace('/msg/', '/')} topic {topic} (topics: {listing})")
    joints = transmission.joint_names
    stamps, received, rows = [], [], []
    for number, (connection, time, raw) in enumerate(reader.messages(connections=[
            c for c in reader.connections if c.topic == topic]), start=1):
        message = reader.deserialize(raw, connection.msgtype)
        names = list(message.name)
        missing = [j for j in joints if j not in names]
        if missing:
            raise DataError(f"{source}: {topic} message {number} has no {', '.join(missing)} (it names "
                            f"{', '.join(names) or 'no joint'})")
        index = [names.index(j) for j in joints]
        row = []
        for field in ("position", "velocity", "effort"):
            values = np.asarray(getattr(message, field), dtype=float)
            if values.size and values.size != len(names):
                raise DataError(f"{source}: {topic} message {number}: {len(names)} names and {values.size} {field}s")
            row.append(values[index] if values.size else np.full(len(joints), np.nan))
        if np.isnan(row[0]).any():
            raise DataError(f"{source}: {topic} message {number} has no positions")
        rows.append(row)
        stamps.append(int(message.header.stamp.sec) * 1_000_000_000 + int(message.header.stamp.nanosec))
        received.append(int(time))
    if not rows:
        raise DataError(f"{source}: {topic} holds no messages")
    stamps = np.array(stamps, dtype=np.int64)
    header = bool((stamps > 0).all())
    nanoseconds = stamps if header else np.array(received, dtype=np.int64)
    order = np.argsort(nanoseconds, kind="stable")
    nanoseconds = nanoseconds[order]
    if np.any(np.diff(nanoseconds) <= 0):
        k = int(np.argmax(np.diff(nanoseconds) <= 0)) + 1
        raise DataError(f"{source}: {topic} message {order[k] + 1} has the time of another message: two samples "
                        "at one instant")
    positions, velocities, efforts = (np.array([rows[i][f] for i in order]) for f in range(3))
    if np.isnan(efforts).all():
        raise DataError(f"{source}: {topic} carries no efforts: dynamic identification needs the joint torques")
    notes = [] if header else [f"{topic}: header stamps unset, receive times used"]
    return TorqueRecording(source, joints, (nanoseconds - nanoseconds[0]) * 1e-9, transmission.joint_positions(positions),
                           efforts, None if np.isnan(velocities).any() else velocities, None, order + 1,
                           notes=tuple(notes))


def bag_files(recording: TorqueRecording, name: str, storage: str = "mcap", topic: str = "/joint_states",
              start_ns: int = START_NS) -> dict[str, bytes]:
    """The files of a ROS 2 bag folder named ``name`` holding ``recording`` (file name -> bytes), for an
    output transaction to write (:meth:`pincal.io.outputs.Outputs.folder`)."""
    scratch = Path(tempfile.mkdtemp(prefix=".pincal-bag."))
    try:
        folder = scratch / name
        _write(folder, recording, storage, topic, start_ns)
        return {entry.name: entry.read_bytes() for entry in sorted(folder.iterdir())}
    except OSError as exc:
        raise OutputError(f"{name}: cannot write the bag: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def bag_file_names(name: str, storage: str = "mcap") -> tuple[str, ...]:
    """The files :func:`bag_files` writes for a bag folder named ``name``."""
    return ("metadata.yaml", f"{name}.{'mcap' if storage == 'mcap' else 'db3'}")


def write_bag_recording(path: str | os.PathLike, recording: TorqueRecording, storage: str = "mcap",
                        topic: str = "/joint_states", start_ns: int = START_NS) -> None:
    """Write ``recording`` as a ROS 2 bag folder at ``path``, which must not exist (written beside it, then
    renamed: a failure leaves nothing)."""
    path = Path(path)
    if path.exists():
        raise OutputError(f"{path}: exists already; a bag is never overwritten")
    parent = path.resolve().parent
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot write, directory {parent} does not exist")
    scratch = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=parent))
    try:
        _write(scratch / path.name, recording, storage, topic, start_ns)
        os.replace(scratch / path.name, path)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _write(folder: Path, recording: TorqueRecording, storage: str, topic: str, start_ns: int) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    if storage not in ("mcap", "sqlite3"):
        raise ValueError(f"storage must be mcap or sqlite3, not {storage!r}")
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    types = typestore.types
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(folder, version=9, storage_plugin=plugin) as writer:
        connection = writer.add_connection(topic, JOINT_STATE, typestore=typestore)
        velocities = recording.velocities
        for k, t in enumerate(recording.times):
            stamp = start_ns + int(round(t * 1e9))
            time = types["builtin_interfaces/msg/Time"](sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
            header = types["std_msgs/msg/Header"](stamp=time, frame_id="")
            message = types[JOINT_STATE](
                header=header, name=list(recording.joint_names), position=recording.positions[k].copy(),
                velocity=velocities[k].copy() if velocities is not None else np.zeros(0),
                effort=np.nan_to_num(recording.torques[k]).copy())
            writer.write(connection, stamp, typestore.serialize_cdr(message, JOINT_STATE))
