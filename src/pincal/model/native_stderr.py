"""Silence what C++ libraries print on the process's stderr, and keep it for the error message.

Pinocchio's URDF parser (urdfdom) and its mesh loaders write their
complaints straight to file descriptor 2 (``Error: ... at line 262 in
model.cpp``), past Python's ``sys.stderr``. pincal's contract is one
``error:`` line, so around those calls descriptor 2 is pointed at a
temporary file, and the first message is folded into pincal's own line.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

from pincal.records import dataclass

__all__ = ["NativeOutput", "captured_stderr"]

#: At most this much of what the libraries printed is kept [bytes].
_KEPT = 64 * 1024


@dataclass(eq=False)  # a record of one run: compared by identity
class NativeOutput:
    """What was written to file descriptor 2 inside :func:`captured_stderr` (set when the block ends)."""

    text: str = ""

    def first_error(self) -> str | None:
        """The first ``Error:`` message (urdfdom's, continued lines joined), or None."""
        lines = self.text.splitlines()
        for i, line in enumerate(lines):
            if line.lstrip().startswith("Error:"):
                message = [line.split("Error:", 1)[1]]
                # urdfdom continues with an indented "at line N in FILE.cpp": its own source, not the user's.
                message += [m for m in lines[i + 1 : i + 3] if m.startswith(" ") and " at line " not in m]
                return " ".join(" ".join(message).split())
        return None


@contextmanager
def captured_stderr() -> Iterator[NativeOutput]:
    """Point file descriptor 2 at a temporary file for the block; its text is in the yielded object after."""
    output = NativeOutput()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:  # unlinked at creation: nothing is left behind
        os.dup2(sink.fileno(), 2)
        try:
            yield output
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            output.text = sink.read(_KEPT).decode("utf-8", errors="replace")
