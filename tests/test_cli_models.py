"""The command line's joint error options: simulate a truth with joint errors, calibrate, choose, write, compensate."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.use.calibration_file import read_calibration
from pincal.io.measurements_csv import read_measurements, write_measurements
from pincal.model.joint_correction import correction_from_document
from pincal.model.robot import load_robot


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def harmonic_campaign(tmp_path_factory) -> Path:
    """A simulated UR10 with 1 mrad first harmonics, 60 tracker rows, its true joint errors written."""
    directory = tmp_path_factory.mktemp("harmonic")
    code = main(["simulate", "ur10", "--n", "60", "--out", str(directory / "data.csv"), "--harmonic", "1e-3",
                 "--truth-joint-errors", str(directory / "truth.yaml"), "--seed", "2"])
    assert code == EXIT_OK
    return directory


def test_auto_chooses_harmonic_and_writes_everything(harmonic_campaign, tmp_path, capsys):
    d = harmonic_campaign
    outputs = {"out": tmp_path / "cal.urdf", "report": tmp_path / "r.json", "joint-corrections": tmp_path / "jc.yaml",
               "parameters": tmp_path / "p.yaml"}
    code, out, _ = run(capsys, "calibrate", "ur10", "--data", str(d / "data.csv"),
                       *[a for k, v in outputs.items() for a in (f"--{k}", str(v))])
    assert code == EXIT_OK
    assert "model selection (5-fold held-out RMS [mm]" in out
    assert [line.split()[0] for line in out.splitlines() if line.endswith("<- chosen")] == ["harmonic"]
    report = json.loads(outputs["report"].read_text())
    selection = report["model_selection"]
    assert selection["chosen"] == "harmonic" and report["joint_error_model"] == ["harmonic"]
    assert [c["model"] for c in selection["candidates"]] == ["geometric", "harmonic", "compliance", "all"]
    held = {c["model"]: c["rms_held_out"] for c in selection["candidates"]}
    assert held["harmonic"] < 0.95 * held["geometric"]
    assert "<!-- pincal: this URDF holds the geometric calibration of the same rows" in outputs["out"].read_text()
    # The joint-correction file: formula, units, one entry per joint; the true values within 3 sigma.
    corrections = yaml.safe_load(outputs["joint-corrections"].read_text())
    truth = yaml.safe_load((d / "truth.yaml").read_text())
    assert corrections["kind"] == "joint-errors" and "formula" in corrections and corrections["units"]["harmonic"] == "rad"
    assert list(corrections["joints"]) == list(truth["joints"])
    for joint, terms in truth["joints"].items():
        for kind, value in terms.items():
            assert abs(corrections["joints"][joint][kind] - value) < 3 * corrections["std"][joint][kind]
    names = {p["name"] for p in yaml.safe_load(outputs["parameters"].read_text())["parameters"]}
    assert "elbow_joint.harmonic.cos1" in names
    # compensate and validate use the joint errors from the report.
    calibrated = read_calibration(outputs["report"])
    robot = load_robot("ur10", "tool0")
    q = robot.random_joint_positions(5, np.random.default_rng(0))
    expected = correction_from_document(truth, robot, "truth")(q)
    np.testing.assert_allclose(calibrated.correction(q), expected, atol=2e-4)
    code = main(["simulate", "ur10", "--n", "90", "--out", str(tmp_path / "check.csv"), "--harmonic", "1e-3",
                 "--seed", "2"])  # the same truth (drawn first from the seed), 30 more configurations
    code, _, _ = run(capsys, "validate", str(outputs["report"]), "--data", str(tmp_path / "check.csv"),
                     "--report", str(tmp_path / "accuracy.json"))
    errors = json.loads((tmp_path / "accuracy.json").read_text())["position_error"]
    assert code == EXIT_OK and errors["calibrated"]["rms"] < 25e-6 < 1e-3 < errors["nominal"]["rms"]


def test_geometric_model_and_cv(harmonic_campaign, tmp_path, capsys):
    d = harmonic_campaign
    code, out, _ = run(capsys, "calibrate", "ur10", "--data", str(d / "data.csv"), "--out", str(tmp_path / "c.urdf"),
                       "--report", str(tmp_path / "r.json"), "--model", "geometric", "--cv", "3",
                       "--joint-corrections", str(tmp_path / "jc.json"), "--force")
    assert code == EXIT_OK
    assert "model selection" not in out and "joint errors: none (geometric model)" in out
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["joint_error_model"] == "geometric" and report["model"]["joint_correction"] == {"kind": "none"}
    assert "<!-- pincal" not in (tmp_path / "c.urdf").read_text()
    assert json.loads((tmp_path / "jc.json").read_text())["kind"] == "none"
    # The same data with the harmonic model: a held-out error at the noise, far below the geometric one.
    code, _, _ = run(capsys, "calibrate", "ur10", "--data", str(d / "data.csv"), "--out", str(tmp_path / "h.urdf"),
                     "--report", str(tmp_path / "h.json"), "--model", "harmonic", "--cv", "3")
    harmonic = json.loads((tmp_path / "h.json").read_text())["validation"]["rms_calibrated"]
    assert code == EXIT_OK and harmonic < 0.2 * report["validation"]["rms_calibrated"] and harmonic < 40e-6


def test_compliance_with_a_payload_column(tmp_path, capsys):
    """A payload that changes from row to row (the data's payload column) is the one the truth carried."""
    from pincal.model.joint_errors import Payload
    from pincal.campaigns.simulate import Perturbation, perturbed_truth

    robot = load_robot("panda", "panda_link8")
    rng = np.random.default_rng(3)
    truth = perturbed_truth(robot, rng, Perturbation(compliance=5e-5), payload=Payload(0.0, (0.0, 0.05, 0.1), True))
    q = robot.random_joint_positions(80, rng, 0.05)
    masses = rng.choice([0.0, 1.0, 3.0], len(q))
    angles = q + truth.joint_errors(q, masses)
    from dataclasses import replace

    points = replace(truth, joint_errors=None).measure(angles, 1e-5, rng)
    write_measurements(tmp_path / "d.csv", robot.joint_names, q, points, extra_columns={"payload": masses})
    assert np.array_equal(read_measurements(tmp_path / "d.csv", robot.joint_names).payload, masses)
    args = ["calibrate", "panda", "--data", str(tmp_path / "d.csv"), "--out", str(tmp_path / "c.urdf"),
            "--report", str(tmp_path / "r.json")]
    code, out, _ = run(capsys, *args, "--payload", "column,0,0.05,0.1", "--model", "compliance")
    assert code == EXIT_OK
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["joint_errors"]["models"]["compliance"]["payload"]["per_row"] is True
    assert report["rms_after"] < 30e-6  # the noise: each row's own mass was used
    code, _, err = run(capsys, *args, "--model", "compliance")  # the column is there but not asked for
    assert code == EXIT_OK and "note: ignoring columns payload" in err
    assert json.loads((tmp_path / "r.json").read_text())["rms_after"] > 100e-6


@pytest.mark.parametrize("extra, message", [
    (["--payload", "two"], "--payload takes MASS or MASS,X,Y,Z"),
    (["--payload", "2,0,0"], "--payload takes MASS or MASS,X,Y,Z"),
    (["--payload", "-1"], "payload mass must be a non-negative number"),
    (["--payload", "column"], "needs a 'payload' column"),
    (["--joint-corrections", "x.txt"], "unknown format '.txt'"),
])
def test_option_errors(harmonic_campaign, tmp_path, capsys, extra, message):
    extra = [str(tmp_path / e) if e.endswith(".txt") else e for e in extra]
    code, _, err = run(capsys, "calibrate", "ur10", "--data", str(harmonic_campaign / "data.csv"),
                       "--out", str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json"), *extra)
    assert code == EXIT_USER_ERROR and err.startswith("error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "c.urdf").exists() and not (tmp_path / "r.json").exists()


def test_compliance_needs_inertias(tmp_path, capsys):
    code = main(["simulate", "fanuc_r2000ic_165f", "--n", "30", "--out", str(tmp_path / "f.csv"),
                 "--no-collision-check"])
    assert code == EXIT_OK
    capsys.readouterr()
    code, _, err = run(capsys, "calibrate", "fanuc_r2000ic_165f", "--data", str(tmp_path / "f.csv"), "--out",
                       str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json"), "--model", "compliance")
    assert code == EXIT_USER_ERROR and "--model compliance cannot be used" in err and "no inertias" in err
    code, _, err = run(capsys, "simulate", "fanuc_r2000ic_165f", "--n", "30", "--out", str(tmp_path / "g.csv"),
                       "--compliance", "1e-5", "--no-collision-check")
    assert code == EXIT_USER_ERROR and "no inertias" in err
    code, out, _ = run(capsys, "calibrate", "fanuc_r2000ic_165f", "--data", str(tmp_path / "f.csv"), "--out",
                       str(tmp_path / "c.urdf"), "--report", str(tmp_path / "r.json"))
    assert code == EXIT_OK and "compliance   not tried: " in out
