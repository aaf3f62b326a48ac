"""``pincal dynamics``, ``pincal validate DYN.json`` and ``pincal simulate --dynamics``: dynamic identification.

A thin layer over :mod:`pincal.dynamics`. :mod:`pincal.cli` adds the
``dynamics`` parser; ``validate`` and ``simulate`` hand a dynamics report,
or ``--dynamics``, to the functions here. Same exit statuses and
``error:`` lines as every command: 0 ok, 1 the physically consistent fit
did not converge (nothing written), 2 bad input (nothing written).
"""

from __future__ import annotations

import argparse
import sys

from pincal.cli.arguments import EXIT_NOT_CONVERGED, EXIT_OK, robot_arguments

_TERMS = ("viscous", "coulomb", "offset", "rotor_inertia")


def add_parser(commands) -> None:
    """Add the ``dynamics`` sub-command."""
    dyn = commands.add_parser(
        "dynamics", help="identify inertial parameters, friction and rotor inertia from torque recordings",
        epilog="examples:\n"
        "  pincal dynamics data/tiago_48_hey5.urdf --tool arm_tool_link --data data/tiago_dynamics.csv:rows=921-4149 \\\n"
        "      --held-out data/tiago_dynamics.csv:rows=4736-6791 --out tiago_id.urdf --report tiago_dyn.json\n"
        "  pincal dynamics ur10 --data run1.csv --data run2.csv --held-out run3.csv --out ur10_id.urdf --report dyn.json\n"
        "  pincal dynamics tx40.urdf --tool tool0 --data tx40.csv --motor-positions --drive-gains joint_1=1,... \\\n"
        "      --gear-ratios joint_1=32,... --coupling joint_6:joint_5=32 --out tx40_id.urdf --report dyn.json\n"
        "exit status: 0 ok, 1 the consistent fit did not converge, 2 bad input or a result worse than the URDF "
        "(nothing written)\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    robot_arguments(dyn)
    dyn.add_argument("--data", action="append", required=True, metavar="RECORDING[:rows=A-B,rate=HZ,payload=...]",
                     help="recording CSV (time, positions, <joint>.effort or .current) or ROS bag of JointState; "
                     "repeatable, each with its own clock")
    dyn.add_argument("--held-out", action="append", metavar="RECORDING[:...]",
                     help="recording to validate on (default: the last quarter of each --data is held out)")
    dyn.add_argument("--out", required=True, metavar="IDENTIFIED.urdf",
                     help="the URDF with the chain links' <inertial> (and <dynamics>) identified")
    dyn.add_argument("--report", required=True, metavar="DYN.json", help="the report (JSON)")
    dyn.add_argument("--parameters", metavar="PARAMS.yaml", help="every parameter, formula and units (.yaml or .json)")
    dyn.add_argument("--html", metavar="DYN.html", help="a self-contained HTML page of the identification")
    transmission_arguments(dyn)
    dyn.add_argument("--joints-topic", default="/joint_states", metavar="TOPIC", help="bags: the JointState topic")
    dyn.add_argument("--cutoff", type=float, metavar="HZ", help="low-pass cut-off (default: from the spectrum)")
    dyn.add_argument("--coulomb-velocity", type=float, default=0.01, metavar="V",
                     help="smooth Coulomb law f_c tanh(v / V) [rad/s, m/s] (default 0.01)")
    dyn.add_argument("--drive-terms", default=",".join(_TERMS), metavar="TERMS",
                     help=f"per-drive terms, comma-separated from {', '.join(_TERMS)} (default all)")
    dyn.add_argument("--method", choices=("consistent", "least-squares"), default="consistent",
                     help="physically consistent fit (default) or plain weighted least squares")
    dyn.add_argument("--prior-weight", type=float, metavar="W",
                     help="weight of the URDF prior (default: chosen on a later block of the training rows)")
    dyn.add_argument("--payload", metavar="MASS,X,Y,Z",
                     help="the payload [kg] at X,Y,Z [m] in the tool frame, in recordings marked payload=known")
    dyn.add_argument("--identify-gains", action="store_true",
                     help="identify a drive-gain correction per joint (needs payload=known and payload-free recordings)")
    dyn.add_argument("--force", action="store_true", help="write a result worse than the URDF on held-out data")
    dyn.add_argument("--quiet", action="store_true", help="print nothing but errors")
    dyn.set_defaults(run=run_dynamics)


def transmission_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--drive-gains", metavar="JOINT=K,...",
                        help="torque per unit of the .current signal, motor side (sign included)")
    parser.add_argument("--gear-ratios", metavar="JOINT=R,...", help="motor turns per joint turn (default 1)")
    parser.add_argument("--coupling", action="append", metavar="MOTOR_JOINT:JOINT=R",
                        help="the motor of MOTOR_JOINT also turns R per unit of JOINT (a coupled wrist)")
    parser.add_argument("--position-offsets", metavar="JOINT=O,...", help="added to the joint angles [rad, m]")
    parser.add_argument("--motor-positions", action="store_true", help="the position columns are motor angles")


