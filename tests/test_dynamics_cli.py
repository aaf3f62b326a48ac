"""``pincal simulate --dynamics``, ``pincal dynamics`` and ``pincal validate DYN.json`` end to end, and every
refusal as a user sees it: one ``error:`` line, exit 2, nothing written, inputs untouched."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pincal.cli import main
from pincal.dynamics.recording_bag import read_bag_recording
from pincal.dynamics.recording_csv import read_recording
from pincal.dynamics.transmission import Transmission
from pincal.model.robot import load_robot
from test_hostile_input import assert_refused, digests, listing, pincal


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> Path:
    """A simulated UR10 truth: a training recording (CSV and bag) and a held-out one, another trajectory."""
    folder = tmp_path_factory.mktemp("dynamics")
    common = ["simulate", "ur10", "--dynamics", "--trajectory", "random", "--seed", "4", "--noise", "0.2"]
    assert main([*common, "--duration", "30", "--trajectory-seed", "1", "--out", str(folder / "train.csv"),
                 "--truth", str(folder / "true.urdf"), "--truth-parameters", str(folder / "true.yaml"),
                 "--bag", str(folder / "train_bag")]) == 0
    assert main([*common, "--duration", "15", "--trajectory-seed", "2", "--jitter", "0.2",
                 "--out", str(folder / "held.csv")]) == 0
    return folder


def test_the_simulated_bag_reads_back_to_the_same_samples(recordings):
    robot = load_robot("ur10", "tool0")
    direct = Transmission.direct(robot.joint_names)
    csv = read_recording(recordings / "train.csv", direct)
    bag = read_bag_recording(recordings / "train_bag", direct)
    assert np.abs(bag.times - csv.times).max() < 1e-9  # (nanosecond stamps)
    assert np.array_equal(bag.positions, csv.positions) and np.array_equal(bag.torques, csv.torques)
    assert np.array_equal(bag.velocities, csv.velocities)
    truth = load_robot(recordings / "true.urdf", "tool0")
    assert not np.allclose(truth.chain_model.inertias[2].mass, robot.chain_model.inertias[2].mass)


@pytest.fixture(scope="module")
def identified(recordings) -> tuple[Path, str]:
    """``pincal dynamics`` on the training bag, validated on the held-out CSV; its folder and what it printed."""
    import contextlib
    import io

    out = recordings / "identified"
    out.mkdir()
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(["dynamics", "ur10", "--data", str(recordings / "train_bag"), "--held-out",
                     str(recordings / "held.csv"), "--out", str(out / "id.urdf"), "--report", str(out / "dyn.json"),
                     "--parameters", str(out / "p.yaml"), "--html", str(out / "dyn.html")]) == 0
    return out, printed.getvalue()


def test_identify_then_validate_on_a_recording_the_fit_did_not_see(recordings, identified):
    out, printed = identified
    assert "held out" in printed and "physically consistent fit: Clarabel optimal" in printed
    report = json.loads((out / "dyn.json").read_text())
    assert report["kind"] == "pincal-dynamics" and report["estimation"]["status"] == "optimal"
    rows = {row["joint"]: row for row in report["validation"]["joints"]}
    assert all(0.18 < row["rms"]["identified"] < 0.22 for row in rows.values())  # the noise: 0.2 N m
    assert report["rms_after"] < report["rms_before"] and report["identifiable_parameters"] > 40
    assert all(row["std"] is not None for row in report["base_parameters"])
    assert "<img" in (out / "dyn.html").read_text() and "kind: pincal-dynamics-parameters" in (out / "p.yaml").read_text()
    assert main(["validate", str(out / "dyn.json"), "--data", str(recordings / "held.csv"),
                 "--predictions", str(out / "P.csv"), "--report", str(out / "v.json")]) == 0
    header = (out / "P.csv").read_text().splitlines()[0].split(",")
    joints = [j["name"] for j in report["robot"]["joints"]]
    assert header == ["time"] + [f"{j}.{k}" for j in joints for k in ("measured", "predicted")]
    table = np.loadtxt(out / "P.csv", delimiter=",", skiprows=1)
    assert len(table) == read_recording(recordings / "held.csv", load_robot("ur10", "tool0")).n_samples
    validation = json.loads((out / "v.json").read_text())
    for row in validation["joints"]:  # the same processing as the identification's held-out figures
        assert row["rms"]["identified"] == pytest.approx(rows[row["joint"]]["rms"]["identified"], rel=1e-9)


def _recording(folder: Path, text: str) -> str:
    (folder / "rec.csv").write_text(text)
    return "rec.csv"


def _table(robot, rows=300, *, time=True, efforts=True, skip=None, extra="") -> str:
    rng = np.random.default_rng(0)
    names = [j for j in robot.joint_names if j != skip]
    header = (["time"] if time else []) + names + ([f"{j}.effort" for j in names] if efforts else [])
    lines = [",".join(header + ([extra] if extra else []))]
    for k in range(rows):
        cells = ([f"{0.01 * k:.4f}"] if time else []) + [f"{np.sin(0.01 * k + i):.6f}" for i in range(len(names))]
        cells += [f"{rng.normal():.4f}" for _ in names] if efforts else []
        lines.append(",".join(cells + (["1"] if extra else [])))
    return "\n".join(lines) + "\n"


def _dynamics(*extra) -> list:
    return ["dynamics", "ur10", "--data", "rec.csv", "--out", "o.urdf", "--report", "r.json", *extra]


@pytest.mark.parametrize("case, expected", [
    ("no-effort", ["rec.csv, line 1", "no effort columns"]),
    ("time-backwards", ["rec.csv, line 12", "not after the previous sample"]),
    ("nan", ["rec.csv, line 6, column 'elbow_joint'", "not a finite number"]),
    ("missing-joint", ["rec.csv, line 1", "no position column for chain joint wrist_2_joint"]),
    ("unknown-gain", ["--drive-gains", "'arm_9_joint' is not a joint of the chain"]),
    ("too-few", ["too few samples"]),
    ("too-few-rows", ["too few samples for the parameters", "84 parameters"]),
    ("too-short", ["too few samples to filter"]),
    ("current-without-gain", ["shoulder_pan_joint.current needs a drive gain"]),
    ("bad-rows", ["rows takes A-B"]),
])
def test_bad_input_is_refused_with_one_line(tmp_path, case, expected):
    robot = load_robot("ur10", "tool0")
    extra: list[str] = []
    data = "rec.csv"
    if case == "no-effort":
        _recording(tmp_path, _table(robot, efforts=False))
    elif case == "time-backwards":
        lines = _table(robot).splitlines()
        lines[11] = "0.0001" + lines[11][lines[11].index(","):]
        _recording(tmp_path, "\n".join(lines) + "\n")
    elif case == "nan":
        lines = _table(robot).splitlines()
        cells = lines[5].split(",")
        cells[3] = "nan"
        lines[5] = ",".join(cells)
        _recording(tmp_path, "\n".join(lines) + "\n")
    elif case == "missing-joint":
        _recording(tmp_path, _table(robot, skip="wrist_2_joint"))
    elif case == "unknown-gain":
        _recording(tmp_path, _table(robot))
        extra = ["--drive-gains", "arm_9_joint=0.1"]
    elif case == "too-few":
        _recording(tmp_path, _table(robot, rows=60))
        extra = ["--cutoff", "10"]
    elif case == "too-few-rows":  # long enough to filter, too short for 84 parameters
        _recording(tmp_path, _table(robot, rows=60))
        extra = ["--cutoff", "10", "--prior-weight", "1"]
    elif case == "too-short":
        _recording(tmp_path, _table(robot, rows=30))
        extra = ["--cutoff", "2"]
    elif case == "current-without-gain":
        _recording(tmp_path, _table(robot).replace(".effort", ".current"))
    elif case == "bad-rows":
        _recording(tmp_path, _table(robot))
        data = "rec.csv:rows=20-10"
    args = _dynamics(*extra)
    args[args.index("rec.csv")] = data
    before, inputs = listing(tmp_path), digests([tmp_path / "rec.csv"])
    assert_refused(pincal(*args, cwd=tmp_path), tmp_path, before, inputs, *expected)


def test_validate_refuses_a_changed_urdf_and_simulate_needs_a_trajectory(recordings, identified, tmp_path):
    report = identified[0] / "dyn.json"
    edited = tmp_path / "edited.urdf"
    edited.write_text(load_robot("ur10", "tool0").urdf_path.read_text().replace('name="ur10"', 'name="ur10b"', 1))
    (tmp_path / "held.csv").write_bytes((recordings / "held.csv").read_bytes())
    before = listing(tmp_path)
    run = pincal("validate", report, "--data", "held.csv", "--urdf", "edited.urdf", "--predictions", "P.csv",
                 cwd=tmp_path)
    assert_refused(run, tmp_path, before, digests([report]), "is not the URDF the model was identified on")
    run = pincal("simulate", "ur10", "--dynamics", "--out", "x.csv", cwd=tmp_path)
    assert_refused(run, tmp_path, before, {}, "--dynamics needs --trajectory")
    run = pincal("simulate", "ur10", "--out", "x.csv", cwd=tmp_path)
    assert_refused(run, tmp_path, before, {}, "--n is required")
    run = pincal("simulate", "ur10", "--dynamics", "--trajectory", "random", "--payload", "2", "--out", "x.csv",
                 cwd=tmp_path)
    assert_refused(run, tmp_path, before, {}, "--payload is for measurement campaigns, not --dynamics")


def test_the_controllers_model_torque_is_scored_beside(recordings, identified, tmp_path):
    lines = (recordings / "held.csv").read_text().splitlines()
    header = lines[0].split(",")
    efforts = [k for k, name in enumerate(header) if name.endswith(".effort")]
    rows = [[header[k].replace(".effort", ".model_effort") for k in efforts]]
    rows += [[repr(float(line.split(",")[k]) + 0.05) for k in efforts] for line in lines[1:]]
    (tmp_path / "held.csv").write_text("\n".join(f"{a},{','.join(b)}" for a, b in zip(lines, rows)) + "\n")
    assert main(["validate", str(identified[0] / "dyn.json"), "--data", str(tmp_path / "held.csv"),
                 "--report", str(tmp_path / "v.json")]) == 0
    validation = json.loads((tmp_path / "v.json").read_text())
    assert "controller" in validation["models"]
    for row in validation["joints"]:  # the controller's model here: the recorded torque plus 0.05 N m
        assert row["rms"]["controller"] == pytest.approx(0.05, rel=1e-6)
