"""The ``pincal`` command line: a thin layer over the Python API.

Exit status: 0 success, every output complete and in place; 1 the fit did
not converge (outputs written, see the report); 2 bad input or an output
that cannot be written (one ``error:`` line on stderr, no traceback, no
output); 128 + N killed by signal N (SIGTERM: 143, Ctrl-C: 130), no output
unless all of them were already in place.

Every option is checked before any work (:mod:`pincal.cli.options`), and the
outputs of a run are one transaction (:class:`pincal.io.outputs.Outputs`).
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
from typing import NoReturn
from pathlib import Path

from pincal.cli.arguments import (
    EXIT_NOT_CONVERGED, EXIT_OK, EXIT_USER_ERROR, Parser, load_robot_of, robot_arguments, xacro_arguments,
)

#: BLAS on one thread: its reductions (dot products, J^T r, QR panels) then always add in one order, so
#: the outputs do not depend on OPENBLAS_NUM_THREADS; on pincal's sizes more threads were slower anyway
#: (20,000 rows: 3.4 s on one thread, 5.6 s on two).
_ONE_BLAS_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    if "numpy" not in sys.modules:  # (a caller that loaded numpy already keeps its BLAS threads)
        os.environ.update({name: "1" for name in _ONE_BLAS_THREAD})
    words = sys.argv[1:] if argv is None else argv
    parser = _parser(words[0] if words and words[0] in COMMANDS else None)
    args = parser.parse_args(argv)
    from pincal.errors import PincalError
    from pincal.io.outputs import Terminated
    from pincal.cli.options import check_options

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
    except Exception as exc:  # a signal that arrived inside a class body comes wrapped (``__set_name__``)
        ending = _ending_within(exc)
        if ending is None:
            raise
        if isinstance(ending, Terminated):
            print(f"error: terminated by {ending}", file=sys.stderr)
            return 128 + ending.signum
        print("error: interrupted", file=sys.stderr)
        return 130


def run() -> NoReturn:
    """The ``pincal`` script (and ``python -m pincal``): :func:`main` in a process of its own, then exit.

    Two settings of the garbage collector that only a process of its own may
    take (in-process callers of :func:`main` keep theirs): young objects are
    collected every 10,000 allocations instead of 700 (imports and fits
    allocate in bursts, and re-walking them was 2% of a run), and at the end
    every object is frozen, so that the interpreter's last collection does not
    walk the whole heap only to free what exit frees anyway (another 2.5%).
    """
    gc.set_threshold(10_000)
    status = main()
    gc.freeze()
    sys.exit(status)


def _ending_within(exc: BaseException) -> BaseException | None:
    """The Terminated or KeyboardInterrupt an exception was raised from, if any (Python re-raises some wrapped)."""
    from pincal.io.outputs import Terminated

    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, (Terminated, KeyboardInterrupt)):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


class _Version(argparse.Action):
    """``--version``: the installed version."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show pincal's version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from pincal import __version__

        print(f"pincal {__version__}")
        parser.exit()


#: Every command, in the order ``pincal --help`` lists them.
COMMANDS = ("calibrate", "import-ur", "import-bag", "import-images", "identify", "simulate", "plan", "dynamics",
            "demo", "compensate", "dh", "validate", "data")


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser; with ``command``, only that command's (a run builds and imports no other)."""

    def wanted(*names: str) -> bool:
        return command is None or command in names

    parser = Parser(
        prog="pincal",
        description="Kinematic calibration of robot arms: measured tool positions in, corrected URDF out.",
        epilog="start with: pincal demo; then pincal COMMAND --help. Exit status: 0 ok (all outputs written), "
        "1 not converged, 2 bad input (nothing written), 143 terminated (nothing written).",
    )
    parser.add_argument("--version", action=_Version)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    if wanted("calibrate"):
        from pincal.cli import calibrate

        calibrate.add_parser(commands)
    if wanted("import-ur"):
        _import_ur_parser(commands)
    if wanted("import-bag"):
        _import_bag_parser(commands)
    if wanted("import-images"):
        from pincal.cli import images

        images.add_parser(commands)
    if wanted("identify"):
        _identify_parser(commands)
    if wanted("simulate", "plan"):
        from pincal.cli import campaigns

        campaigns.add_parsers(commands)
    if wanted("dynamics"):
        from pincal.cli import dynamics

        dynamics.add_parser(commands)
    if wanted("demo"):
        _demo_parser(commands)
    if wanted("compensate", "dh", "validate"):
        _use_commands(commands)
    if wanted("data"):
        _data_parser(commands)
    return parser


