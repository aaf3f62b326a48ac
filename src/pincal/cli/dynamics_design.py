"""``pincal plan --trajectory`` and ``pincal identify --dynamics``: dynamic identification before the robot moves.

A thin layer: the trajectory design is :mod:`pincal.campaigns.trajectory_design`, its limits
:mod:`pincal.campaigns.trajectory_limits`, its report :mod:`pincal.campaigns.trajectory_document`; the base
parameters without data :mod:`pincal.dynamics.structure`. Same exit statuses and ``error:`` lines as every
command; every option is checked before the robot is loaded.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from pincal.cli.arguments import EXIT_OK, load_robot_of

#: Options of a pose plan that a trajectory plan refuses, and the value each has when not given.
_POSE_OPTIONS = (("--n", "n", None), ("--candidates", "candidates", 5000), ("--measure", "measure", "position"),
                 ("--markers", "markers", 1), ("--noise", "noise", 20e-6), ("--cone", "cone", None),
                 ("--tool-point", "tool_point", "0,0,0"))
_TRAJECTORY_OPTIONS = (("--duration", "duration"), ("--harmonics", "harmonics"), ("--period", "period"),
                       ("--rate", "rate"), ("--max-velocity", "max_velocity"),
                       ("--max-acceleration", "max_acceleration"), ("--payload", "payload"),
                       ("--time-limit", "time_limit"), ("--random", "random"))


def add_plan_arguments(parser: argparse.ArgumentParser) -> None:
    """``plan``'s options for ``--trajectory``."""
    parser.add_argument("--trajectory", action="store_true",
                        help="plan an exciting trajectory for dynamic identification instead of configurations: a "
                        "Fourier series per joint, optimised for the base regressor's --criterion within every limit")
    parser.add_argument("--duration", type=float, metavar="S", help="--trajectory: its length [s] (required), a whole "
                        "number of periods")
    parser.add_argument("--harmonics", type=int, metavar="H", help="--trajectory: harmonics per joint (default 5)")
    parser.add_argument("--period", type=float, metavar="S",
                        help="--trajectory: [s] (default: the duration split into periods of at most 10 s)")
    parser.add_argument("--rate", type=float, metavar="HZ", help="--trajectory: sample rate of TRAJ.csv (default 100)")
    parser.add_argument("--max-velocity", metavar="V|JOINT=V,...",
                        help="--trajectory: joint velocity limit [rad/s, m/s], one for every joint or per joint "
                        "(default 80%% of the URDF's)")
    parser.add_argument("--max-acceleration", metavar="A|JOINT=A,...",
                        help="--trajectory: joint acceleration limit [rad/s^2, m/s^2] (default three times the "
                        "velocity limit per second)")
    parser.add_argument("--payload", metavar="MASS,X,Y,Z",
                        help="--trajectory: a payload carried [kg] at X,Y,Z [m] in the tool frame (for the torque limit)")
    parser.add_argument("--time-limit", type=float, metavar="S", help="--trajectory: the planning ends within it "
                        "(default 60 s), with the best feasible trajectory found")
    parser.add_argument("--random", type=int, metavar="N",
                        help="--trajectory: random feasible trajectories to compare with and start from (default 20)")


def refuse_trajectory_options(args) -> None:
    """A pose plan refuses the options of ``--trajectory``, and its criteria."""
    from pincal.errors import PincalError

    for flag, attribute in _TRAJECTORY_OPTIONS:
        if getattr(args, attribute) is not None:
            raise PincalError(f"{flag} is for --trajectory (an exciting trajectory), not a plan of configurations")
    if args.criterion in ("cond", "logdet"):
        raise PincalError(f"--criterion {args.criterion} is for --trajectory; configurations use O1 to O5")


