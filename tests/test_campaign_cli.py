"""The command line with every kind of data: several files and sessions, fixtures, ball bars, gauges,
several frames, both pose directions; the identifiability counts of the new kinds; and every error path."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.io.measurements_csv import read_measurements, write_measurements

DATA = Path("/work/shared/data")
UR10 = ("ur10", "--tool", "tool0")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def calibrate(capsys, tmp_path, *args) -> tuple[int, dict | None, str, str]:
    report = tmp_path / "r.json"
    report.unlink(missing_ok=True)
    (tmp_path / "c.urdf").unlink(missing_ok=True)
    code, out, err = run(capsys, "calibrate", *args, "--out", tmp_path / "c.urdf", "--report", report)
    return code, json.loads(report.read_text()) if report.exists() else None, out, err


def simulate(capsys, path, robot, *args) -> Path:
    code, _, err = run(capsys, "simulate", *robot, "--out", path, "--no-collision-check", *args)
    assert code == EXIT_OK, err
    return path


def assert_refused(capsys, tmp_path, fragments, *args):
    code, report, _, err = calibrate(capsys, tmp_path, *args)
    lines = [line for line in err.splitlines() if line.startswith("error:")]
    assert code == EXIT_USER_ERROR and len(lines) == 1 and "Traceback" not in err, err
    assert report is None and not (tmp_path / "c.urdf").exists()
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def test_two_files_two_sessions_with_their_own_noise(capsys, tmp_path):
    both = simulate(capsys, tmp_path / "both.csv", UR10, "--n", "30", "--sessions", "2", "--remounted", "--markers", "2",
                    "--noise", "2e-5", "--seed", "1")
    header, *rows = both.read_text().splitlines()
    a, b = tmp_path / "day1.csv", tmp_path / "day2.csv"
    for path, session in ((a, "s1"), (b, "s2")):  # one file per session, without the session column
        path.write_text("\n".join([header.rsplit(",", 1)[0]] + [r.rsplit(",", 1)[0] for r in rows
                                                                if r.endswith("," + session)]) + "\n")
    code, report, out, _ = calibrate(capsys, tmp_path, *UR10, "--data", f"{a}:noise=2e-5", "--data",
                                     f"{b}:noise=2e-5,session=second", "--remounted")
    assert code == EXIT_OK and [s["name"] for s in report["sessions"]] == ["day1", "second"]
    assert all(s["rms_after"] < 45e-6 for s in report["sessions"]) and 0.7 < report["noise_scale"] < 1.3
    names = [p["name"] for p in report["parameters"]]
    assert "session.second.base.rz" in names and "session.second.marker2.x" in names and "marker1.x" not in names
    assert "session day1" in out and report["inputs"]["data"] == [str(a), str(b)]
    code, shared, _, err = calibrate(capsys, tmp_path, *UR10, "--data", f"{a}:noise=2e-5", "--data",
                                     f"{b}:noise=2e-5")  # not re-mounted: one set of markers cannot fit both
    assert code == EXIT_USER_ERROR and shared is None and "refusing" in err
    code, shared, _, _ = calibrate(capsys, tmp_path, *UR10, "--data", f"{a}:noise=2e-5", "--data",
                                   f"{b}:noise=2e-5", "--force")
    assert shared["rms_after"] > 10 * report["rms_after"]


def test_session_column_three_placements(capsys, tmp_path):
    data = simulate(capsys, tmp_path / "s.csv", UR10, "--n", "25", "--sessions", "3", "--noise", "2e-5")
    assert read_measurements(data, _joints("ur10")).sessions[:1] == ("s1",)
    code, report, _, _ = calibrate(capsys, tmp_path, *UR10, "--data", data, "--noise", "2e-5")
    assert code == EXIT_OK and [s["rows"] for s in report["sessions"]] == [25, 25, 25]
    assert all(s["rms_after"] < 45e-6 < 1e-3 < s["rms_before"] for s in report["sessions"])
    assert "gauge" not in report  # a tracker sees each placement whole


def test_fixture_sessions_known_distance_and_gauge(capsys, tmp_path):
    data = simulate(capsys, tmp_path / "f.csv", ("panda",), "--instrument", "fixture", "--sessions", "3", "--n", "20",
                    "--noise", "2e-5", "--seed", "3")
    header = data.read_text().splitlines()[0]
    assert header.endswith(",point,session") and "x" not in header.split(",")
    code, report, out, _ = calibrate(capsys, tmp_path, "panda", "--data", data, "--noise", "2e-5",
                                     "--point-distance", "A,B,0.05")
    assert code == EXIT_OK and report["scale_identifiable"] is True
    assert {f"session.p1.base.{k}" for k in ("x", "y", "z", "rx", "ry", "rz")} <= set(report["gauge"])
    assert all(e["gauge"] == (e["name"] in report["gauge"]) for e in report["not_identifiable"])
    assert [p["name"] for p in report["points"]] == ["A", "B"]
    assert np.linalg.norm(np.subtract(*[p["position"] for p in report["points"]])) == pytest.approx(0.05, abs=1e-5)
    assert "not a failure" in out and not any("gauge" in w for w in report["warnings"])
    code, report, _, _ = calibrate(capsys, tmp_path, "panda", "--data", data, "--noise", "2e-5")
    assert code == EXIT_OK and report["scale_identifiable"] is False and "scale_note" in report


def test_ball_bar_gauge_and_two_frames_files(capsys, tmp_path):
    bar = simulate(capsys, tmp_path / "bar.csv", UR10, "--instrument", "ballbar", "--n", "12", "--noise", "5e-6")
    assert bar.read_text().splitlines()[0].endswith(",point,distance")
    code, report, _, _ = calibrate(capsys, tmp_path, *UR10, "--data", f"{bar}:noise=5e-6")
    assert code == EXIT_OK and report["scale_identifiable"] and report["rms_after"] < 20e-6
    pairs = simulate(capsys, tmp_path / "pairs.csv", UR10, "--instrument", "gauge", "--n", "50", "--noise", "5e-6")
    assert pairs.read_text().splitlines()[0].endswith(",pair,distance")
    code, report, _, _ = calibrate(capsys, tmp_path, *UR10, "--data", f"{pairs}:noise=5e-6")
    assert code == EXIT_OK and report["rows"] == 50 and report["rms_after"] < 20e-6
    cams = simulate(capsys, tmp_path / "cams.csv", UR10, "--instrument", "camera", "--frames", "2", "--n", "40",
                    "--noise", "2e-5", "--rotation-noise", "2e-4")
    code, report, _, _ = calibrate(capsys, tmp_path, *UR10, "--data", f"{cams}:noise=2e-5", "--lever", "0.1")
    assert code == EXIT_OK and len(report["tool_placement"]) == 2 and np.shape(report["tool_placement"][1]) == (4, 4)


def test_fr3_read_in_the_other_pose_direction_gives_the_same_geometry(capsys, tmp_path):
    """The FR3 camera set (camera in board frame) inverted (board in camera frame) and read with the flag."""
    joints = _joints("panda")
    table = read_measurements(DATA / "fr3.csv", joints)
    positions, quaternions = [], []
    for x, q in zip(table.points[:, 0], table.orientations[:, 0]):
        inverse = pin.SE3(pin.Quaternion(q[3], *q[:3]).normalized().toRotationMatrix(), x).inverse()
        c = np.array(pin.Quaternion(inverse.rotation).coeffs())
        positions.append(inverse.translation)
        quaternions.append(c if c[3] >= 0 else -c)
    inverted = tmp_path / "fr3_board_in_camera.csv"
    write_measurements(inverted, joints, table.joint_positions, np.array(positions)[:, None],
                       np.array(quaternions)[:, None])
    results = []
    for data, flags in ((DATA / "fr3.csv", ()), (inverted, ("--pose-direction", "instrument-in-frame"))):
        code, report, _, _ = calibrate(capsys, tmp_path, "panda", "--tool", "panda_link8", "--data", data,
                                       "--noise", "1e-3", *flags)
        assert code == EXIT_OK
        results.append(report)
    values = [np.array([p["value"] for p in r["parameters"]]) for r in results]
    assert np.abs(values[0] - values[1]).max() < 1e-9
    assert results[0]["rms_after"] == pytest.approx(results[1]["rms_after"], rel=1e-9)
    code, report, _, err = calibrate(capsys, tmp_path, "panda", "--tool", "panda_link8", "--data", inverted,
                                     "--noise", "1e-3")  # read the wrong way round: refused
    assert code == EXIT_USER_ERROR and report is None and "refusing" in err


@pytest.mark.parametrize("robot, measure, extra, total, joints, gauge, scale", [
    ("panda", "fixture", (), 56, 22, 11, True),
    ("panda", "fixture", ("--unknown-distance",), 56, 21, 10, False),
    ("ur10", "ballbar", (), 30, 18, 6, True),
    ("ur10", "gauge", (), 19, 16, 6, True),
    ("tiago", "fixture", ("--unknown-distance",), 58, 24, 11, True),  # the torso's travel fixes the scale
])
def test_identify_counts_of_the_new_kinds(capsys, robot, measure, extra, total, joints, gauge, scale):
    code, out, _ = run(capsys, "identify", robot, "--measure", measure, "--rows", "24", *extra)
    assert code == EXIT_OK
    answer = json.loads(out)
    assert (answer["identifiable_parameters"], answer["identifiable_joint_parameters"], len(answer["gauge"]),
            answer["scale_identifiable"]) == (total, joints, gauge, scale)


def test_identify_sessions_and_frames(capsys):
    code, out, _ = run(capsys, "identify", "panda", "--sessions", "3", "--remounted", "--markers", "2", "--rows", "20")
    answer = json.loads(out)
    assert code == EXIT_OK and answer["identifiable_parameters"] == 58 and not answer["gauge"]  # 22 + 3 x (6 + 6)
    code, out, _ = run(capsys, "identify", "panda", "--measure", "pose", "--frames", "2", "--rows", "20")
    assert json.loads(out)["identifiable_parameters"] == 40  # 22 + 6 + 2 x 6


def test_plan_seats_the_ball_in_the_sockets(capsys, tmp_path):
    from pincal.model.robot import load_robot

    out = tmp_path / "plan.csv"
    code, stdout, _ = run(capsys, "plan", "panda", "--n", "12", "--socket", "A,0.45,0.1,0.3", "--socket",
                          "B,0.45,0.15,0.3", "--tool-point", "0,0,0.1", "--candidates", "60", "--out", out,
                          "--no-collision-check")
    assert code == EXIT_OK and "chose 12 of 60" in stdout
    robot = load_robot("panda")
    table = read_measurements(out, robot.joint_names)
    assert table.n_markers == 0 and set(table.fixed_points) == {"A", "B"}
    model, data = robot.chain_model, robot.chain_model.createData()
    for q, name in zip(table.joint_positions, table.fixed_points):
        pin.framesForwardKinematics(model, data, robot.configuration(q[None])[0])
        place = data.oMf[robot.tool_frame_id].act(np.array([0.0, 0.0, 0.1]))
        assert np.linalg.norm(place - ({"A": [0.45, 0.1, 0.3], "B": [0.45, 0.15, 0.3]}[name])) < 1e-9


def _joints(robot: str) -> tuple[str, ...]:
    from pincal.model.robot import load_robot

    return load_robot(robot).joint_names


def _fixture_file(tmp_path, rows: list[tuple[str, str]], name="fix.csv", extra_header="") -> Path:
    """A panda fixture file: random readings, a point name and a session per row."""
    joints = _joints("panda")
    rng = np.random.default_rng(0)
    lines = [",".join(joints) + ",point,session" + extra_header]
    for point, session in rows:
        lines.append(",".join(str(v) for v in rng.uniform(-1, 1, len(joints))) + f",{point},{session}")
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_errors_point_named_once(capsys, tmp_path):
    rows = [("A", "s1")] * 10 + [("B", "s1")] * 10 + [("C", "s1")]
    assert_refused(capsys, tmp_path, ["fix.csv, line 22", "'point'", "point 'C'", "this row only"], "panda", "--data",
                   _fixture_file(tmp_path, rows))


def test_errors_session_with_too_few_rows(capsys, tmp_path):
    rows = [("A", "s1")] * 10 + [("B", "s1")] * 10 + [("A", "s2"), ("B", "s2")]
    assert_refused(capsys, tmp_path, ["fix.csv", "session 's2'", "2 rows"], "panda", "--data",
                   _fixture_file(tmp_path, rows))


def test_errors_mixed_units_across_files_and_flags(capsys, tmp_path):
    joints = _joints("ur10")
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, (20, 6))
    metres, millimetres = tmp_path / "m.csv", tmp_path / "mm.csv"
    write_measurements(metres, joints, q, rng.uniform(0.5, 2, (20, 1, 3)))
    write_measurements(millimetres, joints, q, rng.uniform(500, 2000, (20, 1, 3)))
    assert_refused(capsys, tmp_path, ["mm.csv", "millimetres", "--units mm"], *UR10,
                   "--data", metres, "--data", millimetres)
    distances = tmp_path / "bar_mm.csv"  # a ball bar's lengths in millimetres beside coordinates in metres
    distances.write_text(",".join(joints) + ",point,distance\n"
                         + "".join(",".join(map(str, row)) + f",P,{300 + i}\n" for i, row in enumerate(q[:6])))
    assert_refused(capsys, tmp_path, ["bar_mm.csv", "'distance'", "millimetres"], *UR10, "--data", metres,
                   "--data", distances)
    rows = [("A", "s1")] * 10 + [("B", "s1")] * 10
    tracker = tmp_path / "tracker.csv"
    write_measurements(tracker, _joints("panda"), rng.uniform(-1, 1, (20, 7)), rng.uniform(0.5, 2, (20, 1, 3)))
    assert_refused(capsys, tmp_path, ["mixed units", "--point-distance A,B", "millimetres", "tracker.csv"], "panda",
                   "--data", _fixture_file(tmp_path, rows), "--data", tracker, "--point-distance", "A,B,50")


def test_errors_mixed_units_degrees(capsys, tmp_path):
    joints = _joints("ur10")
    rng = np.random.default_rng(1)
    radians, degrees = tmp_path / "rad.csv", tmp_path / "deg.csv"
    write_measurements(radians, joints, rng.uniform(-3, 3, (20, 6)), rng.uniform(0.5, 2, (20, 1, 3)))
    write_measurements(degrees, joints, rng.uniform(-170, 170, (20, 6)), rng.uniform(0.5, 2, (20, 1, 3)))
    assert_refused(capsys, tmp_path, ["deg.csv", "degrees", "--angles deg"], *UR10, "--data", radians, "--data", degrees)
    converted = f"{degrees}:angles=deg,session=second"  # converted, that file is read: the others as they are
    code, _, _, err = calibrate(capsys, tmp_path, *UR10, "--data", radians, "--data", converted)
    assert "degrees" not in err


@pytest.mark.parametrize("arguments, fragments", [
    (("--data", "{fix}:nosie=1"), ["--data", "unknown option 'nosie=1'"]),
    (("--data", "{fix}:noise=-1"), ["--data", "noise must be a positive number"]),
    (("--data", "{fix}:pose-direction=sideways"), ["pose-direction must be"]),
    (("--data", "{fix}", "--point-distance", "A,B"), ["--point-distance takes A,B,D"]),
    (("--data", "{fix}", "--point-distance", "A,A,0.05"), ["two different points"]),
    (("--data", "{fix}", "--point-distance", "A,Z,0.05"), ["'Z'", "no row visits"]),
    (("--data", "{fix}", "--data", "{other}/fix.csv"), ["would both be session 'fix'"]),
])
def test_errors_in_options(capsys, tmp_path, arguments, fragments):
    fix = _fixture_file(tmp_path, [("A", "s1")] * 10 + [("B", "s1")] * 10)
    (tmp_path / "other").mkdir()
    _fixture_file(tmp_path / "other", [("A", "s1")] * 10 + [("B", "s1")] * 10)
    filled = [a.format(fix=fix, other=tmp_path / "other") for a in arguments]
    assert_refused(capsys, tmp_path, fragments, "panda", *filled)


def test_errors_in_rows(capsys, tmp_path):
    joints = _joints("panda")
    header = ",".join(joints)
    q = ",".join(["0.1"] * len(joints))
    cases = [
        (f"{header},x,y,z,point\n{q},1,2,3,A\n", ["line 2", "none of the row kinds", "coordinates", "point"]),
        (f"{header},pair,distance\n{q},d1,0.3\n{q},d1,\n{q},d1,0.3\n", ["pair 'd1'", "3 row(s)", "lines 2, 3, 4"]),
        (f"{header},pair,distance\n{q},d1,0.3\n{q},d1,0.4\n", ["line 3", "'distance'", "pair 'd1'"]),
        (f"{header},pair,distance\n{q},d1,\n{q},d1,\n", ["line 2", "no distance"]),
        (f"{header},point,session\n{q},A,\n", ["line 2", "'session'", "empty cell"]),
        (f"{header},point,distance\n" + f"{q},P,0.3\n" * 3, ["pivot 'P'", "3 ball-bar rows"]),
        (f"{header},x,y,z,qx,qy,qz,qw\n{q},1,2,3,,,,\n", ["line 2", "none of the row kinds"]),
    ]
    for k, (text, fragments) in enumerate(cases):
        path = tmp_path / f"rows{k}.csv"
        path.write_text(text)
        assert_refused(capsys, tmp_path, fragments, "panda", "--data", path)
