"""ROS bags in: joint readings and measurements over time, read with the pure-Python ``rosbags`` library.

ROS 1 bags (``.bag`` files) and ROS 2 bags (folders with ``metadata.yaml``,
sqlite3 or MCAP storage; a path to the ``.db3`` or ``.mcap`` file inside
is taken as its folder) are read without a ROS installation.

- Joints: ``sensor_msgs/JointState`` on one topic; messages may carry
  different joint subsets (each joint gets its own series); messages
  without positions are skipped.
- Measurements: ``geometry_msgs/PointStamped`` (a marker; several topics
  make markers 1..K), ``PoseStamped`` or ``TransformStamped`` (a measured
  frame), or a ``tf:PARENT->CHILD`` edge of ``/tf`` (``tf2_msgs/TFMessage``)
  published either way round (the inverse is taken when the bag has
  CHILD->PARENT). Only direct edges are read: transforms are not chained.
- Times: each message's ``header.stamp``; a series in which any stamp is
  zero (drivers that leave it unset) uses the bag's receive times instead,
  and the recording's notes say so. Seconds from the earliest time read.

Usage::

    recording = read_bag("run.mcap_folder", "/joint_states", ["/tracker/pose"])
    rows = pincal.campaigns.still_phases.still_rows(recording)
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import field
from pathlib import Path

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.io.guarded import parsing
from pincal.io.recordings import JointSamples, MeasuredSamples, Recording

JOINT_STATE = "sensor_msgs/msg/JointState"
POINT = "geometry_msgs/msg/PointStamped"
POSE = "geometry_msgs/msg/PoseStamped"
TRANSFORM = "geometry_msgs/msg/TransformStamped"
TF = "tf2_msgs/msg/TFMessage"
TF_TOPIC = "/tf"
MEASUREMENT_TYPES = (POINT, POSE, TRANSFORM)


@dataclass(frozen=True)
class MeasureSource:
    """What to read as a measurement: a topic, or a tf edge ``parent -> child``."""

    text: str
    topic: str
    parent: str | None = None
    child: str | None = None

    @classmethod
    def parse(cls, text: str) -> "MeasureSource":
        """``/topic`` or ``tf:PARENT->CHILD``."""
        if text.startswith("tf:"):
            parent, arrow, child = text[3:].partition("->")
            parent, child = _frame(parent), _frame(child)
            if not arrow or not parent or not child or parent == child:
                raise DataError(f"--measure {text!r}: a tf edge is written tf:PARENT->CHILD (two frame names)")
            return cls(text, TF_TOPIC, parent, child)
        if not text.strip() or text != text.strip():
            raise DataError(f"--measure {text!r}: not a topic name")
        return cls(text, text)

    @property
    def is_tf(self) -> bool:
        return self.parent is not None



def _finite(value) -> bool:
    """True unless a sample's numbers (a reading, or a position and a quaternion) hold a NaN or an infinity."""
    if isinstance(value, (int, float)):
        return bool(np.isfinite(value))
    if isinstance(value, tuple):
        return all(part is None or isinstance(part, (str, bytes)) or _finite(part) for part in value)
    return True

@dataclass
class Series:
    """Samples of one series while reading: header stamps and receive times [ns], values."""

    header: list[int] = field(default_factory=list)
    received: list[int] = field(default_factory=list)
    values: list = field(default_factory=list)
    frames: set[str] = field(default_factory=set)
    not_finite: int = 0

    def add(self, stamp, received: int, value, frame: str = "") -> None:
        if not _finite(value):  # a lost target or a driver's NaN: not a sample
            self.not_finite += 1
            return
        self.header.append(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))
        self.received.append(int(received))
        self.values.append(value)
        self.frames.add(frame)

    def times(self) -> tuple[np.ndarray, bool]:
        """Times [ns] and whether they are the header stamps (else receive times)."""
        header = np.array(self.header, dtype=np.int64)
        if header.size and (header > 0).all():
            return header, True
        return np.array(self.received, dtype=np.int64), False


