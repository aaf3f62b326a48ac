"""What every command's parser shares: exit statuses, the error-line parser, the robot and collision arguments."""

from __future__ import annotations

import argparse

#: Exit statuses: success; the fit did not converge (outputs written); bad input (nothing written).
EXIT_OK, EXIT_NOT_CONVERGED, EXIT_USER_ERROR = 0, 1, 2


class Parser(argparse.ArgumentParser):
    """argparse, with a usage mistake reported like every other error: one ``error:`` line."""

    def error(self, message: str):
        self.exit(EXIT_USER_ERROR, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def collision_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-collision-check", action="store_true", help="allow self-colliding configurations")
    parser.add_argument("--srdf", help="collision pairs to ignore (default: an SRDF found next to the URDF)")


def robot_arguments(parser: argparse.ArgumentParser, tool: bool = True) -> None:
    """ROBOT (a URDF or xacro file, or a name), its xacro arguments and package folders, and --tool."""
    parser.add_argument("robot", metavar="ROBOT",
                        help="URDF or xacro file, or example-robot-data name (ur10, panda, ...)")
    if tool:
        parser.add_argument(
            "--tool", metavar="FRAME", help="frame carrying the markers (default: the robot's flange, for known names)"
        )
    parser.add_argument("--xacro-arg", action="append", default=[], metavar="NAME:=VALUE",
                        help="an argument of a xacro ROBOT, as xacro takes it (repeatable)")
    parser.add_argument("--package-dir", action="append", default=[], metavar="DIR",
                        help="folder holding ROS packages, or a package's own folder: package:// meshes and a "
                        "xacro's $(find PKG) (repeatable)")


def load_robot_of(args: argparse.Namespace, tool_frame: str | None = None):
    """The robot that ROBOT, --xacro-arg and --package-dir name, to --tool (or ``tool_frame``)."""
    from pincal.model.robot import load_robot

    tool = tool_frame if tool_frame is not None else getattr(args, "tool", None)
    return load_robot(args.robot, tool, xacro_args=xacro_arguments(args), package_dirs=args.package_dir)


def xacro_arguments(args: argparse.Namespace) -> list[tuple[str, str]]:
    """--xacro-arg NAME:=VALUE, as (NAME, VALUE) pairs."""
    if not args.xacro_arg:
        return []
    from pincal.io.xacro_file import parse_xacro_argument

    return [parse_xacro_argument(text) for text in args.xacro_arg]
