"""Instructions of the whole `pincal calibrate` process on each shared data set, counted by callgrind.

Wall time on this project's shared 2-core VMs drifts by tens of percent over
minutes, which hides a change of a few percent. The number of instructions a
process executes (valgrind's callgrind, ``Ir``) does not depend on the load:
it is the figure to compare two versions of the code by. With ``--against
CHECKOUT`` (another clone with its own ``.venv``, say of the previous
commit), both are counted, two processes at a time, and the ratio printed.
A process under callgrind runs about 50 times slower (30-60 s here).

    .venv/bin/python benchmarks/instructions.py [--sets fanuc.csv ...] [--against /tmp/previous]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from real_data import SETS, locate  # noqa: E402

HERE = Path(__file__).resolve().parents[1]
#: Bytecode cached, as an installed package runs (this workplace's shell may turn the cache off).
ENVIRONMENT = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def instructions(runs: list[tuple[Path, list[str]]]) -> list[int | None]:
    """Instructions of ``python -m pincal ARGV`` in each (checkout, ARGV)'s venv, counted side by side.

    Each after one run that fills the caches. A process can crash under callgrind and only there: on talos,
    Pinocchio's model grew past valgrind's fixed heap segment ("brk segment overflow"), depending on where
    the process's memory happened to start. Such a run is counted again, alone, once; None if it crashes
    again.
    """
    pythons = [str(checkout / ".venv" / "bin" / "python") for checkout, _ in runs]
    for python, (_, argv) in zip(pythons, runs):
        subprocess.run([python, "-m", "pincal", *argv], check=True, capture_output=True, env=ENVIRONMENT)
    counts = _counted(list(zip(pythons, [argv for _, argv in runs])))
    return [count if count is not None else _counted([(python, argv)])[0]
            for count, python, (_, argv) in zip(counts, pythons, runs)]


def _counted(runs: list[tuple[str, list[str]]]) -> list[int | None]:
    """Instructions of each (python, ARGV) process under callgrind, started together (None: it crashed)."""
    with tempfile.TemporaryDirectory() as folder:
        started = [subprocess.Popen(["valgrind", "--tool=callgrind", f"--callgrind-out-file={folder}/{k}",
                                     python, "-m", "pincal", *argv], stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=ENVIRONMENT)
                   for k, (python, argv) in enumerate(runs)]
        said = [process.communicate()[1] for process in started]
    found = [re.search(r"I\s+refs:\s+([\d,]+)", text) for text in said]
    return [int(f[1].replace(",", "")) if f and process.returncode == 0 else None
            for f, process in zip(found, started)]


def calibrate_argv(path: Path, robot: str, tool: str, out: str, *extra: str) -> list[str]:
    return ["calibrate", robot, "--data", str(path), "--tool", tool, "--out", f"{out}/c.urdf",
            "--report", f"{out}/r.json", "--quiet", *extra]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sets", nargs="+", choices=[s[0] for s in SETS])
    parser.add_argument("--against", type=Path, help="another checkout (with its .venv) to count beside this one")
    args = parser.parse_args()
    if shutil.which("valgrind") is None:
        raise SystemExit("valgrind is not installed (Debian: apt install valgrind)")
    checkouts = [HERE] + ([args.against.resolve()] if args.against else [])
    print(f"instructions (G) of the whole process, this checkout{' / ' + str(args.against) if args.against else ''}")
    with tempfile.TemporaryDirectory() as out:
        for name, robot, tool in SETS:
            path = locate(name)
            if path is None or (args.sets and name not in args.sets):
                continue
            for label, extra in (("auto", ()), ("geometric", ("--model", "geometric"))):
                for k in range(len(checkouts)):
                    os.makedirs(f"{out}/{k}", exist_ok=True)
                counts = instructions([(checkout, calibrate_argv(path, robot, tool, f"{out}/{k}", *extra))
                                       for k, checkout in enumerate(checkouts)])
                line = f"{name:11s} {label:9s} " + " / ".join("crashed under callgrind" if c is None else
                                                              f"{c / 1e9:.3f}" for c in counts)
                if len(counts) == 2 and None not in counts:
                    line += f"   ratio {counts[0] / counts[1]:.3f}"
                print(line, flush=True)


if __name__ == "__main__":
    main()
