"""``pincal import-bag``: a ROS bag of a calibration run -> a measurement CSV, and what was dropped and why."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from pincal.records import dataclass
from pincal.errors import DataError
from pincal.io.bags import read_bag
from pincal.io.files import check_outputs, write_atomically
from pincal.io.measurements_csv import measurements_bytes
from pincal.campaigns.still_phases import Recording, StillRows, StillSettings, still_rows

#: Name of the CSV column holding each row's time in the recording [s] (calibrate ignores it).
TIME_COLUMN = "t"
#: Dropped phases listed one by one; more are counted.
LISTED = 20


@dataclass(frozen=True)
class BagImport:
    """What :func:`import_bag` read and wrote."""

    recording: Recording
    rows: StillRows
    settings: StillSettings


def import_bag(
    bag: str | os.PathLike,
    joints_topic: str,
    measure: Sequence[str],
    out: str | os.PathLike,
    settings: StillSettings = StillSettings(),
) -> BagImport:
    """Read ``bag``, make one row per still phase and write them to ``out`` (the ``pincal calibrate`` format).

    The CSV holds every recorded joint, the markers ``x, y, z`` (``x1 ..
    zK``) or the pose ``x, y, z, qx, qy, qz, qw``, and a column ``t``: the
    middle of the row's still phase [s from the recording's start].

    Raises:
        DataError: See :func:`pincal.io.bags.read_bag`; or no still phase
            gave a row (the reasons are in the message).
        OutputError: ``out`` is the bag or cannot be written.
    """
    check_outputs([out], [bag])
    result, table = bag_table(bag, joints_topic, measure, settings)
    write_atomically(out, table)
    return result


def bag_table(
    bag: str | os.PathLike, joints_topic: str, measure: Sequence[str], settings: StillSettings = StillSettings()
) -> tuple[BagImport, bytes]:
    """What :func:`import_bag` reads, and the CSV file it writes (as bytes, for a run's outputs)."""
    recording = read_bag(bag, joints_topic, measure)
    rows = still_rows(recording, settings)
    if rows.n_rows == 0:
        reasons = sorted({d.reason for d in rows.dropped})
        why = "; ".join(reasons[:3]) if reasons else "the joints never stood still"
        raise DataError(f"{bag}: no still phase gave a row ({why})")
    times = [round(p.time, 6) for p in rows.phases]
    table = measurements_bytes(rows.joint_names, rows.joint_positions, rows.points, rows.orientations,
                               extra_columns={TIME_COLUMN: times})
    return BagImport(recording, rows, settings), table


def import_summary(result: BagImport, out: str) -> list[str]:
    """Lines for the terminal: what was read, the still phases, the rows written, what was dropped and why."""
    recording, rows, s = result.recording, result.rows, result.settings
    joints = recording.joints
    readings = max(j.times.size for j in joints)
    measured = ", ".join(
        f"{m.times.size} samples of {m.source} ({'a frame' if m.is_pose else 'a point'} in '{m.frame or '(no frame_id)'}')"
        for m in recording.measured
    )
    lines = [
        f"read {recording.source}: {readings} readings of {len(joints)} joints, {measured}",
        f"still phases: joints below {s.speed:g} rad/s (m/s) over {s.window:g} s for {s.min_duration:g} s or more, "
        f"{s.settle:g} s left out at each end; measurements matched to the joints within ±{s.tolerance:g} s",
    ]
    joint_counts = [p.joint_samples for p in rows.phases]
    measure_counts = [c for p in rows.phases for c in p.measurement_samples if c]
    lines.append(
        f"wrote {rows.n_rows} rows to {out}: averages of {int(np.median(joint_counts))} joint readings and "
        f"{int(np.median(measure_counts))} measurement samples per row (median), largest measurement spread "
        f"in a row {max(p.spread for p in rows.phases) * 1e3:.3g} mm"
    )
    for k, m in enumerate(recording.measured):
        unseen = sum(1 for p in rows.phases if p.measurement_samples[k] == 0)
        if unseen:
            lines.append(f"{m.source}: not seen in {unseen} rows (cells left empty)")
    if rows.dropped:
        lines.append(f"dropped {len(rows.dropped)} still phases:")
        lines += [f"  {d.start:.2f}-{d.end:.2f} s: {d.reason}" for d in rows.dropped[:LISTED]]
        if len(rows.dropped) > LISTED:
            lines.append(f"  ... and {len(rows.dropped) - LISTED} more")
    else:
        lines.append("dropped: nothing")
    lines += [f"note: {n}" for n in recording.notes]
    return lines
