"""The output files of one run, written as a transaction: all of them, complete, or none.

A run declares every output before its work starts (:meth:`Outputs.file`,
:meth:`Outputs.folder`). Each path is checked then (see
:func:`pincal.io.files.check_output_path`: its directory exists, it is no
input, no directory, device, FIFO or socket, and no link to one) and a
temporary file is created beside it at once, which proves that the
directory takes files. The results are written into the temporaries;
:meth:`Outputs.commit` renames them into place, with SIGTERM, SIGINT and
SIGHUP held back, once every output is complete. Leaving the ``with`` block
any other way (an error, an exception, Ctrl-C, or SIGTERM / SIGHUP, which
raise :class:`Terminated` while a transaction is open) removes the
temporaries: nothing of a failed run is left behind, and files that were
there before are untouched.

The renames themselves are not one atomic step: a power cut or SIGKILL in
the microseconds between two renames can leave some outputs new and others
old. Nothing short of that can.
"""

from __future__ import annotations

import errno
import os
import signal
import threading
from collections.abc import Iterable
from dataclasses import field
from pathlib import Path

from pincal.records import dataclass
from pincal.errors import OutputError
from pincal.io.files import check_output_path, held_signals, normalised, temporary_name

__all__ = ["Outputs", "Terminated", "held_signals"]

#: Signals that end a run; while outputs are open they raise :class:`Terminated` (SIGINT: KeyboardInterrupt).
_ENDING = (signal.SIGTERM, signal.SIGHUP)


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived while a run had outputs open (a BaseException, like KeyboardInterrupt)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@dataclass(eq=False)  # a record of one run: compared by identity
class _Pending:
    """One output: where it goes, its temporary file (and open descriptor), and whether it is complete."""

    target: Path
    flag: str
    shown: str  # the path as the user gave it, for messages
    temporary: Path
    descriptor: int | None
    required: bool = True  # a folder's files may go unwritten (left out at commit)
    complete: bool = False


@dataclass(eq=False)  # a record of one run: compared by identity
class _Folder:
    """A folder of outputs; ``staging`` is a temporary folder beside it when it does not exist yet."""

    target: Path
    flag: str
    staging: Path | None
    names: tuple[str, ...] = field(default_factory=tuple)


