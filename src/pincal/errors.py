"""Exception types for user-facing problems.

Every mistake a user can make (a bad file, an unknown frame, data that
identifies nothing) raises a :class:`PincalError` whose message is one line
saying what is wrong and where. The command line catches it once and prints
``error: <message>``; a notebook user sees the same message.
"""

from __future__ import annotations


class PincalError(Exception):
    """A problem with the user's input: one line, what and where."""


class RobotError(PincalError):
    """The robot description cannot be loaded or does not fit the request."""


class DataError(PincalError):
    """The measurement data is malformed or does not fit the robot."""


class IdentifiabilityError(PincalError):
    """The data does not identify what was asked for."""


class OutputError(PincalError):
    """An output cannot be written where it was asked for."""
