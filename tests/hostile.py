"""What the hostile-input tests share: pincal run as a subprocess, judged on stderr bytes, status, files, inputs."""

from __future__ import annotations

import hashlib
import os
import resource
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from pincal.model.robot import resolve_urdf

PINCAL = [sys.executable, "-m", "pincal"]
UR10_URDF = resolve_urdf("ur10")


@dataclass(frozen=True)
class Run:
    code: int
    stdout: str
    stderr: bytes


def pincal(*args, cwd: Path, env: dict | None = None, file_size_limit: int | None = None,
           memory_limit: int | None = None) -> Run:
    """``pincal ARGS`` in ``cwd`` as a subprocess, with optional rlimits (bytes)."""

    def limits() -> None:
        if file_size_limit is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (file_size_limit, file_size_limit))
        if memory_limit is not None:
            resource.setrlimit(resource.RLIMIT_AS, (memory_limit, memory_limit))

    result = subprocess.run([*PINCAL, *map(str, args)], cwd=cwd, capture_output=True, timeout=300,
                            env={**os.environ, **(env or {})}, preexec_fn=limits)
    return Run(result.returncode, result.stdout.decode(), result.stderr)


def listing(directory: Path) -> set[str]:
    """Every path under ``directory``, hidden ones included (a left temporary is a failure)."""
    return {str(p.relative_to(directory)) for p in directory.rglob("*")}


def digests(paths) -> dict[str, str]:
    return {str(p): hashlib.sha256(Path(p).read_bytes()).hexdigest() for p in paths}


def assert_one_error_line(stderr: bytes, *expected: str) -> str:
    """The single ``error:`` line (and nothing but notes and warnings), holding every ``expected`` text."""
    lines = stderr.decode("utf-8").splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    others = [line for line in lines if not line.startswith(("error: ", "note: ", "warning: "))]
    assert len(errors) == 1 and not others, stderr.decode()
    for text in expected:
        assert text in errors[0], (text, errors[0])
    return errors[0]


def assert_refused(run: Run, directory: Path, before: set[str], inputs: dict[str, str], *expected: str) -> str:
    """Exit 2, one error line, no file left behind, inputs untouched."""
    assert run.code == 2, (run.code, run.stderr.decode())
    line = assert_one_error_line(run.stderr, *expected)
    assert listing(directory) == before
    assert digests(inputs) == inputs
    return line
