"""Tests for pincal.io.measurements_csv: the measurement CSV contract."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pincal.errors import DataError, OutputError
from pincal.io.measurements_csv import MeasurementTable, read_measurements, write_measurements
from pincal.cli.options import MAX_MAGNITUDE

JOINTS = ("j1", "j2", "j3")


def write_text(tmp_path: Path, text: str, name: str = "data.csv") -> Path:
    path = tmp_path / name
    path.write_bytes(text.encode("utf-8"))
    return path


def expect_error(path: Path, *fragments: str, joints=JOINTS) -> str:
    """Read ``path``, expect a one-line DataError naming the file and ``fragments``."""
    with pytest.raises(DataError) as info:
        read_measurements(path, joints)
    message = str(info.value)
    assert "\n" not in message
    assert path.name in message
    for fragment in fragments:
        assert fragment in message, message
    return message


def random_quaternions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll, pitch, yaw) for f in (math.cos, math.sin))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


# ------------------------------------------------------------------ round trip


@pytest.mark.parametrize("n_markers", [1, 3])
def test_round_trip_is_exact(tmp_path, n_markers):
    rng = np.random.default_rng(n_markers)
    q = rng.uniform(-3, 3, size=(6, 3))
    p = rng.normal(size=(6, n_markers, 3)) * [1e-7, 1.0, 1e5]
    p[1, 0] = np.nan
    p[4, n_markers - 1] = np.nan
    o = random_quaternions(rng, (6, n_markers))
    o[np.isnan(p[..., 0])] = np.nan
    o[2, 0] = np.nan  # position seen, orientation not
    planes = ["", "table", "wall, north", "", "table", ""]
    path = tmp_path / "out.csv"
    write_measurements(path, JOINTS, q, p, o, extra_columns={"plane": planes, "note": [1, None, "a", 2.5, np.nan, ""]})

    table = read_measurements(path, JOINTS)
    assert isinstance(table, MeasurementTable)
    assert table.source == str(path)
    assert table.joint_names == JOINTS
    assert (table.n_rows, table.n_markers) == (6, n_markers)
    np.testing.assert_array_equal(table.joint_positions, q)
    np.testing.assert_array_equal(table.points, p)
    np.testing.assert_array_equal(table.orientations, o)
    assert table.planes == tuple(planes)
    assert table.ignored_columns == ("note",)
    np.testing.assert_array_equal(table.lines, np.arange(2, 8))
    assert table.rows_without_measurement == 0
    assert not table.points.flags.writeable


def test_header_order_and_format(tmp_path):
    path = tmp_path / "out.csv"
    p = np.array([[[0.1, 0.2, 0.3], [np.nan] * 3]])
    o = np.array([[[0.0, 0.0, 0.0, 1.0], [np.nan] * 4]])
    write_measurements(path, ["a", "b"], [[1.0, -2.0]], p, o, {"plane": ["p"]})
    assert path.read_bytes() == (
        b"a,b,x1,y1,z1,x2,y2,z2,qx1,qy1,qz1,qw1,qx2,qy2,qz2,qw2,plane\n"
        b"1.0,-2.0,0.1,0.2,0.3,,,,0.0,0.0,0.0,1.0,,,,,p\n"
    )
    write_measurements(path, ["a"], [[0.5]], [[[1e-20, 2, 3]]])
    assert path.read_text() == "a,x,y,z\n0.5,1e-20,2.0,3.0\n"


def test_write_is_deterministic_and_leaves_no_temporary(tmp_path):
    rng = np.random.default_rng(0)
    args = (JOINTS, rng.normal(size=(20, 3)), rng.normal(size=(20, 2, 3)))
    write_measurements(tmp_path / "a.csv", *args)
    write_measurements(tmp_path / "b.csv", *args)
    write_measurements(tmp_path / "b.csv", *args)  # replaces the existing file
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert b"\r" not in (tmp_path / "a.csv").read_bytes()
    assert sorted(os.listdir(tmp_path)) == ["a.csv", "b.csv"]


def test_write_errors(tmp_path):
    good = (JOINTS, np.zeros((2, 3)), np.zeros((2, 1, 3)))
    missing_dir = tmp_path / "nowhere" / "out.csv"
    with pytest.raises(OutputError, match="nowhere.*does not exist"):
        write_measurements(missing_dir, *good)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match="afile"):
        write_measurements(tmp_path / "afile" / "out.csv", *good)
    (tmp_path / "adir").mkdir()
    with pytest.raises(OutputError, match="adir"):
        write_measurements(tmp_path / "adir", *good)  # os.replace onto a directory fails
    assert sorted(os.listdir(tmp_path)) == ["adir", "afile"]
    assert os.listdir(tmp_path / "adir") == []

    bad = [
        dict(joint_positions=np.zeros((2, 2))),
        dict(joint_positions=np.array([[0, 0, np.nan]] * 2)),
        dict(points=np.zeros((2, 3))),
        dict(points=np.array([[[0, np.nan, 0]]] * 2)),
        dict(points=np.array([[[0, np.inf, 0]]] * 2)),
        dict(orientations=np.ones((2, 1, 4))),
        dict(extra_columns={"j1": [1, 2]}),
        dict(extra_columns={"x2": [1, 2]}),
        dict(extra_columns={"note": [1]}),
    ]
    for change in bad:
        kwargs = {"joint_positions": good[1], "points": good[2], **change}
        with pytest.raises(ValueError):
            write_measurements(tmp_path / "out.csv", JOINTS, **kwargs)
    with pytest.raises(ValueError):
        unseen = np.full((2, 1, 3), np.nan)
        write_measurements(tmp_path / "out.csv", JOINTS, good[1], unseen, np.ones((2, 1, 4)) / 2)
    assert not (tmp_path / "out.csv").exists()


# ------------------------------------------------------------------ reading


def test_lenient_syntax(tmp_path):
    text = (
        "\ufeff j1 , j2,j3, x , y ,z,other\r\n"
        "\r\n"
        " 0.1 , -2, 3e-1, 1, 2, 3, whatever\r\n"
        " \t \r\n"
        '1,2,3,,,,"quoted\r\nnewline"\r\n'
        "  \r\n"
        "+.5,5.,-0,4,5,6,\r\n"
        "\r\n\r\n"
    )
    table = read_measurements(write_text(tmp_path, text), JOINTS)
    np.testing.assert_array_equal(table.joint_positions, [[0.1, -2, 0.3], [1, 2, 3], [0.5, 5, 0]])
    np.testing.assert_array_equal(table.points[:, 0], [[1, 2, 3], [np.nan] * 3, [4, 5, 6]])
    np.testing.assert_array_equal(table.lines, [3, 5, 8])
    assert table.ignored_columns == ("other",)
    assert table.orientations is None and table.planes is None
    assert table.rows_without_measurement == 1


def test_plain_tables_read_at_once_as_row_by_row(tmp_path):
    """A table of plain numbers is read in one go; one spaced cell sends it row by row: same table."""
    rng = np.random.default_rng(3)
    values = rng.normal(size=(20, 9))
    rows = [",".join(repr(float(v)) for v in row) for row in values]
    header = "j1,j2,j3,x1,y1,z1,x2,y2,z2\n"
    plain = read_measurements(write_text(tmp_path, header + "\n".join(rows) + "\n", "plain.csv"), JOINTS)
    rows[7] = " " + rows[7]
    spaced = read_measurements(write_text(tmp_path, header + "\n".join(rows) + "\n", "spaced.csv"), JOINTS)
    for a, b in ((plain.joint_positions, spaced.joint_positions), (plain.points, spaced.points), (plain.lines, spaced.lines)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(plain.points[:, 1], values[:, 6:])
    assert not plain.points.flags.writeable and plain.ignored_columns == spaced.ignored_columns == ()


def test_plain_tables_with_quaternions_read_at_once_as_row_by_row(tmp_path):
    """Pose rows of plain numbers too: unit quaternions kept bit for bit, others normalised, as row by row."""
    rng = np.random.default_rng(4)
    values = np.column_stack([rng.normal(size=(30, 6)), rng.normal(size=(30, 4))])
    values[:, 6:] /= np.linalg.norm(values[:, 6:], axis=1)[:, None]
    values[::3, 6:] *= 1.0 + 5e-4  # within the norm tolerance: normalised on reading
    rows = [",".join(repr(float(v)) for v in row) for row in values]
    header = "j1,j2,j3,x,y,z,qx,qy,qz,qw\n"
    plain = read_measurements(write_text(tmp_path, header + "\n".join(rows) + "\n", "plain.csv"), JOINTS)
    rows[4] = " " + rows[4]
    spaced = read_measurements(write_text(tmp_path, header + "\n".join(rows) + "\n", "spaced.csv"), JOINTS)
    for a, b in ((plain.joint_positions, spaced.joint_positions), (plain.points, spaced.points),
                 (plain.orientations, spaced.orientations)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(plain.orientations[1::3, 0], values[1::3, 6:])  # unit ones untouched
    assert not plain.orientations.flags.writeable
    rows[4], rows[9] = rows[4].strip(), ",".join(rows[9].split(",")[:6] + ["0.5", "0.5", "0.5", "0.9"])
    with pytest.raises(DataError, match=r"line 11, .*quaternion norm"):
        read_measurements(write_text(tmp_path, header + "\n".join(rows) + "\n", "bad.csv"), JOINTS)


def test_joint_column_order_and_ignored_joints(tmp_path):
    text = "x,z,y,elbow,shoulder,gripper\n1,3,2,0.2,0.1,9\n"
    table = read_measurements(write_text(tmp_path, text), ["shoulder", "elbow"])
    np.testing.assert_array_equal(table.joint_positions, [[0.1, 0.2]])
    np.testing.assert_array_equal(table.points, [[[1, 2, 3]]])
    assert table.ignored_columns == ("gripper",)


def test_joint_named_like_a_marker_column(tmp_path):
    table = read_measurements(write_text(tmp_path, "x1,x,y,z\n0.5,1,2,3\n"), ["x1"])
    np.testing.assert_array_equal(table.joint_positions, [[0.5]])


def test_planes_count_as_measurements(tmp_path):
    text = "j1,j2,j3,x,y,z,plane\n0,0,0,,,,floor\n0,0,0,,,,\n0,0,0,1,2,3,\n"
    table = read_measurements(write_text(tmp_path, text), JOINTS)
    assert table.planes == ("floor", "", "")
    assert table.rows_without_measurement == 1


def test_quaternions_are_normalised(tmp_path):
    text = "j1,j2,j3,x,y,z,qx,qy,qz,qw\n0,0,0,1,2,3,0,0,0,1.0005\n"
    table = read_measurements(write_text(tmp_path, text), JOINTS)
    np.testing.assert_allclose(table.orientations, [[[0, 0, 0, 1]]], rtol=0, atol=1e-15)


def test_phi_columns_become_quaternions(tmp_path):
    rng = np.random.default_rng(7)
    rpy = rng.uniform(-math.pi, math.pi, size=(10, 2, 3))
    rpy[0, 0] = [0, 0, math.pi / 2]
    rows = []
    for r in range(10):
        cells = ["0", "0", "0", "1", "2", "3", "4", "5", "6"] + [repr(float(v)) for v in rpy[r].ravel()]
        rows.append(",".join(cells))
    header = "j1,j2,j3,x1,y1,z1,x2,y2,z2,phix1,phiy1,phiz1,phix2,phiy2,phiz2"
    table = read_measurements(write_text(tmp_path, "\n".join([header] + rows)), JOINTS)
    q = table.orientations
    assert q.shape == (10, 2, 4)
    np.testing.assert_allclose(q[0, 0], [0, 0, math.sqrt(0.5), math.sqrt(0.5)], atol=1e-15)
    assert (q[..., 3] >= 0).all()
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1, atol=1e-15)
    for r in range(10):
        for k in range(2):
            np.testing.assert_allclose(quaternion_matrix(q[r, k]), rpy_matrix(*rpy[r, k]), atol=1e-12)


def test_orientation_for_some_markers_only(tmp_path):
    text = "j1,j2,j3,x1,y1,z1,x2,y2,z2,qx2,qy2,qz2,qw2\n0,0,0,1,2,3,4,5,6,0,0,1,0\n"
    table = read_measurements(write_text(tmp_path, text), JOINTS)
    np.testing.assert_array_equal(table.orientations, [[[np.nan] * 4, [0, 0, 1, 0]]])


# ------------------------------------------------------------------ read errors


def test_missing_and_unreadable_files(tmp_path):
    expect_error(tmp_path / "absent.csv", "No such file")
    (tmp_path / "folder.csv").mkdir()
    expect_error(tmp_path / "folder.csv", "cannot read")


def test_binary_content(tmp_path):
    (tmp_path / "data.csv").write_bytes(b"j1,j2,j3,x,y,z\n\xff\xfe,1,2\n")
    expect_error(tmp_path / "data.csv", "UTF-8")
    (tmp_path / "data.csv").write_bytes(b"j1,j2,j3,x,y,z\n0,0,0\x00,1,2,3\n")
    expect_error(tmp_path / "data.csv", "NUL")


@pytest.mark.parametrize("text", ["", "\n\n", "\ufeff", "j1,j2,j3,x,y,z\n", "j1,j2,j3,x,y,z\n\n \t\n"])
def test_no_data_rows(tmp_path, text):
    expect_error(write_text(tmp_path, text), "no data rows")


HEADER_ERRORS = [
    ("j1,j2,j3,x,y,z,j2", ["line 1", "'j2'", "more than once"]),
    ("\nj1,j2,j3,x,y,z,,k", ["line 2", "column 7", "empty name"]),
    ("j1,x,y,z", ["line 1", "'j2', 'j3'"]),
    ("j1,j2,j3,a,b", ["line 1", "no marker columns"]),
    ("j1,j2,j3,x,y,z,x1,y1,z1", ["line 1", "'x'", "'x1'", "mix"]),
    ("j1,j2,j3,x1,y1,x2,y2,z2", ["line 1", "'x1', 'y1'", "'z1'"]),
    ("j1,j2,j3,x1,y1,z1,x3,y3,z3", ["line 1", "skip marker 2", "'x2'"]),
    ("j1,j2,j3,x0,y0,z0", ["line 1", "'x0'", "numbered 1"]),
    ("j1,j2,j3,x01,y01,z01", ["line 1", "'x01'"]),
    ("j1,j2,j3,x1,y1,z1,x99999999,y99999999,z99999999", ["line 1", "'x99999999'"]),
    ("j1,j2,j3,x,y,z,qx,qy,qw", ["line 1", "'qz'"]),
    ("j1,j2,j3,x,y,z,phix,phiz", ["line 1", "'phiy'"]),
    ("j1,j2,j3,x,y,z,qx1,qy1,qz1,qw1", ["line 1", "'qx1'", "no position columns"]),
    ("j1,j2,j3,x1,y1,z1,qx2,qy2,qz2,qw2", ["line 1", "'qx2'", "no position columns"]),
    ("j1,j2,j3,x,y,z,qx,qy,qz,qw,phix,phiy,phiz", ["line 1", "'phix'", "both"]),
]


@pytest.mark.parametrize("header, fragments", HEADER_ERRORS)
def test_header_errors(tmp_path, header, fragments):
    expect_error(write_text(tmp_path, header + "\n0,0,0,0,0,0,0,0,0,0,0,0,0,0\n"), *fragments)


ROW_ERRORS = [
    ("1,2,3,4,5\n", ["line 3", "5 cells, expected 6"]),
    ("1,2,3,4,5,6,7\n", ["line 3", "7 cells, expected 6"]),
    ("1,,3,4,5,6\n", ["line 3", "column 'j2'", "empty"]),
    ("1,abc,3,4,5,6\n", ["line 3", "column 'j2'", "'abc'"]),
    ("1,2,inf,4,5,6\n", ["line 3", "column 'j3'", "'inf'"]),
    ("1,2,3,nan,5,6\n", ["line 3", "column 'x'", "'nan'"]),
    ("1,2,3,4,-Infinity,6\n", ["line 3", "column 'y'", "not a finite number"]),
    ("1,2,3,4,5,1e999\n", ["line 3", "column 'z'", "'1e999'"]),
    ("1,2,3,4,5,1_0\n", ["line 3", "column 'z'", "'1_0'"]),
    ("1,2,3,4,5,0x10\n", ["line 3", "column 'z'", "'0x10'"]),
    ("1,2,3,4,,6\n", ["line 3", "marker 1", "'y'"]),
    ('1,2,3,"4\n4",5,6\n', ["line 3", "column 'x'", "'4\\n4'"]),
    ('"\n1",2,3,4,5,6,7\n', ["line 3", "7 cells, expected 6"]),
    ("\n\n1,2,3,4,5,x\n", ["line 5", "column 'z'"]),
    (",,,,,\n", ["line 3", "column 'j1'", "empty"]),  # empty cells are not a blank line
]


@pytest.mark.parametrize("row, fragments", ROW_ERRORS)
def test_row_errors(tmp_path, row, fragments):
    expect_error(write_text(tmp_path, "j1,j2,j3,x,y,z\n0,0,0,0,0,0\n" + row), *fragments)


def test_row_error_with_crlf_and_several_markers(tmp_path):
    text = "j1,j2,j3,x1,y1,z1,x2,y2,z2\r\n0,0,0,1,2,3,,,\r\n0,0,0,1,2,3,4,,\r\n"
    expect_error(write_text(tmp_path, text), "line 3", "marker 2", "'y2', 'z2'")


ORIENTATION_ERRORS = [
    ("1,2,3,0,0,0,1.01", ["line 2", "'qx'", "norm 1.01"]),
    ("1,2,3,0,0,0,0", ["line 2", "'qw'", "norm 0"]),
    ("1,2,3,0,,0,1", ["line 2", "orientation of marker 1", "'qy'"]),
    ("1,2,3,0,0,0,abc", ["line 2", "column 'qw'", "'abc'"]),
    (",,,0,0,0,1", ["line 2", "'qx'", "position is empty"]),
]


@pytest.mark.parametrize("row, fragments", ORIENTATION_ERRORS)
def test_orientation_errors(tmp_path, row, fragments):
    expect_error(write_text(tmp_path, "j1,j2,j3,x,y,z,qx,qy,qz,qw\n0,0,0," + row + "\n"), *fragments)


def test_phi_cells_must_be_finite(tmp_path):
    text = "j1,j2,j3,x,y,z,phix,phiy,phiz\n0,0,0,1,2,3,0,0,nan\n"
    expect_error(write_text(tmp_path, text), "line 2", "column 'phiz'")


def test_oversized_field(tmp_path):
    text = "j1,j2,j3,x,y,z\n0,0,0,0,0,0\n" + '"' + "1" * 200_000 + '",0,0,0,0,0\n'
    expect_error(write_text(tmp_path, text), "line 3")


# ------------------------------------------------------------------ fuzzing

CSV_ALPHABET = st.sampled_from(list("j123xyzqwphiplane,,,,\n\n\r\"  .-+e0123456789nanif\ufeff\x00\xe9"))


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")  # module scope: hypothesis reruns the test body, not fixtures


def read_or_data_error(directory: Path, data: bytes) -> None:
    path = directory / "fuzz.csv"
    path.write_bytes(data)
    try:
        table = read_measurements(path, JOINTS)
    except DataError as e:
        assert "\n" not in str(e) and "fuzz.csv" in str(e)
    else:
        assert isinstance(table, MeasurementTable)
        assert table.points.shape == (table.n_rows, table.n_markers, 3)
        assert np.isfinite(table.joint_positions).all()


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_fuzz_bytes(fuzz_dir, data):
    read_or_data_error(fuzz_dir, data)


@settings(max_examples=200, deadline=None)
@given(st.text(CSV_ALPHABET, max_size=200))
def test_fuzz_csv_like_text(fuzz_dir, body):
    read_or_data_error(fuzz_dir, body.encode("utf-8"))


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from(["j1,j2,j3,x,y,z", "j1,j2,j3,x1,y1,z1,x2,y2,z2,plane", "j3,j1,j2,x,y,z,qx,qy,qz,qw,phix"]),
    st.text(CSV_ALPHABET, max_size=200),
)
def test_fuzz_rows_after_valid_header(fuzz_dir, header, body):
    read_or_data_error(fuzz_dir, (header + "\n" + body).encode("utf-8"))


#: Every number a table may hold: finite, and no larger than any robot (MAX_MAGNITUDE, m or rad).
finite = st.floats(min_value=-MAX_MAGNITUDE, max_value=MAX_MAGNITUDE, allow_nan=False)


@st.composite
def tables(draw):
    n_rows = draw(st.integers(1, 8))
    n_markers = draw(st.integers(1, 4))
    n_joints = draw(st.integers(0, 4))
    size = n_rows * (n_joints + 3 * n_markers)
    flat = np.array(draw(st.lists(finite, min_size=size, max_size=size)), dtype=float)
    q = flat[: n_rows * n_joints].reshape(n_rows, n_joints)
    p = flat[n_rows * n_joints :].reshape(n_rows, n_markers, 3)
    seen = draw(st.lists(st.booleans(), min_size=n_rows * n_markers, max_size=n_rows * n_markers))
    p[~np.array(seen, dtype=bool).reshape(n_rows, n_markers)] = np.nan
    o = None
    if draw(st.booleans()):
        o = random_quaternions(np.random.default_rng(draw(st.integers(0, 2**32 - 1))), (n_rows, n_markers))
        o[np.isnan(p[..., 0])] = np.nan
    return tuple(f"joint_{i}" for i in range(n_joints)), q, p, o


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tables())
def test_fuzz_round_trip(fuzz_dir, table):
    names, q, p, o = table
    path = fuzz_dir / "round_trip.csv"
    write_measurements(path, names, q, p, o)
    back = read_measurements(path, names)
    np.testing.assert_array_equal(back.joint_positions, q)
    np.testing.assert_array_equal(back.points, p)
    if o is None:
        assert back.orientations is None
    else:
        np.testing.assert_array_equal(back.orientations, o)
    assert back.rows_without_measurement == int(np.isnan(p).all(axis=(1, 2)).sum())


@pytest.mark.parametrize("cell, column", [("1e300", "y"), ("-2e6", "j2"), ("1000000.5", "x")])
@pytest.mark.parametrize("plane", [False, True])  # the fast parse and the row-by-row parse
def test_magnitudes_beyond_any_robot_name_their_line(tmp_path, cell, column, plane):
    header = "j1,j2,x,y,z" + (",plane" if plane else "")
    rows = ["0.1,0.2,1.0,2.0,3.0" + (",A" if plane else "")] * 6
    cells = rows[4].split(",")
    cells[header.split(",").index(column)] = cell
    rows[4] = ",".join(cells)
    path = tmp_path / "big.csv"
    path.write_text("\n".join([header, *rows, ""]))
    with pytest.raises(DataError, match=rf"big\.csv, line 6, column '{column}': {cell} is beyond any robot"):
        read_measurements(path, ["j1", "j2"])


def test_ignored_columns_may_be_large(tmp_path):
    path = tmp_path / "stamped.csv"
    path.write_text("time,j1,x,y,z\n1.7e18,0.1,1,2,3\n")
    assert read_measurements(path, ["j1"]).ignored_columns == ("time",)


# ------------------------------------------------------------------ the plain-text path


def _as_records_give(path: Path, read, *args):
    """``read(path, *args)`` with and without the plain-text path: the table (or the error's message) each."""
    from unittest import mock

    import pincal.io.measurements_csv as measurements_csv
    import pincal.use.targets as targets

    outcomes = []
    for fast in (True, False):
        with mock.patch.object(measurements_csv, "plain_text_table", measurements_csv.plain_text_table if fast
                               else (lambda text: None)), \
                mock.patch.object(targets, "plain_text_table", measurements_csv.plain_text_table if fast
                                  else (lambda text: None)):
            try:
                outcomes.append(read(path, *args))
            except DataError as exc:
                outcomes.append(str(exc))
    return outcomes


def _same(a, b) -> None:
    assert type(a) is type(b), (a, b)
    if isinstance(a, str):
        assert a == b
        return
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.flags.writeable == y.flags.writeable, name
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert x == y, name


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"])
@pytest.mark.parametrize("last", [True, False])
def test_plain_text_tables_read_as_their_records(tmp_path, end, last):
    """Every line ending, with or without the last one, a BOM: the plain-text path gives the records' table."""
    from pincal.io.measurements_csv import plain_text_table

    values = np.random.default_rng(5).normal(size=(12, 10))
    values[:, 6:] /= np.linalg.norm(values[:, 6:], axis=1)[:, None]
    text = end.join(["j1,j2,j3,x,y,z,qx,qy,qz,qw", *(",".join(map(repr, row)) for row in values.tolist())])
    header, read = plain_text_table(text + end * last)
    assert header == "j1,j2,j3,x,y,z,qx,qy,qz,qw".split(",")
    np.testing.assert_array_equal(read, values)
    path = tmp_path / "plain.csv"
    path.write_bytes(b"\xef\xbb\xbf" + (text + end * last).encode())
    fast, slow = _as_records_give(path, read_measurements, JOINTS)
    _same(fast, slow)
    np.testing.assert_array_equal(fast.lines, np.arange(2, 14))


@pytest.mark.parametrize("text", [
    "j1,j2,j3,x,y,z\n1,2,3,4,5,6\n\n1,2,3,4,5,6\n",  # a blank line: the rows' lines are not 2..N+1
    '"j1",j2,j3,x,y,z\n1,2,3,4,5,6\n',  # a quoted header
    "j1,j2,j3,x,y,z\n1,2,3,4,5,6,7\n1,2,3,4,5\n",  # ragged rows whose cells add up
    "j1,j2,j3,x,y,z\n1,2,3,4,5,\n",  # an empty cell
    "j1,j2,j3,x,y,z\n1,2,3,4,5,-\n",  # a lone sign
    "j1,j2,j3,x,y,z\n1,2,3,4,5,1e999\n",  # not finite
    "j1,j2,j3,x,y,z\n1,2,3,4,5, 6\n",  # a space
    "j1,j2,j3,x,y,z",  # no data line
    "\nj1,j2,j3,x,y,z\n1,2,3,4,5,6\n",  # the header not on the first line
])
def test_plain_text_path_declines_what_only_records_tell(tmp_path, text):
    from pincal.io.measurements_csv import plain_text_table

    assert plain_text_table(text) is None
    fast, slow = _as_records_give(write_text(tmp_path, text), read_measurements, JOINTS)
    _same(fast, slow)


PLAIN_ALPHABET = st.sampled_from(list("0123456789.eE+-,,,,\n\n\r \""))
NEAR_NUMBERS = st.sampled_from(["1.5", "-0.25", "3e-2", "1e7", "", " 1", "-", '"2"', "nan", "1_0"])


@st.composite
def near_plain_tables(draw):
    """A header, then rows mostly as wide as it of mostly numbers: what the plain-text path takes or declines."""
    header = draw(st.sampled_from(["j1,j2,j3,x,y,z", "j1,j2,j3,x1,y1,z1,x2,y2,z2,t", "j1,j2,j3,x,y,z,qx,qy,qz,qw",
                                   "j1,j2,j3,x,y,z,payload", "j1,j2,j3,x,y,z,plane", "j1,j2,j3,x,y,z,phix,phiy,phiz"]))
    width = header.count(",") + 1
    cell = st.one_of(finite.map(repr), finite.map(repr), NEAR_NUMBERS, st.text(PLAIN_ALPHABET, max_size=4))
    number = st.floats(-1.0, 1.0).map(repr)
    rows = draw(st.lists(st.one_of(st.lists(number, min_size=width, max_size=width),
                                   st.lists(cell, min_size=width, max_size=width),
                                   st.lists(cell, min_size=1, max_size=width + 1)), max_size=6))
    return header, rows, draw(st.sampled_from(["\n", "\r\n"])), draw(st.booleans())


@settings(max_examples=300, deadline=None)
@given(near_plain_tables())
def test_fuzz_plain_text_path_agrees_with_records(fuzz_dir, table):
    """Near-plain tables (numbers, stray signs, spaces, quotes, blank and ragged lines): the same table or error."""
    header, rows, end, last = table
    path = fuzz_dir / "plain.csv"
    path.write_bytes((end.join([header, *(",".join(row) for row in rows)]) + end * last).encode())
    fast, slow = _as_records_give(path, read_measurements, JOINTS)
    _same(fast, slow)


@pytest.mark.parametrize("kind", ["joints", "poses", "seeded poses", "rpy poses"])
@pytest.mark.parametrize("change", [None, "blank line", "spaced cell", "beyond any robot", "degrees", "CRLF",
                                    "empty cell", "unit quaternion off"])
def test_target_tables_read_by_the_plain_text_path_as_by_their_records(tmp_path, kind, change):
    """``pincal compensate``'s targets: the same table, or the same error, with and without the plain-text path."""
    from pincal.model.robot import load_robot
    from pincal.use.targets import read_targets

    robot = load_robot("ur10", "tool0")
    rng = np.random.default_rng(6)
    joints = rng.uniform(-1.0, 1.0, size=(9, robot.n_joints))
    quaternions = random_quaternions(rng, (9,))
    poses = np.column_stack([rng.uniform(-0.5, 0.5, size=(9, 3)),
                             rng.uniform(-1.0, 1.0, size=(9, 3)) if kind == "rpy poses" else quaternions])
    header = {"joints": list(robot.joint_names), "poses": ["x", "y", "z", "qx", "qy", "qz", "qw"],
              "rpy poses": ["x", "y", "z", "phix", "phiy", "phiz"]}.get(kind, [*robot.joint_names, "x", "y", "z", "qx",
                                                                                 "qy", "qz", "qw"])
    values = joints if kind == "joints" else poses if kind != "seeded poses" else np.column_stack([joints, poses])
    rows = [[repr(v) for v in row] for row in values.tolist()]
    if change == "spaced cell":
        rows[3][1] = " " + rows[3][1]
    elif change == "beyond any robot":
        rows[4][2] = "2e6"
    elif change == "degrees":
        rows[5][0] = "170.0"
    elif change == "empty cell":
        rows[2][1] = ""
    elif change == "unit quaternion off" and kind in ("poses", "seeded poses"):
        rows[6][-1] = "5.0"
    lines = [",".join(header), *(",".join(row) for row in rows)]
    if change == "blank line":
        lines.insert(4, "")
    path = tmp_path / "targets.csv"
    path.write_bytes(("\r\n" if change == "CRLF" else "\n").join(lines).encode() + b"\n")
    fast, slow = _as_records_give(path, read_targets, robot)
    _same(fast, slow)
