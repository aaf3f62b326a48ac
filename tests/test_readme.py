"""README.md: every command and Python block runs as written, top to bottom, on a plain clone.

The steps are read from README.md itself, so that commands added later are
run too: indented lines that start with ``.venv/bin/``, ``make`` or ``cat``
(``\\`` continues a command on the next line; a here-document is read to its
end marker) and fenced ``python`` blocks, each
in a fresh interpreter. ``make test`` is left out: it is this suite. The
clone has no ``../shared`` beside it and the shared-data lookup points
nowhere, so only what the repository ships is there.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass


from conftest import HIDE_SHARED, REPO

SKIPPED = {"make test"}  # runs this very suite


@dataclass(frozen=True)
class Step:
    line: int  # 1-based line of README.md where the step starts
    kind: str  # "command" or "python"
    text: str


def readme_steps(text: str) -> list[Step]:
    """The README's commands and Python blocks, in order."""
    steps, lines, i = [], text.splitlines(), 0
    while i < len(lines):
        fence = re.fullmatch(r"```(\w*)\s*", lines[i])
        if fence:
            end = next(j for j in range(i + 1, len(lines)) if lines[j].startswith("```"))
            if fence[1] == "python":
                steps.append(Step(i + 1, "python", "\n".join(lines[i + 1 : end]) + "\n"))
            i = end + 1
            continue
        command = re.match(r" {4}((?:\.venv/bin/|make |cat )\S.*)", lines[i])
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
                steps.append(Step(start + 1, "command", text))
        i += 1
    return steps


def test_readme_parser_finds_the_steps():
    steps = readme_steps((REPO / "README.md").read_text(encoding="utf-8"))
    kinds = [s.kind for s in steps]
    assert kinds.count("python") >= 3 and kinds.count("command") >= 8
    texts = [s.text for s in steps]
    assert "make demo" in texts and not any(t.startswith("make test") for t in texts)
    assert any("import-bag out/run_mcap" in t for t in texts)  # reads the MCAP bag a Python block writes
    assert all("\\" not in s.text for s in steps if s.kind == "command")
    assert any(t.startswith("cat > out/program.csv <<'EOF'\n") and t.endswith("\nEOF") for t in texts)


def test_every_readme_step_runs_on_a_plain_clone(plain_clone):
    env = {**os.environ, **HIDE_SHARED}
    for step in readme_steps((plain_clone / "README.md").read_text(encoding="utf-8")):
        if step.kind == "python":
            argv, shell = [str(plain_clone / ".venv" / "bin" / "python"), "-c", step.text], False
        else:
            argv, shell = step.text, True
        done = subprocess.run(argv, shell=shell, cwd=plain_clone, env=env, capture_output=True, text=True,
                              timeout=600)
        where = f"README.md line {step.line} ({step.kind}): {step.text.splitlines()[0]}"
        assert done.returncode == 0, f"{where}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        assert "Traceback" not in done.stderr, f"{where}\n{done.stderr[-2000:]}"
    assert (plain_clone / "out" / "run.csv").is_file() and (plain_clone / "out" / "talos.html").is_file()


if __name__ == "__main__":  # list the steps
    for s in readme_steps((REPO / "README.md").read_text(encoding="utf-8")):
        print(s.line, s.kind, s.text.splitlines()[0])
    sys.exit(0)
