"""The error contract under hostile input and faults, judged as a user sees it.

Every case runs ``pincal`` as a subprocess and is judged on the real bytes
written to file descriptor 2 (one ``error:`` line, nothing else but
``note:`` / ``warning:`` lines: the C++ URDF parser writes past Python's
``sys.stderr``), the exit status, the files present afterwards (none of a
failed run, no temporary) and the inputs' hashes (unchanged).
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hostile import UR10_URDF, Run, assert_one_error_line, assert_refused, digests, listing, pincal  # noqa: F401
from pincal.cli import main


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    """A small simulated UR10 campaign (30 rows), made once."""
    folder = tmp_path_factory.mktemp("data")
    assert main(["simulate", "ur10", "--n", "30", "--out", str(folder / "good.csv"), "--seed", "5",
                 "--no-collision-check"]) == 0
    return folder / "good.csv"


@pytest.fixture()
def work(tmp_path, data) -> Path:
    """A fresh working folder holding a copy of the campaign."""
    (tmp_path / "good.csv").write_bytes(data.read_bytes())
    return tmp_path


def calibrate(*extra) -> list:
    return ["calibrate", "ur10", "--data", "good.csv", "--tool", "tool0", "--out", "o.urdf", "--report", "r.json",
            *extra]


def edited_urdf(folder: Path, old: str, new: str, name: str = "robot.urdf") -> Path:
    text = UR10_URDF.read_text()
    assert old in text
    path = folder / name
    path.write_text(text.replace(old, new, 1))
    return path


# ----------------------------------------------------------------------------- 1, 5: outputs as one transaction


@pytest.mark.parametrize("extra, expected", [
    (["--html", "/proc/r.html"], ["--html /proc/r.html", "cannot create a file in /proc"]),
    (["--html", "missing/r.html"], ["--html missing/r.html", "does not exist"]),
    (["--figures", "good.csv"], ["--figures good.csv", "not a folder"]),
    (["--parameters", "o.urdf"], ["--parameters", "unknown format"]),
    (["--offsets-file", "r.json"], ["the same file is also the output of --report"]),
    (["--ur-yaml", "k.yaml"], ["axis 0 0 1"]),  # ur10 of example-robot-data is not in ur_description's layout
])
def test_a_late_output_that_cannot_be_written_leaves_no_early_one(work, extra, expected):
    before, inputs = listing(work), digests([work / "good.csv"])
    assert_refused(pincal(*calibrate(*extra), cwd=work), work, before, inputs, *expected)


def test_a_file_size_limit_during_the_last_outputs_leaves_nothing(work):
    before, inputs = listing(work), digests([work / "good.csv"])
    # 64 kB: room for the URDF (9 kB) and the report, not for the HTML page.
    run = pincal(*calibrate("--parameters", "p.yaml", "--html", "r.html"), cwd=work, file_size_limit=64_000)
    assert_refused(run, work, before, inputs, "--html r.html", "file too large")


@pytest.mark.parametrize("args, expected", [
    (["--out", "/proc/data.csv", "--truth", "t.urdf"], ["--out /proc/data.csv"]),
    (["--out", "s.csv", "--truth", "missing/t.urdf"], ["--truth missing/t.urdf"]),
])
def test_simulate_writes_both_files_or_neither(work, args, expected):
    before = listing(work)
    assert_refused(pincal("simulate", "ur10", "--n", "20", *args, cwd=work), work, before, {}, *expected)


def test_simulate_under_a_file_size_limit_leaves_nothing(work):
    before = listing(work)
    run = pincal("simulate", "ur10", "--n", "400", "--out", "s.csv", "--truth", "t.urdf", "--no-collision-check",
                 cwd=work, file_size_limit=16_000)
    assert_refused(run, work, before, {}, "file too large")


def test_devices_fifos_and_links_to_them_are_not_replaced(work):
    os.mkfifo(work / "fifo")
    os.symlink("/dev/null", work / "null_link")
    before, inputs = listing(work), digests([work / "good.csv"])
    run = pincal(*calibrate()[:-2], "--report", "fifo", cwd=work)
    assert_refused(run, work, before, inputs, "--report fifo", "is a FIFO")
    run = pincal(*calibrate()[:-2], "--report", "null_link", cwd=work)
    assert_refused(run, work, before, inputs, "--report null_link", "is a link to a character device")
    assert os.readlink(work / "null_link") == "/dev/null"


def test_figures_never_replace_an_input(work):
    (work / "figs").mkdir()
    data = work / "figs" / "01_residuals_per_row.png"
    data.write_bytes((work / "good.csv").read_bytes())
    before, inputs = listing(work), digests([data])
    run = pincal("calibrate", "ur10", "--data", "figs/01_residuals_per_row.png", "--tool", "tool0", "--out", "o.urdf",
                 "--report", "r.json", "--figures", "figs", cwd=work)
    assert_refused(run, work, before, inputs, "--figures", "refusing to overwrite the input")


def test_a_complete_run_leaves_its_outputs_and_nothing_else(work):
    run = pincal(*calibrate("--offsets-file", "off.yaml", "--parameters", "p.json", "--quiet"), cwd=work)
    assert run.code == 0 and run.stderr == b""
    assert listing(work) == {"good.csv", "o.urdf", "r.json", "p.json", "off.yaml"}


@pytest.mark.parametrize("target", ["file", "folder"])
def test_demo_out_dir_must_be_a_folder(work, target):
    path = work / "demo"
    if target == "file":
        path.write_text("not a folder")
        expected = ["--out-dir demo", "is not a folder"]
    else:
        path = work / "missing" / "demo"
        expected = ["--out-dir missing/demo", "does not exist"]
    before = listing(work)
    assert_refused(pincal("demo", "--out-dir", path.relative_to(work), cwd=work), work, before, {}, *expected)


@pytest.fixture(scope="module")
def calibration(data) -> Path:
    """A report of pincal calibrate on the small campaign (the CALIBRATION of compensate, dh, validate)."""
    folder = data.parent
    assert main(["calibrate", "ur10", "--data", str(data), "--tool", "tool0", "--out", str(folder / "cal.urdf"),
                 "--report", str(folder / "cal.json"), "--quiet"]) == 0
    return folder / "cal.json"


@pytest.mark.parametrize("args, expected", [
    (["compensate", "CAL", "--targets", "t.csv", "--out", "c.csv", "--report", "/proc/s.json"], "--report /proc/s.json"),
    (["dh", "CAL", "--out", "fifo.yaml"], "--out fifo.yaml: is a FIFO"),
    (["validate", "CAL", "--data", "good.csv", "--report", "a.json", "--html", "missing/a.html"], "--html missing/a.html"),
    (["validate", "CAL", "--data", "good.csv", "--report", "good.csv"], "refusing to overwrite the input"),
    (["validate", "huge.json", "--data", "good.csv"], "huge.json: not a calibration report"),
])
def test_commands_that_use_a_calibration_keep_the_contract(work, calibration, args, expected):
    lines = (work / "good.csv").read_text().splitlines()
    (work / "t.csv").write_text("\n".join(",".join(line.split(",")[:6]) for line in lines) + "\n")
    os.mkfifo(work / "fifo.yaml")
    (work / "huge.json").write_text('{"model": ' + "1" * 5000 + "}")
    before, inputs = listing(work), digests([work / "good.csv", work / "t.csv", calibration])
    args = [str(calibration) if a == "CAL" else a for a in args]
    assert_refused(pincal(*args, cwd=work), work, before, inputs, expected)


# ----------------------------------------------------------------------------- 2, 8: the URDF parser


@pytest.mark.parametrize("old, new, expected", [
    ('<parent link="base_link"/>', '<parent link="nolink"/>', ["line 50", "parent link 'nolink' is not a link"]),
    ('xyz="0.0 0.0 0.1273"', 'xyz="0.0 nan 0.1273"', ["line 52", "'0.0 nan 0.1273'", "three finite numbers"]),
    ('xyz="0.0 0.0 0.1273"', 'xyz="0.0 ${L} 0.1273"', ["line 52", "unexpanded xacro"]),
    ('xyz="0.0 0.0 0.1273"', 'xyz="0.0 1e150 0.1273"', ["line 52", "beyond any robot"]),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', ["line 53", "joint 'shoulder_pan_joint': the axis is zero"]),
    ('lower="-6.28318530718" upper="6.28318530718"', 'lower="1" upper="-1"', ["line 54", "lower=1 is above upper=-1"]),
    # Not caught before Pinocchio: its parser's own message, silenced on fd 2, becomes the one line.
    ('<limit effort="330.0" lower="-6.28318530718" upper="6.28318530718" velocity="2.16"/>', "",
     ["cannot build a robot model", "shoulder_pan_joint"]),
])
def test_a_broken_urdf_is_one_line_naming_file_and_place(work, old, new, expected):
    urdf = edited_urdf(work, old, new)
    before, inputs = listing(work), digests([urdf, work / "good.csv"])
    run = pincal("calibrate", urdf.name, *calibrate()[2:], cwd=work)
    line = assert_refused(run, work, before, inputs, "robot.urdf", *expected)
    assert "model.cpp" not in line and "Traceback" not in run.stderr.decode()


def test_other_roots_and_internal_dtd_subsets_are_refused(work):
    sdf = work / "model.urdf"
    sdf.write_text('<?xml version="1.0"?>\n<sdf version="1.6"><model name="m"/></sdf>\n')
    text = UR10_URDF.read_text()
    start = text.index("<robot")
    entity = "<!DOCTYPE robot [\n<!ENTITY fake \"<joint name='shoulder_pan_joint'><origin xyz='0 0 0'/></joint>\">\n]>\n"
    dtd = work / "dtd.urdf"
    dtd.write_text(text[:start] + entity + text[start:])
    before, inputs = listing(work), digests([sdf, dtd, work / "good.csv"])
    assert_refused(pincal("calibrate", sdf.name, *calibrate()[2:], cwd=work), work, before, inputs,
                   "model.urdf, line 2: the root element is <sdf>")
    assert_refused(pincal("calibrate", dtd.name, *calibrate()[2:], cwd=work), work, before, inputs,
                   "dtd.urdf", "internal DTD subset")


@pytest.mark.parametrize("command", [
    ["calibrate", "robot.urdf", "--data", "good.csv", "--tool", "tool0", "--out", "o.urdf", "--report", "r.json"],
    ["identify", "robot.urdf", "--tool", "tool0"],
    ["simulate", "robot.urdf", "--tool", "tool0", "--n", "10", "--out", "s.csv"],
    ["plan", "robot.urdf", "--tool", "tool0", "--n", "10", "--out", "p.csv"],
])
def test_limits_upside_down_in_every_command(work, command):
    edited_urdf(work, 'lower="-6.28318530718" upper="6.28318530718"', 'lower="1" upper="-1"')
    before, inputs = listing(work), digests([work / "robot.urdf", work / "good.csv"])
    assert_refused(pincal(*command, cwd=work), work, before, inputs, "line 54", "above upper")


# ----------------------------------------------------------------------------- 3, 4: options and sizes


@pytest.mark.parametrize("args, expected", [
    (calibrate("--noise", "1e-200"), "--noise must be a finite number in [1e-09, 1] m, not 1e-200"),
    (calibrate("--noise", "1e200"), "--noise must be"),
    (calibrate("--robust", "--robust-factor", "nan"), "--robust-factor must be"),
    (calibrate("--robust", "--robust-factor", "0"), "--robust-factor must be"),
    (calibrate("--lever", "nan"), "--lever must be"),
    (calibrate("--lever", "inf"), "--lever must be"),
    (calibrate("--lever", "-1"), "--lever must be"),
    (calibrate("--max-iterations", "-1"), "--max-iterations must be an integer in [1, 100000], not -1"),
    (calibrate("--prior", "inf,1,1"), "--prior takes"),
    (calibrate("--cv", "1"), "--cv must be"),
    (calibrate("--cv", "3", "--holdout", "0.2"), "not both"),
    (calibrate("--offsets", "separate"), "needs --offsets-file"),
    (["simulate", "ur10", "--n", "10", "--out", "s.csv", "--noise", "nan"], "--noise must be"),
    (["simulate", "ur10", "--n", "10", "--out", "s.csv", "--noise", "-1"], "--noise must be"),
    (["simulate", "ur10", "--n", "10", "--out", "s.csv", "--noise", "inf"], "--noise must be"),
    (["simulate", "ur10", "--n", "10", "--out", "s.csv", "--seed", "-1"], "--seed must be"),
    (["simulate", "ur10", "--n", "0", "--out", "s.csv"], "--n must be"),
    (["simulate", "ur10", "--n", "1e9", "--out", "s.csv"], "argument --n: invalid int value"),
    (["plan", "ur10", "--n", "10", "--out", "p.csv", "--margin", "0.6"], "--margin must be"),
    (["plan", "ur10", "--n", "10", "--out", "p.csv", "--markers", "0"], "--markers must be"),
    (["plan", "ur10", "--n", "10", "--out", "p.csv", "--candidates", "5"], "need --n <= --candidates"),
    (["plan", "ur10", "--n", "10", "--out", "p.csv", "--box", "0,0,0,1,1,nan"], "--box takes"),
    (["plan", "ur10", "--n", "10", "--out", "p.csv", "--cone", "0,0,0,0,0,0,0.5"], "must not be zero"),
    (["identify", "ur10", "--rows", "0"], "--rows must be"),
    (["demo", "--seed", "-3"], "--seed must be"),
])
def test_options_out_of_range_are_refused_before_any_work(work, args, expected):
    before, inputs = listing(work), digests([work / "good.csv"])
    assert_refused(pincal(*args, cwd=work), work, before, inputs, expected)


@pytest.mark.parametrize("args, expected", [
    (["simulate", "ur10", "--n", "1000000000", "--out", "s.csv"], "simulating --n 1000000000 rows needs about"),
    (["plan", "ur10", "--n", "10", "--candidates", "1000000000", "--out", "p.csv"], "--candidates 1000000000"),
    (["identify", "ur10", "--rows", "1000000000"], "--rows 1000000000"),
])
def test_sizes_beyond_the_machine_are_refused_with_the_memory_needed(work, args, expected):
    before = listing(work)
    line = assert_refused(pincal(*args, cwd=work), work, before, {}, expected, "TiB of memory", "this process can have")
    assert "(physical memory)" in line or "(the cgroup" in line


def test_a_data_set_too_large_for_the_memory_is_refused_before_the_fit(work):
    """6,000 markers on 10 rows: the markers are eliminated from the normal equations (no rows x markers x
    markers Jacobian), but the covariance of 18,000 parameters alone is 2.6 GB: refused under a 3 GB
    address-space limit. (1,000 markers, the size this refused before the markers were eliminated, now fit in
    about 0.5 GB: benchmarks/markers.py.)"""
    rng = np.random.default_rng(0)
    joints = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint"]
    header = joints + [f"{a}{k}" for k in range(1, 6001) for a in "xyz"]
    rows = [",".join(map(repr, np.r_[rng.uniform(-3, 3, 6), rng.uniform(-1, 1, 18000)].tolist())) for _ in range(10)]
    (work / "many.csv").write_text("\n".join([",".join(header), *rows]) + "\n")
    before, inputs = listing(work), digests([work / "many.csv"])
    run = pincal("calibrate", "ur10", "--data", "many.csv", "--tool", "tool0", "--out", "o.urdf", "--report", "r.json",
                 cwd=work, memory_limit=3 * 2**30)
    assert_refused(run, work, before, inputs, "many.csv: 10 rows of 6000 marker(s)", "GiB of memory", "(ulimit -v)")


@pytest.mark.parametrize("cell, expected", [("1e300", "line 6, column 'x': 1e300 is beyond any robot"),
                                            ("1e150", "line 6, column 'x': 1e150 is beyond any robot")])
def test_overflowing_coordinates_name_their_line(work, cell, expected):
    lines = (work / "good.csv").read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[5].split(",")
    cells[header.index("x")] = cell
    lines[5] = ",".join(cells)
    (work / "good.csv").write_text("\n".join(lines) + "\n")
    before, inputs = listing(work), digests([work / "good.csv"])
    assert_refused(pincal(*calibrate(), cwd=work), work, before, inputs, "good.csv, " + expected)


# ----------------------------------------------------------------------------- 7: UR files


@pytest.mark.parametrize("content, expected", [
    ("a0: &a0 [1, 2, 3, 4, 5, 6, 7, 8, 9, 10]\n"
     + "".join(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]\n" for i in range(1, 9)) + "kinematics: *a8\n",
     ["k.yaml: YAML alias *a0 refused", "(line 2)"]),
    ("kinematics:\n  shoulder: {x: " + "1" * 5000 + ", y: 0, z: 0.1, roll: 0, pitch: 0, yaw: 0}\n",
     ["k.yaml: a value of 5000 characters", "(line 2)"]),
    ("kinematics:\n  shoulder: {x: 1e200, y: 0, z: 0.1, roll: 0, pitch: 0, yaw: 0}\n",
     ["kinematics.shoulder.x = '1e200' is beyond any robot"]),
])
def test_absurd_ur_yaml_is_one_short_line(work, content, expected):
    (work / "k.yaml").write_text(content)
    before, inputs = listing(work), digests([work / "k.yaml"])
    run = pincal("import-ur", "ros_ur5", "--calibration", "k.yaml", "--out", "u.urdf", cwd=work)
    assert_refused(run, work, before, inputs, *expected)
    assert len(run.stderr) < 300


# ----------------------------------------------------------------------------- 10: the message names the problem


def test_a_folder_named_like_a_robot_does_not_shadow_the_robot(work):
    (work / "ur10").mkdir()
    run = pincal("identify", "ur10", "--rows", "20", cwd=work)
    assert run.code == 0 and json.loads(run.stdout)["identifiable_parameters"] == 27
    before = listing(work)
    assert_refused(pincal("identify", "./ur10", cwd=work), work, before, {}, "'./ur10' is a directory, not a URDF")
    assert_refused(pincal("identify", "ur10x", "--tool", "t", cwd=work), work, before, {}, "unknown robot 'ur10x'")


def test_a_usage_mistake_is_one_line(work):
    run = pincal("calibrate", "ur10", "--data", cwd=work)
    assert run.code == 2
    assert_one_error_line(run.stderr, "pincal calibrate: argument --data: expected one argument")


# ----------------------------------------------------------------------------- 6, 9: what the outputs are made of


def test_the_urdf_is_read_once(tmp_path):
    """An edit of the URDF after loading (during a fit) does not reach the export."""
    import pinocchio as pin

    from pincal.io.urdf_document import UrdfDocument
    from pincal.model.robot import load_robot

    path = tmp_path / "robot.urdf"
    path.write_bytes(UR10_URDF.read_bytes())
    robot = load_robot(str(path), "tool0")
    path.write_text(UR10_URDF.read_text().replace('xyz="0.0 0.0 0.1273"', 'xyz="0.5 0.5 0.5"'))
    moved = {"elbow_joint": pin.SE3(np.eye(3), np.array([0.0, -0.6, 0.01]))}
    exported = UrdfDocument.parse(robot.urdf.patched(moved))
    assert exported.joint_origins["shoulder_pan_joint"].isApprox(robot.urdf.joint_origins["shoulder_pan_joint"], 0)
    assert exported.joint_origins["elbow_joint"].isApprox(moved["elbow_joint"], 1e-15)
    assert robot.urdf.data == UR10_URDF.read_bytes()


def test_outputs_do_not_depend_on_the_blas_thread_count(tmp_path):
    """4,000 rows: enough residuals for OpenBLAS to split its dot products and J^T r between threads."""
    assert main(["simulate", "ur10", "--n", "4000", "--out", str(tmp_path / "d.csv"), "--no-collision-check",
                 "--seed", "2"]) == 0
    outputs = []
    for threads in ("1", "2"):
        folder = tmp_path / threads
        folder.mkdir()
        run = pincal("calibrate", "ur10", "--data", tmp_path / "d.csv", "--tool", "tool0", "--out", folder / "o.urdf",
                     "--report", folder / "r.json", "--quiet", cwd=folder, env={"OPENBLAS_NUM_THREADS": threads})
        assert run.code == 0, run.stderr
        outputs.append(((folder / "o.urdf").read_bytes(), (folder / "r.json").read_bytes()))
    assert outputs[0] == outputs[1]


def _strict_loads(text: str):
    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def test_reports_are_strict_json(work):
    from pincal.io.strict_json import strict_json

    run = pincal(*calibrate("--parameters", "p.json", "--quiet"), cwd=work)
    assert run.code == 0
    for name in ("r.json", "p.json"):
        _strict_loads((work / name).read_text())
    document = _strict_loads(strict_json({"a": [1.0, float("nan")], "b": {"c": float("-inf")}, "d": 2}))
    assert document["a"] == [1.0, None] and document["b"] == {"c": None} and document["d"] == 2
    assert [(n["key"], n["was"]) for n in document["null_values"]] == [("a[1]", "NaN"), ("b.c", "-Infinity")]
    assert all(n["reason"] for n in document["null_values"])


# ----------------------------------------------------------------------------- faults: SIGTERM at random moments

#: A process that imports pincal once and forks one child per run, each running ``pincal.cli.main.main`` as the
#: console script does: the runs skip the interpreter's start and the imports (which open no output), so that
#: 50 of them take seconds. Protocol: a JSON line [folder, stderr file, argv] in; "pid" out, then "status seconds".
_FORK_SERVER = """
import json, os, sys, time
os.environ["OPENBLAS_NUM_THREADS"] = "1"  # no BLAS threads: forking is safe
import numpy, pinocchio, scipy.linalg, yaml  # noqa: F401  (what a calibrate run loads)
from pincal.cli import main
import pincal.fit.calibration, pincal.report.document, pincal.report.parameters  # noqa: F401
for line in sys.stdin:
    folder, stderr, argv = json.loads(line)
    pid = os.fork()
    if pid == 0:
        os.chdir(folder)
        fd = os.open(stderr, os.O_WRONLY | os.O_CREAT, 0o666)
        os.dup2(fd, 2)
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
        os._exit(main(argv))
    print(pid, flush=True)
    began = time.monotonic()
    _, status = os.waitpid(pid, 0)
    print(os.waitstatus_to_exitcode(status), time.monotonic() - began, flush=True)
