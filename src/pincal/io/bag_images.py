"""Camera images in ROS bags: ``sensor_msgs/Image`` and ``sensor_msgs/CompressedImage`` topics, with rosbags.

Reading takes two passes, so that a long recording's images are never all
held at once: :func:`read_bag_images` reads the joint readings and every
image's time stamp (a :class:`~pincal.io.recordings.Recording` whose one
measured series is the images' times, for the still phases), and
:func:`bag_images` decodes the images asked for by their index.

Encodings: ``mono8``, ``mono16``, ``8UC1``, ``16UC1``, ``rgb8``, ``bgr8``,
``rgba8``, ``bgra8`` and the 8-bit Bayer patterns (``bayer_rggb8`` ...);
compressed images in any format OpenCV decodes (JPEG, PNG). Times as in
:mod:`pincal.io.bags` (header stamps, else receive times).
:func:`write_image_bag` writes such a bag (for tests and trials without a robot).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError, OutputError
# The bag reader's own steps (open, check a topic, add joint states, sort times): the same rules for both.
from pincal.io.bags import JOINT_STATE, add_joint_state, bag_path, check_topic, open_bag, rosbags_errors, \
    Series, sorted_seconds
from pincal.io.images import as_grey, decode_grey
from pincal.io.recordings import JointSamples, MeasuredSamples, Recording

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
_BAYER = {"bayer_rggb8": "COLOR_BayerRG2GRAY", "bayer_bggr8": "COLOR_BayerBG2GRAY",
          "bayer_gbrg8": "COLOR_BayerGB2GRAY", "bayer_grbg8": "COLOR_BayerGR2GRAY"}


@dataclass(frozen=True)
class BagImages:
    """The joints and the images' times of a bag.

    Attributes:
        recording: The joints, and one measured series named after the image topic: the images' times
            (positions zero, no frame), so that still phases can be found and matched as for measurements.
        topic: The image topic.
        times: (M,) each image's time [s from the recording's start], in the topic's order.
    """

    recording: Recording
    topic: str
    times: np.ndarray


def read_bag_images(path: str | os.PathLike, joints_topic: str, image_topic: str) -> BagImages:
    """The joint readings and the time of every image on ``image_topic`` (Image or CompressedImage).

    Raises:
        DataError: The bag cannot be read, a topic is missing or of another type, no image or joint reading.
    """
    bag = bag_path(Path(path))
    try:
        reader = open_bag(bag)
        try:
            topics = {c.topic: c.msgtype for c in reader.connections}
            check_topic(topics, joints_topic, (JOINT_STATE,), str(path), "--joints")
            check_topic(topics, image_topic, (IMAGE, COMPRESSED), str(path), "--images")
            joints: dict[str, Series] = {}
            stamps = Series()
            wanted = [c for c in reader.connections if c.topic in (joints_topic, image_topic)]
            for connection, received, raw in reader.messages(connections=wanted):
                message = reader.deserialize(raw, connection.msgtype)
                if connection.topic == joints_topic:
                    add_joint_state(joints, message, received, str(path), joints_topic)
                else:
                    stamps.add(message.header.stamp, received, len(stamps.values))
        finally:
            reader.close()
    except (*rosbags_errors(), OSError) as exc:
        raise DataError(f"{path}: cannot read the bag: {' '.join(str(exc).split()) or type(exc).__name__}") from None
    if not joints:
        raise DataError(f"{path}: {joints_topic} holds no joint positions")
    if not stamps.values:
        raise DataError(f"{path}: no images on {image_topic}")
    start = min(int(s.times()[0].min()) for s in (*joints.values(), stamps))
    series, notes = [], []
    for name, samples in joints.items():
        times, values, note = sorted_seconds(samples, start, f"{joints_topic} ({name})")
        series.append(JointSamples(name, times, np.asarray(values, float)))
        notes += [note] if note else []
    stamped, header = stamps.times()
    times = (stamped - start) * 1e-9  # in the topic's order; the recording's series sorted
    if not header:
        notes.append(f"{image_topic}: header stamps unset, receive times used")
    measured = MeasuredSamples(image_topic, "", np.sort(times), np.zeros((len(times), 3)))
    return BagImages(Recording(str(path), tuple(series), (measured,), tuple(dict.fromkeys(notes))), image_topic, times)


def bag_images(path: str | os.PathLike, topic: str, indices: Sequence[int]) -> dict[int, np.ndarray]:
    """The images ``indices`` (their order on ``topic``) of the bag, decoded to 8-bit grey."""
    wanted, out = set(int(i) for i in indices), {}
    try:
        reader = open_bag(bag_path(Path(path)))
        try:
            connections = [c for c in reader.connections if c.topic == topic]
            for k, (connection, _, raw) in enumerate(reader.messages(connections=connections)):
                if k in wanted:
                    message = reader.deserialize(raw, connection.msgtype)
                    out[k] = decode_image_message(message, connection.msgtype, f"{path}: {topic} image {k + 1}")
                if len(out) == len(wanted):
                    break
        finally:
            reader.close()
    except (*rosbags_errors(), OSError) as exc:
        raise DataError(f"{path}: cannot read the bag: {' '.join(str(exc).split()) or type(exc).__name__}") from None
    return out


def decode_image_message(message, msgtype: str, source: str) -> np.ndarray:
    """An Image or CompressedImage message's pixels as 8-bit grey."""
    data = np.asarray(message.data, dtype=np.uint8)
    if msgtype == COMPRESSED:
        return decode_grey(data.tobytes(), source)
    import cv2

    height, width, step, encoding = int(message.height), int(message.width), int(message.step), message.encoding
    channels = {"mono8": 1, "8UC1": 1, "mono16": 2, "16UC1": 2, "rgb8": 3, "bgr8": 3, "8UC3": 3, "rgba8": 4,
                "bgra8": 4, "8UC4": 4, **{name: 1 for name in _BAYER}}.get(encoding)
    if channels is None:
        raise DataError(f"{source}: encoding '{encoding}' is not read (mono8, mono16, rgb8, bgr8, rgba8, bgra8, "
                        "bayer_*8)")
    row = width * channels
    if height <= 0 or width <= 0 or step < row or data.size < step * height:
        raise DataError(f"{source}: {data.size} bytes do not hold a {width}x{height} {encoding} image (step {step})")
    rows = data[: step * height].reshape(height, step)[:, :row]
    if channels == 2:  # 16-bit grey, in the message's byte order
        image = rows.copy().view(">u2" if message.is_bigendian else "<u2").reshape(height, width).astype(np.uint16)
        return as_grey(image, source)
    image = rows.reshape(height, width, channels) if channels > 1 else rows.reshape(height, width)
    if encoding in _BAYER:
        return np.ascontiguousarray(cv2.cvtColor(image, getattr(cv2, _BAYER[encoding])))
    if encoding.startswith(("rgb", "rgba")):
        image = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY if channels == 3 else cv2.COLOR_RGBA2GRAY)
    return as_grey(np.ascontiguousarray(image), source)