def read_bag(path: str | os.PathLike, joints_topic: str, measure: Sequence[str]) -> Recording:
    """Read joint readings from ``joints_topic`` and the measurements ``measure`` from a bag.

    Args:
        path: A ROS 1 ``.bag`` file or a ROS 2 bag folder (or a file inside it).
        joints_topic: The ``sensor_msgs/JointState`` topic.
        measure: Topics (``PointStamped``, ``PoseStamped``, ``TransformStamped``)
            or ``tf:PARENT->CHILD`` edges, one per marker (a pose: just one).

    Raises:
        DataError: The bag cannot be read, a topic is missing or of another
            type, a tf edge is not in the bag, or a message is malformed.
    """
    sources = [MeasureSource.parse(m) for m in measure]
    if not sources:
        raise DataError("give at least one --measure topic or tf:PARENT->CHILD edge")
    if len({s.text for s in sources}) != len(sources):
        raise DataError("the same --measure is given twice")
    bag = bag_path(Path(path))
    with parsing(str(path), "bag", rosbags_errors()):  # a damaged bag: its length fields can ask for anything
        reader = open_bag(bag)
        try:
            return _read(reader, str(path), joints_topic, sources)
        finally:
            reader.close()


def open_bag(bag: Path):
    """An open AnyReader; ROS's standard message types are loaded only for a bag without its own.

    (Building rosbags' full type store takes about half a second; ROS 1 bags
    and recent ROS 2 bags carry the definitions of their messages.)
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    reader = AnyReader([bag])
    try:
        reader.open()
    except AnyReaderError:
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    return reader


def rosbags_errors() -> tuple[type[Exception], ...]:
    """What rosbags raises on a damaged or foreign file."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Bag1Error
    from rosbags.rosbag2 import ReaderError as Bag2Error
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    return AnyReaderError, Bag1Error, Bag2Error, SerdeError, TypesysError


def bag_path(path: Path) -> Path:
    if not path.exists():
        raise DataError(f"{path}: no such bag (a ROS 1 .bag file or a ROS 2 bag folder)")
    if path.is_file() and path.suffix != ".bag":
        if (path.parent / "metadata.yaml").is_file():
            return path.parent  # the .db3 / .mcap file of a ROS 2 bag: rosbags reads the folder
        raise DataError(f"{path}: not a ROS 1 .bag file, and no ROS 2 metadata.yaml beside it")
    if path.is_dir() and not (path / "metadata.yaml").is_file():
        raise DataError(f"{path}: a folder without metadata.yaml is not a ROS 2 bag")
    return path


def _read(reader, source: str, joints_topic: str, sources: list[MeasureSource]) -> Recording:
    topics = {c.topic: c.msgtype for c in reader.connections}
    check_topic(topics, joints_topic, (JOINT_STATE,), source, "--joints")
    for s in sources:
        check_topic(topics, s.topic, (TF,) if s.is_tf else MEASUREMENT_TYPES, source, f"--measure {s.text}")
    wanted = {joints_topic, *(s.topic for s in sources)}
    connections = [c for c in reader.connections if c.topic in wanted]
    joints: dict[str, Series] = {}
    measured = {s.text: Series() for s in sources}
    edges: set[tuple[str, str]] = set()
    skipped = 0
    for connection, received, raw in reader.messages(connections=connections):
        message = reader.deserialize(raw, connection.msgtype)
        if connection.topic == joints_topic:
            skipped += add_joint_state(joints, message, received, source, joints_topic)
        for s in sources:
            if s.topic != connection.topic:
                continue
            if s.is_tf:
                _add_tf(measured[s.text], s, message, received, edges)
            else:
                _add_measurement(measured[s.text], message, received, connection.msgtype)
    notes = [f"{skipped} joint state messages without positions skipped"] if skipped else []
    notes += [f"{series.not_finite} samples of {label} were not finite (NaN or infinite) and were left out"
              for label, series in [*((f"{joints_topic} ({n})", j) for n, j in joints.items()), *measured.items()]
              if series.not_finite]
    if not joints:
        raise DataError(f"{source}: {joints_topic} holds no joint positions")
    for name, series in joints.items():
        if not series.values:
            raise DataError(f"{source}: {joints_topic} holds no finite position of joint {name}")
    for s in sources:
        if not measured[s.text].values:
            raise DataError(f"{source}: no samples of {s.text}" + (_edges_hint(s, edges) if s.is_tf else ""))
    start = min(int(series.times()[0].min()) for series in (*joints.values(), *measured.values()))
    joint_samples = []
    for name, series in joints.items():
        times, values, note = sorted_seconds(series, start, f"{joints_topic} ({name})")
        joint_samples.append(JointSamples(name, times, np.asarray(values, float)))
        notes += [note] if note else []
    measured_samples = []
    for s in sources:
        series = measured[s.text]
        times, values, note = sorted_seconds(series, start, s.text)
        notes += [note] if note else []
        frame = _one_frame(series, s.text, source)
        positions = np.array([v[0] for v in values], float).reshape(-1, 3)
        quaternions = None if values[0][1] is None else np.array([v[1] for v in values], float).reshape(-1, 4)
        measured_samples.append(MeasuredSamples(s.text, frame, times, positions, quaternions))
    return Recording(source, tuple(joint_samples), tuple(measured_samples), _merged(notes))


