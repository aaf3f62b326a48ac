"""Bad input of every kind: one 'error:' line naming what and where, exit 2, no output, inputs untouched."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from pincal.cli import main

JOINTS = "shoulder_pan_joint,shoulder_lift_joint,elbow_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint"
ROW = "0.1,0.2,0.3,0.4,0.5,0.6"
GOOD_URDF = """<?xml version="1.0"?>
<robot name="two">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"""

CSV_CASES = {
    "empty file": ("", "no data rows"),
    "header only": (f"{JOINTS},x,y,z\n", "no data rows"),
    "ragged row": (f"{JOINTS},x,y,z\n{ROW},1,2\n", "line 2"),
    "duplicate column": (f"{JOINTS},x,y,z,x\n{ROW},1,2,3,4\n", "'x'"),
    "incomplete marker group": (f"{JOINTS},x1,y1\n{ROW},1,2\n", "x1"),
    "text in a cell": (f"{JOINTS},x,y,z\n{ROW},1,two,3\n", "line 2"),
    "nan in a cell": (f"{JOINTS},x,y,z\n{ROW},1,nan,3\n", "line 2"),
    "inf in a cell": (f"{JOINTS},x,y,z\n{ROW},1,inf,3\n", "line 2"),
    "missing joint column": ("x,y,z\n1,2,3\n", "shoulder_pan_joint"),
    "partly seen marker": (f"{JOINTS},x,y,z\n{ROW},1,,3\n", "line 2"),
}


def _digest(paths) -> dict[str, str]:
    return {str(p): hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths if Path(p).is_file()}


def _run_and_check(capsys, tmp_path, argv, inputs, expected):
    outputs = tmp_path / "outputs"
    outputs.mkdir(exist_ok=True)
    before = _digest(inputs)
    argv = [a.replace("OUT", str(outputs)) for a in argv]
    code = main(argv)
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if not line.startswith(("note:", "warning:"))]
    assert code == 2, (argv, err)
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0], err
    assert "Traceback" not in err
    assert list(outputs.iterdir()) == []
    assert _digest(inputs) == before


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_csv_problems(tmp_path, capsys, case):
    text, expected = CSV_CASES[case]
    data = tmp_path / "data.csv"
    data.write_text(text)
    argv = ["calibrate", "ur10", "--data", str(data), "--tool", "tool0", "--out", "OUT/c.urdf", "--report", "OUT/r.json"]
    _run_and_check(capsys, tmp_path, argv, [data], expected)
    _run_and_check(capsys, tmp_path, argv, [data], "data.csv")  # and says which file


def test_binary_data(tmp_path, capsys):
    data = tmp_path / "data.csv"
    data.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe binary")
    argv = ["calibrate", "ur10", "--data", str(data), "--tool", "tool0", "--out", "OUT/c.urdf", "--report", "OUT/r.json"]
    _run_and_check(capsys, tmp_path, argv, [data], "data.csv")


URDF_CASES = {
    "broken link": (GOOD_URDF.replace('<child link="c"/>', '<child link="nowhere"/>'), "two.urdf"),
    "cycle": (GOOD_URDF.replace("</robot>", '  <joint name="j3" type="fixed"><parent link="c"/><child link="a"/></joint>\n</robot>'), "two.urdf"),
    "not xml": ("this is not a robot", "two.urdf"),
    "truncated": (GOOD_URDF[: len(GOOD_URDF) // 2], "two.urdf"),
}


@pytest.mark.parametrize("case", sorted(URDF_CASES))
def test_urdf_problems(tmp_path, capsys, case):
    text, expected = URDF_CASES[case]
    urdf = tmp_path / "two.urdf"
    urdf.write_text(text)
    data = tmp_path / "data.csv"
    data.write_text("j1,j2,x,y,z\n0,0,1,2,3\n")
    argv = ["calibrate", str(urdf), "--data", str(data), "--tool", "c", "--out", "OUT/c.urdf", "--report", "OUT/r.json"]
    _run_and_check(capsys, tmp_path, argv, [urdf, data], expected)


@pytest.mark.parametrize("argv, expected", [
    (["identify", "no_such_robot", "--tool", "x"], "unknown robot 'no_such_robot'"),
    (["identify", "ur10", "--tool", "no_frame"], "no_frame"),
    (["identify", "ur10", "--tool", "base_link"], "fixed to the root"),
    (["simulate", "ur10", "--tool", "tool0", "--n", "0", "--out", "OUT/d.csv"], "--n must be a positive integer"),
    (["simulate", "ur10", "--tool", "tool0", "--n", "5", "--out", "OUT/missing/d.csv"], "does not exist"),
    (["plan", "ur10", "--tool", "tool0", "--n", "3", "--out", "OUT/p.csv", "--candidates", "50",
      "--no-collision-check"], "plan more configurations"),
    (["import-ur", "ur10", "--calibration", "nothing.yaml", "--out", "OUT/u.urdf"], "axis 0 0 1"),
])
def test_command_errors(tmp_path, capsys, argv, expected):
    _run_and_check(capsys, tmp_path, argv, [], expected)


def test_outputs_are_deterministic(tmp_path, capsys):
    """Same inputs, byte-identical outputs (seeded randomness, no time stamps)."""
    names = ("d.csv", "t.urdf", "c.urdf", "r.json", "p.yaml", "r.html", "p.csv")
    runs = []
    for _ in range(2):
        assert main(["simulate", "ur10", "--n", "40", "--out", str(tmp_path / "d.csv"), "--truth", str(tmp_path / "t.urdf")]) == 0
        assert main(["calibrate", "ur10", "--data", str(tmp_path / "d.csv"), "--out", str(tmp_path / "c.urdf"),
                     "--report", str(tmp_path / "r.json"), "--parameters", str(tmp_path / "p.yaml"),
                     "--html", str(tmp_path / "r.html"), "--quiet"]) == 0
        assert main(["plan", "ur10", "--n", "12", "--out", str(tmp_path / "p.csv"), "--candidates", "200",
                     "--no-collision-check"]) == 0
        runs.append({name: (tmp_path / name).read_bytes() for name in names})
    capsys.readouterr()
    for name in names:
        assert runs[0][name] == runs[1][name], name