"""


def _temporaries(folder: Path) -> list[str]:
    return [p.name for p in folder.rglob(".*")]


def test_sigterm_at_random_moments_leaves_all_outputs_or_none(work):
    """50 runs killed at random moments: every output complete and identical to an uncut run's, or none."""
    args = calibrate("--parameters", "p.json", "--offsets-file", "off.yaml", "--quiet")
    args[args.index("good.csv")] = str(work / "good.csv")
    names = {"o.urdf", "r.json", "p.json", "off.yaml"}
    server = subprocess.Popen([sys.executable, "-c", _FORK_SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                              text=True)

    def start(folder: Path, stderr: Path) -> int:
        folder.mkdir()
        server.stdin.write(json.dumps([str(folder), str(stderr), args]) + "\n")
        server.stdin.flush()
        return int(server.stdout.readline())

    def finish() -> tuple[int, float]:
        code, seconds = server.stdout.readline().split()
        return int(code), float(seconds)

    try:
        for name in ("warm-up", "reference"):
            start(work / name, work / f"{name}.err")
            code, seconds = finish()
            assert code == 0, (work / f"{name}.err").read_text()
        durations = [seconds]  # of runs that were not cut: the moments follow the machine's current speed
        expected = {name: (work / "reference" / name).read_bytes() for name in names}
        assert set(expected) == set(os.listdir(work / "reference"))
        rng = random.Random(18)
        outcomes = {"complete": 0, "none": 0, "cut while staged": 0}
        for k in range(50):
            if k % 10 == 5:  # an uncut run now and then: the moments follow the machine's speed as the load changes
                start(work / f"pace{k}", work / f"pace{k}.err")
                code, seconds = finish()
                assert code == 0, (work / f"pace{k}.err").read_text()
                durations.append(seconds)
            folder, stderr = work / f"run{k}", work / f"run{k}.err"
            pid = start(folder, stderr)
            typical = sorted(durations)[len(durations) // 2]
            if k % 2:  # every other run: a moment while the temporaries exist, the window that matters
                deadline = time.monotonic() + 10 * typical
                while not os.listdir(folder) and time.monotonic() < deadline:
                    time.sleep(0.001)
                time.sleep(rng.uniform(0.0, 0.5 * typical))
            else:
                time.sleep(rng.uniform(0.0, 1.5 * typical))
            staged = bool(_temporaries(folder))
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass  # the run ended first
            code, seconds = finish()
            present = set(os.listdir(folder))
            assert not _temporaries(folder), (k, present)
            assert present in (set(), names), (k, present)
            if present:
                outcomes["complete"] += 1
                assert {name: (folder / name).read_bytes() for name in names} == expected, k
                assert code in (0, 128 + signal.SIGTERM, -signal.SIGTERM), k
                if code == 0:
                    durations.append(seconds)
            else:
                outcomes["none"] += 1
                outcomes["cut while staged"] += staged
                assert code in (128 + signal.SIGTERM, -signal.SIGTERM), (k, code, stderr.read_text())
            if code == 128 + signal.SIGTERM:
                assert_one_error_line(stderr.read_bytes(), "terminated by SIGTERM")
    finally:
        server.stdin.close()
        server.wait(timeout=60)
    # The test could not fail if no kill landed while outputs were staged, or none after they were complete.
    assert outcomes["cut while staged"] >= 5 and outcomes["complete"] >= 1, outcomes
