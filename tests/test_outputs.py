"""pincal.io.outputs: a run's outputs appear together, complete, or not at all."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from pincal.errors import OutputError
from pincal.io.outputs import Outputs, Terminated


def everything(directory: Path) -> set[str]:
    return {str(p.relative_to(directory)) for p in directory.rglob("*")}


def test_outputs_appear_only_at_commit(tmp_path):
    (tmp_path / "old.txt").write_text("previous run")
    with Outputs() as outputs:
        a = outputs.file(tmp_path / "a.txt", "--a")
        old = outputs.file(tmp_path / "old.txt", "--old")
        figures = outputs.folder(tmp_path / "figs", ["1.png", "2.png"], "--figures")
        assert {p for p in everything(tmp_path) if not p.startswith(".")} == {"old.txt"}
        outputs.write(a, b"A")
        outputs.write(old, b"new run")
        outputs.write(figures / "1.png", b"1")
        outputs.write(figures / "2.png", b"2")
        assert (tmp_path / "old.txt").read_text() == "previous run"
        outputs.commit()
    assert everything(tmp_path) == {"a.txt", "old.txt", "figs", "figs/1.png", "figs/2.png"}
    assert (tmp_path / "old.txt").read_text() == "new run" and (tmp_path / "figs" / "2.png").read_bytes() == b"2"


def test_an_existing_folder_keeps_its_other_files(tmp_path):
    (tmp_path / "figs").mkdir()
    (tmp_path / "figs" / "notes.txt").write_text("mine")
    with Outputs() as outputs:
        folder = outputs.folder(tmp_path / "figs", ["1.png"], "--figures")
        outputs.write(folder / "1.png", b"1")
        outputs.commit()
    assert everything(tmp_path) == {"figs", "figs/notes.txt", "figs/1.png"}


@pytest.mark.parametrize("failure", [OutputError("late"), KeyboardInterrupt(), Terminated(signal.SIGTERM)])
def test_any_exit_before_commit_leaves_nothing(tmp_path, failure):
    (tmp_path / "kept.txt").write_text("before")
    with pytest.raises(type(failure)):
        with Outputs() as outputs:
            a = outputs.file(tmp_path / "a.txt", "--a")
            outputs.file(tmp_path / "kept.txt", "--kept")
            outputs.folder(tmp_path / "figs", ["1.png"], "--figures")
            outputs.write(a, b"A")
            raise failure
    assert everything(tmp_path) == {"kept.txt"} and (tmp_path / "kept.txt").read_text() == "before"


def test_commit_needs_every_output(tmp_path):
    with pytest.raises(RuntimeError, match="--b"):
        with Outputs() as outputs:
            outputs.write(outputs.file(tmp_path / "a", "--a"), b"")
            outputs.file(tmp_path / "b", "--b")
            outputs.commit()
    assert everything(tmp_path) == set()


def test_declaration_checks(tmp_path):
    source = tmp_path / "input.csv"
    source.write_text("x")
    os.link(source, tmp_path / "hard.csv")
    (tmp_path / "folder").mkdir()
    with Outputs(inputs=[source]) as outputs:
        with pytest.raises(OutputError, match="--out .*hard.csv: refusing to overwrite the input"):
            outputs.file(tmp_path / "hard.csv", "--out")
        with pytest.raises(OutputError, match="is a directory"):
            outputs.file(tmp_path / "folder", "--out")
        with pytest.raises(OutputError, match="does not exist"):
            outputs.file(tmp_path / "missing" / "a", "--out")
        outputs.file(tmp_path / "a", "--out")
        with pytest.raises(OutputError, match="also the output of --out"):
            outputs.file(tmp_path / "." / "a", "--report")
        with pytest.raises(OutputError, match="also the output of --out"):
            outputs.folder(tmp_path / "a", ["x"], "--figures")
    assert everything(tmp_path) == {"input.csv", "hard.csv", "folder"}


def test_sigterm_inside_the_block_removes_the_temporaries(tmp_path):
    """The signal handler turns SIGTERM into Terminated, whose unwinding removes what was staged."""
    script = f"""
import os, signal, sys
from pincal.io.outputs import Outputs, Terminated
try:
    with Outputs() as outputs:
        path = outputs.file({str(tmp_path / 'a.txt')!r}, "--a")
        os.kill(os.getpid(), signal.SIGTERM)
        outputs.write(path, b"never")
        outputs.commit()
except Terminated as exc:
    restored = signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler lives as long as the block
    sys.exit(100 + exc.signum if restored else 1)
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60)
    assert result.returncode == 100 + signal.SIGTERM, result.stderr
    assert everything(tmp_path) == set()


@pytest.mark.parametrize("exists", [False, True])
def test_a_folders_files_that_a_run_does_not_draw_are_left_out(tmp_path, exists):
    if exists:
        (tmp_path / "figs").mkdir()
    with Outputs() as outputs:
        folder = outputs.folder(tmp_path / "figs", ["1.png", "2.png", "3.png"], "--figures")
        outputs.write(folder / "2.png", b"2")
        outputs.commit()
    assert everything(tmp_path) == {"figs", "figs/2.png"}
