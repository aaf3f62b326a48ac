"""YAML input read safely: no objects, no aliases, no absurd sizes.

``yaml.safe_load`` builds no Python objects, but it expands aliases: a
kilobyte of nested ``&a [*b, *b, ...]`` becomes gigabytes in memory (and in
any message that prints it). Calibration files have no use for aliases,
so they are refused, and so are files and scalars far larger than any
calibration file holds (a 5,000-digit integer, say).
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from pincal.errors import DataError
from pincal.io.guarded import read_bytes

__all__ = ["MAX_FILE_BYTES", "MAX_SCALAR_CHARACTERS", "load_yaml", "shown"]

#: Largest YAML file read [bytes]; calibration files are a few kilobytes.
MAX_FILE_BYTES = 1_000_000
#: Longest scalar accepted [characters]; numbers and hashes are a few dozen.
MAX_SCALAR_CHARACTERS = 256
#: Deepest nesting of mappings and sequences accepted; calibration files nest three or four levels.
MAX_DEPTH = 32


class _Refused(yaml.YAMLError):
    def __init__(self, mark, problem: str) -> None:
        super().__init__(problem)
        self.problem_mark, self.problem = mark, problem


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses aliases and overlong scalars while composing, before anything is built."""

    depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _Refused(event.start_mark, f"YAML alias *{event.anchor[:40]} refused (aliases can expand without bound)")
        self.depth += 1
        try:
            if self.depth > MAX_DEPTH:  # before the parser's own recursion can exhaust the stack
                raise _Refused(self.peek_event().start_mark, f"nesting deeper than {MAX_DEPTH} levels is refused")
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1

    def compose_scalar_node(self, anchor):
        event = self.peek_event()
        if len(event.value) > MAX_SCALAR_CHARACTERS:
            raise _Refused(
                event.start_mark,
                f"a value of {len(event.value)} characters ({shown(event.value)}) is refused "
                f"(at most {MAX_SCALAR_CHARACTERS})",
            )
        return super().compose_scalar_node(anchor)


def load_yaml(path: str | os.PathLike, what: str = "YAML file"):
    """The data of a YAML file, read with :class:`_StrictLoader`.

    Raises:
        DataError: The file cannot be read, is too large, is not YAML, or has
            an alias or an overlong scalar (naming the line).
    """
    path = Path(path)
    data = read_bytes(path, str(path), what, MAX_FILE_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: the {what} is not UTF-8 text (undecodable byte at offset {exc.start})") from None
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except _Refused as exc:
        raise DataError(f"{path}: {exc.problem} (line {exc.problem_mark.line + 1})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise DataError(f"{path}: not valid YAML{where}: {problem}") from None
    except RecursionError:
        raise DataError(f"{path}: the {what} is nested too deeply to read") from None


def shown(value, limit: int = 40) -> str:
    """``repr(value)`` cut to ``limit`` characters, for messages about values that may be huge."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"
