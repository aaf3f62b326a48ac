"""Read a recording CSV for dynamic identification.

File contract
-------------
* UTF-8 (an optional BOM is accepted), comma separated, header in the first line, whitespace
  around cells stripped, lines of only whitespace skipped.
* ``time`` [s], strictly increasing (the clock may jitter). A file without it takes its
  sample rate from the caller (``FILE:rate=HZ``), and the report says the rate was stated.
* One column per chain joint, named exactly as in the URDF: its position [rad, m] (motor
  angles when the transmission says so).
* Per joint, optional: ``<joint>.velocity`` [rad/s, m/s] (checked against the positions, not
  used), ``<joint>.effort`` [N m, N] (joint torque), or ``<joint>.current`` (a motor-side
  signal, converted with the drive gains, gear ratios and coupling), and
  ``<joint>.model_effort`` [N m, N] (the controller's own model torque, for comparison).
  A file holds ``.effort`` or ``.current`` columns, not both kinds.
* Every cell of a column that is present is a finite number of magnitude at most 1e6; but an
  ``.effort`` (or ``.current``) column may be empty in every row: nothing recorded (a planned
  trajectory, ``pincal plan --trajectory``), as if it were absent.
* Columns of joints outside the chain, and any other column, are ignored and named in the notes.

Every problem raises :class:`~pincal.errors.DataError` naming the file, the 1-based line and the column.
"""

from __future__ import annotations

import io
import os
import numpy as np

from pincal.dynamics.recording import TorqueRecording
from pincal.dynamics.transmission import Transmission
from pincal.errors import DataError
from pincal.io.guarded import read_bytes

#: Column suffixes per chain joint, and what they hold.
SUFFIXES = ("velocity", "effort", "current", "model_effort")
_MAX_MAGNITUDE = 1e6


