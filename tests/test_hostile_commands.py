"""Hostile input, round three: the newer commands and kinds held to the error contract (issue 22).

Each case runs ``pincal`` as a subprocess and is judged on the bytes of its
stderr (one ``error:`` line, nothing else but notes and warnings: no
traceback, no numpy warning), its exit status, the files present afterwards
and the inputs' hashes.
"""

from __future__ import annotations

import csv
import os
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hostile import UR10_URDF, assert_one_error_line, assert_refused, digests, listing, pincal
from pincal.campaigns.simulate import perturbed_truth, simulate_pose_campaign
from pincal.campaigns.simulate_recording import Timing, simulate_recording
from pincal.cli import main
from pincal.io.bag_writer import write_bag

STORAGES = {"ros1": "run.bag", "sqlite3": "run_sqlite3", "mcap": "run_mcap"}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    """A folder with a 30-row UR10 tracker campaign, its calibration report and a ball-bar campaign."""
    folder = tmp_path_factory.mktemp("campaign")
    assert main(["simulate", "ur10", "--n", "30", "--out", str(folder / "good.csv"), "--seed", "5", "--noise", "2e-5",
                 "--no-collision-check"]) == 0
    assert main(["calibrate", "ur10", "--data", str(folder / "good.csv"), "--out", str(folder / "cal.urdf"),
                 "--report", str(folder / "cal.json"), "--quiet"]) == 0
    assert main(["simulate", "ur10", "--n", "12", "--instrument", "ballbar", "--noise", "5e-6", "--seed", "2",
                 "--out", str(folder / "bar.csv"), "--no-collision-check"]) == 0
    return folder


@pytest.fixture()
def work(tmp_path, campaign) -> Path:
    for name in ("good.csv", "cal.json", "bar.csv"):
        (tmp_path / name).write_bytes((campaign / name).read_bytes())
    return tmp_path


def _edit_column(source: Path, target: Path, column: str, rows: dict[int, object]) -> Path:
    """A copy of a CSV with some cells of one column replaced (rows counted from the first data row, 0)."""
    table = list(csv.reader(source.read_text().splitlines()))
    index = table[0].index(column)
    for row, value in rows.items():
        cell = table[row + 1][index]
        table[row + 1][index] = repr(value(float(cell))) if callable(value) else str(value)
    target.write_text("\n".join(",".join(r) for r in table) + "\n")
    return target


# ----------------------------------------------------------------------------- 1. tracebacks become one error line


@pytest.fixture(scope="module")
def bags(tmp_path_factory, robots):
    """A small simulated pose campaign written as a bag of each storage kind."""
    robot = robots("ur10", "tool0")
    rng = np.random.default_rng(3)
    truth = perturbed_truth(robot, rng)
    recording = simulate_recording(truth, simulate_pose_campaign(truth, 6, 1e-4, 1e-3, rng),
                                   timing=Timing(still=1.0, move=1.0, joint_rate=50, measure_rate=25))
    folder = tmp_path_factory.mktemp("bags")
    for storage, name in STORAGES.items():
        write_bag(folder / name, recording, storage)
    return folder, recording


