"""Every script in examples/ runs (smoke tests)."""

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))
DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(script, tmp_path, monkeypatch, capsys):
    needs_data = "shared" in script.read_text()
    if needs_data and not DATA.is_dir():
        pytest.skip(f"real data not found at {DATA}")
    monkeypatch.setattr(sys, "argv", [str(script), str(DATA if needs_data else tmp_path)])
    runpy.run_path(str(script), run_name="__main__")
    assert capsys.readouterr().out.strip()
