"""The ``pincal`` command line: a thin layer over the Python API.

Exit status: 0 success, every output complete and in place; 1 the fit did
not converge (outputs written, see the report); 2 bad input or an output
that cannot be written (one ``error:`` line on stderr, no traceback, no
output); 128 + N killed by signal N (SIGTERM: 143, Ctrl-C: 130), no output
unless all of them were already in place.

Every option is checked before any work (:mod:`pincal.options`), and the
outputs of a run are one transaction (:class:`pincal.io.outputs.Outputs`).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_USER_ERROR = 0, 1, 2

#: BLAS on one thread: its reductions (dot products, J^T r, QR panels) then always add in one order, so
#: the outputs do not depend on OPENBLAS_NUM_THREADS; on pincal's sizes more threads were slower anyway
#: (20,000 rows: 3.4 s on one thread, 5.6 s on two).
_ONE_BLAS_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")

_EPILOG_CALIBRATE = """examples:
  pincal calibrate ur10 --data tracker.csv --tool tool0 --out ur10_cal.urdf --report report.json
  pincal calibrate robot.urdf --data mocap.csv --tool flange --out cal.urdf --report r.json --noise 1e-4
  pincal calibrate ur10 --data day1.csv --data day2.csv:noise=2e-5 --remounted --out cal.urdf --report r.json
  pincal calibrate panda --data fixture.csv --point-distance A,B,0.05 --out cal.urdf --report r.json

