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
    parser.add_argument("--package-dir", action="append", default=[], help="folder holding package:// meshes")


def robot_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("robot", metavar="ROBOT", help="URDF file or example-robot-data name (ur10, panda, ...)")
    parser.add_argument(
        "--tool", metavar="FRAME", help="frame carrying the markers (default: the robot's flange, for known names)"
    )
