"""The package's layers (docs/architecture.md): import-linter's contracts hold, and they catch what breaks them.

The contracts live in pyproject.toml. Each check runs ``lint-imports`` in a
subprocess on a package found through ``PYTHONPATH``: the real one, or a copy
of it with one module added that breaks a rule.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO

SRC = REPO / "src"


def _lint(package_parent: Path) -> subprocess.CompletedProcess:
    environment = {**os.environ, "PYTHONPATH": str(package_parent)}
    command = [sys.executable, "-c", "from importlinter.cli import lint_imports_command; lint_imports_command()",
               "--config", str(REPO / "pyproject.toml"), "--no-cache"]
    return subprocess.run(command, cwd=package_parent, env=environment, capture_output=True, text=True)


def test_the_stages_keep_their_contracts():
    run = _lint(SRC)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "2 kept, 0 broken" in run.stdout


@pytest.fixture()
def package_copy(tmp_path) -> Path:
    shutil.copytree(SRC / "pincal", tmp_path / "pincal", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


@pytest.mark.parametrize("path, text, broken", [
    # The model reaching up into the fit.
    ("model/upward.py", "from pincal.fit.result import CalibrationResult\n", "Stages import only the stages below them"),
    # Two independent siblings of one layer.
    ("use/sideways.py", "from pincal.measurements.position import PositionMeasurements\n",
     "Stages import only the stages below them"),
    # io knowing a robot.
    ("io/robot_aware.py", "from pincal.model.robot import Robot\n", "Stages import only the stages below them"),
    # A new folder that no layer names.
    ("unplaced/__init__.py", "", "Stages import only the stages below them"),
    # Two modules of one folder importing each other.
    ("fit/circle_a.py", "from pincal.fit import circle_b\n", "No circles between the modules of a folder"),
], ids=["upward", "sideways", "io-robot", "unplaced-folder", "circle"])
def test_a_module_that_breaks_a_layer_is_caught(package_copy, path, text, broken):
    target = package_copy / "pincal" / path
    target.parent.mkdir(exist_ok=True)
    target.write_text(text)
    if path == "fit/circle_a.py":
        (package_copy / "pincal" / "fit" / "circle_b.py").write_text("from pincal.fit import circle_a\n")
    run = _lint(package_copy)
    assert run.returncode != 0, run.stdout
    assert f"{broken} BROKEN" in run.stdout, run.stdout
