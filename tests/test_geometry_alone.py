"""What a user loads alone (URDF, DH table, UR kinematics) is the best geometry alone; the whole model stays exact.

Judged as a user would: the exported file is read back (the URDF by
Pinocchio, the UR file through ur_description's reading of it, the DH
table by its own formula), the instrument and the markers are fitted to the
training rows on it, and rows it has not seen are predicted. The reference
is the URDF of ``--model geometric``. The whole model (its own geometry and
the joint errors, from the report's ``model`` section and from the
joint-correction file alone) must keep its gain.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import yaml

import pincal
from conftest import DATA, SHARED_DATA
from pincal.campaigns.simulate import Perturbation, perturbed_truth
from pincal.cli import EXIT_OK, main
from pincal.fit.geometry_alone import held_out_alone, urdf_alone
from pincal.fit.model_selection import candidates, refit_chosen, select_model
from pincal.fit.registration import register_base_and_tool
from pincal.io.measurements_csv import write_measurements
from pincal.io.urdf_export import write_corrected_urdf
from pincal.measurements import PositionMeasurements
from pincal.measurements.from_table import model_from_table
from pincal.model.joint_correction import correction_from_document
from pincal.model.robot import load_robot
from pincal.use.calibrated import CalibratedRobot, frame_poses
from pincal.use.calibration_file import read_calibration
from pincal.use.dh import dh_table

NOISE = 20e-6
#: The URDF alone may predict at most this much worse than the geometric fit's URDF.
WITHIN = 0.02


def placed_error(train_poses, test_poses, train, test) -> float:
    """Held-out RMS [m] of a geometry given by its tool poses: base and markers fitted on the training rows."""
    base, points = register_base_and_tool(train_poses[:, :3, :3], train_poses[:, :3, 3], train.points)
    predicted = np.einsum("rij,kj->rki", test_poses[:, :3, :3], points) + test_poses[:, None, :3, 3]
    predicted = predicted @ base.rotation.T + base.translation
    return float(np.sqrt(np.mean(np.sum((predicted - test.points) ** 2, axis=2))))


def urdf_poses(path, tool: str = "tool0"):
    robot = load_robot(str(path), tool)
    return lambda q: frame_poses(robot, robot.chain_model, q)


def campaign(robot, truth, rng, n: int, margin: float = 0.05) -> PositionMeasurements:
    q = robot.random_joint_positions(n, rng, margin)
    return PositionMeasurements(q, truth.measure(q, NOISE, rng), NOISE)


def test_urdf_dh_and_ur_yaml_alone_are_the_geometric_fit_on_a_harmonic_ur(tmp_path, capsys):
    robot = load_robot("ros_ur5")
    rng = np.random.default_rng(4)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=1e-3), n_markers=2)
    train, test = campaign(robot, truth, rng, 80), campaign(robot, truth, rng, 200)
    write_measurements(tmp_path / "train.csv", robot.joint_names, train.joint_positions, train.points)
    files = {k: tmp_path / v for k, v in (("out", "cal.urdf"), ("report", "r.json"), ("ur-yaml", "k.yaml"),
                                          ("joint-corrections", "jc.yaml"))}
    args = ["calibrate", "ros_ur5", "--data", str(tmp_path / "train.csv"), "--quiet"]
    assert main(args + [a for k, v in files.items() for a in (f"--{k}", str(v))]) == EXIT_OK
    assert main(args + ["--model", "geometric", "--out", str(tmp_path / "g.urdf"), "--report",
                        str(tmp_path / "g.json")]) == EXIT_OK
    assert main(["dh", str(files["report"]), "--out", str(tmp_path / "dh.yaml"), "--quiet"]) == EXIT_OK
    assert main(args + ["--offsets", "separate", "--offsets-file", str(tmp_path / "offsets.yaml"), "--out",
                        str(tmp_path / "separate.urdf"), "--report", str(tmp_path / "s.json")]) == EXIT_OK
    report = json.loads(files["report"].read_text())
    assert report["joint_error_model"] == ["harmonic"]
    q, qt = train.joint_positions, test.joint_positions
    reference = placed_error(urdf_poses(tmp_path / "g.urdf")(q), urdf_poses(tmp_path / "g.urdf")(qt), train, test)
    # The UR file as ur_description reads it (URDF rpy) applied to the nominal URDF.
    from pincal.ur.files import read_ur_yaml
    from pincal.ur.model import JOINTS

    kinematics = read_ur_yaml(files["ur-yaml"], convention="urdf")
    write_corrected_urdf(robot.urdf_path, tmp_path / "from_yaml.urdf", {JOINTS[s]: kinematics.segments[s] for s in JOINTS})
    calibration = read_calibration(files["report"])
    table = dh_table(calibration.alone(), "classic")
    offsets = yaml.safe_load((tmp_path / "offsets.yaml").read_text())
    assert "fitted without joint errors" in offsets["geometry"]
    shift = np.array([offsets["joint_offsets"][name] for name in robot.joint_names])
    separate = urdf_poses(tmp_path / "separate.urdf")  # a controller adds the offsets to the readings
    exported = {"urdf": urdf_poses(files["out"]), "ur yaml": urdf_poses(tmp_path / "from_yaml.urdf"),
                "dh": table.forward, "offsets separate": lambda x: separate(x + shift)}
    for name, poses in exported.items():
        alone = placed_error(poses(q), poses(qt), train, test)
        assert alone <= (1 + WITHIN) * reference, (name, alone, reference)
    # Before: the whole model's geometry written alone predicted worse; with its joint errors it is at the noise.
    whole_geometry = CalibratedRobot(robot, calibration.joint_placements, calibration.encoder_offsets,
                                     calibration.correction, calibration.calibrated, calibration.nominal)
    assert placed_error(*(frame_poses(robot, whole_geometry.chain_model(), x) for x in (q, qt)), train, test) > \
        (1 + WITHIN) * reference
    whole = placed_error(*(calibration.tool_poses(x) for x in (q, qt)), train, test)
    assert whole < 1.2 * np.sqrt(3) * NOISE < 0.1 * reference
    # Each file says which geometry it holds.
    assert "this URDF holds the geometric calibration" in files["out"].read_text()
    assert "fitted without joint errors" in files["ur-yaml"].read_text().splitlines()[1]
    dh = yaml.safe_load((tmp_path / "dh.yaml").read_text())
    assert dh["geometry"] == "alone" and "do not apply the correction" in dh["note"]
    assert main(["dh", str(files["report"]), "--out", str(tmp_path / "whole.json"), "--geometry", "whole",
                 "--quiet"]) == EXIT_OK
    assert json.loads((tmp_path / "whole.json").read_text())["geometry"] == "whole"
    older = dict(report, model={k: v for k, v in report["model"].items() if k != "geometry_alone"})
    (tmp_path / "older.json").write_text(json.dumps(older))  # a report of a pincal before the geometry alone
    capsys.readouterr()
    assert main(["dh", str(tmp_path / "older.json"), "--out", str(tmp_path / "older_dh.json"), "--quiet"]) == EXIT_OK
    assert "holds no geometry_alone" in capsys.readouterr().err
    assert json.loads((tmp_path / "older_dh.json").read_text())["geometry"] == "whole"
    assert report["geometry_alone"]["same_as_whole_model"] is False
    # The joint-correction file alone rebuilds the whole model: its own joint origins and the corrections.
    corrections = yaml.safe_load(files["joint-corrections"].read_text())
    assert "not to the calibrated URDF" in corrections["geometry"]["holds"]
    origins = {name: _se3(o) for name, o in corrections["geometry"]["joint_origins"].items()}
    write_corrected_urdf(robot.urdf_path, tmp_path / "whole.urdf", origins)
    rebuilt = load_robot(str(tmp_path / "whole.urdf"), "tool0")
    angles = qt + correction_from_document(corrections, robot, "jc")(qt)
    np.testing.assert_allclose(frame_poses(rebuilt, rebuilt.chain_model, angles), calibration.tool_poses(qt),
                               atol=1e-12)


def _se3(origin: dict):
    import pinocchio as pin

    from pincal.transforms import se3

    return se3(pin.rpy.rpyToMatrix(*origin["rpy"]), origin["xyz"])


@pytest.mark.parametrize("name, tool", [("ur10", "tool0"), ("panda", "panda_link8")])
def test_large_harmonics_over_the_whole_joint_ranges(robots, name, tool):
    """3 mrad harmonics, every joint over its whole range: the URDF and DH table alone are the geometric fit's."""
    robot = robots(name, tool)
    rng = np.random.default_rng(2)
    truth = perturbed_truth(robot, rng, Perturbation(harmonic=3e-3), n_markers=2)
    train, test = campaign(robot, truth, rng, 80, margin=0.0), campaign(robot, truth, rng, 200, margin=0.0)
    selection = select_model(robot, train, candidates(robot)[0][:2])
    result = selection.result
    assert selection.chosen == "harmonic"
    geometric = select_model(robot, train, candidates(robot)[0][:1]).result
    q, qt = train.joint_positions, test.joint_positions

    def via_urdf(fitted):
        loaded = urdf_alone(fitted)
        return lambda x: frame_poses(loaded, loaded.chain_model, x)

    reference = placed_error(via_urdf(geometric)(q), via_urdf(geometric)(qt), train, test)
    table = dh_table(CalibratedRobot.from_result(result).alone(), "modified")
    for poses in (via_urdf(result), table.forward):
        assert placed_error(poses(q), poses(qt), train, test) <= (1 + WITHIN) * reference
    whole_geometry = via_urdf(replace(result, geometric=None))  # the joint errors dropped from the whole model
    assert placed_error(whole_geometry(q), whole_geometry(qt), train, test) > (1 + WITHIN) * reference
    whole = np.sqrt(np.mean(np.sum(test.position_errors(result.param, result.phi) ** 2, axis=1)))
    assert whole < 1.2 * np.sqrt(3) * NOISE < 0.1 * reference


