"""The command line: the contract of docs/interface.md, end to end, and its error paths."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import DATA, SHARED_DATA
from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    """A simulated UR10 campaign (60 rows) and its true URDF."""
    directory = tmp_path_factory.mktemp("campaign")
    code = main(["simulate", "ur10", "--tool", "tool0", "--n", "60", "--out", str(directory / "data.csv"),
                 "--truth", str(directory / "true.urdf"), "--seed", "4"])
    assert code == EXIT_OK
    return directory


def test_calibrate_writes_urdf_and_report(campaign, tmp_path, capsys):
    out, report = tmp_path / "cal.urdf", tmp_path / "report.json"
    code, stdout, _ = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0",
                          "--out", str(out), "--report", str(report), "--noise", "2e-5")
    assert code == EXIT_OK
    assert "position error [mm]" in stdout and "calibrated, fitted rows" in stdout
    data = json.loads(report.read_text())
    for key in ("base_placement", "tool_points", "rms_before", "rms_after", "identifiable_parameters", "parameters"):
        assert key in data
    assert data["identifiable_parameters"] == 27
    assert np.array(data["base_placement"]).shape == (4, 4)
    assert len(data["tool_points"]) == 1
    assert data["rms_after"] < 40e-6 < 1e-3 < data["rms_before"]
    assert all({"name", "value", "std", "unit"} <= set(p) for p in data["parameters"])
    _check_prediction(campaign, out, data)


def _check_prediction(campaign: Path, urdf: Path, report: dict) -> None:
    """base_placement * FK_calibrated(q) * tool_point predicts the measurements (the contract)."""
    import pinocchio as pin

    from pincal.io.measurements_csv import read_measurements
    from pincal.model.robot import load_robot

    robot = load_robot(str(urdf), "tool0")
    table = read_measurements(campaign / "data.csv", robot.joint_names)
    model, data = robot.chain_model, robot.chain_model.createData()
    base = np.array(report["base_placement"])
    point = np.append(report["tool_points"][0], 1.0)
    predicted = []
    for q in robot.configuration(table.joint_positions):
        pin.framesForwardKinematics(model, data, q)
        predicted.append((base @ data.oMf[robot.tool_frame_id].homogeneous @ point)[:3])
    errors = np.linalg.norm(np.array(predicted) - table.points[:, 0], axis=1)
    assert np.sqrt(np.mean(errors**2)) == pytest.approx(report["rms_after"], rel=1e-6)


@pytest.mark.parametrize(
    "robot, tool, measure, expected",
    [("ur10", "tool0", "position", 27), ("ur10", "tool0", "pose", 30), ("panda", "panda_link8", "pose", 34),
     ("tiago", "arm_tool_link", "position", 33)],
)
def test_identify_counts(capsys, robot, tool, measure, expected):
    code, out, _ = run(capsys, "identify", robot, "--tool", tool, "--measure", measure)
    assert code == EXIT_OK
    data = json.loads(out)
    assert data["identifiable_parameters"] == expected == len(data["identifiable"])
    assert all(u["merges_with"] for u in data["not_identifiable"])


def test_identify_markers(capsys):
    code, out, _ = run(capsys, "identify", "ur10", "--tool", "tool0", "--markers", "3")
    assert code == EXIT_OK and json.loads(out)["identifiable_parameters"] == 33


def test_demo(tmp_path, capsys):
    code, out, _ = run(capsys, "demo", "--out-dir", str(tmp_path))
    assert code == EXIT_OK
    assert "on 200 new configs" in out
    for name in ("ur10_calibrated.urdf", "report.json", "measurements.csv", "ur10_true.urdf", "errors.png"):
        assert (tmp_path / name).stat().st_size > 0


def _write_csv(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


JOINTS = "shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint"


@pytest.mark.parametrize(
    "case, make_args, message",
    [
        ("missing data", lambda d, c: ["ur10", "--data", str(d / "none.csv")], "none.csv"),
        ("unknown robot", lambda d, c: ["no_such_robot", "--data", str(c)], "unknown robot 'no_such_robot'"),
        ("missing urdf", lambda d, c: [str(d / "robot.urdf"), "--data", str(c)], "robot.urdf"),
        ("malformed urdf", lambda d, c: [str(_write_csv(d / "bad.urdf", "<robot><link")), "--data", str(c)],
         "bad.urdf"),
        ("missing joint", lambda d, c: ["ur10", "--data", str(_write_csv(d / "m.csv", "x,y,z\n1,2,3\n"))],
         "shoulder_pan_joint"),
        ("text cell", lambda d, c: ["ur10", "--data", str(_write_csv(
            d / "t.csv", f"{JOINTS},x,y,z\n0,0,0,0,0,0,1,abc,3\n"))], "line 2"),
        ("nan cell", lambda d, c: ["ur10", "--data", str(_write_csv(
            d / "n.csv", f"{JOINTS},x,y,z\n0,0,0,0,0,0,1,nan,3\n"))], "line 2"),
        ("too few rows", lambda d, c: ["ur10", "--data", str(_write_csv(
            d / "few.csv", "\n".join(c.read_text().splitlines()[:9]) + "\n"))], "too few measurements"),
        ("identical rows", lambda d, c: ["ur10", "--data", str(_write_csv(
            d / "same.csv", c.read_text().splitlines()[0] + "\n" + (c.read_text().splitlines()[1] + "\n") * 40))],
         "line"),
    ],
)
def test_calibrate_errors(campaign, tmp_path, capsys, case, make_args, message):
    data = campaign / "data.csv"
    before = data.read_bytes()
    out, report = tmp_path / "out" / "cal.urdf", tmp_path / "out" / "r.json"
    out.parent.mkdir()
    args = ["calibrate", *make_args(tmp_path, data), "--tool", "tool0", "--out", str(out), "--report", str(report)]
    code, _, err = run(capsys, *args)
    assert code == EXIT_USER_ERROR, case
    lines = err.strip().splitlines()
    assert lines[-1].startswith("error: ") and message in lines[-1], (case, err)
    assert "Traceback" not in err
    assert list(out.parent.iterdir()) == []
    assert data.read_bytes() == before


def test_unknown_frame(campaign, tmp_path, capsys):
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "no_frame",
                       "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"))
    assert code == EXIT_USER_ERROR and "no_frame" in err and not list(tmp_path.iterdir())
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool_0",
                       "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"))
    assert err == "error: ur10_robot.urdf: no frame or link named 'tool_0' (nearest: tool0)\n"
    code, _, err = run(capsys, "identify", "ur10", "--tool", "xyzzy")
    assert code == EXIT_USER_ERROR and "(links at the ends of the tree: base, ee_link, tool0)" in err


@pytest.mark.parametrize("which", ["out", "report"])
def test_refuses_to_overwrite_inputs(campaign, tmp_path, capsys, which):
    data = campaign / "data.csv"
    before = data.read_bytes()
    paths = {"out": str(tmp_path / "a.urdf"), "report": str(tmp_path / "r.json")}
    paths[which] = str(data)
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(data), "--tool", "tool0",
                       "--out", paths["out"], "--report", paths["report"])
    assert code == EXIT_USER_ERROR and "overwrite" in err
    assert data.read_bytes() == before and not list(tmp_path.iterdir())


def test_unwritable_output(campaign, tmp_path, capsys):
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0",
                       "--out", str(tmp_path / "nowhere" / "a.urdf"), "--report", str(tmp_path / "r.json"))
    assert code == EXIT_USER_ERROR and "nowhere" in err and not list(tmp_path.iterdir())


def test_console_script_help_and_version():
    result = subprocess.run([sys.executable, "-m", "pincal", "--version"], capture_output=True, text=True)
    assert result.returncode == 0 and result.stdout.startswith("pincal ")
    result = subprocess.run([sys.executable, "-m", "pincal", "calibrate", "--help"], capture_output=True, text=True)
    assert result.returncode == 0 and "--data" in result.stdout and "examples:" in result.stdout


def test_offsets_separate_and_parameter_files(campaign, tmp_path, capsys):
    """--offsets separate: the URDF keeps its joint zeros; readings + offsets reproduce the folded URDF."""
    import pinocchio as pin
    import yaml

    from pincal.model.robot import load_robot

    data = str(campaign / "data.csv")
    common = ["calibrate", "ur10", "--data", data, "--tool", "tool0"]
    assert run(capsys, *common, "--out", str(tmp_path / "f.urdf"), "--report", str(tmp_path / "f.json"))[0] == 0
    code, _, err = run(capsys, *common, "--out", str(tmp_path / "s.urdf"), "--report", str(tmp_path / "s.json"),
                       "--offsets", "separate", "--offsets-file", str(tmp_path / "off.yaml"),
                       "--parameters", str(tmp_path / "par.json"))
    assert code == 0, err
    offsets = yaml.safe_load((tmp_path / "off.yaml").read_text())["joint_offsets"]
    parameters = json.loads((tmp_path / "par.json").read_text())
    assert parameters["identifiability"]["identifiable_parameters"] == 27
    assert set(parameters["encoder_offsets"]["joints"]) == set(offsets)
    assert any(abs(v) > 1e-4 for v in offsets.values())
    folded, separate = load_robot(str(tmp_path / "f.urdf"), "tool0"), load_robot(str(tmp_path / "s.urdf"), "tool0")
    readings = folded.random_joint_positions(50, np.random.default_rng(0))
    corrected = readings + np.array([offsets[name] for name in separate.joint_names])
    for q_raw, q_model in zip(folded.configuration(readings), separate.configuration(corrected)):
        a, b = folded.chain_model.createData(), separate.chain_model.createData()
        pin.framesForwardKinematics(folded.chain_model, a, q_raw)
        pin.framesForwardKinematics(separate.chain_model, b, q_model)
        assert np.allclose(a.oMf[folded.tool_frame_id].homogeneous, b.oMf[separate.tool_frame_id].homogeneous, atol=1e-9)


def test_unidentifiable_std_is_null_in_every_file(campaign, tmp_path, capsys):
    """A parameter the data cannot see has no std (null), not 0.0 (which reads as perfectly known)."""
    import yaml

    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0",
                       "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"),
                       "--parameters", str(tmp_path / "p.yaml"))
    assert code == 0, err
    report = json.loads((tmp_path / "r.json").read_text())
    document = yaml.safe_load((tmp_path / "p.yaml").read_text())
    for rows in (report["parameters"], document["parameters"]):
        fixed = [p for p in rows if not p["identifiable"]]
        assert fixed and all(p["std"] is None for p in fixed)
        assert all(p["std"] > 0 for p in rows if p["identifiable"])
    offsets = document["encoder_offsets"]["joints"]
    assert offsets["shoulder_pan_joint"]["std"] is None  # merges with base.rz
    assert offsets["elbow_joint"]["std"] > 0


@pytest.mark.parametrize("extra, message", [
    (["--offsets", "separate"], "needs --offsets-file"),
    (["--parameters", "p.txt"], "unknown format"),
    (["--prior", "1,2"], "--prior takes"),
])
def test_option_errors_leave_no_output(campaign, tmp_path, capsys, extra, message):
    extra = [str(tmp_path / e) if e.endswith(".txt") else e for e in extra]
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0",
                       "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"), *extra)
    assert code == EXIT_USER_ERROR and message in err and not list(tmp_path.iterdir())


def test_robust_names_file_lines(campaign, tmp_path, capsys):
    lines = (campaign / "data.csv").read_text().splitlines()
    header = lines[0].split(",")
    for i in (5, 17, 40):
        cells = lines[i].split(",")
        cells[header.index("x")] = repr(float(cells[header.index("x")]) + 0.005)
        lines[i] = ",".join(cells)
    data = tmp_path / "dirty.csv"
    data.write_text("\n".join(lines) + "\n")
    code, out, _ = run(capsys, "calibrate", "ur10", "--data", str(data), "--tool", "tool0", "--noise", "2e-5",
                       "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"), "--robust")
    assert code == EXIT_OK
    report = json.loads((tmp_path / "r.json").read_text())
    assert [o["line"] for o in report["outliers"]] == [6, 18, 41]
    assert "file lines 6, 18, 41" in out
    assert report["rms_after_inliers"] < 50e-6


UR_DATA = SHARED_DATA / "ur_calibrations"  # real calibrations state no licence: not shipped, used where present


def test_calibrate_ur_yaml_rebuilds_the_calibrated_urdf(tmp_path, capsys):
    """The YAML, read as ur_description reads it (URDF rpy), gives the calibrated URDF's kinematics to 1 um."""
    import pinocchio as pin

    from pincal.io.urdf_export import write_corrected_urdf
    from pincal.model.robot import load_robot
    from pincal.ur.files import read_ur_yaml
    from pincal.ur.model import JOINTS

    data = tmp_path / "ur5.csv"
    assert main(["simulate", "ros_ur5", "--n", "60", "--out", str(data), "--seed", "3"]) == 0
    code, _, err = run(capsys, "calibrate", "ros_ur5", "--data", str(data), "--noise", "2e-5",
                       "--out", str(tmp_path / "cal.urdf"), "--report", str(tmp_path / "r.json"),
                       "--ur-yaml", str(tmp_path / "cal.yaml"))
    assert code == 0, err
    kinematics = read_ur_yaml(tmp_path / "cal.yaml", convention="urdf")
    rebuilt = tmp_path / "rebuilt.urdf"
    nominal = load_robot("ros_ur5")
    write_corrected_urdf(nominal.urdf_path, rebuilt, {JOINTS[s]: kinematics.segments[s] for s in JOINTS})
    calibrated, from_yaml = load_robot(str(tmp_path / "cal.urdf"), "tool0"), load_robot(str(rebuilt), "tool0")
    readings = calibrated.random_joint_positions(200, np.random.default_rng(1))
    worst = 0.0
    for q in calibrated.configuration(readings):
        a, b = calibrated.chain_model.createData(), from_yaml.chain_model.createData()
        pin.framesForwardKinematics(calibrated.chain_model, a, q)
        pin.framesForwardKinematics(from_yaml.chain_model, b, q)
        worst = max(worst, np.linalg.norm(a.oMf[calibrated.tool_frame_id].translation - b.oMf[from_yaml.tool_frame_id].translation))
    assert worst < 1e-6
    assert load_robot("ros_ur5").urdf_path.read_bytes() == nominal.urdf_path.read_bytes()


