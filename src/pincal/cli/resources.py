"""What a run will need, against what the machine has: sizes refused before the work, not after it.

The estimates count the largest arrays each computation holds at once,
times the copies its code makes (measured with tracemalloc on small runs,
see benchmarks/memory_estimates.py, and rounded up). They are meant to
catch sizes that cannot work (a billion candidates, a thousand markers
with a Jacobian of many gigabytes), not to budget memory to the byte.
"""

from __future__ import annotations

import os
from pathlib import Path

from pincal.errors import PincalError

#: Bytes of one float64.
_FLOAT = 8
#: Copies of the stacked Jacobian that a fit holds at its peak (linearisation, gathered
#: rows, the stacked matrix and its decomposition); measured 4.3-5.7.
FIT_JACOBIAN_COPIES = 6
#: The same for the Jacobian of all candidates of ``plan`` and of ``identify``'s rows; measured 2.5-3.6.
DESIGN_JACOBIAN_COPIES = 5
#: Bytes per cell of a simulated table (the arrays and the CSV text as Python strings); measured ~130.
SIMULATED_CELL_BYTES = 200
#: Memory a fit holds beside its Jacobian: the accuracy prediction's chunks (see pincal.fit.uncertainty).
FIT_OVERHEAD_BYTES = 2 * 64 * 2**20


#: Copies of the split Jacobian (dense on the global parameters, 3 values per residual on its marker) that a
#: fit with its local blocks eliminated holds at its peak (pincal.fit.local_blocks); measured 2.3-4.1.
FIT_SPLIT_COPIES = 6
#: Copies of the (P, P) covariance and its (L, 3, L, 3) local block held at once; measured 3.1-4.0.
COVARIANCE_COPIES = 5


def fit_bytes(residuals: int, parameters: int, local_parameters: int = 0) -> int:
    """Peak memory of a calibration with this many residuals and parameters [bytes].

    ``local_parameters``: those of the local blocks the fit eliminates (many markers,
    :func:`pincal.fit.local_blocks.local_family`); the dense Jacobian is then never formed.
    """
    if not local_parameters:
        return FIT_JACOBIAN_COPIES * _FLOAT * residuals * parameters + FIT_OVERHEAD_BYTES
    split = FIT_SPLIT_COPIES * _FLOAT * residuals * (parameters - local_parameters + 3)
    return split + COVARIANCE_COPIES * _FLOAT * parameters**2 + FIT_OVERHEAD_BYTES


def design_bytes(configurations: int, residuals_per_configuration: int, parameters: int) -> int:
    """Peak memory of ``plan`` (candidates) or ``identify`` (rows) [bytes]."""
    return DESIGN_JACOBIAN_COPIES * _FLOAT * configurations * residuals_per_configuration * parameters


def simulation_bytes(rows: int, cells_per_row: int) -> int:
    """Peak memory of simulating and writing a table [bytes]."""
    return SIMULATED_CELL_BYTES * rows * cells_per_row


def machine_memory() -> tuple[int, str]:
    """Memory this process can have [bytes], and what sets it: physical memory, a cgroup or ``ulimit -v``."""
    import resource

    limits = [(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "physical memory")]
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(limit_file).read_text().strip()
        except OSError:
            continue
        if text.isdigit():
            limits.append((int(text), "the cgroup's memory limit"))
    for which, name in ((resource.RLIMIT_AS, "ulimit -v"), (resource.RLIMIT_DATA, "ulimit -d")):
        soft = resource.getrlimit(which)[0]
        if soft != resource.RLIM_INFINITY:
            limits.append((soft, name))
    return min(limits)


def check_memory(what: str, needed: int) -> None:
    """Refuse a run that needs more memory than the process can have.

    Raises:
        PincalError: ``"{what} needs about N GiB of memory; this process can have M GiB (physical memory)"``.
    """
    available, limit = machine_memory()
    if needed > available:
        raise PincalError(f"{what} needs about {_size(needed)} of memory; this process can have {_size(available)} ({limit})")


def _size(count: float) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if count >= scale:
            return f"{count / scale:.1f} {unit}"
    return f"{count / 2**10:.0f} KiB"
