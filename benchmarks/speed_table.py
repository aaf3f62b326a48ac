"""The speed table (docs/speed.md), measured in one run: every figure beside its anchor (run by hand).

Each row is measured here, its anchor in the same run: Pinocchio's
Jacobian for an iteration, the fit in process for a whole process, the
finite-difference baselines and FIGAROH's whole process (where its venv is
present) for a calibration, the dense normal equations for many markers,
the row-by-row solve for a path. The load average is read before and after
each row: the machines are shared, and wall time under load says little (CPU
time from getrusage and the ratios measured side by side say more).

    .venv/bin/python benchmarks/speed_table.py [--quick] [--write-page] [--figaroh-python /tmp/fvenv/bin/python]

``--quick`` leaves out the slowest rows (100,000 rows, FIGAROH's
cross-validation on its own recordings, the Panda path row by row);
``--write-page`` puts the table between the speed page's table markers;
``--rows NAME ...`` measures only those rows and keeps the others as the page has them.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the pincal command line runs

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402

PAGE = HERE.parent / "docs" / "speed.md"  # the page that holds the table
BEGIN, END = "<!-- speed table: benchmarks/speed_table.py -->", "<!-- end of speed table -->"
ENVIRONMENT = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def iteration_rows() -> list[tuple[str, str]]:
    import pincal
    from iteration import floor_seconds, iteration_seconds

    robot, out = pincal.load_robot("ur5"), []
    for rows in (1000, 10000):
        start_load = load()
        rng = np.random.default_rng(0)
        data = pincal.simulate_campaign(pincal.perturbed_truth(robot, rng), rows, 20e-6, rng)
        result = pincal.calibrate(robot, data)
        pairs = np.array([(floor_seconds(robot, data.joint_positions), iteration_seconds(result)) for _ in range(25)])
        floor, iteration = pairs.min(axis=0)
        out.append((f"one Gauss-Newton iteration (linearisation, step, cost at the new point), {rows:,} UR5 rows "
                    "(`benchmarks/iteration.py`)",
                    f"{iteration * 1e3:.1f} ms: {iteration / floor:.1f}x Pinocchio computing the frame Jacobian at "
                    f"every row ({floor * 1e3:.1f} ms), best of 25 each, one BLAS thread; median ratio "
                    f"{np.median(pairs[:, 1] / pairs[:, 0]):.1f}; load {start_load}-{load()}"))
    return out


def scale_row(quick: bool) -> tuple[str, str]:
    sizes = [100, 1000, 10000] if quick else [100, 1000, 10000, 100000]
    start_load = load()
    # Through scale.py's own small process: a child's peak (max RSS) counts the memory of the process it was
    # forked from, and this one is large by now.
    run = subprocess.run([sys.executable, str(HERE / "scale.py"), "--sizes", *map(str, sizes)], capture_output=True,
                         text=True, check=True)
    cells = [(float(line.split()[1]), float(line.split()[3])) for line in run.stdout.splitlines()[1:] if line.strip()]
    sizes_text = " / ".join(f"{n:,}" for n in sizes)
    return (f"whole `pincal.calibrate`, {sizes_text} rows (`benchmarks/scale.py`)",
            " / ".join(f"{s:.2f}" for s, _ in cells) + " s, peak memory " + " / ".join(f"{m:.0f}" for _, m in cells)
            + f" MB; load {start_load}-{load()}")


def process_rows() -> list[tuple[str, str]]:
    """`pincal calibrate` on 1,000 UR5 rows, whole process, against the fit in process and the FD baselines."""
    import pincal
    from fd_baseline import fit_baseline
    from vs_fd_baseline import _pincal_process

    start_load = load()
    robot = pincal.load_robot("ur5")
    rng = np.random.default_rng(0)
    data = pincal.simulate_campaign(pincal.perturbed_truth(robot, rng), 1000, 20e-6, rng)
    with tempfile.TemporaryDirectory() as tmp:
        process, _, _ = _pincal_process(robot, data, Path(tmp))
    start = time.perf_counter()
    pincal.calibrate(robot, data)
    fit = time.perf_counter() - start
    baselines = []
    for as_figaroh in (True, False):
        start = time.perf_counter()
        fit_baseline(robot, data, as_figaroh=as_figaroh)
        baselines.append(time.perf_counter() - start)
    return [
        ("`pincal calibrate` on 1,000 UR5 rows, whole process (`benchmarks/vs_fd_baseline.py`)",
         f"{process:.2f} s; `pincal.calibrate` alone {fit:.2f} s; load {start_load}-{load()}"),
        ("finite-difference LM, 6 error parameters per joint, same data and start, fit alone (`benchmarks/fd_baseline.py`)",
         f"evaluated as FIGAROH evaluates its model: {baselines[0]:.2f} s ({baselines[0] / process:.1f}x pincal's whole "
         f"process); leanest evaluation we could write: {baselines[1]:.2f} s ({baselines[1] / process:.1f}x)"),
    ]


def figaroh_rows(python: str | None, quick: bool) -> list[tuple[str, str]]:
    if python is None:
        return [("FIGAROH 1.0.2 (`benchmarks/vs_figaroh.py`, optional venv)",
                 "not measured: FIGAROH's venv is not present (install it as vs_figaroh.py says)")]
    import pincal
    from real_data import SETS, locate
    from vs_figaroh import compare, cross_validation_splits, simulated_splits

    start_load = load()
    robot, splits = simulated_splits(0)
    outcomes = compare(python, robot, splits)
    p, f = outcomes["pincal"], outcomes["FIGAROH"]
    rows = [("FIGAROH 1.0.2 itself on the same 1,000 rows (`benchmarks/vs_figaroh.py`, optional venv)",
             f"fit {f.seconds:.1f} s ({f.seconds / p.seconds:.0f}x pincal's fit, {p.seconds:.2f} s), its process "
             f"{f.process_seconds:.1f} s; held-out {_rms(f.errors) * 1e6:.1f} um against pincal's "
             f"{_rms(p.errors) * 1e6:.1f} um; load {start_load}-{load()}")]
    if quick:
        return rows
    cells = []
    for name, robot_name, tool in SETS:
        if name not in ("tiago.csv", "talos.csv", "ur10.csv"):
            continue
        robot = pincal.load_robot(robot_name, tool)
        table = pincal.read_measurements(locate(name), robot.joint_names)
        outcomes = compare(python, robot, cross_validation_splits(table, 1e-5, 5, 0))  # a weight: the level is estimated
        p, f = outcomes["pincal"], outcomes["FIGAROH"]
        figaroh = "failed" if f.errors is None else f"{f.seconds:.1f} s / {_rms(f.errors) * 1e3:.3f} mm"
        cells.append(f"{name.removesuffix('.csv')}: pincal {p.seconds:.2f} s / {_rms(p.errors) * 1e3:.3f} mm, "
                     f"FIGAROH {figaroh}")
    rows.append(("FIGAROH on its own recordings, 5-fold CV, fit time summed over folds / held-out RMS "
                 "(`benchmarks/vs_figaroh.py`)", "; ".join(cells) + f"; load {load()}"))
    return rows


def whole_process_rows(python: str | None) -> list[tuple[str, str]]:
    from whole_process import measure

    start_load = load()
    rows = measure(5, python)
    cells = []
    for r in rows:
        name = r["set"].removesuffix(".csv")
        text = (f"{name} {r['auto'][0]:.2f} / {r['geometric'][0]:.2f} s wall ({r['auto'][1]:.2f} / {r['geometric'][1]:.2f} CPU; "
                f"its imports alone {r['imports'][0]:.2f} s)")
        if r["figaroh"] is not None:
            text += f", FIGAROH {r['figaroh'][0]:.1f} s ({r['figaroh'][0] / r['auto'][0]:.1f}x)"
        else:
            text += f", the fit in process {r['fit'][1]:.2f} s CPU"
        cells.append(text)
    anchor = "FIGAROH's whole process on the same rows" if python else "the fit in process (FIGAROH not present)"
    return [(f"whole `pincal calibrate` process on each shared set, `--model auto` (default) / `--model geometric`, "
             f"best of 5, beside {anchor}, best of 3 runs interleaved with pincal's (`benchmarks/whole_process.py`)",
             "; ".join(cells) + f"; load {start_load}-{load()}")]


def markers_row() -> tuple[str, str]:
    from markers import in_process, whole_process

    start_load = load()
    cells = []
    for rows in (10, 100):
        r = whole_process(rows, 1000)
        cells.append(f"{rows} x 1,000: {r['wall']:.2f} s wall ({r['cpu']:.2f} s CPU), peak {r['peak_mb']:.0f} MB "
                     f"(estimate {r['estimate_mb']:.0f} MB)")
    reduced, reduced_seconds = in_process(10, 150)
    dense, dense_seconds = in_process(10, 150, dense=True)
    difference = float(np.max(np.abs(reduced.phi - dense.phi)))
    return ("many markers, whole `pincal calibrate` process with defaults, rows x markers (`benchmarks/markers.py`)",
            "; ".join(cells) + f"; the anchor, 10 x 150 in process: Schur {reduced_seconds:.2f} s CPU, dense "
            f"{dense_seconds:.2f} s ({dense_seconds / reduced_seconds:.0f}x), parameters equal to "
            f"{difference:.0e}; load {start_load}-{load()}")


def compensation_rows(quick: bool) -> list[tuple[str, str]]:
    out = []
    for robot in ("ur10", "panda"):
        start_load = load()
        run = subprocess.run([sys.executable, str(HERE / "compensation.py"), "--robot", robot, "--runs", "3",
                              *(["--row-by-row"] if robot == "panda" and not quick else [])],
                             capture_output=True, text=True, check=True, env=ENVIRONMENT)
        lines = [" ".join(line.split()) for line in run.stdout.splitlines() if line.startswith("  ")]
        out.append((f"`pincal compensate`, 10,000 {robot.upper() if robot == 'ur10' else 'Panda'} targets, whole "
                    "process (`benchmarks/compensation.py`)", "; ".join(lines) + f"; load {start_load}-{load()}"))
    return out


def threads_and_memory_row() -> tuple[str, str]:
    """memory_estimates.py: 20,000 UR10 rows on one and two BLAS threads, and the estimates against the peaks."""
    start_load = load()
    run = subprocess.run([sys.executable, str(HERE / "memory_estimates.py")], capture_output=True, text=True,
                         check=True)
    ratios = [float(line.split()[-1]) for line in run.stdout.splitlines()
              if line.split() and line.split()[0] in ("calibrate", "simulate", "plan", "identify")]
    seconds = [float(re.search(r": ([0-9.]+) s", line)[1]) for line in run.stdout.splitlines() if "THREADS" in line]
    return ("whole `pincal.calibrate`, 20,000 UR10 rows, one / two OpenBLAS threads (`benchmarks/memory_estimates.py`)",
            f"{seconds[0]:.2f} s / {seconds[1]:.2f} s: the `pincal` command runs BLAS on one thread, which also makes "
            "its outputs independent of `OPENBLAS_NUM_THREADS`; the memory estimates that refuse oversized runs "
            f"against measured peaks (many markers included): estimate / peak {min(ratios):.1f}-{max(ratios):.1f}, "
            f"never below 1; load {start_load}-{load()}")


def real_data_row() -> tuple[str, str]:
    """real_data.py: five-fold cross-validation of every shared set, pincal's fits against the lean FD fit."""
    start_load = load()
    run = subprocess.run([sys.executable, str(HERE / "real_data.py")], capture_output=True, text=True, check=True)
    rows = [line.split() for line in run.stdout.splitlines() if line.split() and line.split()[0].endswith(".csv")
            and len(line.split()) > 10]
    pincal, baseline = [float(r[-3]) for r in rows], [float(r[-1]) for r in rows]
    return (f"{len(rows)} real data sets, 5-fold CV (`benchmarks/real_data.py`)",
            f"pincal {min(pincal):.2f}-{max(pincal):.2f} s per set (five fits), lean FD fit "
            f"{min(baseline):.1f}-{max(baseline):.1f} s; load {start_load}-{load()}")