def test_ur_yaml_needs_the_ur_layout(campaign, tmp_path, capsys):
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0",
                       "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"),
                       "--ur-yaml", str(tmp_path / "k.yaml"))
    assert code == EXIT_USER_ERROR and "axis 0 0 1" in err and not list(tmp_path.iterdir())
    assert "ur10 (example-robot-data) is laid out differently: use ros_ur10" in err


@pytest.mark.skipif(not UR_DATA.is_dir(), reason="shared UR calibrations not found")
@pytest.mark.parametrize("robot, calibration, expected", [
    ("ros_ur5", "tungkw_ur5.yaml", None),
    ("ros_ur5e", "pearl_ur5e.yaml", "785 mm"),
    ("ros_ur5", "yongyu_ur10e.yaml", "not a ur5 calibration"),
])
def test_import_ur_command(tmp_path, capsys, robot, calibration, expected):
    source = UR_DATA / calibration
    before = source.read_bytes()
    code, out, err = run(capsys, "import-ur", robot, "--calibration", str(source), "--out", str(tmp_path / "o.urdf"))
    if expected is None:
        assert code == EXIT_OK and "6 joint origins" in out and (tmp_path / "o.urdf").exists()
    else:
        assert code == EXIT_USER_ERROR and err.startswith("error: ") and expected in err
        assert not list(tmp_path.iterdir())
    assert source.read_bytes() == before


