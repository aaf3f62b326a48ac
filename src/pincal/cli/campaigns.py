"""``pincal simulate`` and ``pincal plan``: campaigns made up, and campaigns chosen before measuring.

Kept apart from :mod:`pincal.cli.main`, which adds the parsers with
:func:`add_parsers`; the same exit statuses and ``error:`` lines apply.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pincal.cli.arguments import EXIT_OK, collision_arguments, load_robot_of, robot_arguments


def add_parsers(commands) -> None:
    """Add the ``simulate`` and ``plan`` sub-commands."""
    _simulate_parser(commands)
    _plan_parser(commands)


def _simulate_parser(commands) -> None:
    sim = commands.add_parser(
        "simulate", help="simulate a perturbed robot and a measurement campaign",
        epilog="examples:\n  pincal simulate ur10 --n 60 --out ur10.csv --truth ur10_true.urdf\n"
        "  pincal simulate panda --n 100 --instrument camera --out fr3_like.csv --seed 3\n"
        "  pincal simulate ur10 --n 30 --sessions 3 --remounted --markers 2 --out sessions.csv\n"
        "  pincal simulate panda --n 40 --instrument fixture --sessions 6 --out fixture.csv\n"
        "  pincal simulate tiago --n 30 --instrument ballbar --out ballbar.csv\n"
        "  pincal simulate panda --n 60 --instrument camera --frames 2 --pose-direction instrument-in-frame "
        "--out two_cameras.csv\n"
        "  pincal simulate ur10 --n 60 --instrument theodolite --length 1 --out stations.csv\n"
        "  pincal simulate panda --n 40 --instrument wrist-camera --images wrist_images --out wrist.csv\n"
        "  pincal simulate ur10 --n 40 --instrument tool-board --sessions 2 --images cell_images --out cell.csv\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    robot_arguments(sim)
    sim.add_argument("--n", type=int,
                     help="rows per session (tracker, mocap, camera, fixture), per pivot (ballbar), or pairs (gauge); "
                     "required but with --dynamics")
    sim.add_argument("--out", required=True, help="measurements CSV to write")
    sim.add_argument("--instrument", choices=("tracker", "mocap", "camera", "fixture", "ballbar", "gauge",
                                              "theodolite", "cameras", "wrist-camera", "tool-board"),
                     default="tracker",
                     help="tracker (10 um), mocap (0.1 mm), camera (poses: 0.3 mm, 1 mrad), fixture (two sockets "
                     "--spacing apart, moved to --sessions placements; 10 um seating), ballbar (three pivots, "
                     "1 um), gauge (distances between pairs of rows, 5 um), theodolite (--sessions stations, default "
                     "2, sighting the markers and a --length scale bar as markers 2 and 3; 5 arc seconds), cameras "
                     "(--sessions fixed cameras, default 2, watching an 8-point marker body on the tool; 0.3 px), "
                     "wrist-camera (a camera on the tool over a 9x6 checkerboard; 0.3 px), tool-board (--sessions "
                     "fixed cameras, default 1, watching an 8x5 checkerboard on the tool; 0.3 px); default tracker")
    sim.add_argument("--images", metavar="DIR",
                     help="wrist-camera, tool-board: render each row's image into DIR (PNG; the true camera's "
                     "intrinsics and distortion, blur and noise) and write DATA.csv with an image column "
                     "instead of pixels")
    sim.add_argument("--board", metavar="SPEC", help="wrist-camera, tool-board: the board, COLUMNSxROWSxSQUARE or "
                     "charuco:COLUMNSxROWSxSQUARExMARKER:DICT (default 9x6x0.03, tool-board 8x5x0.03)")
    sim.add_argument("--occluded", type=int, default=0, metavar="K",
                     help="--images: hide half the board in K of the images (they are named and skipped on reading)")
    sim.add_argument("--image-noise", type=float, default=2.0, metavar="GREY",
                     help="--images: sensor noise, grey levels of 255 (default 2)")
    sim.add_argument("--blur", type=float, default=0.7, metavar="PX",
                     help="--images: the lens's Gaussian blur [px] (default 0.7)")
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
    from pincal.cli.models import add_simulate_arguments

    add_simulate_arguments(sim)
    collision_arguments(sim)
    from pincal.cli.dynamics import add_simulate_arguments as add_dynamics_arguments

    add_dynamics_arguments(sim)
    sim.set_defaults(run=_run_simulate)


def _plan_parser(commands) -> None:
    pln = commands.add_parser(
        "plan", help="choose the configurations that identify the parameters best",
        epilog="examples:\n  pincal plan ur5 --tool tool0 --n 20 --out poses.csv\n"
        "  pincal plan panda --n 30 --out poses.csv --measure pose --floor 0.05 --candidates 5000\n"
        "  pincal plan ur10 --trajectory --duration 20 --out traj.csv --report plan.json --floor 0.05\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    robot_arguments(pln)
    pln.add_argument("--n", type=int, help="number of configurations to choose (required but with --trajectory)")
    pln.add_argument("--out", required=True, help="CSV of the chosen configurations (measurement columns empty); "
                     "--trajectory: the trajectory in the recording format (effort columns empty)")
    pln.add_argument("--candidates", type=int, default=5000, help="candidates to choose from (default 5000)")
    pln.add_argument("--criterion", choices=("O1", "O2", "O3", "O4", "O5", "cond", "logdet"),
                     help="observability index to maximise (default O1, D-optimality); --trajectory: cond (default: "
                     "the base regressor's condition number, minimised) or logdet (its log-determinant, maximised)")
    pln.add_argument("--measure", choices=("position", "pose"), default="position")
    pln.add_argument("--markers", type=int, default=1)
    pln.add_argument("--noise", type=float, default=20e-6, help="instrument noise [m], for the predicted accuracy")
    pln.add_argument("--margin", type=float, default=0.05, help="fraction of each joint range left out at both ends")
    pln.add_argument("--floor", type=float, help="lowest height of the marker in the root frame [m]; --trajectory: "
                     "of the chain joints' origins and the tool frame's, at every instant")
    pln.add_argument("--box", metavar="X0,Y0,Z0,X1,Y1,Z1", help="box the marker must stay in (root frame) [m]; "
                     "--trajectory: the chain joints' origins and the tool frame's")
    pln.add_argument("--cone", metavar="AX,AY,AZ,DX,DY,DZ,ANGLE",
                     help="instrument's cone of view: apex, direction, half angle [m, rad] (root frame)")
    pln.add_argument("--socket", action="append", default=[], metavar="NAME,X,Y,Z",
                     help="fixture plan: a socket's centre in the root frame [m] (repeatable): the configurations "
                     "seat the tool ball in the sockets (inverse kinematics), written with a point column")
    pln.add_argument("--tool-point", metavar="X,Y,Z", default="0,0,0",
                     help="fixture plan: the ball's centre in the tool frame [m] (default 0,0,0)")
    pln.add_argument("--seed", type=int, default=0)
    collision_arguments(pln)
    pln.add_argument("--report", metavar="PLAN.json", help="also write the plan's figures as JSON")
    from pincal.cli.dynamics_design import add_plan_arguments

    add_plan_arguments(pln)
    pln.set_defaults(run=_run_plan)


def _run_simulate(args) -> int:
    import numpy as np

    from pincal.campaigns.kinds import simulated_campaign
    from pincal.model.collision import self_collision
    from pincal.campaigns.campaign_csv import campaign_bytes
    from pincal.io.outputs import Outputs
    from pincal.cli.options import check_sizes
    from pincal.cli.models import simulated_perturbation, truth_joint_errors_bytes
    from pincal.campaigns.simulate import INSTRUMENTS, perturbed_truth

    if args.dynamics or args.trajectory:  # a torque recording for dynamic identification
        from pincal.cli.dynamics import run_simulate

        return run_simulate(args)
    if args.n is None:
        from pincal.errors import PincalError

        raise PincalError("simulate: --n is required (rows of the campaign), unless --dynamics")
    robot = load_robot_of(args)
    check_sizes("simulate", args, robot)
    default_sessions = {"fixture": 6, "theodolite": 2, "cameras": 2}.get(args.instrument, 1)
    board = _simulated_board(args)
    perturbation, payload = simulated_perturbation(robot, args)
    sessions = args.sessions if args.sessions is not None else default_sessions
    with Outputs(inputs=[*robot.input_files, args.srdf]) as outputs:
        out = outputs.file(args.out, "--out")
        truth_path = outputs.file(args.truth, "--truth") if args.truth else None
        errors_path = outputs.file(args.truth_joint_errors, "--truth-joint-errors") if args.truth_joint_errors else None
        instrument = INSTRUMENTS[args.instrument]
        noise = instrument.noise if args.noise is None else args.noise
        rotation_noise = args.rotation_noise if args.rotation_noise is not None else (instrument.rotation_noise or 0.0)
        collision = None if args.no_collision_check else self_collision(robot, args.srdf, args.package_dir)
        rng = np.random.default_rng(args.seed)
        truth = perturbed_truth(robot, rng, perturbation, n_markers=args.markers, payload=payload)
        if args.images:
            from pincal.cli.images import write_rendered_campaign

            models = write_rendered_campaign(outputs, out, args, robot, truth, board, sessions, rng, collision)
        else:
            models = simulated_campaign(truth, args.instrument, args.n, noise, rng, sessions, args.remounted,
                                        args.frames, rotation_noise, args.spacing, args.length, collision, board)
            outputs.write(out, campaign_bytes(robot.joint_names, models, args.pose_direction))
        if truth_path is not None:
            outputs.write(truth_path, robot.urdf.patched(truth.joint_origins()))
        if errors_path is not None:
            outputs.write(errors_path, truth_joint_errors_bytes(truth, args.truth_joint_errors))
        camera_files = _camera_files(outputs, args, models, board)
        outputs.commit()
    checked = "no collision check" if collision is None else "collision-free"
    rows = sum(2 * m.n_rows if hasattr(m, "joint_positions_b") else m.n_rows for m in models)
    told = f"image noise {args.image_noise:g} grey levels, blur {args.blur:g} px" if args.images else \
        f"noise {noise:g} {instrument.unit}"
    print(f"wrote {rows} rows ({instrument.name}, {told}, {checked}) to {args.out}"
          + (f" and the true robot to {args.truth}" if args.truth else ""))
    if args.instrument == "fixture":
        print(f"calibrate with --point-distance A,B,{args.spacing:g} (the sockets' distance fixes the scale)")
    if camera_files and args.images:
        print(f"wrote {len(models[0].pixels) * len(models)} images to {args.images} (the true camera: "
              f"{Path(args.out).with_suffix('')}.camera.yaml)")
        print(f"calibrate with --data {args.out}:{camera_files} (the camera's intrinsics estimated from the images)")
    elif camera_files:
        print(f"calibrate with --data {args.out}:{camera_files},px={noise:g}")
    if args.instrument == "theodolite":
        print(f"calibrate with --data {args.out}:arcsec={noise / 4.84813681109536e-06:g} --scale-bar 2,3,{args.length:g} "
              "(the bar's length fixes the scale)")
    return EXIT_OK


def _simulated_board(args):
    """The --board of a board campaign (None: the instrument's default), refused where it has no meaning."""
    from pincal.errors import PincalError
    from pincal.io.boards import parse_board

    boards = ("wrist-camera", "tool-board")
    for flag, given in (("--board", args.board), ("--images", args.images), ("--occluded", args.occluded)):
        if given and args.instrument not in boards:
            raise PincalError(f"{flag} goes with --instrument wrist-camera or tool-board, not {args.instrument}")
    if args.occluded and not args.images:
        raise PincalError("--occluded hides part of the board in rendered images: give --images DIR")
    if args.occluded < 0 or args.occluded > args.n:
        raise PincalError(f"--occluded must be between 0 and --n ({args.n}), not {args.occluded}")
    board = parse_board(args.board) if args.board else None
    if args.images and board is None:
        board = parse_board("9x6x0.03" if args.instrument == "wrist-camera" else "8x5x0.03")
    if board is not None and board.symmetric:
        raise PincalError(f"--board {args.board}: a checkerboard with both corner counts odd or both even looks the "
                          "same turned by half a turn; detection refuses it (one odd, one even, or a ChArUco board)")
    return board


def _camera_files(outputs, args, models, board=None) -> str:
    """Simulated image rows: write their camera (and marker body) beside --out; the --data options naming them."""
    from pincal.measurements.camera_file import camera_info_bytes, target_bytes

    if args.instrument not in ("cameras", "wrist-camera", "tool-board"):
        return ""
    stem = Path(args.out).with_suffix("")
    camera = outputs.file(f"{stem}.camera.yaml", "--out (its camera file)")
    outputs.write(camera, camera_info_bytes(models[0].camera))
    mount = "wrist" if args.instrument == "wrist-camera" else "fixed"
    if args.images:
        return f"board={board.text},mount={mount}"
    if args.instrument in ("wrist-camera", "tool-board"):
        named = board.text if board else "9x6x0.03" if mount == "wrist" else "8x5x0.03"
        return f"camera={stem}.camera.yaml,board={named},mount={mount}"
    target = outputs.file(f"{stem}.target.csv", "--out (its target file)")
    outputs.write(target, target_bytes(models[0].layout))
    return f"camera={stem}.camera.yaml,target={stem}.target.csv,mount=fixed"


def _run_plan(args) -> int:
    import numpy as np

    from pincal.errors import PincalError
    from pincal.model.collision import self_collision
    from pincal.io.measurements_csv import measurements_bytes
    from pincal.io.outputs import Outputs
    from pincal.io.strict_json import strict_json
    from pincal.cli.options import check_sizes
    from pincal.campaigns.planning import plan

    if args.trajectory:  # an exciting trajectory for dynamic identification
        from pincal.cli.dynamics_design import run_plan_trajectory

        return run_plan_trajectory(args)
    from pincal.cli.dynamics_design import refuse_trajectory_options

    refuse_trajectory_options(args)
    if args.n is None:
        raise PincalError("plan: --n is required (configurations to choose), unless --trajectory")
    args.criterion = args.criterion or "O1"
    robot = load_robot_of(args)
    check_sizes("plan", args, robot)
    sockets = dict(_socket(text) for text in args.socket)
    if len(sockets) != len(args.socket):
        raise PincalError("--socket: the same socket name is given twice")
    with Outputs(inputs=[*robot.input_files, args.srdf]) as outputs:
        out = outputs.file(args.out, "--out")
        report = outputs.file(args.report, "--report") if args.report else None
        collision = None if args.no_collision_check else self_collision(robot, args.srdf, args.package_dir)
        if sockets:
            from pincal.campaigns.fixture_plan import plan_fixture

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

    from pincal.cli.options import numbers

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

    from pincal.campaigns.planning import Workspace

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