def write_image_bag(path: str | os.PathLike, joint_names: Sequence[str], joint_times: np.ndarray,
                    joint_values: np.ndarray, image_times: np.ndarray, images: Sequence[np.ndarray],
                    image_topic: str = "/camera/image_raw", compressed: bool = False, storage: str = "mcap",
                    start_ns: int = 1_700_000_000_000_000_000) -> None:
    """Write a ROS 2 bag folder (``storage`` mcap or sqlite3) of joint states and grey images (mono8, or PNG)."""
    import cv2
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    if path.exists():
        raise OutputError(f"{path}: exists already; a bag is never overwritten")
    store = get_typestore(Stores.ROS2_HUMBLE)
    types, serialize = store.types, store.serialize_cdr

    def header(t: float, frame: str):
        stamp = start_ns + int(round(t * 1e9))
        time = types["builtin_interfaces/msg/Time"](sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
        return stamp, types["std_msgs/msg/Header"](stamp=time, frame_id=frame)

    messages = []
    empty = np.zeros(0)
    for t, values in zip(joint_times, joint_values):
        stamp, head = header(float(t), "")
        state = types[JOINT_STATE](header=head, name=list(joint_names), position=np.asarray(values, float),
                                   velocity=empty, effort=empty)
        messages.append((stamp, "/joint_states", JOINT_STATE, state))
    for t, image in zip(image_times, images):
        stamp, head = header(float(t), "camera")
        if compressed:
            data = np.frombuffer(cv2.imencode(".png", image)[1].tobytes(), np.uint8)
            messages.append((stamp, image_topic, COMPRESSED, types[COMPRESSED](header=head, format="png", data=data)))
        else:
            message = types[IMAGE](header=head, height=image.shape[0], width=image.shape[1], encoding="mono8",
                                   is_bigendian=0, step=image.shape[1], data=image.reshape(-1).copy())
            messages.append((stamp, image_topic, IMAGE, message))
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = {}
        for topic, msgtype in dict.fromkeys((topic, msgtype) for _, topic, msgtype, _ in messages):
            connections[topic] = writer.add_connection(topic, msgtype, typestore=store)
        for stamp, topic, msgtype, message in sorted(messages, key=lambda m: m[0]):
            writer.write(connections[topic], stamp, serialize(message, msgtype))