def _bag_file(bag: Path) -> Path:
    return bag if bag.is_file() else next(p for p in bag.iterdir() if p.name != "metadata.yaml")


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("damage", ["truncated", "garbled"])
def test_a_damaged_bag_of_every_storage_kind_is_one_error_line(bags, work, storage, damage):
    folder, _ = bags
    bag = work / STORAGES[storage]
    (shutil.copytree if (folder / STORAGES[storage]).is_dir() else shutil.copy)(folder / STORAGES[storage], bag)
    data = _bag_file(bag)
    content = bytearray(data.read_bytes())
    if damage == "truncated":
        content = content[: len(content) * 2 // 3]
    else:  # every length field and record from a third on is noise: lengths of gigabytes, broken records
        rng = np.random.default_rng(7)
        start = len(content) // 3
        content[start:] = rng.integers(0, 256, len(content) - start, dtype=np.uint8).tobytes()
    data.write_bytes(bytes(content))
    before, inputs = listing(work), digests([data])
    run = pincal("import-bag", bag, "--measure", "/tracker/pose", "--out", "rows.csv", cwd=work)
    assert_refused(run, work, before, inputs, bag.name)


def test_non_finite_samples_in_a_bag_are_left_out_and_said(bags, work):
    _, recording = bags
    measured = recording.measured[0]
    positions = measured.positions.copy()
    positions[5] = np.nan  # a lost target, published as NaN inside a still phase
    bag = work / "nan_mcap"
    write_bag(bag, replace(recording, measured=(replace(measured, positions=positions),)), "mcap")
    run = pincal("import-bag", bag, "--measure", "/tracker/pose", "--out", "rows.csv", cwd=work)
    assert run.code == 0, run.stderr.decode()
    assert "1 samples of /tracker/pose were not finite" in run.stdout
    assert np.isfinite(np.loadtxt(work / "rows.csv", delimiter=",", skiprows=1)).all()


def test_a_board_of_a_trillion_corners_is_refused_before_any_allocation(work):
    (work / "cam.yaml").write_text("fx: 500\nfy: 500\ncx: 320\ncy: 240\nwidth: 640\nheight: 480\n")
    before, inputs = listing(work), digests([work / "good.csv"])
    run = pincal("calibrate", "ur10", "--data", "good.csv:board=1000000x1000000x0.01,camera=cam.yaml", "--out",
                 "o.urdf", "--report", "r.json", cwd=work, memory_limit=4_000_000_000)
    assert_refused(run, work, before, inputs, "1000000 x 1000000 corners")


def test_a_deeply_nested_yaml_is_one_error_line(work):
    (work / "deep.yaml").write_text("kinematics: " + "[" * 100_000 + "]" * 100_000 + "\n")
    before, inputs = listing(work), digests([work / "deep.yaml"])
    run = pincal("import-ur", "ros_ur5", "--calibration", "deep.yaml", "--out", "u.urdf", cwd=work)
    assert_refused(run, work, before, inputs, "deep.yaml", "nesting deeper than")


def test_a_joint_named_like_a_measurement_column_is_refused_before_a_file_is_written(work):
    urdf = work / "ur10_x.urdf"
    urdf.write_text(UR10_URDF.read_text().replace('"elbow_joint"', '"x"'))
    before, inputs = listing(work), digests([urdf])
    run = pincal("simulate", urdf, "--tool", "tool0", "--n", "10", "--out", "s.csv", "--no-collision-check", cwd=work)
    assert_refused(run, work, before, inputs, "chain joint 'x' is named like the measurement column 'x'")


def test_a_prior_beyond_any_tolerance_is_refused(work):
    before, inputs = listing(work), digests([work / "good.csv"])
    for prior, flag in (("1e-300,1e-3,1e-3", "--prior length"), ("1e-3,10,1e-3", "--prior angle"),
                        ("1e-3,1e-3,1e300", "--prior")):
        run = pincal("calibrate", "ur10", "--data", "good.csv", "--out", "o.urdf", "--report", "r.json", "--prior",
                     prior, cwd=work)
        assert_refused(run, work, before, inputs, flag)


def test_a_pose_target_beyond_any_robot_names_its_cell_and_prints_no_numpy_warning(work):
    header = "shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint"
    (work / "t.csv").write_text(f"{header},x,y,z,qx,qy,qz,qw\n0,-1,1,-1,-1.5,0,1e300,0,0.5,0,0,0,1\n")
    before, inputs = listing(work), digests([work / "t.csv", work / "cal.json"])
    run = pincal("compensate", "cal.json", "--targets", "t.csv", "--out", "c.csv", cwd=work)
    assert_refused(run, work, before, inputs, "t.csv, line 2, column 'x'", "beyond any robot")


# ----------------------------------------------------------------------------- 2. inputs never overwritten


def test_an_output_over_a_file_inside_an_input_bag_folder_is_refused(bags, work):
    folder, _ = bags
    shutil.copytree(folder / "run_mcap", work / "run_mcap")
    before, inputs = listing(work), digests(sorted((work / "run_mcap").iterdir()))
    run = pincal("import-bag", "run_mcap", "--measure", "/tracker/pose", "--out", "run_mcap/metadata.yaml", cwd=work)
    assert_refused(run, work, before, inputs, "refusing to overwrite the input run_mcap")


def test_a_link_to_a_process_descriptor_is_refused_and_a_link_to_a_file_is_written_through(work):
    os.symlink("/proc/self/fd/1", work / "stdout_link")
    before, inputs = listing(work), digests([work / "good.csv"])
    run = pincal("calibrate", "ur10", "--data", "good.csv", "--out", "o.urdf", "--report", "stdout_link", cwd=work)
    assert_refused(run, work, before, inputs, "--report stdout_link", "/proc/self/fd/1")
    assert os.readlink(work / "stdout_link") == "/proc/self/fd/1"
    (work / "reports").mkdir()
    os.symlink("reports/latest.json", work / "report_link")
    run = pincal("calibrate", "ur10", "--data", "good.csv", "--out", "o.urdf", "--report", "report_link", "--quiet",
                 cwd=work)
    assert run.code == 0, run.stderr.decode()
    assert os.readlink(work / "report_link") == "reports/latest.json"
    assert (work / "reports" / "latest.json").read_text().startswith("{")


# ----------------------------------------------------------------------------- 3. no wrong result with exit 0


def test_validate_refuses_millimetres_and_degrees_and_converts_them_when_told(work):
    table = list(csv.reader((work / "good.csv").read_text().splitlines()))
    scaled = [table[0]] + [[repr(float(v) * 180 / np.pi) for v in row[:6]] + [repr(float(v) * 1e3) for v in row[6:]]
                           for row in table[1:]]
    (work / "v.csv").write_text("\n".join(",".join(r) for r in scaled) + "\n")
    before, inputs = listing(work), digests([work / "v.csv", work / "cal.json"])
    run = pincal("validate", "cal.json", "--data", "v.csv", "--report", "a.json", cwd=work)
    assert_refused(run, work, before, inputs, "v.csv", "look like millimetres", "--units mm")
    run = pincal("validate", "cal.json", "--data", "v.csv", "--units", "mm", "--angles", "deg", cwd=work)
    assert run.code == 0 and "calibrated" in run.stdout, run.stderr.decode()


def test_a_negative_payload_mass_in_the_column_is_refused_like_the_flag(work):
    table = list(csv.reader((work / "good.csv").read_text().splitlines()))
    rows = [table[0] + ["payload"]] + [r + ["2.0" if k != 7 else "-2.0"] for k, r in enumerate(table[1:])]
    (work / "p.csv").write_text("\n".join(",".join(r) for r in rows) + "\n")
    before, inputs = listing(work), digests([work / "p.csv"])
    run = pincal("calibrate", "ur10", "--data", "p.csv", "--payload", "column", "--model", "compliance", "--out",
                 "o.urdf", "--report", "r.json", cwd=work)
    assert_refused(run, work, before, inputs, "p.csv, line 9, column 'payload'", "negative mass")


# ----------------------------------------------------------------------------- 4. the message names the right thing


@pytest.mark.parametrize("edit, expected", [
    ({3: lambda v: -v}, ["bar_edited.csv, line 5, column 'distance'", "negative"]),
    ({5: lambda v: v * 1e3}, ["bar_edited.csv, line 7, column 'distance'", "looks like millimetres"]),
], ids=["negative-length", "one-length-in-mm"])
def test_a_length_that_is_no_length_names_its_cell(work, edit, expected):
    _edit_column(work / "bar.csv", work / "bar_edited.csv", "distance", edit)
    before, inputs = listing(work), digests([work / "bar_edited.csv"])
    run = pincal("calibrate", "ur10", "--data", "bar_edited.csv:noise=5e-6", "--out", "o.urdf", "--report", "r.json",
                 cwd=work)
    assert_refused(run, work, before, inputs, *expected)


def test_a_known_distance_in_millimetres_names_the_flag(work):
    before, inputs = listing(work), digests([work / "bar.csv"])
    run = pincal("calibrate", "ur10", "--data", "bar.csv", "--point-distance", "P1,P2,50", "--out", "o.urdf",
                 "--report", "r.json", cwd=work)
    assert_refused(run, work, before, inputs, "--point-distance P1,P2", "millimetres")
    assert main(["simulate", "panda", "--n", "10", "--instrument", "fixture", "--sessions", "2", "--seed", "3",
                 "--out", str(work / "fixture.csv"), "--no-collision-check"]) == 0
    before, inputs = listing(work), digests([work / "fixture.csv"])
    run = pincal("calibrate", "panda", "--data", "fixture.csv", "--point-distance", "A,B,50", "--out", "o.urdf",
                 "--report", "r.json", cwd=work)  # no other length to compare with: the flag alone
    assert_refused(run, work, before, inputs, "--point-distance A,B", "50 m looks like millimetres")


def test_gross_outliers_are_named_with_robust_suggested_not_blamed_on_the_robot(work):
    _edit_column(work / "good.csv", work / "out.csv", "x", {4: lambda v: v + 0.3, 11: lambda v: v - 0.3,
                                                            20: lambda v: v + 0.3})
    before, inputs = listing(work), digests([work / "out.csv"])
    run = pincal("calibrate", "ur10", "--data", "out.csv", "--out", "o.urdf", "--report", "r.json", cwd=work)
    line = assert_refused(run, work, before, inputs, "3 rows are far off the rest", "--robust")
    assert all(f"out.csv, line {n}" in line for n in (6, 13, 22)), line
    run = pincal("calibrate", "ur10", "--data", "out.csv", "--robust", "--out", "o.urdf", "--report", "r.json",
                 "--quiet", cwd=work)
    assert run.code == 0, run.stderr.decode()


def test_sockets_written_as_coordinates_say_how_to_write_a_fixture(work):
    assert main(["simulate", "panda", "--n", "20", "--instrument", "fixture", "--sessions", "3", "--noise", "2e-5",
                 "--seed", "3", "--out", str(work / "fixture.csv"), "--no-collision-check"]) == 0
    table = list(csv.reader((work / "fixture.csv").read_text().splitlines()))
    point = table[0].index("point")
    sockets = {"A": ("0.0", "0.0", "0.0"), "B": ("0.05", "0.0", "0.0")}  # the sockets in the fixture's frame
    rows = [table[0][:point] + ["x", "y", "z"] + table[0][point + 1:]]
    rows += [r[:point] + list(sockets[r[point]]) + r[point + 1:] for r in table[1:]]
    (work / "sockets.csv").write_text("\n".join(",".join(r) for r in rows) + "\n")
    before, inputs = listing(work), digests([work / "sockets.csv"])
    run = pincal("calibrate", "panda", "--data", "sockets.csv", "--out", "o.urdf", "--report", "r.json", cwd=work)
    assert_refused(run, work, before, inputs, "two places repeated", "'point' column naming the socket")


# ----------------------------------------------------------------------------- 6. no silent guess


def test_a_plumb_bob_camera_with_three_coefficients_is_refused(work):
    (work / "cam.yaml").write_text(
        "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, "
        "0, 1]}\ndistortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 3, data: [0.1, -0.2, 0.01]}\n")
    header = "shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint"
    (work / "img.csv").write_text(f"{header},u1,v1\n" + "".join(f"0.{k},-1,1,-1,-1.5,0,{300 + k},{200 + k}\n"
                                                                  for k in range(8)))
    before, inputs = listing(work), digests([work / "cam.yaml", work / "img.csv"])
    run = pincal("calibrate", "ur10", "--data", "img.csv:camera=cam.yaml,board=9x6x0.03,mount=wrist", "--out",
                 "o.urdf", "--report", "r.json", cwd=work)
    assert_refused(run, work, before, inputs, "cam.yaml", "3 numbers, the plumb_bob model has 5")


def test_no_numpy_warning_reaches_stderr_on_an_absurd_but_finite_campaign(work):
    _edit_column(work / "good.csv", work / "far.csv", "x", {k: 9.9e5 for k in range(30)})
    inputs = digests([work / "far.csv"])
    run = pincal("calibrate", "ur10", "--data", "far.csv", "--force", "--out", "o.urdf", "--report", "r.json",
                 cwd=work)
    assert b"RuntimeWarning" not in run.stderr and b"Traceback" not in run.stderr, run.stderr.decode()
    assert digests(inputs) == inputs
    if run.code != 0:
        assert_one_error_line(run.stderr)