SETS = [("tiago.csv", "tiago", "wrist_ft_tool_link"), ("talos.csv", "talos", "gripper_left_base_link"),
        ("ur10.csv", "ur10", "tool0"), ("fr3.csv", "panda", "panda_link8"),
        ("fanuc.csv", "fanuc_r2000ic_165f", "tool0")]


@pytest.mark.parametrize("name, robot_name, tool", SETS, ids=[s[0] for s in SETS])
def test_on_the_shared_sets_the_urdf_alone_is_the_geometric_one(robots, name, robot_name, tool):
    """Defaults, 5-fold: the default's URDF alone within 2% of --model geometric's; the whole model keeps its gain."""
    path = DATA / name if (DATA / name).is_file() else SHARED_DATA / name
    if not path.is_file():
        pytest.skip(f"{name} is not shipped (no licence) and not present in {SHARED_DATA}")
    robot = robots(robot_name, tool)
    measurements = model_from_table(pincal.read_measurements(path, robot.joint_names), 1e-5)
    selection = select_model(robot, measurements, candidates(robot)[0])
    models = selection.result.param.error_models
    if not models:  # auto keeps the geometry: the URDF written is the geometric fit's, nothing to compare
        assert selection.result.geometry_alone is selection.result and name in ("tiago.csv", "ur10.csv", "fr3.csv")
        return
    geometric = held_out_alone(robot, measurements, fit=refit_chosen((), selection.weighting)).rms_alone
    default = held_out_alone(robot, measurements, fit=refit_chosen(models, selection.weighting))
    assert default.rms_alone <= (1 + WITHIN) * geometric, (default.rms_alone, geometric)
    assert default.rms_calibrated < 0.9 * geometric  # the whole model keeps its gain