def _import_ur_parser(commands) -> None:
    imp = commands.add_parser(
        "import-ur", help="apply a UR factory calibration (ur_calibration YAML or calibration.conf) to a URDF",
        epilog="examples:\n  pincal import-ur ros_ur5e --calibration my_robot_calibration.yaml --out ur5e_cal.urdf\n"
        "  pincal import-ur ros_ur10 --calibration calibration.conf --out ur10_cal.urdf\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    robot_arguments(imp, tool=False)
    imp.add_argument("--calibration", required=True, help="ur_calibration YAML, or the controller's calibration.conf")
    imp.add_argument("--out", required=True, help="calibrated URDF to write")
    imp.set_defaults(run=_run_import_ur)


def _identify_parser(commands) -> None:
    ide = commands.add_parser(
        "identify", help="list the parameters that measurements can identify",
        epilog="examples:\n  pincal identify ur10 --tool tool0\n  pincal identify panda --measure pose\n"
        "  pincal identify robot.urdf --tool flange --markers 3\n  pincal identify panda --dynamics\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    robot_arguments(ide)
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
    ide.add_argument("--dynamics", action="store_true",
                     help="the base parameters of dynamic identification instead (inertial parameters, friction, "
                     "offsets, rotor inertia): each with what it combines, from the chain's structure")
    ide.set_defaults(run=_run_identify)


def _demo_parser(commands) -> None:
    demo = commands.add_parser(
        "demo", help="end-to-end run on a simulated UR10 with a laser tracker",
        epilog="example:\n  pincal demo --out-dir pincal-demo\n", formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.add_argument("--out-dir", default="pincal-demo", help="where to write the results (default pincal-demo)")
    demo.add_argument("--seed", type=int, default=0)
    demo.set_defaults(run=_run_demo)


def _data_parser(commands) -> None:
    data = commands.add_parser(
        "data", help="the real data sets shipped with pincal: list them, or print one's path",
        epilog="examples:\n  pincal data\n  pincal calibrate talos --data \"$(pincal data talos.csv)\" "
        "--tool gripper_left_base_link --out talos_cal.urdf --report talos.json\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    data.add_argument("name", nargs="?", metavar="NAME",
                      help="a shipped file (talos.csv, README.md, ...): print its path alone")
    data.set_defaults(run=_run_data)


def _import_bag_parser(commands) -> None:
    bag = commands.add_parser(
        "import-bag", help="turn a ROS bag of a measurement run into a measurements CSV (still phases averaged)",
        epilog="examples:\n  pincal import-bag run.bag --joints /joint_states --measure /tracker/point --out data.csv\n"
        "  pincal import-bag run_ros2/ --measure /camera/board_pose --out poses.csv\n"
        "  pincal import-bag run_ros2/ --measure tf:mocap->tool_body --out poses.csv\n"
        "  pincal import-bag run_ros2/ --images /camera/image_raw --board 9x6x0.03 --out wrist.csv\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bag.add_argument("bag", metavar="BAG", help="ROS 1 .bag file, or ROS 2 bag folder (sqlite3 or MCAP)")
    bag.add_argument("--joints", default="/joint_states", metavar="TOPIC",
                     help="sensor_msgs/JointState topic (default /joint_states)")
    bag.add_argument("--measure", action="append", metavar="TOPIC|tf:PARENT->CHILD",
                     help="PointStamped topic (repeat for markers 1..K), or one PoseStamped / TransformStamped "
                     "topic or tf edge")
    bag.add_argument("--images", metavar="TOPIC", help="instead of --measure: a sensor_msgs/Image or CompressedImage "
                     "topic; the board (--board) is detected in the image of each still phase")
    bag.add_argument("--board", metavar="SPEC", help="with --images: COLUMNSxROWSxSQUARE or "
                     "charuco:COLUMNSxROWSxSQUARExMARKER:DICT")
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
    """compensate, dh, validate: using a calibration on the robot (pincal.cli.use)."""
    from pincal.cli.use import add_parsers

    add_parsers(commands)


def _run_import_ur(args) -> int:
    from pincal.io.outputs import Outputs
    from pincal.ur.calibration import load_ur_arm, ur_calibration_origins

    robot = load_ur_arm(args.robot, xacro_arguments(args), args.package_dir)
    with Outputs(inputs=[*robot.input_files, args.calibration]) as outputs:
        out = outputs.file(args.out, "--out")
        result = ur_calibration_origins(robot, args.calibration)
        outputs.write(out, robot.urdf.patched(result.origins))
        outputs.commit()
    label = f" ({result.hash})" if result.hash else ""
    print(f"applied the {result.model} calibration {args.calibration}{label}: {len(result.origins)} joint origins -> {args.out}")
    return EXIT_OK


def _run_import_bag(args) -> int:
    from pincal.campaigns.bag_import import bag_table, import_summary
    from pincal.io.outputs import Outputs
    from pincal.campaigns.still_phases import StillSettings

    settings = StillSettings(speed=args.still_speed, min_duration=args.min_still, settle=args.settle,
                             tolerance=args.tolerance, max_spread=args.max_spread)
    if args.images or args.board:
        from pincal.cli.images import import_bag_images

        return import_bag_images(args, settings)
    if not args.measure:
        from pincal.errors import PincalError

        raise PincalError("import-bag: give --measure TOPIC (points, poses) or --images TOPIC with --board")
    with Outputs(inputs=[args.bag]) as outputs:
        out = outputs.file(args.out, "--out")
        result, table = bag_table(args.bag, args.joints, args.measure, settings)
        outputs.write(out, table)
        outputs.commit()
    print("\n".join(import_summary(result, args.out)))
    return EXIT_OK


def _run_identify(args) -> int:
    if args.dynamics:
        from pincal.cli.dynamics_design import run_identify_dynamics

        return run_identify_dynamics(args)
    from pincal.campaigns.analysis import identify_report
    from pincal.io.strict_json import strict_json
    from pincal.cli.options import check_sizes

    default_sessions = {"fixture": 6, "theodolite": 2, "cameras": 2}.get(args.measure, 1)
    sessions = args.sessions if args.sessions is not None else default_sessions
    robot = load_robot_of(args)
    check_sizes("identify", args, robot)
    report = identify_report(robot, args.measure, args.markers, args.rows, args.seed, sessions,
                             args.remounted, args.frames, not args.unknown_distance)
    print(strict_json(report), end="")
    return EXIT_OK


def _run_data(args) -> int:
    from pincal.io.shipped_data import shipped_data, shipped_data_names

    if args.name is not None:
        print(shipped_data(args.name))
        return EXIT_OK
    for name in shipped_data_names():
        print(f"{name:24s} {shipped_data(name)}")
    return EXIT_OK


def _run_demo(args) -> int:
    from pincal.cli.demo import run_demo

    return EXIT_OK if run_demo(Path(args.out_dir), args.seed) else EXIT_NOT_CONVERGED