def check_topic(topics: dict[str, str], topic: str, types: tuple[str, ...], source: str, flag: str) -> None:
    if topic not in topics:
        listing = ", ".join(f"{t} ({_short(m)})" for t, m in sorted(topics.items())) or "none"
        raise DataError(f"{source}: {flag}: no topic {topic} in the bag (topics: {listing})")
    if topics[topic] not in types:
        raise DataError(
            f"{source}: {flag}: {topic} is {_short(topics[topic])}, not {' or '.join(_short(t) for t in types)}"
        )


def _short(msgtype: str) -> str:
    return msgtype.replace("/msg/", "/")


def _frame(name: str) -> str:
    """A tf frame name without ROS 1's leading slash."""
    return name.strip().lstrip("/")


def add_joint_state(joints: dict[str, Series], message, received: int, source: str, topic: str) -> int:
    """Add one JointState's readings; return 1 if it had no positions (skipped)."""
    names, positions = list(message.name), np.asarray(message.position, float)
    if positions.size == 0:
        return 1
    if positions.size != len(names):
        raise DataError(f"{source}: a {topic} message has {len(names)} names and {positions.size} positions")
    for name, value in zip(names, positions):
        joints.setdefault(name, Series()).add(message.header.stamp, received, float(value))
    return 0


def _add_measurement(series: Series, message, received: int, msgtype: str) -> None:
    frame = _frame(message.header.frame_id)
    if msgtype == POINT:
        p = message.point
        series.add(message.header.stamp, received, ((p.x, p.y, p.z), None), frame)
        return
    if msgtype == POSE:
        p, q = message.pose.position, message.pose.orientation
    else:
        p, q = message.transform.translation, message.transform.rotation
    series.add(message.header.stamp, received, ((p.x, p.y, p.z), (q.x, q.y, q.z, q.w)), frame)


def _add_tf(series: Series, s: MeasureSource, message, received: int, edges: set) -> None:
    for transform in message.transforms:
        parent, child = _frame(transform.header.frame_id), _frame(transform.child_frame_id)
        edges.add((parent, child))
        t, r = transform.transform.translation, transform.transform.rotation
        position, quaternion = np.array([t.x, t.y, t.z]), np.array([r.x, r.y, r.z, r.w])
        if (parent, child) == (s.parent, s.child):
            series.add(transform.header.stamp, received, (tuple(position), tuple(quaternion)), parent)
        elif (parent, child) == (s.child, s.parent):
            series.add(transform.header.stamp, received, _inverse(position, quaternion), child)


def _inverse(position: np.ndarray, quaternion: np.ndarray) -> tuple[tuple, tuple]:
    """The inverse of the transform (position, quaternion x, y, z, w)."""
    import pinocchio as pin

    x, y, z, w = quaternion
    rotation = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    inverse = (-rotation.T @ position, (-x, -y, -z, w))
    return tuple(inverse[0]), inverse[1]


def _edges_hint(s: MeasureSource, edges: set[tuple[str, str]]) -> str:
    """The tf edges the bag has, those touching the asked frames first."""
    if not edges:
        return " (/tf holds no transforms)"
    near = sorted(e for e in edges if {s.parent, s.child} & set(e)) or sorted(edges)
    shown = ", ".join(f"{a}->{b}" for a, b in near[:12]) + (" ..." if len(near) > 12 else "")
    return f": /tf has no {s.parent}->{s.child} edge, only direct edges are read (it has {shown})"


def sorted_seconds(series: Series, start: int, label: str) -> tuple[np.ndarray, list, str | None]:
    """Times [s from start] sorted, duplicates dropped (the first kept), values in that order, and a note."""
    times, header = series.times()
    order = np.argsort(times, kind="stable")
    times = times[order]
    keep = np.append(True, np.diff(times) > 0)
    values = [series.values[i] for i, k in zip(order, keep) if k]
    note = None if header else f"{label}: header stamps unset, receive times used"
    return (times[keep] - start) * 1e-9, values, note


def _one_frame(series: Series, label: str, source: str) -> str:
    frames = sorted(series.frames)
    if len(frames) > 1:
        raise DataError(f"{source}: {label} is given in several frames ({', '.join(frames)}), not one measurement frame")
    return frames[0]


def _merged(notes: list[str]) -> tuple[str, ...]:
    return tuple(dict.fromkeys(notes))
