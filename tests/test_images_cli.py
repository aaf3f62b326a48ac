"""Cameras from their images on the command line: simulate --images, calibrate from an image column, import-images,
import-bag --images, --camera-out, and bad input refused (as subprocesses, judged as a user sees them).

One rendered campaign (a Panda's wrist camera over a 9x6x0.03 checkerboard, 14 images, two with half the board
hidden) is made once: the hidden ones are named and skipped, the rest calibrate the camera's intrinsics with the
hand-eye and the kinematics (within their uncertainty of the true camera), and the three roads in (image column,
folder of images, ROS bag) give the same pixels.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from test_campaign_cli import run
from test_hostile_input import assert_refused, digests, listing, pincal
from pincal.io.bag_images import COMPRESSED, IMAGE, decode_image_message, write_image_bag
from pincal.io.board_detection import detect_board
from pincal.io.boards import parse_board
from pincal.measurements.camera_file import read_camera

N = 12
OPTIONS = "board=9x6x0.03,mount=wrist"
JOINTS = [f"panda_joint{k}" for k in range(1, 8)]


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    """``wrist.csv`` (joints and an image column), ``imgs/`` (14 PNG images) and the true camera, made once."""
    folder = tmp_path_factory.mktemp("shots")
    from pincal.cli import main

    code = main(["simulate", "panda", "--n", str(N), "--instrument", "wrist-camera", "--images", str(folder / "imgs"),
                 "--occluded", "2", "--out", str(folder / "wrist.csv"), "--seed", "7", "--no-collision-check"])
    assert code == 0
    return folder


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _calibrate(capsys, folder: Path, data: str, *extra):
    code, out, err = run(capsys, "calibrate", "panda", "--data", data, "--out", folder / "c.urdf", "--report",
                         folder / "r.json", "--model", "geometric", *extra)
    return code, json.loads((folder / "r.json").read_text()) if code == 0 else None, out, err


def test_images_calibrate_the_camera_with_the_robot(capsys, shots, tmp_path):
    rows = _rows(shots / "wrist.csv")
    assert len(rows) == N and all(Path(shots / r["image"]).is_file() for r in rows)
    code, report, out, err = _calibrate(capsys, shots, f"{shots / 'wrist.csv'}:{OPTIONS}", "--camera-out",
                                        tmp_path / "camera.yaml", "--cv", "3", "--robust", "huber")
    assert code == 0, err
    (found,) = report["images"]
    assert found["images"] == N and found["used"] == N - 2 and (found["width"], found["height"]) == (1280, 1024)
    for skipped in found["skipped"]:  # the two half-hidden images: named on stderr and in the report, by line
        assert "not found" in skipped["reason"] and f"line {skipped['line']}: image {skipped['image']} skipped" in err
    (camera,) = report["cameras"]
    assert camera["intrinsics"] == "free" and camera["start"]["source"] == "calibrateCamera"
    assert camera["start"]["views"] == N - 2 and camera["start"]["reprojection_rms"] < 0.1
    truth = read_camera(shots / "wrist.camera.yaml")
    for name, value in zip(truth.names, truth.intrinsics):
        assert abs(camera["values"][name] - value) < 4 * camera["std"][name], (name, camera)
    written = read_camera(tmp_path / "camera.yaml")
    np.testing.assert_allclose(written.intrinsics, [camera["values"][k] for k in truth.names], rtol=0, atol=0)
    assert (written.width, written.height) == (1280, 1024)
    (images,) = report["observations"]
    assert images["count"] == 54 * (N - 2) and images["rms_after"] < 0.1  # detection is this good on renders
    assert report["validation"]["folds"] == 3 and report["robust_threshold"] > 0
    assert "camera wrist (free intrinsics, started from calibrateCamera" in out


def test_a_folder_of_images_and_a_bag_give_the_same_pixels(capsys, shots, tmp_path):
    rows = _rows(shots / "wrist.csv")
    with open(tmp_path / "joints.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([*JOINTS, "image", "note"])
        for r in rows:
            writer.writerow([*(r[j] for j in JOINTS), Path(r["image"]).name, "kept as it is"])
    code, out, err = run(capsys, "import-images", shots / "imgs", "--joints", tmp_path / "joints.csv", "--board",
                         "9x6x0.03", "--out", tmp_path / "data.csv")
    assert code == 0, err
    assert f"wrote {N - 2} rows" in out and "size=1280x1024" in out and err.count("skipped") == 2
    table = _rows(tmp_path / "data.csv")
    assert len(table) == N - 2 and table[0]["note"] == "kept as it is"
    board = parse_board("9x6x0.03")
    first = cv2.imread(str(shots / "imgs" / table[0]["source_image"]), cv2.IMREAD_GRAYSCALE)
    expected = detect_board(board, first).pixels
    got = np.array([[float(table[0][f"u{j + 1}"]), float(table[0][f"v{j + 1}"])] for j in range(board.n_points)])
    np.testing.assert_array_equal(got, expected)
    # The same folder's images as a ROS bag: still phases of the joints, one image in each, one taken while moving.
    names = [r["image"] for r in rows[:4]]
    q = np.array([[float(r[j]) for j in JOINTS] for r in rows[:4]])
    times, values, shot_times, images = [], [], [], []
    for k, (row, name) in enumerate(zip(q, names)):
        for t in np.arange(0.0, 1.2, 0.02):  # 1.2 s still at the row, then 0.8 s moving to the next
            times.append(2.0 * k + t)
            values.append(row)
        for t in np.arange(1.2, 2.0, 0.02):
            times.append(2.0 * k + t)
            values.append(row + (t - 1.2) * 0.5)
        shot_times += [2.0 * k + 0.6, 2.0 * k + 1.6]
        image = cv2.imread(str(shots / name), cv2.IMREAD_GRAYSCALE)
        images += [image, np.zeros_like(image)]
    write_image_bag(tmp_path / "run", JOINTS, np.array(times), np.array(values), np.array(shot_times), images)
    code, out, err = run(capsys, "import-bag", tmp_path / "run", "--images", "/camera/image_raw", "--board",
                         "9x6x0.03", "--out", tmp_path / "bag.csv")
    assert code == 0, err
    from_bag = _rows(tmp_path / "bag.csv")
    seen = [n for n in names if Path(n).name in {r["source_image"] for r in table}]
    assert len(from_bag) == len(seen) and all(r["source_image"].startswith("/camera/image_raw#") for r in from_bag)
    bag_first = next(r for r in from_bag if r["source_image"] == "/camera/image_raw#1") if names[0] in seen else None
    if bag_first is not None:
        np.testing.assert_array_equal([float(bag_first[f"u{j + 1}"]) for j in range(board.n_points)],
                                      detect_board(board, cv2.imread(str(shots / names[0]), 0)).pixels[:, 0])
        np.testing.assert_allclose([float(bag_first[j]) for j in JOINTS], q[0], rtol=0, atol=1e-12)


def test_image_messages_of_every_encoding():
    grey = (np.arange(24 * 16) % 256).astype(np.uint8).reshape(16, 24)
    colour = np.dstack([grey, grey, grey])

    def message(encoding, data, channels=1, step=None, big=0):
        return SimpleNamespace(height=16, width=24, step=step or 24 * channels, encoding=encoding, data=data,
                               is_bigendian=big)

    np.testing.assert_array_equal(decode_image_message(message("mono8", grey.reshape(-1)), IMAGE, "m"), grey)
    np.testing.assert_array_equal(decode_image_message(message("rgb8", colour.reshape(-1), 3), IMAGE, "m"), grey)
    padded = np.hstack([grey, np.zeros((16, 8), np.uint8)]).reshape(-1)  # rows padded to 32 bytes
    np.testing.assert_array_equal(decode_image_message(message("mono8", padded, step=32), IMAGE, "m"), grey)
    deep = (grey.astype(">u2") * 256).view(np.uint8).reshape(-1)
    assert decode_image_message(message("mono16", deep, 2, big=1), IMAGE, "m").max() == 255
    png = np.frombuffer(cv2.imencode(".png", grey)[1].tobytes(), np.uint8)
    np.testing.assert_array_equal(decode_image_message(SimpleNamespace(format="png", data=png), COMPRESSED, "m"), grey)
    from pincal.errors import DataError

    for bad, fragment in ((message("yuv422", grey.reshape(-1)), "is not read"),
                          (message("mono8", grey.reshape(-1)[:100]), "do not hold")):
        with pytest.raises(DataError, match=fragment):
            decode_image_message(bad, IMAGE, "m")


@pytest.fixture()
def work(tmp_path, shots) -> Path:
    shutil.copy(shots / "wrist.csv", tmp_path / "wrist.csv")
    shutil.copytree(shots / "imgs", tmp_path / "imgs")
    return tmp_path


def _refused(work: Path, args: list[str], *expected: str) -> None:
    before = listing(work)
    inputs = digests([work / "wrist.csv", *sorted((work / "imgs").iterdir())])
    assert_refused(pincal(*args, cwd=work), work, before, inputs, *expected)


def _calibrate_args(data: str, *extra) -> list[str]:
    return ["calibrate", "panda", "--data", data, "--out", "o.urdf", "--report", "r.json", "--camera-out", "cam.yaml",
            *extra]


@pytest.mark.parametrize("case", ["unreadable image", "another board", "camera of another size"])
def test_bad_images_are_refused_with_one_error_line_and_no_output(work, case):
    if case == "unreadable image":
        (work / "imgs" / "image_0003.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
        _refused(work, _calibrate_args(f"wrist.csv:{OPTIONS}"), "wrist.csv, line 4, column 'image'",
                 "not an image OpenCV can read")
    elif case == "another board":  # (four rows: OpenCV takes a second to give up on each image)
        lines = (work / "wrist.csv").read_text().splitlines()
        (work / "wrist.csv").write_text("\n".join(lines[:5]) + "\n")
        _refused(work, _calibrate_args("wrist.csv:board=7x6x0.03,mount=wrist"), "board 7x6x0.03 is found in none")
    else:
        (work / "small.yaml").write_text("fx: 450\nfy: 450\ncx: 320\ncy: 240\nwidth: 640\nheight: 480\n")
        _refused(work, _calibrate_args(f"wrist.csv:{OPTIONS},camera=small.yaml"),
                 "wrist.csv, line 2, column 'image'", "is 1280x1024 pixels, but the camera file's images are 640x480")


def test_import_images_refuses_bad_input(work):
    (work / "imgs" / "image_0002.png").write_bytes(b"GIF89a")
    with open(work / "joints.csv", "w") as f:
        f.write(",".join(JOINTS) + "\n" + "\n".join(",".join(["0.1"] * 7) for _ in range(N)) + "\n")
    before = listing(work)
    inputs = digests([work / "joints.csv", *sorted((work / "imgs").iterdir())])
    run = pincal("import-images", "imgs", "--joints", "joints.csv", "--board", "9x6x0.03", "--out", "d.csv", cwd=work)
    assert_refused(run, work, before, inputs, "image_0002.png", "not an image OpenCV can read")
    run = pincal("import-images", "imgs", "--joints", "joints.csv", "--board", "8x6x0.03", "--out", "d.csv", cwd=work)
    assert_refused(run, work, before, inputs, "looks the same turned by half a turn")
