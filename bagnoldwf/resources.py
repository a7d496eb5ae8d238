"""What a run needs of the machine, checked before LAMMPS starts: memory.

A run's peak memory (resident set) is a fixed part, the Python process with numpy and the LAMMPS
library, plus a part per disk: LAMMPS' per-atom arrays, neighbour lists and communication
buffers, and the Python side's end state (the data file LAMMPS writes, read back into arrays).
Measured on this model (``python benchmarks/memory.py``, 2 cores, Dec 2026): the peak RSS of
``bagnoldwf run`` is 99 MB at N = 256 and grows by 1.7-1.9 kB per disk up to N = 32768 (stock
and plugin pair styles alike); of that, the end state's data file written and read back in
Python peaks at 1.9 kB per disk (linear to N = 10^6), a plain ``lmp`` process at 0.42 kB per
atom over 33 MB. The constants below are these rounded up (the LAMMPS and Python parts added,
though LAMMPS is closed before the end state is read), so that the refusal is never laxer than
the measurement. Under mpiexec each rank is an ``lmp`` process with a fixed part of its own
(33-35 MB measured for one; the 60 MB allowed include mpiexec's proxy); the disks are divided
among the ranks, which on one machine together hold them all once (ghost disks are within the
per-disk allowance). The machine's memory is the smaller of its physical memory (/proc/meminfo MemTotal, or
os.sysconf) and the memory limit of its cgroup (a container's or a batch job's).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from .model import N_MIN, ParameterError

GiB = 2.0**30
BASE_BYTES = 110e6  #: one run's process at N -> 0 (Python, numpy, h5py, the LAMMPS library)
PER_DISK_BYTES = 2.5e3  #: per disk: LAMMPS (atoms, neighbours, ghosts) and the end state in Python
RANK_BYTES = 60e6  #: each ``lmp`` process under mpiexec (ranks > 1) at N -> 0
#: per unit area of the box (d_s^2): LAMMPS' neighbour and atom-sorting bins, which fill the box
#: whatever its density (20 B/d_s^2 measured at phi = 0.001, skin 0.6; x 1.6 for the smallest
#: skin's smaller bins): negligible in dense packings, the whole need of a dilute one
AREA_BYTES = 32.0
#: cgroup files that hold a memory limit (v2, then v1); values from 2**60 up mean "no limit"
CGROUP_LIMITS = ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes")


def run_bytes(N: int, ranks: int = 1, area: float = 0.0) -> float:
    """Estimated peak memory of one run of N disks on ``ranks`` MPI ranks in a box of ``area``
    (d_s^2, L^2 of Eq. 7) (bytes)."""
    fixed = BASE_BYTES + (RANK_BYTES * ranks if ranks > 1 else 0.0)
    return fixed + PER_DISK_BYTES * N + AREA_BYTES * area


def _meminfo_total(path: str = "/proc/meminfo") -> int | None:
    try:
        for line in Path(path).read_text().splitlines():
            if line.startswith("MemTotal:"):
                return int(line.split()[1]) * 1024  # kB
    except (OSError, ValueError, IndexError):
        pass
    return None


def _own_cgroup_files() -> list[str]:
    """The memory-limit files of this process's own cgroup (v2, v1), from /proc/self/cgroup."""
    out = []
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return out
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) == 3 and parts[2].startswith("/") and parts[2] != "/":
            if parts[0] == "0" and parts[1] == "":
                out.append(f"/sys/fs/cgroup{parts[2]}/memory.max")
            elif "memory" in parts[1].split(","):
                out.append(f"/sys/fs/cgroup/memory{parts[2]}/memory.limit_in_bytes")
    return out


def _cgroup_limit(paths=None) -> tuple[int, str] | None:
    """(bytes, file) of the smallest memory limit among the cgroup files (own cgroup first, then
    the mounted root: a container's); None when none is set."""
    found = []
    for path in paths if paths is not None else [*_own_cgroup_files(), *CGROUP_LIMITS]:
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) < 2**60:
            found.append((int(text), path))
    return min(found) if found else None


def machine_memory() -> tuple[float, str]:
    """(bytes, where from) of the memory a run on this machine may use: the physical memory, or
    the cgroup's limit if it is smaller. (inf, ...) where neither can be read."""
    total, src = _meminfo_total(), "MemTotal in /proc/meminfo"
    if total is None:
        try:
            total, src = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "os.sysconf"
        except (ValueError, OSError, AttributeError):
            total, src = None, ""
    lim = _cgroup_limit()
    if lim is not None and (total is None or lim[0] < total):
        return float(lim[0]), f"the memory limit of this cgroup, {lim[1]}"
    return (float(total), src) if total is not None else (math.inf, "unknown")