def run_dynamics(args) -> int:
    from pincal.dynamics.consistent import SolverFailure
    from pincal.dynamics.identification import Settings, identify_dynamics
    from pincal.dynamics.recording_files import parse_recording_argument
    from pincal.dynamics.regressor import DriveModel
    from pincal.dynamics.signals import FilterSettings
    from pincal.errors import PincalError
    from pincal.io.outputs import Outputs
    from pincal.report.parameters import check_document_path
    from pincal.model.robot import load_robot

    _check_numbers(args)
    terms = tuple(t.strip() for t in args.drive_terms.split(",") if t.strip())
    if any(t not in _TERMS for t in terms) or len(set(terms)) != len(terms):
        raise PincalError(f"--drive-terms takes a comma-separated subset of {', '.join(_TERMS)}, not {args.drive_terms!r}")
    if args.parameters:
        check_document_path(args.parameters, "--parameters")
    data = [parse_recording_argument(t, "--data") for t in args.data]
    held = [parse_recording_argument(t, "--held-out") for t in args.held_out or []]
    robot = load_robot(args.robot, args.tool)
    transmission = _transmission(args, robot)
    from pincal.cli.options import payload_option

    payload = payload_option(args.payload)
    settings = Settings(filter=FilterSettings(cutoff=args.cutoff), drives=DriveModel(terms, args.coulomb_velocity),
                        method=args.method, prior_weight=args.prior_weight, identify_gains=args.identify_gains)
    inputs = [robot.urdf_path, *(a.path for a in data), *(a.path for a in held)]
    with Outputs(inputs=inputs) as outputs:
        out = outputs.file(args.out, "--out")
        report = outputs.file(args.report, "--report")
        parameters = outputs.file(args.parameters, "--parameters") if args.parameters else None
        page = outputs.file(args.html, "--html") if args.html else None
        training = [_read(a, transmission, payload, args.joints_topic, "--data") for a in data]
        held_out = [_read(a, transmission, payload, args.joints_topic, "--held-out") for a in held] or None
        try:
            result = identify_dynamics(robot, training, held_out, transmission, settings)
        except SolverFailure as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_NOT_CONVERGED
        document = _document(result, args)
        _refuse_if_worse(result, args)
        urdf = _urdf(result)
        outputs.write(out, urdf)
        outputs.write(report, _json(document))
        if parameters is not None:
            from pincal.report.parameters import document_bytes

            outputs.write(parameters, document_bytes(result.parameters_document(), args.parameters))
        if page is not None:
            from pincal.report.dynamics_page import dynamics_html

            outputs.write(page, dynamics_html(result, document).encode("utf-8"))
        outputs.commit()
    if not args.quiet:
        from pincal.report.dynamics_summary import summary_lines

        print("\n".join(summary_lines(result, document)))
        print(f"wrote {args.out} and {args.report}" + (f", {args.parameters}" if args.parameters else "")
              + (f", {args.html}" if args.html else ""))
    return EXIT_OK


