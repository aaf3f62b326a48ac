"""Output files: written whole or not at all, never over an input, never over a device.

:class:`pincal.io.outputs.Outputs` writes the outputs of a command-line run
as one transaction; :func:`write_atomically` writes one file for the Python
API. Both check each path with :func:`check_output_path` first.
"""

from __future__ import annotations

import os
import signal
import stat
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from pincal.errors import OutputError

#: Signals held back while a few system calls that must not be cut in two run.
_HELD = {signal.SIGTERM, signal.SIGHUP, signal.SIGINT}


@contextmanager
def held_signals() -> Iterator[None]:
    """Hold SIGTERM, SIGINT and SIGHUP back for a few system calls that must not be cut in two."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signals are delivered to the main thread only
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
)


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True if both paths name one file (hard and symbolic links included)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


def normalised(path: str | os.PathLike) -> Path:
    """Where an output at ``path`` is written: the path made absolute, and through a link to its target.

    An output replaces its target atomically (a temporary beside it, renamed
    over it), so a link keeps pointing where it pointed and what it names
    gets the new contents, as a shell's ``>`` would write it.
    """
    absolute = Path(os.path.abspath(os.fspath(path)))
    return Path(os.path.realpath(absolute)) if os.path.islink(absolute) else absolute


def temporary_name(name: str) -> str:
    """A hidden, unique name for the temporary file of the output ``name`` (beside it)."""
    return f".{name}.{os.urandom(4).hex()}.tmp"  # (secrets would import hashlib)


def check_output_path(path: str | os.PathLike, flag: str, inputs: Iterable[str | os.PathLike] = ()) -> None:
    """Refuse an output path that cannot take a new regular file, or that is an input.

    An output is written beside its path and renamed over it, which would
    replace a device (``/dev/null``), a FIFO or ``/dev/stdout`` by a regular
    file: those are refused, and so are links to them, directories, and
    paths whose directory does not exist.

    Raises:
        OutputError: Naming ``flag`` (``"--out"``, or the function's argument) and the path.
    """
    where = f"{flag} {path}" if flag else str(path)
    process = next((hop for hop in _link_hops(path) if hop.parts[1:2] == ("proc",)), None)
    if process is not None:  # /dev/stdout, /proc/self/fd/1: a process's descriptor, whatever it points to now
        raise OutputError(f"{where}: is a link to {process}, a process's file descriptor, not a regular file; "
                          "pincal writes regular files only")
    target = normalised(path)
    for source in inputs:
        if same_file(target, source) or _inside_folder(target, source):
            raise OutputError(f"{where}: refusing to overwrite the input {source}")
    if os.path.lexists(target):
        try:
            mode = os.stat(target).st_mode
        except OSError:
            mode = None  # a dangling link: it is replaced, and what it named does not exist
        if mode is not None:
            for test, kind in _KINDS:
                if test(mode):
                    link = "a link to " if os.path.islink(path) else ""
                    raise OutputError(f"{where}: is {link}{kind}, not a regular file; pincal writes regular files only")
    directory = target.parent
    if not directory.is_dir():
        raise OutputError(f"{where}: cannot write, directory {directory} does not exist")


def _link_hops(path: str | os.PathLike, limit: int = 40) -> list[Path]:
    """Every path a chain of links from ``path`` passes through (``/proc/self/fd/1`` before where it points)."""
    hops, current = [], Path(os.path.abspath(os.fspath(path)))
    while os.path.islink(current) and len(hops) < limit:
        current = Path(os.path.abspath(os.path.join(current.parent, os.readlink(current))))
        hops.append(current)
    return hops


def _inside_folder(target: Path, source: str | os.PathLike) -> bool:
    """True if ``target`` is an existing file inside the input folder ``source`` (a bag's metadata, say)."""
    folder = Path(source)
    if not folder.is_dir() or not target.exists():
        return False
    return Path(os.path.realpath(target)).is_relative_to(Path(os.path.realpath(folder)))


def check_outputs(outputs: Iterable[str | os.PathLike], inputs: Iterable[str | os.PathLike]) -> None:
    """Refuse, before any work, outputs that would overwrite an input or land nowhere."""
    outputs, inputs = list(outputs), list(inputs)
    for out in outputs:
        check_output_path(out, "", inputs)
    resolved = [Path(o).resolve() for o in outputs]
    if len(set(resolved)) != len(resolved):
        raise OutputError("the same output path is given twice")


def write_atomically(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``path``, then rename it into place."""
    check_output_path(path, "")
    path = normalised(path)
    temporary = path.with_name(temporary_name(path.name))
    created = False
    try:
        with held_signals():  # once the temporary exists, the handler below is sure to see it
            # O_EXCL never clobbers another file; 0o666 lets the umask decide, as for any new file.
            fd = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            created = True
        with os.fdopen(fd, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException as exc:
        if created:
            with held_signals():
                temporary.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None
        raise
