"""Commands that use a calibration on the robot: ``compensate``, ``dh``, ``validate``.

Each takes the JSON report of ``pincal calibrate`` as its CALIBRATION
(see :mod:`pincal.use.calibration_file`). Kept apart from :mod:`pincal.cli.main`,
which adds these parsers with :func:`add_parsers`; the same exit statuses
and ``error:`` lines apply.
"""

from __future__ import annotations

import argparse
import sys

from pincal.cli.arguments import EXIT_NOT_CONVERGED, EXIT_OK

_CALIBRATION_HELP = "the report (JSON) that pincal calibrate wrote"


def add_parsers(commands) -> None:
    """Add the ``compensate``, ``dh`` and ``validate`` sub-commands."""
    _compensate_parser(commands)
    _dh_parser(commands)
    _validate_parser(commands)


def _calibration_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("calibration", metavar="CALIBRATION", help=_CALIBRATION_HELP)
    parser.add_argument("--urdf", metavar="NOMINAL.urdf",
                        help="the nominal URDF, if it moved since the calibration (it must be the same file)")


# ----------------------------------------------------------------------------- compensate


def _compensate_parser(commands) -> None:
    com = commands.add_parser(
        "compensate", help="joint commands that make the calibrated robot reach nominal targets",
        epilog="examples:\n"
        "  pincal compensate report.json --targets program.csv --out commands.csv\n"
        "  pincal compensate report.json --targets poses.csv --out commands.csv --frame measurement\n"
        "  pincal compensate report.json --targets path.csv --out commands.csv --seed-from previous \\\n"
        "      --start 0,-1.2,1.5,0,1.2,0\n"
        "exit status: 0 every target reached, 1 some not (the others are written), 2 bad input\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _calibration_arguments(com)
    com.add_argument("--targets", required=True, metavar="T.csv",
                     help="joint targets (one column per chain joint) or tool poses (x,y,z,qx,qy,qz,qw)")
    com.add_argument("--out", required=True, metavar="C.csv", help="commands, corrections and residuals to write")
    com.add_argument("--frame", choices=("base", "measurement"),
                     help="pose targets: given in the robot base (URDF root) frame (default) or the measurement frame")
    com.add_argument("--seed-from", choices=("columns", "previous"),
                     help="pose targets: start each row from its joint columns (default when present) or from "
                     "the previous row's command (a path)")
    com.add_argument("--start", metavar="Q1,...,Qn", help="pose targets, --seed-from previous: the first row's seed")
    com.add_argument("--report", metavar="SUMMARY.json", help="also write the summary as JSON")
    com.add_argument("--quiet", action="store_true", help="print nothing but errors and unreached rows")
    com.set_defaults(run=_run_compensate)


def _run_compensate(args) -> int:
    from pincal.use.calibration_file import read_calibration
    from pincal.report.compensation import compensation_dict, compensation_text
    from pincal.io.outputs import Outputs
    from pincal.io.strict_json import strict_json
    from pincal.use.targets import format_commands, read_targets

    calibrated = read_calibration(args.calibration, args.urdf)
    inputs = [args.calibration, args.targets, *calibrated.robot.input_files]
    with Outputs(inputs=inputs) as outputs:
        out = outputs.file(args.out, "--out")
        report = outputs.file(args.report, "--report") if args.report else None
        table = read_targets(args.targets, calibrated.robot)
        if table.ignored_columns:
            print(f"note: ignoring columns {', '.join(table.ignored_columns)} of {args.targets}", file=sys.stderr)
        compensation = _compensation(calibrated, table, args)
        summary = compensation_dict(compensation, calibrated.robot, table.lines, table.kind)
        outputs.write(out, format_commands(calibrated.joint_names, compensation, table.lines))
        if report is not None:
            outputs.write(report, strict_json(summary).encode())
        outputs.commit()
    for row in summary["not_reached"]:
        print(f"{args.targets}, line {row['line']}: not reached: {row['reason']}", file=sys.stderr)
    if not args.quiet:
        print(compensation_text(summary, args.targets, args.out))
    missed = len(summary["not_reached"])
    if missed:
        print(f"error: {missed} of {summary['rows']} targets not reached (lines above); the other "
              f"{summary['reached']} are in {args.out}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _compensation(calibrated, table, args):
    """Compensate joint targets, or solve pose targets with the seeds the flags ask for."""
    from pincal.use.compensation import compensate, poses_from_xyz_quaternion, solve_pose
    from pincal.errors import PincalError

    if table.kind == "joints":
        flags = (("--frame", args.frame), ("--seed-from", args.seed_from), ("--start", args.start))
        given = [flag for flag, value in flags if value is not None]
        if given:
            raise PincalError(f"{', '.join(given)}: only for pose targets, and {args.targets} holds joint targets")
        return compensate(calibrated, table.joint_positions)
    poses = poses_from_xyz_quaternion(table.positions, table.quaternions)
    frame = args.frame or "base"
    seed = args.seed_from or ("columns" if table.joint_positions is not None else "previous")
    if seed == "columns":
        if table.joint_positions is None:
            raise PincalError(f"--seed-from columns: {args.targets} has no joint columns to seed from")
        if args.start is not None:
            raise PincalError("--start goes with --seed-from previous (each row has its seed columns)")
        return solve_pose(calibrated, poses, table.joint_positions, frame)
    if args.start is not None:
        start = _joint_list(args.start, calibrated.robot, "--start")
    elif table.joint_positions is not None:
        start = table.joint_positions[0]
    else:
        raise PincalError(f"--seed-from previous needs --start Q1,...,Q{calibrated.robot.n_joints} "
                          "(the first row's seed), "
                          f"or joint columns in {args.targets}")
    return solve_pose(calibrated, poses, start, frame, continuity=True)


def _joint_list(text: str, robot, flag: str):
    import numpy as np

    from pincal.errors import PincalError

    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        values = np.zeros(0)
    if values.size != robot.n_joints or not np.all(np.isfinite(values)):
        raise PincalError(f"{flag} takes {robot.n_joints} comma-separated joint values "
                          f"({', '.join(robot.joint_names)}), not '{text}'")
    return values


# ----------------------------------------------------------------------------- dh


def _dh_parser(commands) -> None:
    dh = commands.add_parser(
        "dh", help="the calibrated geometry as a DH table (classic or modified), checked by forward kinematics",
        epilog="examples:\n  pincal dh report.json --out ur10_dh.yaml\n"
        "  pincal dh report.json --convention modified --units mm-deg --out ur10_mdh.json\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _calibration_arguments(dh)
    dh.add_argument("--out", required=True, metavar="DH.yaml", help="the table to write (.yaml, .yml or .json)")
    dh.add_argument("--convention", choices=("classic", "modified"), default="classic",
                    help="classic (distal) or modified (proximal, Craig) DH (default classic)")
    dh.add_argument("--units", choices=("m-rad", "mm-deg"), default="m-rad",
                    help="metres and radians (default) or millimetres and degrees")
    dh.add_argument("--geometry", choices=("alone", "whole"), default="alone",
                    help="alone (default): the geometry best used without joint errors, as the calibrated URDF "
                    "holds it; whole: the whole model's geometry, exact only with its joint correction")
    dh.add_argument("--quiet", action="store_true", help="print nothing but errors")
    dh.set_defaults(run=_run_dh)


def _run_dh(args) -> int:
    from pincal.use.dh import dh_table
    from pincal.errors import PincalError
    from pincal.use.calibration_file import read_calibration
    from pincal.report.dh_table import dh_document, dh_text
    from pincal.io.outputs import Outputs
    from pincal.io.documents import check_document_path, document_bytes

    check_document_path(args.out, "--out")
    calibrated = read_calibration(args.calibration, args.urdf)
    with Outputs(inputs=[args.calibration, *calibrated.robot.input_files]) as outputs:
        out = outputs.file(args.out, "--out")
        kind = calibrated.correction.as_document()["kind"]
        geometry = args.geometry
        if geometry == "alone" and kind != "none" and calibrated.geometry_alone is None:
            geometry = "whole"  # a report of an older pincal: it holds the whole model only
            print(f"note: {args.calibration} holds no geometry_alone (calibrate again to get it): the table holds "
                  "the whole model's geometry", file=sys.stderr)
        chosen = calibrated.alone() if geometry == "alone" else calibrated
        try:
            table = dh_table(chosen, args.convention)
        except PincalError as exc:
            raise PincalError(f"{args.calibration}: {exc}") from None
        robot = calibrated.robot
        document = dh_document(table, args.units, robot.source, robot.tool_frame, args.calibration, kind, geometry)
        outputs.write(out, document_bytes(document, args.out))
        outputs.commit()
    if not args.quiet:
        print(dh_text(document))
        print(f"wrote {args.out}")
    return EXIT_OK


# ----------------------------------------------------------------------------- validate


def _validate_parser(commands) -> None:
    val = commands.add_parser(
        "validate", help="ISO 9283-style accuracy (AP, RP) of the calibrated and the nominal model on new measurements; "
        "held-out torques of a dynamics report",
        epilog="examples:\n  pincal validate report.json --data validation.csv\n"
        "  pincal validate dyn.json --data recording.csv --predictions predictions.csv\n"
        "  pincal validate report.json --data validation.csv --report accuracy.json --html accuracy.html\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _calibration_arguments(val)
    val.add_argument("--data", required=True, metavar="V.csv",
                     help="measurements in the calibration's format; rows with the same readings visit one target")
    val.add_argument("--report", metavar="ACCURACY.json", help="also write the figures as JSON")
    val.add_argument("--html", metavar="ACCURACY.html", help="also write a self-contained HTML page")
    val.add_argument("--same-target", type=float, default=1e-4, metavar="TOL",
                     help="rows whose readings all agree within TOL [rad, m] visit the same target (default 1e-4)")
    val.add_argument("--register", nargs="?", const="base", metavar="base|tool|base,tool",
                     help="refit per model on this data, before judging: base, the measurement frame's placement "
                     "(the instrument moved; the default of a bare --register), tool, the marker points (re-mounted), "
                     "or both (another session)")
    val.add_argument("--units", choices=("m", "mm"), default="m",
                     help="lengths in the data file: m (default) or mm (converted)")
    val.add_argument("--angles", choices=("rad", "deg"), default="rad",
                     help="angles in the data file: rad (default) or deg (converted)")
    val.add_argument("--quiet", action="store_true", help="print nothing but errors")
    from pincal.cli.dynamics import add_validate_arguments

    add_validate_arguments(val)
    val.set_defaults(run=_run_validate)


def _validation_table(args, robot):
    """The validation file in metres and radians, refused where its substance looks wrong (as calibrate's)."""
    from pincal.errors import PincalError
    from pincal.io.measurements_csv import read_measurements
    from pincal.io.units import Units
    from pincal.measurements.checks import substance_problems

    units = Units(args.units, args.angles)
    table = units.to_si(robot, read_measurements(args.data, robot.joint_names, rpy_unit=units.angle_scale))
    problems = substance_problems(robot, table)
    if problems:
        raise PincalError(problems[0])
    return table


def _run_validate(args) -> int:
    from dataclasses import replace

    from pincal.fit.session_registration import parse_parts, register_session
    from pincal.use.accuracy import accuracy
    from pincal.errors import PincalError
    from pincal.report.accuracy import accuracy_dict, accuracy_html, accuracy_text
    from pincal.use.calibration_file import read_calibration
    from pincal.io.outputs import Outputs
    from pincal.io.strict_json import strict_json
    from pincal.cli.dynamics import is_dynamics_report, run_validate

    if is_dynamics_report(args.calibration):  # a report of pincal dynamics: held-out torques
        return run_validate(args)
    if args.predictions:
        raise PincalError(f"--predictions is for dynamics reports; {args.calibration} is not one")
    parts = parse_parts(args.register) if args.register is not None else ()
    calibrated = read_calibration(args.calibration, args.urdf)
    with Outputs(inputs=[args.calibration, args.data, *calibrated.robot.input_files]) as outputs:
        report = outputs.file(args.report, "--report") if args.report else None
        page = outputs.file(args.html, "--html") if args.html else None
        table = _validation_table(args, calibrated.robot)
        if table.ignored_columns:
            print(f"note: ignoring columns {', '.join(table.ignored_columns)} of {args.data}", file=sys.stderr)
        try:
            registered = register_session(calibrated, table.joint_positions, table.points, parts)
            result = replace(accuracy(registered, table.joint_positions, table.points, args.same_target),
                             refitted=parts, registered=bool(parts))
        except PincalError as exc:
            raise PincalError(f"{args.data}: {exc}") from None
        summary = accuracy_dict(result, {"calibration": args.calibration, "data": args.data,
                                         "same_target": args.same_target}, table.lines)
        if report is not None:
            outputs.write(report, strict_json(summary).encode())
        if page is not None:
            title = f"pincal accuracy: {calibrated.robot.source} on {args.data}"
            outputs.write(page, accuracy_html(summary, result, title).encode("utf-8"))
        outputs.commit()
    if not args.quiet:
        print(accuracy_text(summary, args.data))
    return EXIT_OK