def help_row() -> tuple[str, str]:
    pincal = str(Path(sys.executable).with_name("pincal"))
    subprocess.run([pincal, "--help"], capture_output=True, env=ENVIRONMENT)
    times = []
    for _ in range(5):
        start = time.perf_counter()
        subprocess.run([pincal, "--help"], capture_output=True, env=ENVIRONMENT, check=True)
        times.append(time.perf_counter() - start)
    return "`pincal --help`", f"{min(times):.3f} s: commands import what they run; load {load()}"


def _rms(errors) -> float:
    return float(np.sqrt(np.mean(np.sum(np.asarray(errors) ** 2, axis=1))))


def table(rows: list[tuple[str, str]]) -> str:
    head = (f"Measured by `benchmarks/speed_table.py` on {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}; the machine is "
            "shared, so each figure's load average is given beside it and its anchor was measured in the same run.")
    lines = [head, "", "| benchmark | figure |", "|---|---|"]
    lines += [f"| {name} | {figure} |" for name, figure in rows]
    return "\n".join(lines)


def write_page(text: str) -> None:
    readme = PAGE.read_text()
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(readme):
        raise SystemExit(f"{PAGE} has no {BEGIN} ... {END} markers")
    PAGE.write_text(pattern.sub(lambda _: f"{BEGIN}\n{text}\n{END}", readme))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--write-page", action="store_true")
    parser.add_argument("--figaroh-python", default="/tmp/fvenv/bin/python")
    parser.add_argument("--rows", nargs="+", choices=("iteration", "scale", "process", "figaroh", "threads", "real",
                                                      "sets", "markers", "compensate", "help"),
                        help="measure only these rows (the others are kept as the page has them)")
    args = parser.parse_args()
    from whole_process import figaroh_python_or_none

    python = figaroh_python_or_none(args.figaroh_python)
    print(f"load average at the start {load()}; FIGAROH: {python or 'not present'}", flush=True)
    rows: list[tuple[str, str]] = []
    steps = {"iteration": iteration_rows, "scale": lambda: [scale_row(args.quick)], "process": process_rows,
             "figaroh": lambda: figaroh_rows(python, args.quick), "threads": lambda: [threads_and_memory_row()],
             "real": lambda: [real_data_row()], "sets": lambda: whole_process_rows(python),
             "markers": lambda: [markers_row()], "compensate": lambda: compensation_rows(args.quick),
             "help": lambda: [help_row()]}
    for name, step in steps.items():
        if args.rows and name not in args.rows:
            continue
        for row in step():
            print(f"| {row[0]} | {row[1]} |", flush=True)
            rows.append(row)
    if args.rows:  # the other rows as the page has them
        rows = _merged(rows)
    text = table(rows)
    print("\n" + text)
    if args.write_page:
        write_page(text)
        print(f"\nwritten to {PAGE}")


def _merged(new_rows: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """The page's table rows with those measured now put in (by their benchmark's name) or appended."""
    readme = PAGE.read_text()
    block = readme[readme.index(BEGIN):readme.index(END)]
    old = [tuple(cell.strip() for cell in line.strip("|").split(" | ", 1)) for line in block.splitlines()
           if line.startswith("| ") and not line.startswith("| benchmark")]
    by_name = dict(new_rows)
    out = [(name, by_name.pop(name, figure)) for name, figure in old]
    return out + list(by_name.items())


if __name__ == "__main__":
    main()