def read_recording(path: str | os.PathLike, transmission, rate: float | None = None,
                   require_torques: bool = True) -> TorqueRecording:
    """Read ``path`` (see the module's contract) through ``transmission``.

    Args:
        path: The CSV file.
        transmission: Chain joints, gears and drive gains (:class:`~pincal.dynamics.transmission.Transmission`),
            or a :class:`~pincal.model.robot.Robot` (its chain, no gears).
        rate: Sample rate [Hz] for a file without a ``time`` column (then required).
        require_torques: False for a trajectory file (positions only; its torques are NaN).

    Raises:
        DataError: What is wrong, with the line and column.
    """
    source = os.fspath(path)
    if not isinstance(transmission, Transmission):
        transmission = Transmission.direct(transmission.joint_names)
    try:
        text = read_bytes(path, source, "recording").decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(f"{source}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    lines = text.splitlines()
    numbered = [(k + 1, line) for k, line in enumerate(lines) if line.strip()]
    if not numbered:
        raise DataError(f"{source}: empty file (a header line is needed: time, one column per chain joint, "
                        "<joint>.effort ...)")
    header_line, header_text = numbered[0]
    header = [cell.strip() for cell in header_text.split(",")]
    rows = numbered[1:]
    header, rows, unrecorded = _without_empty_torque_columns(header, rows, transmission.joint_names)
    if unrecorded and require_torques and not any(n.endswith((".effort", ".current")) for n in header):
        raise DataError(f"{source}: every torque cell is empty ({unrecorded[0]} ...): a trajectory to be recorded, "
                        "not a recording")
    columns = _columns(header, source, header_line, transmission.joint_names, require_torques)
    if not rows:
        raise DataError(f"{source}: no samples after the header")
    table = _numbers(rows, len(header), header, source)
    file_lines = np.array([number for number, _ in rows])
    return _recording(source, table, file_lines, columns, transmission, rate)


def _without_empty_torque_columns(header: list[str], rows: list[tuple[int, str]], joints: tuple[str, ...]):
    """``.effort`` and ``.current`` columns with every cell empty (a planned trajectory, nothing measured yet) left
    out: (header, rows, the names left out). A column empty in some rows only stays, and is refused there."""
    torque = [i for i, name in enumerate(header) if name.rpartition(".")[0] in joints
              and name.rpartition(".")[2] in ("effort", "current")]
    if not torque or not rows:
        return header, rows, []
    first = rows[0][1].split(",")
    candidates = [i for i in torque if i < len(first) and not first[i].strip()]
    if not candidates:  # (a recording: nothing to look at further)
        return header, rows, []
    split = [line.split(",") for _, line in rows]
    if any(len(cells) != len(header) for cells in split):  # (refused below, with the line)
        return header, rows, []
    empty = {i for i in candidates if all(not cells[i].strip() for cells in split)}
    if not empty:
        return header, rows, []
    kept = [i for i in range(len(header)) if i not in empty]
    rows = [(number, ",".join(cells[i] for i in kept)) for (number, _), cells in zip(rows, split)]
    return [header[i] for i in kept], rows, [header[i] for i in sorted(empty)]


def _columns(header: list[str], source: str, line: int, joints: tuple[str, ...], require_torques: bool) -> dict:
    """Where each quantity is: {"time": index or None, "position": {joint: index}, suffix: {joint: index}, "ignored": [...]}."""
    seen: dict[str, int] = {}
    for index, name in enumerate(header):
        if not name:
            raise DataError(f"{source}, line {line}, column {index + 1}: empty column name")
        if name in seen:
            raise DataError(f"{source}, line {line}: column {name!r} appears twice")
        seen[name] = index
    found: dict = {"time": seen.get("time"), "position": {}, **{suffix: {} for suffix in SUFFIXES}, "ignored": []}
    for name, index in seen.items():
        if name == "time":
            continue
        joint, dot, suffix = name.rpartition(".")
        if name in joints:
            found["position"][name] = index
        elif dot and joint in joints and suffix in SUFFIXES:
            found[suffix][joint] = index
        else:
            found["ignored"].append(name)
    missing = [j for j in joints if j not in found["position"]]
    if missing:
        raise DataError(f"{source}, line {line}: no position column for chain joint{'s' if len(missing) > 1 else ''} "
                        f"{', '.join(missing)} (a column named as the joint in the URDF)")
    if require_torques and not found["effort"] and not found["current"]:
        raise DataError(f"{source}, line {line}: no effort columns: give <joint>.effort [N m, N] or <joint>.current "
                        "(with --drive-gains) for the chain joints")
    if found["effort"] and found["current"]:
        raise DataError(f"{source}, line {line}: both .effort and .current columns: a file holds joint torques "
                        "or motor signals, not both")
    return found


def _numbers(rows: list[tuple[int, str]], width: int, header: list[str], source: str) -> np.ndarray:
    """(N, width) floats; the first bad cell is named with its line and column."""
    body = "\n".join(line for _, line in rows)
    try:
        table = np.loadtxt(io.StringIO(body), delimiter=",", dtype=float, ndmin=2, comments=None)
    except ValueError:
        table = None
    if table is not None and table.shape[1] == width:
        bad = ~np.isfinite(table) | (np.abs(table) > _MAX_MAGNITUDE)
        if not bad.any():
            return table
    for number, line in rows:  # the slow road, only to say where
        cells = line.split(",")
        if len(cells) != width:
            raise DataError(f"{source}, line {number}: {len(cells)} cells, the header has {width}")
        for k, cell in enumerate(cells):
            where = f"{source}, line {number}, column {header[k]!r}"
            try:
                value = float(cell)
            except ValueError:
                raise DataError(f"{where}: {cell.strip()!r} is not a number" if cell.strip()
                                else f"{where}: empty cell") from None
            if not np.isfinite(value):
                raise DataError(f"{where}: {cell.strip()} is not a finite number")
            if abs(value) > _MAX_MAGNITUDE:
                raise DataError(f"{where}: {cell.strip()} is beyond any robot (magnitudes above 1e6 are refused)")
    raise DataError(f"{source}: cannot read the numbers")  # (loadtxt refused what float() reads: not expected)


def _recording(source: str, table: np.ndarray, lines: np.ndarray, columns: dict, transmission: Transmission,
               rate: float | None) -> TorqueRecording:
    joints = transmission.joint_names
    n_samples = table.shape[0]
    if columns["time"] is not None:
        if rate is not None:
            raise DataError(f"{source}: has a time column: rate= is for files without one")
        times = table[:, columns["time"]]
        step = np.diff(times)
        if np.any(step <= 0):
            k = int(np.argmax(step <= 0))
            raise DataError(f"{source}, line {lines[k + 1]}: time {times[k + 1]:.9g} s is not after the previous "
                            f"sample's {times[k]:.9g} s: samples must be in time order, each time once")
        clock = "recorded"
    else:
        if rate is None:
            raise DataError(f"{source}: no 'time' column: add one [s], or state the sample rate (--data {source}:rate=HZ)")
        times = np.arange(n_samples) / rate
        clock = "stated rate"

    def block(suffix: str) -> np.ndarray | None:
        if suffix != "position" and not columns[suffix]:
            return None
        values = np.full((n_samples, len(joints)), np.nan)
        for k, joint in enumerate(joints):
            index = columns[suffix].get(joint)
            if index is not None:
                values[:, k] = table[:, index]
        return values

    recorded = block("position")
    positions = transmission.joint_positions(recorded)
    notes = []
    if columns["current"]:
        gains = transmission.drive_gains
        needed = [j for j in columns["current"] if gains is None or np.isnan(gains[joints.index(j)])]
        if needed:
            raise DataError(f"{source}: {needed[0]}.current needs a drive gain (--drive-gains {needed[0]}=K: torque "
                            "per unit of the signal, motor side)")
        torques = transmission.joint_torques(block("current"))
        notes.append("joint torques from the .current columns: tau = G^T (k * signal)")
    elif columns["effort"]:
        if transmission.drive_gains is not None:
            raise DataError(f"{source}: --drive-gains convert .current columns, and this file holds joint torques "
                            "(.effort)")
        torques = block("effort")
    else:
        torques = np.full((n_samples, len(joints)), np.nan)
    velocities = block("velocity")
    if velocities is not None and transmission.motor_positions:
        velocities = np.linalg.solve(transmission.gear, np.nan_to_num(velocities).T).T
    model = block("model_effort")
    for name, values in (("velocity", velocities), ("model_effort", model)):
        if values is not None and np.isnan(values).any():
            partial = [j for k, j in enumerate(joints) if np.isnan(values[:, k]).all()]
            raise DataError(f"{source}: .{name} columns are given for some chain joints but not for "
                            f"{', '.join(partial)}: give them for every chain joint or none")
    if columns["ignored"]:
        notes.append(f"ignored columns: {', '.join(columns['ignored'])}")
    unmeasured = [j for k, j in enumerate(joints) if np.isnan(torques[:, k]).all()]
    if unmeasured and len(unmeasured) < len(joints):
        notes.append(f"no torque for {', '.join(unmeasured)}: their rows are not fitted")
    return TorqueRecording(source, joints, times, positions, torques, velocities, model, lines, clock,
                           notes=tuple(notes))


def recording_bytes(recording: TorqueRecording) -> bytes:
    """``recording`` in this format: ``time``, positions, ``.velocity`` (if it has them), ``.effort``
    (every number as the shortest text that reads back to the same double)."""
    names = recording.joint_names
    velocities = recording.velocities
    header = ["time", *names, *((f"{j}.velocity" for j in names) if velocities is not None else ()),
              *(f"{j}.effort" for j in names)]
    blocks = [recording.times[:, None], recording.positions, *((velocities,) if velocities is not None else ()),
              recording.torques]
    table = np.hstack(blocks)
    lines = [",".join(header)]
    lines += [",".join(repr(float(v)) for v in row) for row in table]
    return ("\n".join(lines) + "\n").encode()
