"""Output files: written whole or not at all, never over an input."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from pincal.errors import OutputError


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True if both paths name one file (hard and symbolic links included)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


def check_outputs(outputs: Iterable[str | os.PathLike], inputs: Iterable[str | os.PathLike]) -> None:
    """Refuse, before any work, outputs that would overwrite an input or land nowhere."""
    outputs, inputs = list(outputs), list(inputs)
    for out in outputs:
        for source in inputs:
            if same_file(out, source):
                raise OutputError(f"{out}: refusing to overwrite the input {source}")
        directory = Path(out).resolve().parent
        if not directory.is_dir():
            raise OutputError(f"{out}: cannot write, directory {directory} does not exist")
        if Path(out).is_dir():
            raise OutputError(f"{out}: is a directory")
    resolved = [Path(o).resolve() for o in outputs]
    if len(set(resolved)) != len(resolved):
        raise OutputError("the same output path is given twice")


def write_atomically(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place."""
    path = Path(path)
    if not path.resolve().parent.is_dir():
        raise OutputError(f"{path}: cannot write, directory {path.resolve().parent} does not exist")
    temporary = path.with_name(f".{path.name}.{os.urandom(4).hex()}.tmp")  # (secrets would import hashlib)
    try:
        # O_EXCL never clobbers another file; 0o666 lets the umask decide, as for any new file.
        fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException as exc:
        temporary.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None
        raise