def _check_numbers(args) -> None:
    from pincal.errors import PincalError

    for flag, value, low, high in (("--cutoff", args.cutoff, 0.0, 1e6), ("--coulomb-velocity", args.coulomb_velocity,
                                   0.0, 100.0), ("--prior-weight", args.prior_weight, 0.0, 1e12)):
        if value is not None and not (low < value < high):
            raise PincalError(f"{flag} must be a finite number in ({low:g}, {high:g}), not {value!r}")


def _transmission(args, robot):
    from pincal.dynamics.transmission import parse_transmission

    return parse_transmission(robot.joint_names, args.gear_ratios, args.coupling, args.drive_gains,
                              args.position_offsets, args.motor_positions)


def _read(argument, transmission, payload, topic, flag):
    from pincal.dynamics.recording_files import read_recording_argument

    recording = read_recording_argument(argument, transmission, payload, topic, flag)
    for note in recording.notes:
        print(f"note: {recording.source}: {note}", file=sys.stderr)
    return recording


def _document(result, args) -> dict:
    from pincal.report.dynamics_document import report_document

    inputs = {"data": list(args.data), "held_out": list(args.held_out or []), "tool": result.robot.tool_frame}
    outputs = {"urdf": args.out, "report": args.report, "parameters": args.parameters, "html": args.html}
    return report_document(result, inputs, outputs)


def _refuse_if_worse(result, args) -> None:
    from pincal.errors import PincalError

    if not result.worse_than_nominal:
        return
    nominal, identified = result.validation.normalised("nominal"), result.validation.normalised("identified")
    text = (f"held out, the identified model predicts the torques worse than the URDF ({identified ** 0.5:.3g} "
            f"against {nominal ** 0.5:.3g} of the signal RMS)")
    if not args.force:
        raise PincalError(f"{text}; nothing written (--force writes it anyway)")
    print(f"warning: {text}; written because of --force", file=sys.stderr)


def _urdf(result) -> bytes:
    from pincal.errors import PincalError, RobotError

    try:
        return result.urdf_bytes()
    except RobotError as exc:
        raise PincalError(f"{exc}; nothing written (the default consistent fit writes a valid URDF)") from None


def _json(document: dict) -> bytes:
    from pincal.io.strict_json import strict_json

    return strict_json(document).encode()


# ----------------------------------------------------------------------------- validate DYN.json


def add_validate_arguments(parser: argparse.ArgumentParser) -> None:
    """``validate``'s options for a dynamics report."""
    parser.add_argument("--predictions", metavar="P.csv",
                        help="dynamics report: write time, <joint>.measured and <joint>.predicted [N m] per sample")


def is_dynamics_report(path: str) -> bool:
    from pincal.dynamics.report_file import is_dynamics_report as check

    return check(path)


def run_validate(args) -> int:
    """``pincal validate DYN.json --data RECORDING.csv [--predictions P.csv] [--report FIGURES.json]``."""
    from pincal.dynamics.recording_files import parse_recording_argument, read_recording_argument
    from pincal.dynamics.replay import predictions_csv, replay
    from pincal.dynamics.report_file import read_dynamics_report
    from pincal.report.dynamics_summary import validation_lines
    from pincal.errors import PincalError
    from pincal.io.outputs import Outputs

    for flag, given in (("--html", args.html), ("--register", args.register)):
        if given:
            raise PincalError(f"{flag} is for calibration reports; {args.calibration} is a dynamics report")
    stored = read_dynamics_report(args.calibration, args.urdf)
    argument = parse_recording_argument(args.data, "--data")
    with Outputs(inputs=[args.calibration, argument.path, stored.robot.urdf_path]) as outputs:
        predictions = outputs.file(args.predictions, "--predictions") if args.predictions else None
        report = outputs.file(args.report, "--report") if args.report else None
        recording = read_recording_argument(argument, stored.regressor.transmission, None)
        result = replay(stored, recording)
        summary = _validation_document(result.validation, result.checks, args)
        if predictions is not None:
            outputs.write(predictions, predictions_csv(stored.robot.joint_names, result))
        if report is not None:
            outputs.write(report, _json(summary))
        outputs.commit()
    if not args.quiet:
        print("\n".join(f"  {text}" for text in result.checks.texts()))
        print("\n".join(validation_lines(summary, f"{args.data}: RMS of recorded minus predicted torque "
                                                  "(a recording the fit did not see):")))
    return EXIT_OK


