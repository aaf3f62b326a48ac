"""A robot described in xacro, expanded to URDF text by the ``xacro`` package from PyPI (no ROS needed).

Most ROS robots are described in xacro (ur_description, franka_description,
the ROS-Industrial support packages). :func:`expand_xacro` runs xacro's own
processor on the file with the arguments the user gave (``NAME:=VALUE``, as
``xacro`` and ``roslaunch`` take them) and resolves ``$(find PKG)`` through
the package folders the user named (``--package-dir``) instead of a ROS
installation's package index. The expansion is the URDF that pincal reads,
calibrates and writes back (with the same lossless rules as a URDF file), and
:attr:`XacroExpansion.note` is the comment that names where it came from.

xacro keeps its state in module globals (the file stack, the includes, the
``$(find)`` resolver): :func:`expand_xacro` sets what it needs for one
expansion and restores every global it touched, whatever happens.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
from collections.abc import Iterator, Sequence
from pathlib import Path

from pincal.records import dataclass
from pincal.errors import DataError, RobotError
from pincal.io.guarded import read_bytes

__all__ = ["XacroExpansion", "expand_xacro", "parse_xacro_argument"]

_ARGUMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*):=(.*)", re.DOTALL)


def parse_xacro_argument(text: str) -> tuple[str, str]:
    """``NAME:=VALUE`` -> ``(NAME, VALUE)``.

    Raises:
        RobotError: The text is not of that form (named with the flag).
    """
    match = _ARGUMENT.fullmatch(text)
    if match is None:
        raise RobotError(f"--xacro-arg {text!r}: expected NAME:=VALUE (as xacro takes its arguments)")
    return match[1], match[2]


@dataclass(frozen=True)
class XacroExpansion:
    """A xacro file expanded with given arguments.

    Attributes:
        path: The xacro file (absolute).
        arguments: The ``(NAME, VALUE)`` arguments it was expanded with, in the order given.
        package_dirs: The folders ``$(find PKG)`` was looked up in (absolute).
        urdf: The expanded URDF, UTF-8 bytes.
        includes: Every file the expansion read besides ``path`` (included
            xacro files, YAML files read by ``xacro.load_yaml``), absolute,
            in the order read.
    """

    path: Path
    arguments: tuple[tuple[str, str], ...]
    package_dirs: tuple[Path, ...]
    urdf: bytes
    includes: tuple[Path, ...]

    @property
    def note(self) -> str:
        """One line for the comment of a URDF written from this expansion: the xacro file and its arguments."""
        given = " ".join(f"{name}:={value}" for name, value in self.arguments) or "no arguments"
        return _comment_safe(f"expanded by xacro from {self.path} with {given}")

    @property
    def yaml_files(self) -> tuple[Path, ...]:
        """The YAML files the expansion read (where a description keeps kinematics, limits, inertias)."""
        return tuple(p for p in self.includes if p.suffix.lower() in (".yaml", ".yml"))


def expand_xacro(path: str | os.PathLike, arguments: Sequence[tuple[str, str]] = (),
                 package_dirs: Sequence[str | os.PathLike] = ()) -> XacroExpansion:
    """Expand ``path`` with xacro.

    Args:
        path: The xacro file.
        arguments: ``(NAME, VALUE)`` pairs, as ``xacro FILE NAME:=VALUE`` takes them.
        package_dirs: Folders that hold ROS packages (``DIR/PKG``), or a
            package's own folder (named PKG, or whose ``package.xml`` names
            it): ``$(find PKG)`` resolves to the first match.

    Raises:
        RobotError: The file is missing or too large, xacro is not installed,
            or xacro fails (an unknown argument, a macro error, an included
            file or package that cannot be found): one line with xacro's
            reason and the file it was reading.
    """
    path = Path(path).resolve()
    try:
        text = read_bytes(path, str(path), "URDF")  # the same bound as a URDF, before xacro reads anything
    except DataError as exc:
        raise RobotError(str(exc)) from None
    try:
        import xacro
        import xacro.substitution_args as substitution
    except ImportError:
        raise RobotError(f"{path}: reading xacro files needs the 'xacro' package (pip install xacro)") from None
    dirs = tuple(Path(d).resolve() for d in package_dirs)
    messages = io.StringIO()
    with _xacro_state(xacro, substitution, dirs, path) as state, contextlib.redirect_stderr(messages):
        try:
            document = xacro.parse(text.decode("utf-8"), str(path))
            xacro.process_doc(document, mappings=dict(arguments), verbosity=0)
            urdf = document.toprettyxml(indent="  ").encode("utf-8")
        except Exception as exc:  # xacro raises its own, expat's, NameError, KeyError... on a bad description
            where = xacro.filestack[-1] if xacro.filestack and xacro.filestack[-1] else str(path)
            if state.missing:
                searched = ", ".join(map(str, dirs)) or "no folder (name the folder holding it with --package-dir)"
                reason = f"$(find {state.missing[0]}): no ROS package {state.missing[0]!r} in {searched}"
            else:
                reason = (" ".join(str(exc).split()) or type(exc).__name__) + _hint(exc)
            raise RobotError(f"{where}: xacro cannot expand it: {reason}") from None
    read = tuple(dict.fromkeys(Path(p).resolve() for p in state.includes if Path(p).resolve() != path))
    return XacroExpansion(path, tuple(arguments), dirs, urdf, read)


@dataclass(frozen=True)
class _Expansion:
    includes: list[str]  # what xacro read (it appends to this list)
    missing: list[str]  # packages $(find) did not find


@contextlib.contextmanager
def _xacro_state(xacro, substitution, dirs: tuple[Path, ...], path: Path) -> Iterator[_Expansion]:
    """xacro's globals set for one expansion (``$(find)`` through ``dirs``), every one restored afterwards."""
    saved = (substitution._eval_find, substitution._eval_dict["find"], xacro.all_includes, xacro.filestack,
             xacro.macrostack, xacro.verbosity)
    state = _Expansion([], [])

    def find(package: str) -> str:
        found = find_package(package, dirs)
        if found is None:
            state.missing.append(package)
            raise RobotError(f"no ROS package {package!r}")
        return str(found)

    substitution._eval_find = substitution._eval_dict["find"] = find
    xacro.all_includes = state.includes
    xacro.init_stacks(str(path))
    try:
        yield state
    finally:
        (substitution._eval_find, substitution._eval_dict["find"], xacro.all_includes, xacro.filestack,
         xacro.macrostack, xacro.verbosity) = saved


def find_package(package: str, dirs: Sequence[Path]) -> Path | None:
    """The folder of ROS package ``package``: ``DIR/package``, or a DIR that is that package, in order."""
    for folder in dirs:
        if (folder / package).is_dir():
            return folder / package
        manifest = folder / "package.xml"
        if folder.name == package or (manifest.is_file() and _manifest_name(manifest) == package):
            return folder
    return None


def _manifest_name(manifest: Path) -> str | None:
    match = re.search(rb"<name>\s*([^<\s]+)\s*</name>", manifest.read_bytes()[:100_000])
    return match[1].decode("utf-8", "replace") if match else None


def _hint(exc: Exception) -> str:
    if "Undefined substitution argument" in str(exc):
        return " (give it with --xacro-arg NAME:=VALUE)"
    return ""


def _comment_safe(text: str) -> str:
    """``text`` with what an XML comment cannot hold (``--``, a trailing ``-``) broken up."""
    while "--" in text:
        text = text.replace("--", "- -")
    return text + " " if text.endswith("-") else text