def test_holdout_cv_and_known_noise(campaign, tmp_path, capsys):
    common = ["calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0", "--noise", "2e-5",
              "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json")]
    code, out, _ = run(capsys, *common, "--holdout", "0.25", "--noise-known")
    assert code == EXIT_OK and "calibrated, 15 held out" in out
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["validation"]["held_out_rows"] == 15
    assert report["validation"]["rms_calibrated"] < 0.1 * report["validation"]["rms_nominal"]
    assert all(len(s["costs"]) == s["iterations"] + 1 or s["message"].startswith(("no step", "the linear model"))
               for s in report["stages"])
    code, _, err = run(capsys, *common, "--holdout", "0.25", "--cv", "3")
    assert code == EXIT_USER_ERROR and "not both" in err


def test_html_report_and_figures(campaign, tmp_path, capsys):
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0",
                       "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"),
                       "--html", str(tmp_path / "r.html"), "--figures", str(tmp_path / "figs"), "--cv", "3")
    assert code == EXIT_OK, err
    page = (tmp_path / "r.html").read_text()
    assert page.count("data:image/png;base64,") >= 6 and "https://" not in page
    assert len(list((tmp_path / "figs").glob("*.png"))) >= 6


def test_summary_quiet_verbose_and_warnings(tmp_path, capsys):
    data = DATA / "talos.csv"
    common = ["calibrate", "talos", "--data", str(data), "--tool", "gripper_left_base_link",
              "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json")]
    code, out, err = run(capsys, *common, "--verbose", "--cv", "3")
    assert code == EXIT_OK
    assert "fold 3 of 3 done" in err and "stage 'full geometry'" in out and "not identifiable:" in out
    assert "warning: badly conditioned problem" in out
    assert json.loads((tmp_path / "r.json").read_text())["warnings"]
    code, out, _ = run(capsys, *common, "--quiet")
    assert code == EXIT_OK and out == ""
    code, out, err = run(capsys, *common, "--max-iterations", "1")
    assert code == 1 and "did not converge" in err and "NOT converged" in out
    assert run(capsys, *common, "--max-iterations", "1", "--allow-unconverged")[0] == EXIT_OK