def max_N(
    ranks: int = 1, at_once: int = 1, memory: float | None = None, area_per_disk: float = 0.0
) -> int:
    """The largest even N whose ``at_once`` concurrent runs fit in ``memory`` (bytes; default:
    this machine's) at a packing fraction whose box has ``area_per_disk`` (L^2/N, d_s^2); 0 when
    not even N_MIN fits."""
    mem = machine_memory()[0] if memory is None else memory
    if math.isinf(mem):
        return 2**62
    per_run = mem / max(1, at_once) - run_bytes(0, ranks)
    n = int(per_run // (PER_DISK_BYTES + AREA_BYTES * area_per_disk)) // 2 * 2
    return n if n >= N_MIN else 0


def _size(b: float) -> str:
    return f"{b / GiB / 1024:.3g} TiB" if b >= 1024 * GiB else f"{b / GiB:.3g} GiB"


def refusal(
    N: int,
    ranks: int = 1,
    at_once: int = 1,
    key: str = "N",
    *,
    area: float = 0.0,
    phi: float | None = None,
) -> ParameterError | None:
    """The error that refuses N (in a box of ``area`` d_s^2 at packing fraction ``phi``) on this
    machine (None: it fits): the parameter ``key``, the largest N that fits and what N would
    need; ``ranks`` or ``phi`` instead when no N fits for them."""
    mem, src = machine_memory()
    need = at_once * run_bytes(N, ranks, area)
    if need <= mem:
        return None
    runs = "one run" if at_once == 1 else f"{at_once} runs at once"
    on = f" on {ranks} MPI ranks" if ranks > 1 else ""
    largest = max_N(ranks, at_once, mem, area / N if N else 0.0)
    spare = mem / at_once - BASE_BYTES - PER_DISK_BYTES * N  # for the ranks and the box
    box_bound = AREA_BYTES * area > PER_DISK_BYTES * N  # a dilute box: its bins decide
    if (
        (largest == 0 or box_bound)
        and phi is not None
        and spare - RANK_BYTES * ranks * (ranks > 1) > 0
    ):
        fits = (spare - RANK_BYTES * ranks * (ranks > 1)) / AREA_BYTES  # the largest box area
        return ParameterError(
            "phi",
            phi,
            f"phi >= {phi * area / fits:.3g} on this machine for N={N}: {runs} in a box of "
            f"{area:.3g} d_s^2 would need about {_size(need)} of memory (LAMMPS' neighbour bins, "
            f"{AREA_BYTES:g} B per d_s^2), this machine has {_size(mem)} ({src})",
        )
    if largest == 0 and ranks > 1:  # the ranks' processes alone do not fit: say so, not "N <= 0"
        most = max(1, int((spare - AREA_BYTES * area) // RANK_BYTES))
        return ParameterError(
            "ranks",
            ranks,
            f"ranks <= {most} on this machine for N={N}: {runs} on {ranks} MPI ranks would need "
            f"about {_size(need)} of memory ({RANK_BYTES / 1e6:.0f} MB per lmp process), this "
            f"machine has {_size(mem)} ({src})",
        )
    return ParameterError(
        key,
        N,
        f"N <= {largest} on this machine: {runs} of N={N} disks{on} "
        f"would need about {_size(need)} of memory ({PER_DISK_BYTES / 1e3:.3g} kB per disk "
        f"+ {run_bytes(0, ranks) / 1e6:.0f} MB per run"
        + (f" + {_size(AREA_BYTES * area)} for the box" if AREA_BYTES * area > 1e6 else "")
        + f"), this machine has {_size(mem)} ({src})",
    )


def check(N: int, *args, **kw) -> None:
    """Refuse (ParameterError naming ``key``) an N whose runs would not fit in memory; the
    arguments are :func:`refusal`'s."""
    err = refusal(N, *args, **kw)
    if err is not None:
        raise err


def plan_refusal(plan, workers: int = 1, ranks: int | None = None) -> str | None:
    """Why this machine cannot run a plan's sweep (None: it can): its largest N, ``workers``
    runs at once (at most one per chain) on ``ranks`` ranks each (default the plan's), must fit
    in memory. The message names the plan key campaign.N."""
    chains = plan.chains()
    r = plan.options.ranks if ranks is None else ranks
    specs = [s.params for ch in chains for s in ch]
    if not specs:
        return None
    p = max(specs, key=lambda p: run_bytes(p.N, r, p.L**2))  # the largest run decides
    err = refusal(p.N, r, max(1, min(workers, len(chains))), "N", area=p.L**2, phi=p.phi)
    if err is None:
        return None
    key = {"N": "campaign.N", "phi": "grid.phi"}.get(err.name, f"campaign.{err.name}")
    return f"plan key {key!r}: {err}"


def runs_at_once(workers: int = 1, dask_local: int | None = None, cores=None, ranks=1) -> int:
    """How many runs a sweep may hold in memory at once: its local workers, its loopback Dask
    workers, or the runs its ``cores`` take at ``ranks`` each ("auto": one rank, the most runs)."""
    r = ranks if isinstance(ranks, int) and ranks > 0 else 1
    return max(1, workers or 1, dask_local or 1, (cores or 0) // r)


def sweep_refusal(plan, workers: int = 1, dask_local=None, cores=None, ranks=None) -> str | None:
    """The one memory check of a sweep and of its ``--pretend``: why this machine cannot hold
    the runs that ``workers`` local processes, ``dask_local`` loopback Dask workers or ``cores``
    cores would run at once (None: it can). ranks: an integer, None (the plan's) or "auto"."""
    r = ranks if isinstance(ranks, int) else (plan.options.ranks if ranks is None else 1)
    at_once = runs_at_once(workers, dask_local, cores, r)
    return plan_refusal(plan, at_once, ranks if isinstance(ranks, int) else None)