def run_plan_trajectory(args) -> int:
    """``pincal plan ROBOT --trajectory --duration T --out TRAJ.csv ...``."""
    started = time.monotonic()
    from pincal.campaigns.trajectory_design import design_trajectory
    from pincal.campaigns.trajectory_document import plan_document, summary_lines
    from pincal.dynamics.trajectory import trajectory_csv
    from pincal.io.outputs import Outputs
    from pincal.io.strict_json import strict_json

    duration, period, harmonics, rate = _timing(args)
    robot = load_robot_of(args)
    limits, sources = _limits(args, robot)
    with Outputs(inputs=[*robot.input_files, args.srdf]) as outputs:
        out = outputs.file(args.out, "--out")
        report = outputs.file(args.report, "--report") if args.report else None
        limits = _with_collision(limits, args)

        def progress(text: str) -> None:
            print(f"plan: {text}", file=sys.stderr, flush=True)

        plan = design_trajectory(limits, duration, period, harmonics, rate, args.criterion or "cond",
                                 args.time_limit or 60.0, args.random or 20, seed=args.seed,
                                 progress=progress if sys.stderr.isatty() else None, started=started)
        document = plan_document(plan, limits, sources, {"out": args.out, "time_limit": args.time_limit or 60.0})
        outputs.write(out, trajectory_csv(plan.trajectory, rate))
        if report is not None:
            outputs.write(report, strict_json(document).encode())
        outputs.commit()
    print("\n".join(summary_lines(document)))
    return EXIT_OK


def _timing(args) -> tuple[float, float, int, float]:
    """Duration, period, harmonics and rate, refused before any work where they cannot make a trajectory."""
    from pincal.errors import PincalError

    for flag, attribute, default in _POSE_OPTIONS:
        if getattr(args, attribute) != default:
            raise PincalError(f"{flag} is for a plan of configurations, not --trajectory")
    if args.socket:
        raise PincalError("--socket is for a fixture plan, not --trajectory")
    if args.criterion not in (None, "cond", "logdet"):
        raise PincalError(f"--criterion {args.criterion} is for configurations; --trajectory uses cond or logdet")
    if args.duration is None:
        raise PincalError("--trajectory needs --duration S (the trajectory's length)")
    duration = args.duration
    harmonics = 5 if args.harmonics is None else args.harmonics
    rate = 100.0 if args.rate is None else args.rate
    period = args.period if args.period is not None else duration / math.ceil(duration / 10.0 - 1e-9)
    periods = duration / period
    if periods < 1 - 1e-9:
        raise PincalError(f"--duration {duration:g} s is shorter than one --period ({period:g} s)")
    if abs(periods - round(periods)) > 1e-9 * periods:
        raise PincalError(f"--duration {duration:g} s is not a whole number of --period {period:g} s periods "
                          f"({math.floor(periods)} or {math.ceil(periods)} periods: {math.floor(periods) * period:g} "
                          f"or {math.ceil(periods) * period:g} s)")
    # the identification filters at five times the motion's bandwidth (the highest harmonic, H / P), below 0.4
    # times the rate (pincal.dynamics.signals): a faster motion cannot be identified from samples at this rate
    highest = harmonics / period
    if 12.5 * highest > rate:
        raise PincalError(f"--duration {duration:g} s (period {period:g} s) is too short for {harmonics} harmonics at "
                          f"--rate {rate:g} Hz: the highest harmonic is at {highest:.3g} Hz and identification filters "
                          f"at five times it, below 0.4 times the rate (a period of at least "
                          f"{12.5 * harmonics / rate:.3g} s, fewer --harmonics, or --rate {12.5 * highest:.3g} Hz)")
    if duration * rate > 1_000_000:
        raise PincalError(f"--duration {duration:g} s at --rate {rate:g} Hz is {duration * rate:.3g} samples: at most "
                          "a million are written")
    return duration, period, harmonics, rate