def test_rows_outside_limits_warned(tmp_path, capsys):
    assert main(["simulate", "panda", "--n", "40", "--out", str(tmp_path / "p.csv"), "--no-collision-check"]) == 0
    lines = (tmp_path / "p.csv").read_text().splitlines()
    cells = lines[3].split(",")
    cells[1] = "3.0"  # panda_joint2 is limited to +-1.76 rad
    lines[3] = ",".join(cells)
    (tmp_path / "p.csv").write_text("\n".join(lines) + "\n")
    _, _, err = run(capsys, "calibrate", "panda", "--data", str(tmp_path / "p.csv"), "--out", str(tmp_path / "a.urdf"),
                    "--report", str(tmp_path / "r.json"), "--quiet", "--allow-unconverged")
    assert "column 'panda_joint2': 1 rows outside the joint limits" in err and "(lines 4)" in err


def test_noise_above_stated_warned(campaign, tmp_path, capsys):
    code, out, _ = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0",
                       "--noise", "1e-6", "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"))
    assert code == EXIT_OK and "warning: residuals are" in out and "x the stated noise (1e-06 m)" in out
    code, out, _ = run(capsys, "calibrate", "ur10", "--data", str(campaign / "data.csv"), "--tool", "tool0",
                       "--noise", "2e-5", "--out", str(tmp_path / "a.urdf"), "--report", str(tmp_path / "r.json"))
    assert code == EXIT_OK and "warning" not in out
