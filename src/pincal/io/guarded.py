"""The one guarded way every reader takes a file in: its size bounded before reading, the parser's failures named.

A hostile or damaged file must end in one ``error:`` line naming it, never
in a traceback or an exhausted machine: :func:`read_bytes` refuses a file
larger than its kind ever is before reading it (a FIFO or a device is read
only up to the bound), and :func:`parsing` turns what a third-party parser
raises on bad bytes (its own errors, ``MemoryError`` from a corrupt length
field, ``RecursionError`` from absurd nesting, ``struct.error``,
``EOFError``, ``UnicodeError``) into a :class:`~pincal.errors.DataError`.
Keep a ``parsing`` block around the library's calls only, so that a bug of
pincal's own is not mistaken for a bad file.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from pincal.errors import DataError, PincalError

#: Largest files read [bytes], per kind: far beyond any real one, well below the machine's memory.
LIMITS = {
    "YAML file": 1_000_000,
    "calibration": 256_000_000,
    "measurement file": 512_000_000,
    "recording": 1_000_000_000,
    "URDF": 64_000_000,
    "camera file": 1_000_000,
    "image": 512_000_000,
}
#: What parsers raise on bad bytes (beside their own error types, passed to :func:`parsing`).
_PARSER_FAILURES = (ValueError, EOFError, struct.error, UnicodeError, OSError, KeyError, IndexError, TypeError,
                    AttributeError, AssertionError, OverflowError, NotImplementedError, LookupError)


def read_bytes(path: str | os.PathLike, source: str, what: str, limit: int | None = None) -> bytes:
    """The bytes of ``path``, at most ``limit`` (default: :data:`LIMITS` of ``what``).

    Raises:
        DataError: The file cannot be read, or is larger than ``limit``.
    """
    limit = LIMITS[what] if limit is None else limit
    try:
        with open(path, "rb") as stream:
            data = stream.read(limit + 1)
    except OSError as exc:
        raise DataError(f"{source}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise DataError(f"{source}: more than {limit:,} bytes, far larger than a {what}")
    return data


@contextmanager
def parsing(source: str, what: str, errors: tuple[type[BaseException], ...] = ()) -> Iterator[None]:
    """Run a parser on ``source``'s bytes; what it raises on bad input becomes one :class:`DataError`.

    ``errors`` are the library's own exception types (beside the usual
    failures of parsers on damaged bytes).
    """
    try:
        yield
    except PincalError:
        raise
    except RecursionError:
        raise DataError(f"{source}: the {what} is nested too deeply to read") from None
    except MemoryError:
        raise DataError(f"{source}: the {what} would need more memory than there is: damaged or not a {what}?") from None
    except (*errors, *_PARSER_FAILURES) as exc:
        message = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise DataError(f"{source}: cannot read the {what}: {message}") from None


@contextmanager
def c_stderr_captured() -> Iterator[Callable[[], str]]:
    """Catch what C libraries write on file descriptor 2 inside the block (libpng, libjpeg), for pincal to word.

    Yields a function that returns the captured text once the block has ended. Python's own ``sys.stderr`` is
    untouched; only the descriptor is redirected, to a temporary file, and restored however the block ends.
    """
    import tempfile

    captured = {"text": ""}
    with tempfile.TemporaryFile() as sink:
        saved = os.dup(2)
        try:
            os.dup2(sink.fileno(), 2)
            yield lambda: captured["text"]
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured["text"] = sink.read(10_000).decode("utf-8", "replace")
