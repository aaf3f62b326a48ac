"""ROS bags in: simulated campaigns written as real ROS 1 / ROS 2 (sqlite3, MCAP) bags come back as their CSV."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from pincal.fit.calibration import calibrate
from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main
from pincal.io.bag_writer import write_bag
from pincal.io.bags import TRANSFORM
from pincal.io.measurements_csv import read_measurements, write_measurements
from pincal.measurements.from_table import model_from_table
from pincal.io.recordings import MeasuredSamples
from pincal.campaigns.still_phases import StillSettings, still_rows
from pincal.campaigns.simulate import perturbed_truth, simulate_campaign, simulate_pose_campaign
from pincal.campaigns.simulate_recording import Timing, simulate_recording
from pincal.transforms import quaternion_xyzw

STORAGES = {"ros1": "run.bag", "sqlite3": "run_sqlite3", "mcap": "run_mcap"}


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def ur10(robots):
    return robots("ur10", "tool0")


@pytest.fixture(scope="module")
def pose_campaign(ur10, tmp_path_factory):
    """12 camera-like poses of a perturbed UR10 (joint_states 100 Hz, PoseStamped 50 Hz, 1 s still), and its CSV."""
    rng = np.random.default_rng(5)
    truth = perturbed_truth(ur10, rng)
    poses = simulate_pose_campaign(truth, 12, 50e-6, 0.3e-3, rng)
    directory = tmp_path_factory.mktemp("campaign")
    quaternions = np.array([quaternion_xyzw(r) for r in poses.rotations])[:, None]
    write_measurements(directory / "campaign.csv", ur10.joint_names, poses.joint_positions, poses.positions[:, None],
                       quaternions)
    return truth, poses, directory


@pytest.mark.parametrize("storage", STORAGES)
def test_bag_comes_back_as_the_campaign_and_calibrates_the_same(ur10, pose_campaign, storage, tmp_path, capsys):
    truth, poses, directory = pose_campaign
    recording = simulate_recording(truth, poses, timing=Timing(still=1.0, move=1.5, joint_rate=100, measure_rate=50))
    bag = tmp_path / STORAGES[storage]
    write_bag(bag, recording, storage)
    out = tmp_path / "imported.csv"
    code, stdout, err = run(capsys, "import-bag", str(bag), "--joints", "/joint_states", "--measure", "/tracker/pose",
                            "--out", str(out))
    assert code == EXIT_OK, err
    assert "wrote 12 rows" in stdout and "dropped: nothing" in stdout
    imported = read_measurements(out, ur10.joint_names)
    expected = read_measurements(directory / "campaign.csv", ur10.joint_names)
    assert imported.ignored_columns == ("t",)
    assert np.abs(imported.joint_positions - expected.joint_positions).max() < 1e-9
    assert np.abs(imported.points - expected.points).max() < 1e-9
    assert np.abs(imported.orientations - expected.orientations).max() < 1e-9
    from_bag = calibrate(ur10, model_from_table(imported, 50e-6))
    from_csv = calibrate(ur10, model_from_table(expected, 50e-6))
    assert from_bag.rms_after == pytest.approx(from_csv.rms_after, rel=1e-6)
    assert np.abs(from_bag.phi - from_csv.phi).max() < 1e-7


def test_markers_points_missing_marker_and_clock_offset(ur10, tmp_path, capsys):
    """Two PointStamped markers, one unseen in a row (empty cells), the instrument clock 15 ms ahead."""
    rng = np.random.default_rng(2)
    truth = perturbed_truth(ur10, rng, n_markers=2)
    campaign = simulate_campaign(truth, 6, 20e-6, rng)
    points = campaign.points.copy()
    points[3, 1] = np.nan
    campaign = replace(campaign, points=points)
    recording = simulate_recording(truth, campaign, timing=Timing(clock_offset=0.015))
    bag = tmp_path / "markers.bag"
    write_bag(bag, recording, "ros1")
    out = tmp_path / "markers.csv"
    code, stdout, err = run(capsys, "import-bag", str(bag), "--measure", "/tracker/marker1",
                            "--measure", "/tracker/marker2", "--out", str(out))
    assert code == EXIT_OK, err
    assert "/tracker/marker2: not seen in 1 rows" in stdout
    table = read_measurements(out, ur10.joint_names)
    assert np.abs(table.joint_positions - campaign.joint_positions).max() < 1e-9
    seen = np.isfinite(points)
    assert np.array_equal(np.isfinite(table.points), seen)
    assert np.abs(table.points[seen] - points[seen]).max() < 1e-9


@pytest.mark.parametrize("measure, pose_type", [("tf:tracker->camera", None), ("tf:camera->tracker", None),
                                                ("/camera/transform", TRANSFORM)])
def test_tf_edges_either_way_and_transform_topics(ur10, pose_campaign, tmp_path, capsys, measure, pose_type):
    truth, poses, _ = pose_campaign
    poses = poses.subset(np.arange(4))
    written = "tf:tracker->camera" if measure.startswith("tf:") else measure
    recording = simulate_recording(truth, poses, sources=[written])
    write_bag(tmp_path / "tf", recording, "mcap", **({"pose_type": pose_type} if pose_type else {}))
    code, _, err = run(capsys, "import-bag", str(tmp_path / "tf"), "--measure", measure, "--out", str(tmp_path / "t.csv"))
    assert code == EXIT_OK, err
    table = read_measurements(tmp_path / "t.csv", ur10.joint_names)
    positions, quaternions = poses.positions, np.array([quaternion_xyzw(r) for r in poses.rotations])
    if measure == "tf:camera->tracker":  # the inverse of what the bag holds
        positions = -np.einsum("nji,nj->ni", poses.rotations, poses.positions)
        quaternions = quaternions * np.array([-1.0, -1.0, -1.0, 1.0])
    assert np.abs(table.points[:, 0] - positions).max() < 1e-9
    assert np.abs(table.orientations[:, 0] - quaternions).max() < 1e-9
    if measure.startswith("tf:"):
        code, _, err = run(capsys, "import-bag", str(tmp_path / "tf"), "--measure", "tf:tracker->tool",
                           "--out", str(tmp_path / "u.csv"))
        assert code == EXIT_USER_ERROR and err.endswith(
            "no samples of tf:tracker->tool: /tf has no tracker->tool edge, only direct edges are read "
            "(it has tracker->camera)\n"), err


def _simple_recording(ur10):
    rng = np.random.default_rng(3)
    truth = perturbed_truth(ur10, rng)
    return simulate_recording(truth, simulate_campaign(truth, 4, 20e-6, rng))


def test_dropped_phases_say_why(ur10):
    recording = _simple_recording(ur10)
    measured = recording.measured[0]
    t = measured.times
    positions = measured.positions.copy()
    bumped = (t > 2.9) & (t < 3.1)  # the marker jumps 5 mm inside the second still phase (2.5 - 3.5 s)
    positions[bumped, 0] += 5e-3
    gone = (t > 5.0) & (t < 6.0)  # no measurement in the third still phase
    moved = replace(measured, times=t[~gone], positions=positions[~gone])
    rows = still_rows(replace(recording, measured=(moved,)))
    assert rows.n_rows == 2
    reasons = [d.reason for d in rows.dropped]
    jump = rows.dropped[0]
    used = (t >= jump.start + 0.12) & (t <= jump.end - 0.12)  # settle 0.1 s, tolerance 0.02 s
    stray = 5.0 * (1.0 - bumped[used].mean())  # [mm] the bumped samples' distance from the mean
    assert reasons[0] == f"/tracker/marker1 strayed {stray:.3g} mm from its mean while the joints were still (limit 1 mm)"
    assert any("no sample of /tracker/marker1 within the phase" in r for r in reasons), reasons
    short = still_rows(recording, StillSettings(min_duration=2.0))
    assert short.n_rows == 0 and all("still for 0.9" in d.reason for d in short.dropped)
    assert len(short.dropped) == 4


def test_time_tolerance_is_applied(ur10):
    """A measurement sample counts only where the joints were still within the tolerance around its stamp."""
    recording = _simple_recording(ur10)
    rows = still_rows(recording, StillSettings(tolerance=0.0))
    wide = still_rows(recording, StillSettings(tolerance=0.3))
    narrow = [p.measurement_samples[0] for p in rows.phases]
    assert all(a - b >= 28 for a, b in zip(narrow, (p.measurement_samples[0] for p in wide.phases)))
    for k, phase in enumerate(wide.phases):  # inside the true still interval [2.5 k, 2.5 k + 1], settle left out
        assert 2.5 * k + 0.1 <= phase.start < phase.end <= 2.5 * k + 0.9 and phase.end - phase.start > 0.65


def test_split_joint_messages_and_unset_stamps(tmp_path):
    """Joints in two JointState messages; header stamps left at zero: receive times are used, and said so."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from pincal.io.bags import read_bag

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    zero = types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
    with Writer(tmp_path / "split", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        joints = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        point = writer.add_connection("/p", "geometry_msgs/msg/PointStamped", typestore=store)
        for k in range(300):  # 3 s at 100 Hz: still, then both joints move at 1 rad/s
            t = k * 0.01
            value = 0.2 + max(0.0, t - 1.5)
            for names in (["a"], ["b"]):
                state = types["sensor_msgs/msg/JointState"](
                    header=types["std_msgs/msg/Header"](stamp=zero, frame_id=""), name=names,
                    position=np.array([value]), velocity=np.zeros(0), effort=np.zeros(0))
                writer.write(joints, 10**9 + k * 10**7, store.serialize_cdr(state, "sensor_msgs/msg/JointState"))
            if k % 2 == 0:
                message = types["geometry_msgs/msg/PointStamped"](
                    header=types["std_msgs/msg/Header"](stamp=zero, frame_id="lab"),
                    point=types["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0))
                writer.write(point, 10**9 + k * 10**7, store.serialize_cdr(message, "geometry_msgs/msg/PointStamped"))
    recording = read_bag(tmp_path / "split" / "split.mcap", "/joint_states", ["/p"])
    assert recording.joint_names == ("a", "b")
    assert any("header stamps unset, receive times used" in n for n in recording.notes)
    rows = still_rows(recording)
    assert rows.n_rows == 1 and rows.frame == "lab"
    assert rows.joint_positions[0] == pytest.approx([0.2, 0.2], abs=1e-12)
    assert rows.points[0, 0] == pytest.approx([1.0, 2.0, 3.0], abs=1e-12)


@pytest.fixture(scope="module")
def small_bag(ur10, tmp_path_factory):
    path = tmp_path_factory.mktemp("bag") / "small"
    write_bag(path, _simple_recording(ur10), "mcap")
    return path


@pytest.mark.parametrize("argv, message", [
    (["--measure", "/nope"], "no topic /nope in the bag (topics: /joint_states (sensor_msgs/JointState)"),
    (["--measure", "/joint_states"], "/joint_states is sensor_msgs/JointState, not geometry_msgs/PointStamped"),
    (["--joints", "/tracker/marker1", "--measure", "/tracker/marker1"], "--joints: /tracker/marker1 is geometry"),
    (["--measure", "tf:a"], "a tf edge is written tf:PARENT->CHILD"),
    (["--measure", "tf:a->b"], "no topic /tf in the bag"),
    (["--measure", "/tracker/marker1", "--min-still", "-1"], "--min-still must be a finite number in (0, 3600] s"),
    (["--measure", "/tracker/marker1", "--min-still", "100"], "no still phase gave a row (still for"),
])
def test_import_errors(small_bag, tmp_path, capsys, argv, message):
    out = tmp_path / "o.csv"
    code, _, err = run(capsys, "import-bag", str(small_bag), *argv, "--out", str(out))
    assert code == EXIT_USER_ERROR and err.startswith("error: ") and message in err, err
    assert err.count("\n") == 1 and not out.exists()


def test_bad_bag_paths(small_bag, tmp_path, capsys):
    (tmp_path / "folder").mkdir()
    (tmp_path / "broken.bag").write_bytes(b"#ROSBAG V2.0\nnot a bag at all")
    (tmp_path / "lone.mcap").write_bytes(b"")
    cases = [(tmp_path / "missing.bag", "no such bag"), (tmp_path / "folder", "without metadata.yaml"),
             (tmp_path / "lone.mcap", "no ROS 2 metadata.yaml beside it"), (tmp_path / "broken.bag", "cannot read")]
    for bag, message in cases:
        code, _, err = run(capsys, "import-bag", str(bag), "--measure", "/p", "--out", str(tmp_path / "o.csv"))
        assert code == EXIT_USER_ERROR and message in err and err.count("\n") == 1, err
    code, _, err = run(capsys, "import-bag", str(small_bag / "small.mcap"), "--measure", "/tracker/marker1",
                       "--out", str(small_bag / "small.mcap"))
    assert code == EXIT_USER_ERROR and "refusing to overwrite the input" in err


def test_written_bags_are_never_overwritten(ur10, small_bag, tmp_path):
    from pincal.errors import OutputError

    recording = _simple_recording(ur10)
    before = sorted(p.name for p in small_bag.iterdir())
    with pytest.raises(OutputError, match="exists already"):
        write_bag(small_bag, recording, "mcap")
    assert sorted(p.name for p in small_bag.iterdir()) == before
    with pytest.raises(ValueError, match="ROS 1 bags are .bag files"):
        write_bag(tmp_path / "x", recording, "ros1")
    assert list(tmp_path.iterdir()) == []


def test_measurements_must_share_a_frame(ur10):
    recording = _simple_recording(ur10)
    other = MeasuredSamples("/other", "elsewhere", recording.measured[0].times, recording.measured[0].positions)
    from pincal.errors import DataError

    with pytest.raises(DataError, match="several frames"):
        still_rows(replace(recording, measured=(recording.measured[0], other)))
