"""Every script in examples/ runs on a plain clone: shipped data only, no ../shared beside it."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import HIDE_SHARED, REPO

EXAMPLES = sorted((REPO / "examples").glob("*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(script, plain_clone):
    done = subprocess.run([sys.executable, str(Path("examples") / script.name)], cwd=plain_clone,
                          env={**os.environ, **HIDE_SHARED}, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() and "Traceback" not in done.stderr


def test_real_data_benchmark_runs_without_the_unshipped_set(plain_clone):
    """benchmarks/real_data.py on a plain clone: the shipped sets run, fanuc.csv is said to be absent."""
    done = subprocess.run([sys.executable, "benchmarks/real_data.py", "--sets", "ur10.csv", "fanuc.csv", "--folds", "2"],
                          cwd=plain_clone, env={**os.environ, **HIDE_SHARED}, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    lines = done.stdout.splitlines()
    assert any(line.startswith("ur10.csv        23 ") for line in lines), done.stdout
    assert any(line.startswith("fanuc.csv    not here: it states no licence, so it is not shipped") for line in lines)
