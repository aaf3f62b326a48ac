"""The whole `pincal calibrate` process on each shared data set, beside FIGAROH's whole process on the same rows.

Both are timed from start to exit in a new process (interpreter, imports,
reading, fitting, writing), in the same run, on the same rows (all rows of
the set; FIGAROH through benchmarks/figaroh_driver.py in its own venv, with
its ``full_params`` model, as benchmarks/vs_figaroh.py runs it). pincal runs
with its defaults (``--model auto``: four joint error models, the pose
weighting on pose sets) and with ``--model geometric``; best wall and CPU
(user + system, from getrusage) of ``--repeat`` runs, interleaved with
``--figaroh-repeat`` runs of FIGAROH (the best of those), Python's bytecode
cache on as in any installed package. Where FIGAROH's venv is absent, the
anchor is the in-process floor: the fit alone (``pincal.cli.models.fit``)
in this process. Beside both, the floor under every run: a process that
imports what the geometric run imports (the interpreter, numpy, Pinocchio,
lxml, pincal, in the run's order) and does nothing else, timed among them.
The load average is printed beside the figures: on a loaded machine wall
time says little, CPU time and the ratio more.

    .venv/bin/python benchmarks/whole_process.py [--repeat 5] [--figaroh-repeat 3] [--figaroh-python /tmp/fvenv/bin/python]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the pincal command line runs

sys.path.insert(0, str(Path(__file__).resolve().parent))

from real_data import SETS, locate  # noqa: E402

PINCAL = str(Path(sys.executable).with_name("pincal"))
#: The environment of an installed command: bytecode cached (this workplace's shell may turn that off).
ENVIRONMENT = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def process_seconds(argv: list[str], repeat: int, warm: bool = True) -> tuple[float, float]:
    """Best wall and best CPU seconds of a command over ``repeat`` runs (after one that warms the caches, if ``warm``)."""
    walls, cpus = [], []
    first = 1 if warm else 0
    for k in range(repeat + first):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True, env=ENVIRONMENT)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if k >= first:
            walls.append(wall)
            cpus.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return min(walls), min(cpus)


def pincal_argv(path: Path, robot: str, tool: str, out: str, *extra: str) -> list[str]:
    return [PINCAL, "calibrate", robot, "--data", str(path), "--tool", tool, "--out", f"{out}/c.urdf",
            "--report", f"{out}/r.json", "--quiet", *extra]


def imported_modules(argv: list[str]) -> list[str]:
    """The modules a ``pincal`` command imports, in the order it imports them (run once in a child process)."""
    code = (f"import sys; sys.argv = {argv!r}; from pincal.cli.main import main; status = main(); "
            "sys.stdout.write(chr(10).join(sys.modules)); sys.exit(status)")  # (a failed run would import less)
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=ENVIRONMENT)
    return out.stdout.splitlines()


def import_floor_argv(modules: list[str], folder: str) -> list[str]:
    """A process that imports ``modules`` in order and does nothing else: the floor under the command's wall time.

    (Modules only an interpreter's start makes, such as ``__main__``, are skipped where they cannot be imported.)
    """
    listing = Path(folder) / "modules.txt"
    listing.write_text("\n".join(modules))
    code = ("import importlib, sys\n"
            f"for name in open({str(listing)!r}).read().split():\n"
            "    if name not in sys.modules:\n"
            "        try: importlib.import_module(name)\n"
            "        except Exception: pass\n")
    return [sys.executable, "-c", code]


def in_process_fit(path: Path, robot_name: str, tool: str, extra: tuple[str, ...] = ()) -> tuple[float, float]:
    """(wall, CPU) seconds of the fit alone, in this process (what the command does between reading and writing)."""
    from pincal.cli import models
    from pincal.cli.main import _parser
    from pincal.fit import registration
    from pincal.fit.prior import DEFAULT_PRIOR
    from pincal.fit.solver import SolverOptions
    from pincal.measurements.data_files import load_campaign, parse_data_argument
    from pincal.io.units import Units
    from pincal.model.robot import load_robot

    args = _parser().parse_args(pincal_argv(path, robot_name, tool, "/tmp", *extra)[1:])
    robot = load_robot(args.robot, args.tool)
    files = [parse_data_argument(d, 1e-5, args.lever, args.pose_direction, Units(args.units, args.angles))
             for d in args.data]
    campaign = load_campaign(robot, files, {}, True)
    measurements = campaign.models[0] if len(campaign.models) == 1 else campaign.models
    options = {"options": SolverOptions(max_iterations=args.max_iterations), "prior": DEFAULT_PRIOR, "robust": None,
               "noise": "estimate", "remounted": False, "known_distances": ()}
    best = (float("inf"), float("inf"))
    for _ in range(3):
        registration._REGISTRATIONS.clear()
        wall, cpu = time.perf_counter(), time.process_time()
        models.fit(robot, measurements, args, options)
        best = (min(best[0], time.perf_counter() - wall), min(best[1], time.process_time() - cpu))
    return best


def figaroh_seconds(python: str, path: Path, robot_name: str, tool: str) -> tuple[tuple[float, float] | None, str]:
    """(wall, CPU) of FIGAROH's whole process on all rows of the set (one fit), or None and why not."""
    import pincal
    from vs_figaroh import Split, run_figaroh
    from pincal.measurements.from_table import model_from_table

    robot = pincal.load_robot(robot_name, tool)
    table = pincal.read_measurements(path, robot.joint_names)
    split = Split(model_from_table(table, 1e-5), table.joint_positions, table.points)
    with tempfile.TemporaryDirectory() as folder:
        if not _meshes_found(robot.urdf_path):  # (the FANUC URDF's meshes are not shipped): kinematics only
            robot = pincal.load_robot(str(_without_meshes(robot.urdf_path, Path(folder))), tool)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        outcome = run_figaroh(python, robot, [split])
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if outcome.errors is None:
        return None, outcome.note
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    return (outcome.process_seconds, cpu), outcome.note


def _meshes_found(urdf: str | Path) -> bool:
    """Whether every package:// file the URDF names is found in a directory above it (as the driver looks)."""
    from lxml import etree

    names = [m.get("filename") for m in etree.parse(str(urdf)).iter("mesh")]
    parents = Path(urdf).resolve().parents
    return all(any((p / n.removeprefix("package://")).is_file() for p in parents) for n in names
               if n and n.startswith("package://"))


def _without_meshes(urdf: str | Path, folder: Path) -> Path:
    """A copy of the URDF without its visual and collision elements (the same kinematics)."""
    from lxml import etree

    tree = etree.parse(str(urdf))
    for element in list(tree.iter("visual", "collision")):
        element.getparent().remove(element)
    out = folder / Path(urdf).name
    tree.write(str(out))
    return out


def measure(repeat: int, figaroh_python: str | None, sets=None, figaroh_repeat: int = 3) -> list[dict]:
    """One row per shared data set found: pincal auto / geometric, the fit in process, FIGAROH.

    The runs are interleaved (auto, geometric, FIGAROH, auto, ...), each figure the best of its runs: this
    machine's speed drifts by tens of percent over minutes, and a ratio of runs minutes apart measures the drift.
    """
    rows = []
    with tempfile.TemporaryDirectory() as out:
        for name, robot, tool in SETS:
            path = locate(name)
            if path is None or (sets and name not in sets):
                continue
            auto_argv = pincal_argv(path, robot, tool, out)
            geometric_argv = pincal_argv(path, robot, tool, out, "--model", "geometric")
            process_seconds(auto_argv, 1, warm=False)  # caches warm
            process_seconds(geometric_argv, 1, warm=False)
            floor_argv = import_floor_argv(imported_modules(geometric_argv), out)
            auto, geometric, floor, figaroh, note = [], [], [], [], ""
            for k in range(repeat):
                auto.append(process_seconds(auto_argv, 1, warm=False))
                geometric.append(process_seconds(geometric_argv, 1, warm=False))
                floor.append(process_seconds(floor_argv, 1, warm=False))
                if figaroh_python and k < figaroh_repeat and note == "":
                    seconds, note = figaroh_seconds(figaroh_python, path, robot, tool)
                    if seconds is not None:
                        figaroh.append(seconds)
            fit = in_process_fit(path, robot, tool)
            rows.append({"set": name, "auto": _best(auto), "geometric": _best(geometric), "imports": _best(floor),
                         "fit": fit,
                         "figaroh": _best(figaroh) if figaroh else None, "note": note,
                         "load": os.getloadavg()[0]})
    return rows


def _best(runs: list[tuple[float, float]]) -> tuple[float, float]:
    """Best wall and best CPU of (wall, CPU) runs."""
    return min(r[0] for r in runs), min(r[1] for r in runs)


def figaroh_python_or_none(python: str) -> str | None:
    from vs_figaroh import figaroh_version

    return python if figaroh_version(python) else None


def print_rows(rows: list[dict]) -> None:
    print(f"{'data set':11s} {'auto wall/CPU s':>16s} {'geometric wall/CPU s':>21s} {'imports wall s':>15s} "
          f"{'fit CPU s':>10s} {'FIGAROH wall/CPU s':>19s} {'FIGAROH/auto wall, CPU':>23s} {'load':>5s}")
    for r in rows:
        figaroh, ratio = "-", "-"
        if r["figaroh"] is not None:
            figaroh = f"{r['figaroh'][0]:.2f} / {r['figaroh'][1]:.2f}"
            ratio = f"{r['figaroh'][0] / r['auto'][0]:.1f}x, {r['figaroh'][1] / r['auto'][1]:.1f}x"
        print(f"{r['set']:11s} {r['auto'][0]:8.2f} / {r['auto'][1]:4.2f} {r['geometric'][0]:13.2f} / "
              f"{r['geometric'][1]:4.2f} {r['imports'][0]:15.2f} {r['fit'][1]:10.3f} {figaroh:>19s} {ratio:>23s} "
              f"{r['load']:5.1f}"
              + (f"  {r['note']}" if r["note"] else ""), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--figaroh-python", default="/tmp/fvenv/bin/python", help="python of FIGAROH's venv")
    parser.add_argument("--sets", nargs="+", choices=[s[0] for s in SETS])
    parser.add_argument("--figaroh-repeat", type=int, default=3, help="FIGAROH's runs per set, among pincal's")
    args = parser.parse_args()
    python = figaroh_python_or_none(args.figaroh_python)
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; FIGAROH: "
          f"{python or 'not installed (anchor: the fit in process)'}; best of {args.repeat} [s]")
    print_rows(measure(args.repeat, python, args.sets, args.figaroh_repeat))


if __name__ == "__main__":
    main()
