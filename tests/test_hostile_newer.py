"""Hostile input for the newest readers: image files, dynamics recordings, a signal inside a class body.

Each case runs pincal as a subprocess and is judged as a user sees it: exit 2, one ``error:`` line naming the
file, line and column (nothing a C library printed), no output left, the inputs unchanged.
"""

from __future__ import annotations

import csv
import math
import signal
import struct
import zlib
from pathlib import Path

import pytest

from hostile import assert_one_error_line, assert_refused, digests, listing, pincal
from pincal.cli import main
from pincal.io.outputs import Terminated


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def _png(width: int, height: int, rows: int) -> bytes:
    """A grey PNG declaring ``width`` x ``height`` with image data for ``rows`` rows only."""
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", header)
            + _png_chunk(b"IDAT", zlib.compress(b"\x00" * (width + 1) * rows)) + _png_chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("shots")
    code = main(["simulate", "panda", "--n", "4", "--instrument", "wrist-camera", "--images", str(folder / "imgs"),
                 "--out", str(folder / "wrist.csv"), "--seed", "3", "--no-collision-check"])
    assert code == 0
    return folder


@pytest.mark.parametrize("case, expected", [
    ("folder", ["line 2, column 'image'", "is a folder; name one image file per row"]),
    ("truncated", ["line 2, column 'image'", "not an image OpenCV can read", "libpng error: Not enough image data"]),
    ("bomb", ["line 2, column 'image'", "declares 40000x40000 pixels"]),
    ("device", ["line 2, column 'image'", "no image file /dev/zero"]),
])
def test_hostile_image_files(shots, tmp_path, case, expected):
    for path in (shots / "imgs").iterdir():
        (tmp_path / "imgs").mkdir(exist_ok=True)
        (tmp_path / "imgs" / path.name).write_bytes(path.read_bytes())
    names = {"folder": "imgs", "device": "/dev/zero", "truncated": "cut.png", "bomb": "bomb.png"}
    (tmp_path / "cut.png").write_bytes(_png(1280, 1024, 20))
    (tmp_path / "bomb.png").write_bytes(_png(40000, 40000, 1))
    text = (shots / "wrist.csv").read_text().replace("imgs/image_0001.png", names[case], 1)
    (tmp_path / "wrist.csv").write_text(text)
    before = listing(tmp_path)
    inputs = digests([tmp_path / "wrist.csv", tmp_path / "cut.png", tmp_path / "bomb.png"])
    run = pincal("calibrate", "panda", "--data", "wrist.csv:board=9x6x0.03,mount=wrist", "--out", "o.urdf",
                 "--report", "r.json", cwd=tmp_path)
    assert_refused(run, tmp_path, before, inputs, "wrist.csv", *expected)


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """A simulated 8-s UR10 recording with velocity columns, and the identified report of it."""
    folder = tmp_path_factory.mktemp("recording")
    assert main(["simulate", "ur10", "--dynamics", "--trajectory", "random", "--duration", "8", "--seed", "1",
                 "--out", str(folder / "rec.csv")]) == 0
    assert main(["dynamics", "ur10", "--data", str(folder / "rec.csv"), "--out", str(folder / "id.urdf"),
                 "--report", str(folder / "dyn.json"), "--quiet"]) == 0
    return folder


def _rewritten(source: Path, target: Path, time=1.0, angle=1.0, velocity=1.0, keep_velocities=True) -> None:
    """``source`` with its time, positions and velocities scaled (an angle of 180/pi: degrees)."""
    with open(source, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    columns = [k for k, name in enumerate(header) if keep_velocities or not name.endswith(".velocity")]
    with open(target, "w", newline="") as f:
        out = csv.writer(f)
        out.writerow([header[k] for k in columns])
        for row in rows[1:]:
            cells = []
            for k in columns:
                name, value = header[k], float(row[k])
                scale = (time if name == "time" else velocity if name.endswith(".velocity")
                         else 1.0 if name.endswith(".effort") else angle)
                cells.append(repr(value * scale))
            out.writerow(cells)


@pytest.mark.parametrize("case, expected", [
    ("degrees", ["line 41, column 'shoulder_pan_joint'", "beyond any turn", "positions in degrees?"]),
    ("degrees without velocities", ["line 41, column 'shoulder_pan_joint'", "positions in degrees?"]),
    ("small motions in degrees", ["the positions look like degrees", "57.29 times"]),
    ("milliseconds", ["column 'time'", "samples 10 s apart", "milliseconds"]),
])
@pytest.mark.parametrize("command", ["dynamics", "validate"])
def test_recordings_in_other_units_are_refused(recording, tmp_path, case, expected, command):
    scales = {"degrees": {"angle": 180 / math.pi}, "degrees without velocities": {"angle": 180 / math.pi,
                                                                                  "keep_velocities": False},
              "small motions in degrees": {"angle": 0.05 * 180 / math.pi, "velocity": 0.05},
              "milliseconds": {"time": 1000.0}}[case]
    _rewritten(recording / "rec.csv", tmp_path / "rec.csv", **scales)
    before, inputs = listing(tmp_path), digests([tmp_path / "rec.csv", recording / "dyn.json"])
    if command == "dynamics":
        args = ["dynamics", "ur10", "--data", "rec.csv", "--out", "o.urdf", "--report", "r.json"]
    else:
        args = ["validate", str(recording / "dyn.json"), "--data", "rec.csv", "--predictions", "p.csv"]
    assert_refused(pincal(*args, cwd=tmp_path), tmp_path, before, inputs, "rec.csv", *expected)


def test_a_signal_raised_inside_a_class_body_ends_the_run_as_the_signal(monkeypatch, capfd):
    """Python wraps what ``__set_name__`` raises in a RuntimeError: a SIGTERM during an import is still a SIGTERM."""

    def arrives_while_importing(command, args):
        class Descriptor:
            def __set_name__(self, owner, name):
                raise Terminated(signal.SIGTERM)

        type("Imported", (), {"field": Descriptor()})

    monkeypatch.setattr("pincal.cli.options.check_options", arrives_while_importing)
    assert main(["identify", "ur5"]) == 128 + signal.SIGTERM
    assert_one_error_line(capfd.readouterr().err.encode(), "terminated by SIGTERM")

    def a_bug(command, args):
        raise RuntimeError("a bug of pincal's own")

    monkeypatch.setattr("pincal.cli.options.check_options", a_bug)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["identify", "ur5"])


def test_a_joint_of_several_turns_may_read_beyond_one_turn(robots):
    """Limits of two turns: 10 rad is a reading in radians; 700 (degrees) is not."""
    from dataclasses import replace

    import numpy as np

    from pincal.dynamics.recording import TorqueRecording
    from pincal.dynamics.recording_checks import check_recording
    from pincal.errors import DataError

    robot = robots("ur10", "tool0")
    chain = list(robot.chain)
    chain[5] = replace(chain[5], lower=-4 * np.pi, upper=4 * np.pi)
    wide = replace(robot, chain=tuple(chain))
    times = np.arange(100) * 0.01
    positions = np.zeros((100, 6))
    positions[:, 5] = 10.0 * np.sin(times)
    recording = TorqueRecording("r.csv", robot.joint_names, times, positions, np.zeros((100, 6)),
                                lines=np.arange(2, 102))
    check_recording(wide, recording)
    with pytest.raises(DataError, match="column 'wrist_3_joint'"):
        check_recording(robot, recording)
    with pytest.raises(DataError, match="positions in degrees"):
        check_recording(wide, replace(recording, positions=np.degrees(positions)))
