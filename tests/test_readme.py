"""README.md: every command and Python block runs as written, each block pasted alone into a fresh clone.

The steps are read from README.md itself, so that commands added later are
run too: indented lines that start with ``.venv/bin/``, ``make``, ``mkdir``
or ``cat`` (``\\`` continues a command on the next line; a here-document is
read to its end marker) and fenced ``python`` blocks, each in a fresh
interpreter. A *block* is one indented block (its commands run in order) or
one fenced block; each block runs in a clone of its own, so none may lean on
what another wrote (``out/`` is not there until a block makes it). ``make
test`` is left out: it is this suite. The clone has no ``../shared`` beside
it and the shared-data lookup points nowhere, so only what the repository
ships is there.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass

import pytest

from conftest import HIDE_SHARED, REPO, make_plain_clone

SKIPPED = {"make test"}  # runs this very suite
#: README's length limit: what a visitor needs, the rest is in the documentation (docs/).
MAX_LINES = 200


@dataclass(frozen=True)
class Step:
    line: int  # 1-based line of README.md where the step starts
    kind: str  # "command" or "python"
    text: str
    block: int  # 1-based line where the step's block starts


def readme_steps(text: str) -> list[Step]:
    """The README's commands and Python blocks, in order."""
    steps, lines, i, block = [], text.splitlines(), 0, 0
    while i < len(lines):
        fence = re.fullmatch(r"```(\w*)\s*", lines[i])
        if fence:
            end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
            if fence[1] == "python":
                steps.append(Step(i + 1, "python", "\n".join(lines[i + 1 : end]) + "\n", i + 1))
            i = end + 1
            continue
        if lines[i].startswith("    ") and (i == 0 or not lines[i - 1].strip()) and not (
                i >= 2 and lines[i - 2].startswith("    ")):
            block = i + 1  # an indented block starts after a blank line that follows prose
        command = re.match(r" {4}((?:\.venv/bin/|make |mkdir |cat )\S.*)", lines[i])
        if command and (i == 0 or lines[i - 1].startswith("    ") or not lines[i - 1].strip()):
            start, words = i, [command[1]]
            while words[-1].endswith("\\"):
                i += 1
                words[-1] = words[-1][:-1].rstrip()
                words.append(lines[i].strip())
            text = re.split(r"\s+#", " ".join(words), maxsplit=1)[0].strip()  # a trailing comment is no argument
            heredoc = re.search(r"<<'?(\w+)'?", text)
            if heredoc:  # the document's lines, as the shell reads them, up to its end marker
                body = []
                while lines[i + 1][4:] != heredoc[1]:
                    i += 1
                    body.append(lines[i][4:])
                i += 1
                text = "\n".join([text, *body, heredoc[1]])
            if text not in SKIPPED:
                steps.append(Step(start + 1, "command", text, block))
        i += 1
    return steps


def readme_blocks(text: str) -> dict[int, list[Step]]:
    """The steps grouped by block (keyed by the block's first line)."""
    blocks: dict[int, list[Step]] = {}
    for step in readme_steps(text):
        blocks.setdefault(step.block, []).append(step)
    return blocks


README = (REPO / "README.md").read_text(encoding="utf-8")
BLOCKS = readme_blocks(README)


def test_readme_is_what_a_visitor_needs():
    assert len(README.splitlines()) < MAX_LINES
    steps = readme_steps(README)
    texts = [s.text for s in steps]
    assert "make demo" in texts and not any(t.startswith("make test") for t in texts)
    assert any(".venv/bin/pincal calibrate talos --data data/talos.csv" in t for t in texts)
    assert all("\\" not in s.text for s in steps if s.kind == "command")
    assert len(BLOCKS) >= 2


def test_the_parser_groups_blocks_and_reads_here_documents():
    text = ("Prose.\n\n    make demo\n\n    output line\n\nMore prose.\n\n"
            "    mkdir -p out && cat > out/a.csv <<'EOF'\n    x,y\n    1,2\n    EOF\n    .venv/bin/pincal data \\\n"
            "        talos.csv\n\n```python\nprint(1)\n```\n")
    blocks = readme_blocks(text)
    assert [[s.text for s in b] for b in blocks.values()] == [
        ["make demo"], ["mkdir -p out && cat > out/a.csv <<'EOF'\nx,y\n1,2\nEOF", ".venv/bin/pincal data talos.csv"],
        ["print(1)\n"]]


@pytest.mark.parametrize("block", sorted(BLOCKS), ids=[f"line{n}" for n in sorted(BLOCKS)])
def test_every_readme_block_runs_alone_in_a_fresh_clone(block, tmp_path):
    clone = make_plain_clone(tmp_path / "pincal")
    env = {**os.environ, **HIDE_SHARED}
    for step in BLOCKS[block]:
        if step.kind == "python":
            argv, shell = [str(clone / ".venv" / "bin" / "python"), "-c", step.text], False
        else:
            argv, shell = step.text, True
        done = subprocess.run(argv, shell=shell, cwd=clone, env=env, capture_output=True, text=True, timeout=600)
        where = f"README.md line {step.line} ({step.kind}): {step.text.splitlines()[0]}"
        assert done.returncode == 0, f"{where}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        assert "Traceback" not in done.stderr, f"{where}\n{done.stderr[-2000:]}"


if __name__ == "__main__":  # list the steps
    for s in readme_steps(README):
        print(s.block, s.line, s.kind, s.text.splitlines()[0])
    sys.exit(0)