class Outputs:
    """The outputs of one run, checked before the work and moved into place together.

    Usage::

        with Outputs(inputs=[urdf, data]) as outputs:
            out = outputs.file(args.out, "--out")        # checked, temporary created
            ...                                          # the work
            outputs.write(out, urdf_bytes)
            outputs.commit()                             # all renamed into place

    Args:
        inputs: The run's input files; no output may be one of them.
    """

    def __init__(self, inputs: Iterable[str | os.PathLike | None] = ()) -> None:
        self._inputs = tuple(Path(p) for p in inputs if p is not None)
        self._pending: dict[Path, _Pending] = {}
        self._folders: list[_Folder] = []
        self._previous_handlers: dict[int, object] = {}
        self._committed = False

    # ------------------------------------------------------------------ declaring

    def file(self, path: str | os.PathLike, flag: str) -> Path:
        """Declare an output file; return the path to :meth:`write` it under.

        Raises:
            OutputError: The path cannot take the output (naming ``flag``).
        """
        target = normalised(path)
        check_output_path(path, flag, self._inputs)
        self._check_new(target, flag)
        self._create(target, os.fspath(path), flag, target.parent)
        return target

    def folder(self, path: str | os.PathLike, names: Iterable[str], flag: str) -> Path:
        """Declare a folder that may receive the files ``names``; return it (write ``folder / name``).

        ``names`` is every file the run may write there (each is checked now);
        those not written are left out at :meth:`commit`. The folder may exist
        (its other files are left alone) or not (then its parent must exist,
        and it appears with all its files at once).
        """
        target = normalised(path)
        names = tuple(names)
        if os.path.lexists(target) and not target.is_dir():
            raise OutputError(f"{flag} {path}: is not a folder")
        if target.is_dir():
            folder = _Folder(target, flag, None, names)
            for name in names:
                member = target / name
                check_output_path(os.path.join(os.fspath(path), name), flag, self._inputs)
                self._check_new(member, flag)
                self._create(member, os.path.join(os.fspath(path), name), flag, target, required=False)
            self._folders.append(folder)
            return target
        parent = target.parent
        check_output_path(path, flag, self._inputs)
        self._check_new(target, flag)
        staging = parent / temporary_name(target.name)
        with held_signals():
            try:
                os.mkdir(staging, 0o777)
            except OSError as exc:
                raise OutputError(f"{flag} {path}: cannot create a folder in {parent}: {_reason(exc)}") from None
            folder = _Folder(target, flag, staging, names)
            self._folders.append(folder)
        for name in names:
            member = target / name
            self._check_new(member, flag)
            self._create(member, os.path.join(os.fspath(path), name), flag, staging, required=False)
        return target

    def _check_new(self, target: Path, flag: str) -> None:
        for other in self._pending.values():
            if other.target == target or _same_existing(other.target, target):
                raise OutputError(f"{flag} {other.shown}: the same file is also the output of {other.flag}")

    def _create(self, target: Path, shown: str, flag: str, directory: Path, required: bool = True) -> None:
        temporary = directory / (temporary_name(target.name) if directory == target.parent else target.name)
        with held_signals():  # a temporary that exists is always registered, so always removed
            try:
                # O_EXCL never clobbers another file; 0o666 lets the umask decide, as for any new file.
                descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            except OSError as exc:
                raise OutputError(f"{flag} {shown}: cannot create a file in {directory}: {_reason(exc)}") from None
            self._pending[target] = _Pending(target, flag, shown, temporary, descriptor, required)

    # ------------------------------------------------------------------ writing

    def write(self, path: str | os.PathLike, data: bytes) -> None:
        """Fill a declared output (complete: flushed to disk); it appears only at :meth:`commit`."""
        pending = self._pending.get(normalised(path))
        if pending is None or pending.complete:
            raise RuntimeError(f"{path}: not a declared output, or written twice")
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(pending.descriptor, view):]
            os.fsync(pending.descriptor)
        except OSError as exc:
            raise OutputError(f"{pending.flag} {pending.shown}: cannot write: {_reason(exc)}") from None
        self._close(pending)
        pending.complete = True

    def commit(self) -> None:
        """Move every output into place; all must be complete."""
        missing = [p.flag for p in self._pending.values() if p.required and not p.complete]
        if missing:
            raise RuntimeError(f"outputs not written: {', '.join(missing)}")
        staged_in_new_folders = {f.staging for f in self._folders if f.staging is not None}
        with held_signals():
            for target, pending in list(self._pending.items()):
                if not pending.complete:  # a folder's file this run did not draw
                    self._close(pending)
                    os.unlink(pending.temporary)
                    del self._pending[target]
            for folder in self._folders:
                if folder.staging is not None and os.path.lexists(folder.target):
                    raise OutputError(f"{folder.flag} {folder.target}: appeared while pincal ran; nothing written")
            try:
                for folder in self._folders:
                    if folder.staging is not None:
                        os.rename(folder.staging, folder.target)
                for pending in self._pending.values():
                    if pending.temporary.parent not in staged_in_new_folders:
                        os.replace(pending.temporary, pending.target)
            except OSError as exc:
                raise OutputError(f"cannot move the outputs into place: {_reason(exc)}") from None
            self._committed = True
        for directory in {p.target.parent for p in self._pending.values()}:
            _sync_directory(directory)

    def discard(self) -> None:
        """Remove every temporary file and folder (nothing of the run is left)."""
        with held_signals():
            for pending in self._pending.values():
                self._close(pending)
                try:
                    os.unlink(pending.temporary)
                except FileNotFoundError:
                    pass
            for folder in self._folders:
                if folder.staging is not None:
                    try:
                        os.rmdir(folder.staging)
                    except FileNotFoundError:
                        pass
            self._pending.clear()
            self._folders.clear()

    @staticmethod
    def _close(pending: _Pending) -> None:
        if pending.descriptor is not None:
            os.close(pending.descriptor)
            pending.descriptor = None

    # ------------------------------------------------------------------ the transaction

    def __enter__(self) -> "Outputs":
        if threading.current_thread() is threading.main_thread():
            for signum in _ENDING:
                # Only where the signal would kill the process: a handler or SIG_IGN of the caller stays.
                if signal.getsignal(signum) is signal.SIG_DFL:
                    self._previous_handlers[signum] = signal.signal(signum, self._terminate)
        return self

    def __exit__(self, *exc_info) -> bool:
        try:
            if not self._committed:
                self.discard()
        finally:
            for signum, handler in self._previous_handlers.items():
                signal.signal(signum, handler)
            self._previous_handlers.clear()
        return False

    def _terminate(self, signum: int, frame) -> None:
        # A second signal must not cut the clean-up short: ignore the rest until the block is left.
        for ending in self._previous_handlers:
            signal.signal(ending, signal.SIG_IGN)
        raise Terminated(signum)


def _same_existing(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def _sync_directory(directory: Path) -> None:
    """Flush the renames to disk (best effort: some file systems cannot open a directory)."""
    try:
        descriptor = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)


def _reason(exc: OSError) -> str:
    if exc.errno == errno.EFBIG:
        return "file too large (a file size limit, ulimit -f?)"
    return exc.strerror or str(exc)
