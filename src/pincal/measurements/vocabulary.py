"""The words a data file's options take for the variants of a kind, apart from the kinds themselves.

Reading a file's options checks them before any row is read, and a file of
marker positions should not import the camera models to do so.
"""

from __future__ import annotations

#: How pose rows are given: the measured frame's pose in the instrument frame,
#: or the instrument's pose in the measured frame (a wrist camera's view of a fixed board).
POSE_DIRECTIONS = ("frame-in-instrument", "instrument-in-frame")
#: How the camera is mounted: standing still and watching the tool, or on the tool watching a fixed target.
MOUNTS = ("fixed", "wrist")
#: How the camera's intrinsics are taken: as given, estimated near the given ones, or estimated freely.
INTRINSICS = ("fixed", "prior", "free")

__all__ = ["INTRINSICS", "MOUNTS", "POSE_DIRECTIONS"]