def _limits(args, robot):
    """The trajectory's limits (without the collision check) and where each kind comes from."""
    from pincal.campaigns.trajectory_limits import TrajectoryLimits, effort_limits
    from pincal.dynamics.trajectory import joint_limits

    velocity = _per_joint(args.max_velocity, robot, "--max-velocity")
    acceleration = _per_joint(args.max_acceleration, robot, "--max-acceleration")
    urdf = joint_limits(robot, args.margin)
    velocity = urdf.velocity if velocity is None else _merged(velocity, urdf.velocity)
    acceleration = 3.0 * velocity if acceleration is None else _merged(acceleration, 3.0 * velocity)
    joints = joint_limits(robot, args.margin, velocity, acceleration)
    sources = {
        "position": f"the URDF's limits (one turn for continuous joints), {args.margin:g} of each range left out at "
                    "both ends (--margin)",
        "velocity": "--max-velocity" + (" (the others: 80% of the URDF's)" if "=" in (args.max_velocity or "") else "")
        if args.max_velocity else "80% of the URDF's velocity limit (2 rad/s where it gives none)",
        "acceleration": "--max-acceleration" if args.max_acceleration else "three times the velocity limit per second",
        "torque": "the URDF's effort limit, against the nominal model's inverse dynamics (RNEA)"
                  + (" with the --payload" if args.payload else ""),
    }
    from pincal.cli.options import payload_option

    payload = payload_option(args.payload)
    return TrajectoryLimits(robot, joints, effort_limits(robot), payload, _workspace(args), None), sources


def _workspace(args):
    """--floor and --box (the options check validated --box's corners)."""
    import numpy as np

    from pincal.campaigns.planning import Workspace
    from pincal.cli.options import numbers

    box = np.array(numbers(args.box, 6, "--box")) if args.box else None
    return Workspace(box_min=None if box is None else box[:3], box_max=None if box is None else box[3:],
                     floor=args.floor)


def _with_collision(limits, args):
    from dataclasses import replace

    from pincal.model.collision import self_collision
    from pincal.model.path_collision import PathCollision

    if args.no_collision_check:
        return limits
    checker = self_collision(limits.robot, args.srdf, args.package_dir)
    return replace(limits, collision=PathCollision.of(checker))


def _per_joint(text: str | None, robot, flag: str):
    """``V`` (every joint) or ``JOINT=V,...`` (NaN for the joints not named): positive, finite, at most 1e4."""
    import numpy as np

    from pincal.errors import PincalError

    if text is None:
        return None
    values = np.full(robot.n_joints, np.nan)
    entries = [e.strip() for e in text.split(",")]
    named = "=" in text
    for entry in entries:
        name, _, number = entry.rpartition("=") if named else ("", "", entry)
        try:
            value = float(number)
        except ValueError:
            value = math.nan
        if not (0.0 < value <= 1e4) or (named and name not in robot.joint_names) or (not named and len(entries) > 1):
            raise PincalError(f"{flag} takes one positive number for every joint or JOINT=VALUE,... for chain joints "
                              f"({', '.join(robot.joint_names)}), at most 1e4, not {text!r}")
        if named:
            values[robot.joint_names.index(name)] = value
        else:
            values[:] = value
    return values


def _merged(given, default):
    import numpy as np

    return np.where(np.isnan(given), default, given)


# ----------------------------------------------------------------------------- identify --dynamics


def refuse_kinematic_identify_options(args) -> None:
    """``identify --dynamics`` refuses the options of kinematic identification."""
    from pincal.errors import PincalError

    for flag, attribute, default in (("--measure", "measure", "position"), ("--markers", "markers", 1),
                                     ("--rows", "rows", 100), ("--sessions", "sessions", None),
                                     ("--remounted", "remounted", False), ("--frames", "frames", 1),
                                     ("--unknown-distance", "unknown_distance", False)):
        if getattr(args, attribute) != default:
            raise PincalError(f"{flag} is for kinematic identification, not --dynamics")


def run_identify_dynamics(args) -> int:
    """``pincal identify ROBOT --dynamics [--tool FRAME]``: the structural base parameters, JSON on stdout."""
    from pincal.dynamics.regressor import TorqueRegressor
    from pincal.dynamics.structure import structural_base_parameters, structure_document
    from pincal.io.strict_json import strict_json

    refuse_kinematic_identify_options(args)
    robot = load_robot_of(args)
    regressor = TorqueRegressor(robot)
    base = structural_base_parameters(regressor, seed=args.seed)
    print(strict_json(structure_document(regressor, base)), end="")
    return EXIT_OK