def _validation_document(validation, checks, args) -> dict:
    return {
        "kind": "pincal-dynamics-validation",
        "report": args.calibration,
        "data": args.data,
        "held_out": validation.description,
        "models": list(validation.models),
        "joints": [{"joint": s.joint, "unit": s.unit, "samples": s.samples, "signal_rms": s.signal_rms,
                    "rms": s.rms, "rms_filtered": s.rms_filtered, "percent": {m: s.percent(m) for m in s.rms}}
                   for s in validation.joints],
        "checks": checks.texts(),
    }


# ----------------------------------------------------------------------------- simulate --dynamics


def add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    """``simulate``'s options for ``--dynamics``."""
    parser.add_argument("--dynamics", action="store_true",
                        help="simulate a torque recording of --trajectory on a perturbed truth (see --friction)")
    parser.add_argument("--trajectory", metavar="TRAJ.csv|random",
                        help="--dynamics: the trajectory (time and positions), or random: a random Fourier "
                        "trajectory of --duration inside the limits")
    parser.add_argument("--duration", type=float, default=20.0, help="--dynamics, random trajectory: [s] (20)")
    parser.add_argument("--trajectory-seed", type=int, default=0,
                        help="--dynamics, random trajectory: its seed (the truth's is --seed: one truth, several "
                        "trajectories)")
    parser.add_argument("--rate", type=float, metavar="HZ", help="--dynamics: sample rate (default: the trajectory's; "
                        "100 for random)")
    parser.add_argument("--friction", metavar="VISCOUS,COULOMB[,ROTOR[,OFFSET]]",
                        help="--dynamics: drive terms as fractions of each joint's effort limit E: viscous E per "
                        "rad/s, Coulomb E, rotor inertia E kg m^2 per N m, offset +-E (default 0.01,0.02,0.002,0.005)")
    parser.add_argument("--jitter", type=float, default=0.0, help="--dynamics: clock steps vary by +- this share")
    parser.add_argument("--quantum", type=float, default=0.0, metavar="RAD",
                        help="--dynamics: position readings rounded to multiples of it")
    parser.add_argument("--truth-parameters", metavar="TRUE.yaml", help="--dynamics: the truth's parameter file")
    parser.add_argument("--bag", metavar="BAG_DIR", help="--dynamics: also write the recording as a ROS 2 bag (MCAP)")