--data FILE[:KEY=VALUE,...], keys noise=SIGMA, lever=L, session=NAME, units=m|mm,
angles=rad|deg, pose-direction=frame-in-instrument|instrument-in-frame: each file is a session
(named after the file, or session=NAME; a 'session' column splits a file).
"""


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    if "numpy" not in sys.modules:  # (a caller that loaded numpy already keeps its BLAS threads)
        os.environ.update({name: "1" for name in _ONE_BLAS_THREAD})
    parser = _parser()
    args = parser.parse_args(argv)
    from pincal.errors import PincalError
    from pincal.io.outputs import Terminated
    from pincal.options import check_options

    try:
        check_options(args.command, args)
        return args.run(args)
    except PincalError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Terminated as exc:
        print(f"error: terminated by {exc}", file=sys.stderr)
        return 128 + exc.signum
    except BrokenPipeError:  # output piped into `head`: not an error of ours
        sys.stderr.close()
        return EXIT_OK
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage mistake reported like every other error: one ``error:`` line."""

    def error(self, message: str):
        self.exit(EXIT_USER_ERROR, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    from pincal import __version__

    parser = _Parser(
        prog="pincal",
        description="Kinematic calibration of robot arms: measured tool positions in, corrected URDF out.",
        epilog="start with: pincal demo; then pincal COMMAND --help. Exit status: 0 ok (all outputs written), "
        "1 not converged, 2 bad input (nothing written), 143 terminated (nothing written).",
    )
    parser.add_argument("--version", action="version", version=f"pincal {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    cal = commands.add_parser(
        "calibrate", help="calibrate a robot from measured marker positions", epilog=_EPILOG_CALIBRATE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _robot_arguments(cal)
    cal.add_argument("--data", required=True, action="append", metavar="FILE[:KEY=VALUE,...]",
                     help="measurements CSV (joint columns; x,y,z or x1..zK; qx,qy,qz,qw; plane, point, pair, "
                     "distance, session); repeat for several files / sessions; per-file keys: noise, lever, "
                     "session, pose-direction, units, angles")
    cal.add_argument("--out", required=True, help="corrected URDF to write")
    cal.add_argument("--report", required=True, help="report JSON to write")
    cal.add_argument("--noise", type=float,
                     help="instrument noise per coordinate [m] (default: estimated from the residuals; per file "
                     "FILE:noise=SIGMA, relative weights when the noise is estimated)")
    cal.add_argument(
        "--lever", type=float, default=0.1, help="pose rows: metres that one radian of orientation error weighs (0.1)"
    )
    cal.add_argument("--units", choices=("m", "mm"), default="m",
                     help="lengths in the data files: m (default) or mm (converted; coordinates, distances and "
                     "prismatic joints)")
    cal.add_argument("--angles", choices=("rad", "deg"), default="rad",
                     help="angles in the data files: rad (default) or deg (converted; revolute joints and phix..phiz)")
    cal.add_argument("--force", action="store_true",
                     help="write the outputs even where the data look wrong (units) or the result is worse than nominal")
    cal.add_argument("--pose-direction", choices=("frame-in-instrument", "instrument-in-frame"),
                     default="frame-in-instrument",
                     help="pose rows give the measured frame in the instrument frame (default), or the instrument "
                     "in the measured frame (a wrist camera's view of a fixed board)")
    cal.add_argument("--remounted", action="store_true",
                     help="the markers were re-mounted between sessions: each session gets its own marker points "
                     "(and measured frames)")
    cal.add_argument("--point-distance", action="append", default=[], metavar="A,B,D[,SIGMA]",
                     help="known distance D [m] between fixed points A and B (it fixes the scale), with its "
                     "uncertainty SIGMA [m] (default 1e-6); repeatable")
    cal.add_argument("--scale-bar", action="append", default=[], metavar="J,K,D[,SIGMA]",
                     help="markers J and K (numbers, 1 = marker 1) are D [m] apart on the tool: a scale bar the "
                     "stations or cameras sight (it fixes the scale of bearings); SIGMA [m] default 1e-6; repeatable")
    cal.add_argument("--max-iterations", type=int, default=50, help="iteration cap per stage (default 50)")
    cal.add_argument("--allow-unconverged", action="store_true", help="exit 0 even if the fit did not converge")
    talk = cal.add_mutually_exclusive_group()
    talk.add_argument("--quiet", action="store_true", help="print nothing but errors")
    talk.add_argument("--verbose", action="store_true", help="also print progress, stages and unidentifiable parameters")
    cal.add_argument(
        "--prior", default="default", metavar="default|none|L,A,O",
        help="prior on the joint parameters around nominal: lengths [m], angles [rad], encoder offsets [rad] "
        "(default 0.005,0.01,0.05)",
    )
    cal.add_argument(
        "--robust", nargs="?", const="cauchy", choices=("cauchy", "huber"),
        help="robust loss (default cauchy when given): rows far off the model count less and are listed as outliers",
    )
    cal.add_argument("--robust-factor", type=float, default=3.0, metavar="K",
                     help="outlier threshold: K times the median residual norm (default 3)")
    cal.add_argument("--cv", type=int, default=0, metavar="K", help="also report K-fold cross-validated errors")
    cal.add_argument("--holdout", type=float, default=0.0, metavar="F",
                     help="also report the error on a random fraction F of the rows, fitted without them")
    cal.add_argument("--noise-known", action="store_true",
                     help="take --noise as the true noise for the uncertainty (default: estimate it from the residuals)")
    cal.add_argument(
        "--offsets", choices=("folded", "separate"), default="folded",
        help="folded (default): encoder offsets go into the joint origins; separate: the URDF keeps its "
        "joint zeros and the offsets go to --offsets-file",
    )
    cal.add_argument("--offsets-file", metavar="OFFSETS.yaml", help="write the encoder offsets (YAML or JSON)")
    cal.add_argument("--parameters", metavar="PARAMS.yaml", help="write all parameters with std (YAML or JSON)")
    _model_arguments(cal)
    cal.add_argument("--html", metavar="REPORT.html", help="also write a self-contained HTML report with figures")
    cal.add_argument("--figures", metavar="DIR", help="also save the report's figures as PNG files in DIR")
    cal.add_argument(
        "--ur-yaml", metavar="KINEMATICS.yaml",
        help="UR arms in ur_description's layout: also write the calibration as ur_calibration's YAML, "
        "with angles as ur_description reads them",
    )
    cal.set_defaults(run=_run_calibrate)

    imp = commands.add_parser(
        "import-ur", help="apply a UR factory calibration (ur_calibration YAML or calibration.conf) to a URDF",
        epilog="examples:\n  pincal import-ur ros_ur5e --calibration my_robot_calibration.yaml --out ur5e_cal.urdf\n"
        "  pincal import-ur ros_ur10 --calibration calibration.conf --out ur10_cal.urdf\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    imp.add_argument("robot", metavar="ROBOT", help="URDF in ur_description's layout, or ros_ur3 ... ros_ur16e")
    imp.add_argument("--calibration", required=True, help="ur_calibration YAML, or the controller's calibration.conf")
    imp.add_argument("--out", required=True, help="calibrated URDF to write")
    imp.set_defaults(run=_run_import_ur)

    _import_bag_parser(commands)

    ide = commands.add_parser(
        "identify", help="list the parameters that measurements can identify",
        epilog="examples:\n  pincal identify ur10 --tool tool0\n  pincal identify panda --measure pose\n"
        "  pincal identify robot.urdf --tool flange --markers 3\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _robot_arguments(ide)
    ide.add_argument("--measure", choices=("position", "pose", "fixture", "ballbar", "gauge", "theodolite", "cameras",
                                           "wrist-camera"), default="position",
                     help="position (markers), pose, fixture (two sockets at --sessions placements, their distance "
                     "known unless --unknown-distance), ballbar (three pivots), gauge (distances between pairs of "
                     "rows), theodolite (--sessions stations, default 2, with a 0.3 m scale bar unless "
                     "--unknown-distance), cameras (--sessions fixed cameras, default 2), wrist-camera")
    ide.add_argument("--markers", type=int, default=1, help="markers on the tool (position)")
    ide.add_argument("--rows", type=int, default=100,
                     help="configurations to analyse (default 100; per session, per pivot, or pairs)")
    ide.add_argument("--sessions", type=int, help="instrument or fixture placements (default 1; fixture 6)")
    ide.add_argument("--remounted", action="store_true", help="markers re-mounted between sessions")
    ide.add_argument("--frames", type=int, default=1, help="measured frames per row (pose)")
    ide.add_argument("--unknown-distance", action="store_true", help="fixture: its sockets' distance is not known")
    ide.add_argument("--seed", type=int, default=0)
    ide.set_defaults(run=_run_identify)

    sim = commands.add_parser(
        "simulate", help="simulate a perturbed robot and a measurement campaign",
        epilog="examples:\n  pincal simulate ur10 --n 60 --out ur10.csv --truth ur10_true.urdf\n"
        "  pincal simulate panda --n 100 --instrument camera --out fr3_like.csv --seed 3\n"
        "  pincal simulate ur10 --n 30 --sessions 3 --remounted --markers 2 --out sessions.csv\n"
        "  pincal simulate panda --n 40 --instrument fixture --sessions 6 --out fixture.csv\n"
        "  pincal simulate tiago --n 30 --instrument ballbar --out ballbar.csv\n"
        "  pincal simulate panda --n 60 --instrument camera --frames 2 --pose-direction instrument-in-frame "
        "--out two_cameras.csv\n"
        "  pincal simulate ur10 --n 60 --instrument theodolite --length 1 --out stations.csv\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _robot_arguments(sim)
    sim.add_argument("--n", type=int, required=True,
                     help="rows per session (tracker, mocap, camera, fixture), per pivot (ballbar), or pairs (gauge)")
    sim.add_argument("--out", required=True, help="measurements CSV to write")
    sim.add_argument("--instrument", choices=("tracker", "mocap", "camera", "fixture", "ballbar", "gauge",
                                              "theodolite", "cameras", "wrist-camera"),
                     default="tracker",
                     help="tracker (10 um), mocap (0.1 mm), camera (poses: 0.3 mm, 1 mrad), fixture (two sockets "
                     "--spacing apart, moved to --sessions placements; 10 um seating), ballbar (three pivots, "
                     "1 um), gauge (distances between pairs of rows, 5 um), theodolite (--sessions stations, default "
                     "2, sighting the markers and a --length scale bar as markers 2 and 3; 5 arc seconds), cameras "
                     "(--sessions fixed cameras, default 2, watching an 8-point marker body on the tool; 0.3 px), "
                     "wrist-camera (a camera on the tool over a 9x6 checkerboard; 0.3 px); default tracker")
    sim.add_argument("--noise", type=float, help="noise per position coordinate [m], per angle [rad] for the "
                     "theodolite, per pixel coordinate [px] for cameras (default: the instrument's)")
    sim.add_argument("--rotation-noise", type=float, help="camera: noise per orientation axis [rad]")
    sim.add_argument("--markers", type=int, default=1)
    sim.add_argument("--sessions", type=int, help="instrument (or fixture) placements (default 1; fixture 6)")
    sim.add_argument("--remounted", action="store_true", help="markers re-mounted between sessions")
    sim.add_argument("--frames", type=int, default=1, help="camera: measured frames per row (default 1)")
    sim.add_argument("--pose-direction", choices=("frame-in-instrument", "instrument-in-frame"),
                     default="frame-in-instrument", help="camera: write the measured frame in the instrument frame "
                     "(default) or the instrument in the measured frame")
    sim.add_argument("--spacing", type=float, default=0.05, help="fixture: distance between its sockets [m] (0.05)")
    sim.add_argument("--length", type=float, default=0.3, help="ballbar, theodolite: the bar's length [m] (0.3)")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--truth", help="write the simulated true robot as a URDF here")
    from pincal.cli_models import add_simulate_arguments

    add_simulate_arguments(sim)
    _collision_arguments(sim)
    sim.set_defaults(run=_run_simulate)

    pln = commands.add_parser(
        "plan", help="choose the configurations that identify the parameters best",
        epilog="examples:\n  pincal plan ur5 --tool tool0 --n 20 --out poses.csv\n"
        "  pincal plan panda --n 30 --out poses.csv --measure pose --floor 0.05 --candidates 5000\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _robot_arguments(pln)
    pln.add_argument("--n", type=int, required=True, help="number of configurations to choose")
    pln.add_argument("--out", required=True, help="CSV of the chosen configurations (measurement columns empty)")
    pln.add_argument("--candidates", type=int, default=5000, help="candidates to choose from (default 5000)")
    pln.add_argument("--criterion", choices=("O1", "O2", "O3", "O4", "O5"), default="O1",
                     help="observability index to maximise (default O1, D-optimality)")
    pln.add_argument("--measure", choices=("position", "pose"), default="position")
    pln.add_argument("--markers", type=int, default=1)
    pln.add_argument("--noise", type=float, default=20e-6, help="instrument noise [m], for the predicted accuracy")
    pln.add_argument("--margin", type=float, default=0.05, help="fraction of each joint range left out at both ends")
    pln.add_argument("--floor", type=float, help="lowest height of the marker in the root frame [m]")
    pln.add_argument("--box", metavar="X0,Y0,Z0,X1,Y1,Z1", help="box the marker must stay in (root frame) [m]")
    pln.add_argument("--cone", metavar="AX,AY,AZ,DX,DY,DZ,ANGLE",
                     help="instrument's cone of view: apex, direction, half angle [m, rad] (root frame)")
    pln.add_argument("--socket", action="append", default=[], metavar="NAME,X,Y,Z",
                     help="fixture plan: a socket's centre in the root frame [m] (repeatable): the configurations "
                     "seat the tool ball in the sockets (inverse kinematics), written with a point column")
    pln.add_argument("--tool-point", metavar="X,Y,Z", default="0,0,0",
                     help="fixture plan: the ball's centre in the tool frame [m] (default 0,0,0)")
    pln.add_argument("--seed", type=int, default=0)
    _collision_arguments(pln)
    pln.add_argument("--report", metavar="PLAN.json", help="also write the plan's figures as JSON")
    pln.set_defaults(run=_run_plan)

    demo = commands.add_parser(
        "demo", help="end-to-end run on a simulated UR10 with a laser tracker",
        epilog="example:\n  pincal demo --out-dir pincal-demo\n", formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.add_argument("--out-dir", default="pincal-demo", help="where to write the results (default pincal-demo)")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(run=_run_demo)
    _use_commands(commands)
    return parser


def _model_arguments(parser: argparse.ArgumentParser) -> None:
    """--model, --payload, ...: joint errors beyond geometry (pincal.cli_models)."""
    from pincal.cli_models import add_calibrate_arguments

    add_calibrate_arguments(parser)


def _import_bag_parser(commands) -> None:
    bag = commands.add_parser(
        "import-bag", help="turn a ROS bag of a measurement run into a measurements CSV (still phases averaged)",
        epilog="examples:\n  pincal import-bag run.bag --joints /joint_states --measure /tracker/point --out data.csv\n"
        "  pincal import-bag run_ros2/ --measure /camera/board_pose --out poses.csv\n"
        "  pincal import-bag run_ros2/ --measure tf:mocap->tool_body --out poses.csv\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bag.add_argument("bag", metavar="BAG", help="ROS 1 .bag file, or ROS 2 bag folder (sqlite3 or MCAP)")
    bag.add_argument("--joints", default="/joint_states", metavar="TOPIC",
                     help="sensor_msgs/JointState topic (default /joint_states)")
    bag.add_argument("--measure", action="append", required=True, metavar="TOPIC|tf:PARENT->CHILD",
                     help="PointStamped topic (repeat for markers 1..K), or one PoseStamped / TransformStamped "
                     "topic or tf edge")
    bag.add_argument("--out", required=True, help="measurements CSV to write")
    bag.add_argument("--still-speed", type=float, default=0.005, metavar="V",
                     help="a joint is still below V rad/s (m/s) (default 0.005)")
    bag.add_argument("--min-still", type=float, default=0.5, metavar="S",
                     help="shortest still phase kept [s] (default 0.5)")
    bag.add_argument("--settle", type=float, default=0.1, metavar="S",
                     help="left out at both ends of a still phase [s] (default 0.1)")
    bag.add_argument("--tolerance", type=float, default=0.02, metavar="S",
                     help="largest offset between joint and measurement time stamps [s] (default 0.02)")
    bag.add_argument("--max-spread", type=float, default=1e-3, metavar="M",
                     help="drop a phase whose measurement spreads more than M metres (default 0.001)")
    bag.set_defaults(run=_run_import_bag)


def _use_commands(commands) -> None:
    """compensate, dh, validate: using a calibration on the robot (pincal.cli_use)."""
    from pincal.cli_use import add_parsers

    add_parsers(commands)


def _collision_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-collision-check", action="store_true", help="allow self-colliding configurations")
    parser.add_argument("--srdf", help="collision pairs to ignore (default: an SRDF found next to the URDF)")
    parser.add_argument("--package-dir", action="append", default=[], help="folder holding package:// meshes")


def _robot_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("robot", metavar="ROBOT", help="URDF file or example-robot-data name (ur10, panda, ...)")
    parser.add_argument(
        "--tool", metavar="FRAME", help="frame carrying the markers (default: the robot's flange, for known names)"
    )


def _run_calibrate(args) -> int:
    from dataclasses import replace

    from pincal import cli_models
    from pincal.errors import PincalError
    from pincal.io.data_files import load_campaign, parse_data_argument
    from pincal.io.units import Units
    from pincal.verdict import refusals
    from pincal.io.outputs import Outputs
    from pincal.io.report import report_dict
    from pincal.io.strict_json import strict_json
    from pincal.options import check_fit_size
    from pincal.sessions import campaign_parametrisation
    from pincal.robot import load_robot
    from pincal.robust import RobustLoss
    from pincal.solver import SolverOptions

    # Optional outputs import their modules (YAML, UR, matplotlib) only when asked for.
    if args.offsets_file or args.parameters or args.joint_corrections:
        from pincal.io.parameters import document_bytes, offsets_document, parameters_document
    if args.ur_yaml:
        from pincal.ur_calibration import check_ur_layout, ur_kinematics_of, ur_yaml_bytes
    if args.html or args.figures:
        from pincal.io.html_report import html_report
        from pincal.io.report_figures import figure_names, render_figures

    robot = load_robot(args.robot, args.tool)
    noise = 1e-5 if args.noise is None else args.noise  # estimated: only the files' relative weights matter
    units = Units(args.units, args.angles)
    files = [parse_data_argument(d, noise, args.lever, args.pose_direction, units) for d in args.data]
    if cli_models.payload_per_row(args):  # --payload column: each row's mass from the files' payload column
        files = [replace(f, options=replace(f.options, payload=True)) for f in files]
    with Outputs(inputs=[robot.urdf_path, *(p for f in files for p in (f.path, *f.inputs))]) as outputs:
        out, report_path = outputs.file(args.out, "--out"), outputs.file(args.report, "--report")
        optional = {
            flag: outputs.file(path, flag)
            for flag, path in (("--offsets-file", args.offsets_file), ("--parameters", args.parameters),
                               ("--ur-yaml", args.ur_yaml), ("--html", args.html),
                               ("--joint-corrections", args.joint_corrections))
            if path
        }
        figures = outputs.folder(args.figures, [f"{n}.png" for n in figure_names()], "--figures") if args.figures else None
        if args.ur_yaml:
            check_ur_layout(robot)
        known = [_point_distance(text) for text in args.point_distance]
        bars = [_scale_bar(text) for text in args.scale_bar]
        lengths = {f"--point-distance {k.a},{k.b}": k.length for k in known}
        lengths.update({f"--scale-bar {k.a + 1},{k.b + 1}": k.length for k in bars})
        campaign = load_campaign(robot, files, lengths, args.force)
        known += bars
        for note in campaign.notes:
            print(f"note: {note}", file=sys.stderr)
        for warning in campaign.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        models = campaign.models
        size = campaign_parametrisation(robot, models, args.remounted).size
        for table in campaign.tables:
            check_fit_size(table, size)
        measurements = models[0] if len(models) == 1 else models
        options = {
            "options": SolverOptions(max_iterations=args.max_iterations),
            "prior": _prior(args.prior),
            "robust": RobustLoss(args.robust, args.robust_factor) if args.robust else None,
            "noise": "estimate" if args.noise is None else "known" if args.noise_known else "stated",
            "remounted": args.remounted,
            "known_distances": tuple(known),
        }
        if args.verbose:
            rows = sum(t.n_rows for t in campaign.tables)
            print(f"calibrating {robot.source} from {rows} rows of {', '.join(f.path for f in files)}", file=sys.stderr,
                  flush=True)
        fitted = cli_models.fit(robot, measurements, args, options)
        result = fitted.result
        validation = _validation(robot, measurements, args, options, fitted.refit)
        data = [f.path for f in files]
        inputs = {"robot": args.robot, "data": data[0] if len(data) == 1 else data, "tool": args.tool,
                  "offsets": args.offsets, "model": args.model}
        report = report_dict(result, inputs, validation, parts=campaign.parts, selection=fitted.selection,
                             weighting=fitted.weighting)
        reasons = refusals(result, report["uncertainty"]["predicted_accuracy"]["rms"], validation)
        if reasons and not args.force:
            more = f" (and {len(reasons) - 1} more reason(s) in the report of a --force run)" if len(reasons) > 1 else ""
            raise PincalError(f"refusing to write the calibration: {reasons[0]}{more}; --force writes it anyway")
        for reason in reasons:
            print(f"warning: {reason} (written because of --force)", file=sys.stderr)
        report["warnings"] = list(campaign.warnings) + reasons + report["warnings"]
        origins = result.joint_origins(fold_offsets=args.offsets == "folded")
        outputs.write(out, robot.urdf.patched(origins, cli_models.urdf_note(result)))
        outputs.write(report_path, strict_json(report).encode())
        if args.offsets_file:
            outputs.write(optional["--offsets-file"], document_bytes(offsets_document(result), args.offsets_file))
        if args.parameters:
            outputs.write(optional["--parameters"], document_bytes(parameters_document(result), args.parameters))
        if args.joint_corrections:
            outputs.write(optional["--joint-corrections"],
                          document_bytes(cli_models.joint_corrections_document(result), args.joint_corrections))
        if args.ur_yaml:
            outputs.write(optional["--ur-yaml"], ur_yaml_bytes(ur_kinematics_of(robot, origins), args.ur_yaml))
        if args.html:
            outputs.write(optional["--html"], html_report(result, report, validation).encode("utf-8"))
        if figures is not None:
            for figure in render_figures(result, report, validation):
                outputs.write(figures / f"{figure.name}.png", figure.png)
        outputs.commit()
    if not args.quiet:
        from pincal.io.summary import summary_text

        print(summary_text(result, report, validation, verbose=args.verbose, selection=fitted.selection))
    if not result.converged and not args.allow_unconverged:
        print("error: the fit did not converge (outputs written; see the report's stages)", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    return EXIT_OK


def _validation(robot, measurements, args, options, fit=None):
    """Cross-validation (--cv K) or a held-out fraction (--holdout F), if asked for (of ``fit``: the --model procedure)."""
    import numpy as np

    from pincal.errors import PincalError
    from pincal.validation import cross_validate, held_out

    if args.cv:
        def progress(done: int, total: int) -> None:
            print(f"cross-validation: fold {done} of {total} done", file=sys.stderr, flush=True)

        return cross_validate(robot, measurements, args.cv, progress=progress if args.verbose else None, fit=fit,
                              **options)
    if not args.holdout:
        return None
    if not 0.0 < args.holdout < 1.0:
        raise PincalError(f"--holdout takes a fraction between 0 and 1, not {args.holdout}")
    models = measurements if isinstance(measurements, list) else [measurements]
    rng = np.random.default_rng(0)
    rows = [np.sort(rng.choice(m.n_rows, max(1, int(round(args.holdout * m.n_rows))), replace=False)) for m in models]
    return held_out(robot, measurements, rows if isinstance(measurements, list) else rows[0], fit=fit, **options)


def _point_distance(text: str):
    """``A,B,D[,SIGMA]``: a known distance between two fixed points."""
    from pincal.errors import PincalError
    from pincal.measurements import PointDistance

    parts = [p.strip() for p in text.split(",")]
    try:
        numbers = [float(v) for v in parts[2:]]
    except ValueError:
        numbers = []
    if len(parts) not in (3, 4) or not all(parts[:2]) or len(numbers) != len(parts) - 2:
        raise PincalError(f"--point-distance takes A,B,D or A,B,D,SIGMA (point names, metres), not '{text}'")
    try:
        return PointDistance(parts[0], parts[1], *numbers)
    except PincalError as exc:
        raise PincalError(f"--point-distance {text}: {exc}") from None


def _scale_bar(text: str):
    """``J,K,D[,SIGMA]``: markers J and K (1-based) are D metres apart on the tool."""
    from pincal.errors import PincalError
    from pincal.measurements import MarkerDistance

    parts = [p.strip() for p in text.split(",")]
    try:
        markers = [int(v) for v in parts[:2]]
        numbers = [float(v) for v in parts[2:]]
    except ValueError:
        markers, numbers = [], []
    if len(parts) not in (3, 4) or len(markers) != 2 or min(markers) < 1 or len(numbers) != len(parts) - 2:
        raise PincalError(f"--scale-bar takes J,K,D or J,K,D,SIGMA (marker numbers from 1, metres), not '{text}'")
    try:
        return MarkerDistance(markers[0] - 1, markers[1] - 1, *numbers)
    except PincalError as exc:
        raise PincalError(f"--scale-bar {text}: {exc}") from None


def _prior(text: str):
    from pincal.options import prior_values
    from pincal.prior import DEFAULT_PRIOR, Prior

    values = prior_values(text)
    if text == "default":
        return DEFAULT_PRIOR
    return None if values is None else Prior(*values)


def _run_import_ur(args) -> int:
    from pincal.io.outputs import Outputs
    from pincal.ur_calibration import load_ur_arm, ur_calibration_origins

    robot = load_ur_arm(args.robot)
    with Outputs(inputs=[robot.urdf_path, args.calibration]) as outputs:
        out = outputs.file(args.out, "--out")
        result = ur_calibration_origins(robot, args.calibration)
        outputs.write(out, robot.urdf.patched(result.origins))
        outputs.commit()
    label = f" ({result.hash})" if result.hash else ""
    print(f"applied the {result.model} calibration {args.calibration}{label}: {len(result.origins)} joint origins -> {args.out}")
    return EXIT_OK


def _run_import_bag(args) -> int:
    from pincal.io.bag_import import bag_table, import_summary
    from pincal.io.outputs import Outputs
    from pincal.recording import StillSettings

    settings = StillSettings(speed=args.still_speed, min_duration=args.min_still, settle=args.settle,
                             tolerance=args.tolerance, max_spread=args.max_spread)
    with Outputs(inputs=[args.bag]) as outputs:
        out = outputs.file(args.out, "--out")
        result, table = bag_table(args.bag, args.joints, args.measure, settings)
        outputs.write(out, table)
        outputs.commit()
    print("\n".join(import_summary(result, args.out)))
    return EXIT_OK


def _run_identify(args) -> int:
    from pincal.analysis import identify_report
    from pincal.io.strict_json import strict_json
    from pincal.options import check_sizes
    from pincal.robot import load_robot

    default_sessions = {"fixture": 6, "theodolite": 2, "cameras": 2}.get(args.measure, 1)
    sessions = args.sessions if args.sessions is not None else default_sessions
    robot = load_robot(args.robot, args.tool)
    check_sizes("identify", args, robot)
    report = identify_report(robot, args.measure, args.markers, args.rows, args.seed, sessions,
                             args.remounted, args.frames, not args.unknown_distance)
    print(strict_json(report), end="")
    return EXIT_OK


def _run_simulate(args) -> int:
    import numpy as np

    from pincal.campaigns import simulated_campaign
    from pincal.collision import self_collision
    from pincal.io.campaign_csv import campaign_bytes
    from pincal.io.outputs import Outputs
    from pincal.options import check_sizes
    from pincal.robot import load_robot
    from pincal.cli_models import simulated_perturbation, truth_joint_errors_bytes
    from pincal.simulate import INSTRUMENTS, perturbed_truth

    robot = load_robot(args.robot, args.tool)
    check_sizes("simulate", args, robot)
    default_sessions = {"fixture": 6, "theodolite": 2, "cameras": 2}.get(args.instrument, 1)
    perturbation, payload = simulated_perturbation(robot, args)
    sessions = args.sessions if args.sessions is not None else default_sessions
    with Outputs(inputs=[robot.urdf_path, args.srdf]) as outputs:
        out = outputs.file(args.out, "--out")
        truth_path = outputs.file(args.truth, "--truth") if args.truth else None
        errors_path = outputs.file(args.truth_joint_errors, "--truth-joint-errors") if args.truth_joint_errors else None
        instrument = INSTRUMENTS[args.instrument]
        noise = instrument.noise if args.noise is None else args.noise
        rotation_noise = args.rotation_noise if args.rotation_noise is not None else (instrument.rotation_noise or 0.0)
        collision = None if args.no_collision_check else self_collision(robot, args.srdf, args.package_dir)
        rng = np.random.default_rng(args.seed)
        truth = perturbed_truth(robot, rng, perturbation, n_markers=args.markers, payload=payload)
        models = simulated_campaign(truth, args.instrument, args.n, noise, rng, sessions, args.remounted, args.frames,
                                    rotation_noise, args.spacing, args.length, collision)
        if truth_path is not None:
            outputs.write(truth_path, robot.urdf.patched(truth.joint_origins()))
        if errors_path is not None:
            outputs.write(errors_path, truth_joint_errors_bytes(truth, args.truth_joint_errors))
        outputs.write(out, campaign_bytes(robot.joint_names, models, args.pose_direction))
        camera_files = _camera_files(outputs, args, models)
        outputs.commit()
    checked = "no collision check" if collision is None else "collision-free"
    rows = sum(2 * m.n_rows if hasattr(m, "joint_positions_b") else m.n_rows for m in models)
    print(f"wrote {rows} rows ({instrument.name}, noise {noise:g} {instrument.unit}, {checked}) to {args.out}"
          + (f" and the true robot to {args.truth}" if args.truth else ""))
    if args.instrument == "fixture":
        print(f"calibrate with --point-distance A,B,{args.spacing:g} (the sockets' distance fixes the scale)")
    if camera_files:
        print(f"calibrate with --data {args.out}:{camera_files},px={noise:g}")
    if args.instrument == "theodolite":
        print(f"calibrate with --data {args.out}:arcsec={noise / 4.84813681109536e-06:g} --scale-bar 2,3,{args.length:g} "
              "(the bar's length fixes the scale)")
    return EXIT_OK


def _camera_files(outputs, args, models) -> str:
    """Simulated image rows: write their camera (and marker body) beside --out; the --data options naming them."""
    from pathlib import Path

    from pincal.io.camera_file import camera_info_bytes, target_bytes

    if args.instrument not in ("cameras", "wrist-camera"):
        return ""
    stem = Path(args.out).with_suffix("")
    camera = outputs.file(f"{stem}.camera.yaml", "--out (its camera file)")
    outputs.write(camera, camera_info_bytes(models[0].camera))
    if args.instrument == "wrist-camera":
        return f"camera={stem}.camera.yaml,board=9x6x0.03,mount=wrist"
    target = outputs.file(f"{stem}.target.csv", "--out (its target file)")
    outputs.write(target, target_bytes(models[0].layout))
    return f"camera={stem}.camera.yaml,target={stem}.target.csv,mount=fixed"


def _run_plan(args) -> int:
    import numpy as np

    from pincal.errors import PincalError
    from pincal.collision import self_collision
    from pincal.io.measurements_csv import measurements_bytes
    from pincal.io.outputs import Outputs
    from pincal.io.strict_json import strict_json
    from pincal.options import check_sizes
    from pincal.planning import plan
    from pincal.robot import load_robot

    robot = load_robot(args.robot, args.tool)
    check_sizes("plan", args, robot)
    sockets = dict(_socket(text) for text in args.socket)
    if len(sockets) != len(args.socket):
        raise PincalError("--socket: the same socket name is given twice")
    with Outputs(inputs=[robot.urdf_path, args.srdf]) as outputs:
        out = outputs.file(args.out, "--out")
        report = outputs.file(args.report, "--report") if args.report else None
        collision = None if args.no_collision_check else self_collision(robot, args.srdf, args.package_dir)
        if sockets:
            from pincal.fixture_plan import plan_fixture

            tool_point = _numbers(args.tool_point, 3, "--tool-point")
            result, labels = plan_fixture(robot, args.n, sockets, tool_point, args.candidates, args.criterion,
                                          args.noise, args.seed, args.margin, collision)
            n = len(result.joint_positions)
            table = measurements_bytes(robot.joint_names, result.joint_positions, np.full((n, 0, 3), np.nan),
                                       extra_columns={"point": list(labels)})
        else:
            def progress(text: str) -> None:
                print(f"plan: {text}", file=sys.stderr, flush=True)

            # Progress for a person at a terminal; a script's stderr keeps to the one error line of bad input.
            result = plan(robot, args.n, args.candidates, args.criterion, args.measure, args.markers, args.noise,
                          args.seed, args.margin, collision, _workspace(args),
                          progress=progress if sys.stderr.isatty() else None)
            n, empty = len(result.joint_positions), np.full((len(result.joint_positions), 1, 3), np.nan)
            markers = np.full((n, args.markers, 3), np.nan) if args.measure == "position" else empty
            orientations = np.full((n, 1, 4), np.nan) if args.measure == "pose" else None
            table = measurements_bytes(robot.joint_names, result.joint_positions, markers, orientations)
        outputs.write(out, table)
        summary = {
            "configurations": n, "candidates": result.candidates, "criterion": result.criterion,
            "identifiable_parameters": result.identifiable, "observability": result.indices.as_dict(),
            "predicted_accuracy": result.predicted_accuracy,
            "accuracy_curve": [{"configurations": k, "predicted_accuracy": a} for k, a in result.curve],
            "collision_check": collision.pairs_from if collision else "none",
        }
        if report is not None:
            outputs.write(report, strict_json(summary).encode())
        outputs.commit()
    print(f"chose {n} of {result.candidates} candidates by {result.criterion} "
          f"({result.identifiable} identifiable parameters) -> {args.out}")
    print(f"predicted accuracy after calibration ({args.noise:g} m noise): {result.predicted_accuracy * 1e3:.4f} mm RMS")
    print("configurations  predicted accuracy [mm]")
    for k, accuracy in result.curve:
        print(f"{k:14d}  {accuracy * 1e3:.4f}")
    return EXIT_OK


def _numbers(text: str, count: int, flag: str):
    import numpy as np

    from pincal.options import numbers

    return np.array(numbers(text, count, flag))


def _socket(text: str):
    """``NAME,X,Y,Z``: a socket and its centre [m]."""
    from pincal.errors import PincalError

    name, _, rest = text.partition(",")
    if not name.strip():
        raise PincalError(f"--socket takes NAME,X,Y,Z, not '{text}'")
    return name.strip(), _numbers(rest, 3, f"--socket {name.strip()}")


def _workspace(args):
    import numpy as np

    from pincal.planning import Workspace

    box = _numbers(args.box, 6, "--box") if args.box else None
    cone = _numbers(args.cone, 7, "--cone") if args.cone else None
    return Workspace(
        box_min=box[:3] if box is not None else None,
        box_max=box[3:] if box is not None else None,
        floor=args.floor,
        cone_apex=cone[:3] if cone is not None else None,
        cone_axis=cone[3:6] / np.linalg.norm(cone[3:6]) if cone is not None else None,
        cone_angle=float(cone[6]) if cone is not None else np.pi / 4,
    )


def _run_demo(args) -> int:
    from pincal.demo import run_demo

    return EXIT_OK if run_demo(Path(args.out_dir), args.seed) else EXIT_NOT_CONVERGED


if __name__ == "__main__":
    sys.exit(main())
