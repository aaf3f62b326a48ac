"""The recordings a command names: ``FILE[:rows=A-B,rate=HZ,payload=known|unknown]``, read into recordings.

- ``rows=A-B``: samples ``A`` to ``B - 1`` (0-based, as a Python slice: FIGAROH's
  splits are written so), to fit or validate on part of a file;
- ``rate=HZ``: the sample rate of a file without a ``time`` column;
- ``payload=known``: the recording carries the payload given by ``--payload``;
  ``payload=unknown``: an unknown payload, identified (a recording without it
  is needed to tell it from the last link).

A path that is a ROS bag (a ``.bag`` file, a ROS 2 folder, or a file in one)
is read as ``sensor_msgs/JointState`` (:mod:`pincal.dynamics.recording_bag`),
others as CSV (:mod:`pincal.dynamics.recording_csv`). Options start after
the last ``:`` when what follows holds an ``=``.
"""

from __future__ import annotations

from dataclasses import replace

from pincal.records import dataclass
from pincal.dynamics.recording import Payload, TorqueRecording
from pincal.dynamics.transmission import Transmission
from pincal.errors import DataError

_KEYS = ("rows", "rate", "payload")


@dataclass(frozen=True)
class RecordingArgument:
    """One recording named on the command line, and how to read it."""

    text: str
    path: str
    rows: tuple[int, int] | None = None
    rate: float | None = None
    payload: str | None = None


def parse_recording_argument(text: str, flag: str = "--data") -> RecordingArgument:
    """``FILE[:KEY=VALUE,...]`` (see the module's docstring)."""
    path, options = text, {}
    head, colon, tail = text.rpartition(":")
    if colon and "=" in tail:
        path = head
        for item in tail.split(","):
            key, equals, value = item.partition("=")
            key = key.strip()
            if not equals or key not in _KEYS:
                raise DataError(f"{flag} {text}: unknown option {item!r} (options: rows=A-B, rate=HZ, "
                                "payload=known|unknown)")
            if key in options:
                raise DataError(f"{flag} {text}: option {key!r} given twice")
            options[key] = value.strip()
    if not path:
        raise DataError(f"{flag} {text}: no file name before the options")
    rows = None
    if "rows" in options:
        first, dash, last = options["rows"].partition("-")
        try:
            rows = (int(first), int(last))
        except ValueError:
            rows = None
        if not dash or rows is None or rows[0] < 0 or rows[1] <= rows[0]:
            raise DataError(f"{flag} {text}: rows takes A-B with 0 <= A < B (samples A to B - 1), not {options['rows']!r}")
    rate = None
    if "rate" in options:
        try:
            rate = float(options["rate"])
        except ValueError:
            rate = float("nan")
        if not 0.0 < rate < 1e7:
            raise DataError(f"{flag} {text}: rate takes a sample rate in Hz, not {options['rate']!r}")
    payload = options.get("payload")
    if payload not in (None, "known", "unknown"):
        raise DataError(f"{flag} {text}: payload takes known (the --payload) or unknown (identified), not {payload!r}")
    return RecordingArgument(text, path, rows, rate, payload)


def read_recording_argument(argument: RecordingArgument, transmission: Transmission, payload: Payload | None,
                            topic: str = "/joint_states", flag: str = "--data") -> TorqueRecording:
    """The recording an argument names, its rows cut and its payload set."""
    from pincal.dynamics.recording_bag import is_bag, read_bag_recording
    from pincal.dynamics.recording_csv import read_recording

    if is_bag(argument.path):
        if argument.rate is not None:
            raise DataError(f"{flag} {argument.text}: a bag has its clock; rate= is for CSV files without one")
        recording = read_bag_recording(argument.path, transmission, topic)
    else:
        recording = read_recording(argument.path, transmission, argument.rate)
    if argument.rows is not None:
        start, stop = argument.rows
        if stop > recording.n_samples:
            raise DataError(f"{flag} {argument.text}: rows {start}-{stop} go beyond its {recording.n_samples} samples")
        recording = recording.rows(start, stop, f"{argument.path} rows {start}-{stop}")
    if argument.payload == "known":
        if payload is None:
            raise DataError(f"{flag} {argument.text}: payload=known needs the payload (--payload MASS,X,Y,Z)")
        recording = replace(recording, payload=payload)
    elif argument.payload == "unknown":
        recording = replace(recording, payload=Payload(None))
    return recording