def run_simulate(args) -> int:
    """``pincal simulate ROBOT --dynamics --trajectory TRAJ.csv|random --out REC.csv ...``."""
    from pathlib import Path

    import numpy as np

    from pincal.dynamics.recording_bag import bag_file_names, bag_files
    from pincal.dynamics.recording_csv import read_recording, recording_bytes
    from pincal.dynamics.simulation import perturbed_dynamics, simulate_torques
    from pincal.dynamics.trajectory import fourier_trajectory, sampled_trajectory
    from pincal.dynamics.transmission import Transmission
    from pincal.errors import PincalError
    from pincal.io.outputs import Outputs
    from pincal.report.parameters import check_document_path, document_bytes
    from pincal.model.robot import load_robot

    if not args.dynamics:
        raise PincalError("--trajectory goes with --dynamics (a torque recording)")
    if not args.trajectory:
        raise PincalError("--dynamics needs --trajectory TRAJ.csv (or random)")
    campaign = (("--n", args.n is not None), ("--instrument", args.instrument != "tracker"),
                ("--rotation-noise", args.rotation_noise is not None), ("--markers", args.markers != 1),
                ("--sessions", args.sessions is not None), ("--remounted", args.remounted), ("--frames", args.frames != 1),
                ("--harmonic", args.harmonic != 0.0), ("--compliance", args.compliance != 0.0),
                ("--payload", args.payload is not None), ("--truth-joint-errors", args.truth_joint_errors is not None),
                ("--srdf", args.srdf is not None))
    for flag, given in campaign:
        if given:
            raise PincalError(f"{flag} is for measurement campaigns, not --dynamics")
    drives = _drive_truth(args.friction)
    noise = 0.2 if args.noise is None else args.noise
    for flag, value, high in (("--noise", noise, 1e4), ("--jitter", args.jitter, 0.9), ("--quantum", args.quantum, 1.0),
                              ("--duration", args.duration, 1e5)):
        if not 0.0 <= value <= high or (flag == "--duration" and value <= 0):
            raise PincalError(f"{flag} must be in [0, {high:g}], not {value!r}")
    if args.rate is not None and not 0.0 < args.rate <= 1e5:
        raise PincalError(f"--rate must be in (0, 1e5] Hz, not {args.rate!r}")
    if args.truth_parameters:
        check_document_path(args.truth_parameters, "--truth-parameters")
    robot = load_robot(args.robot, args.tool)
    if not 0 <= args.seed < 2**63 or not 0 <= args.trajectory_seed < 2**63:
        raise PincalError("--seed and --trajectory-seed take integers in [0, 2^63)")
    rng = np.random.default_rng(args.seed)  # the truth, then the noise: one truth per seed, whatever the trajectory
    inputs = [robot.urdf_path] + ([args.trajectory] if args.trajectory != "random" else [])
    with Outputs(inputs=inputs) as outputs:
        out = outputs.file(args.out, "--out")
        truth_path = outputs.file(args.truth, "--truth") if args.truth else None
        parameters = outputs.file(args.truth_parameters, "--truth-parameters") if args.truth_parameters else None
        bag = None
        if args.bag:
            name = Path(args.bag).name
            bag = outputs.folder(args.bag, bag_file_names(name), "--bag")
        truth = perturbed_dynamics(robot, rng, drives=drives)
        if args.trajectory == "random":
            trajectory = fourier_trajectory(robot, args.duration, np.random.default_rng(args.trajectory_seed))
            rate = args.rate or 100.0
        else:
            recorded = read_recording(args.trajectory, Transmission.direct(robot.joint_names), require_torques=False)
            trajectory = sampled_trajectory(recorded)
            rate = args.rate or 1.0 / float(np.median(np.diff(recorded.times)))
        recording = simulate_torques(truth, trajectory, rate, noise, rng, args.jitter, args.quantum, args.out)
        outputs.write(out, recording_bytes(recording))
        if truth_path is not None:
            outputs.write(truth_path, truth.urdf_bytes())
        if parameters is not None:
            outputs.write(parameters, document_bytes(truth.parameters_document(), args.truth_parameters))
        if bag is not None:
            for file_name, content in bag_files(recording, Path(args.bag).name).items():
                outputs.write(bag / file_name, content)
        outputs.commit()
    print(f"wrote {recording.n_samples} samples ({rate:g} Hz, {recording.times[-1]:.4g} s, torque noise {noise:g} "
          f"N m) to {args.out}" + (f", the true robot to {args.truth}" if args.truth else "")
          + (f" and the bag {args.bag}" if args.bag else ""))
    return EXIT_OK


def _drive_truth(text: str | None):
    from pincal.dynamics.simulation import DriveTruth
    from pincal.errors import PincalError

    if text is None:
        return DriveTruth()
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if not 2 <= len(values) <= 4 or not all(0.0 <= v <= 10.0 for v in values):
        raise PincalError(f"--friction takes VISCOUS,COULOMB[,ROTOR[,OFFSET]], fractions in [0, 10], not {text!r}")
    names = ("viscous", "coulomb", "rotor_inertia", "offset")
    return DriveTruth(**dict(zip(names, values)))
