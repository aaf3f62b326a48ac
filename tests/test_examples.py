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
