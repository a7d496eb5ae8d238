"""The cost model's calibration: the runs that measure this machine's price list (LAMMPS).

Calibration (:func:`calibrate`) runs, per N, a short and a long run from the same random start
(the difference gives R(N), the rest the random-start overhead) and a short run from the long
run's end state (the configuration-start overhead), all in this process with the same timing a
sweep worker sees (``runner.run`` with a run file written), plus one fresh interpreter that
imports the package and starts LAMMPS. With ``mpi`` it times, per N, the same long and
short runs with 2 ranks: the 2-rank speed-up of the shear run (the load average of the machine
is stored beside it: on shared cores these numbers are noisy). Measured at phi = 0.84, rate = 1e-3, sampling every
1e-3 strain (every 10 steps): the throughput depends mildly on phi (contacts per disk) and on
how often the stress is sampled.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .. import store
from ..campaign.costmodel import (
    CAL_PHI,
    CAL_RATE,
    CAL_SAMPLE_STRAIN,
    CostModel,
    MpiScaling,
    PairCost,
    describe_scaling,
    fit_scaling,
    load,
    save,
)
from ..engine import plugin, runner
from ..model import ParameterError, Params

DEFAULT_SIZES = (256, 1024, 4096)
#: atom-steps of the long calibration run per N (about 3 s at 7e6 atom-steps/s)
DEFAULT_ATOM_STEPS = 2.0e7
SHORT_STEPS = 500  #: the short runs: 50 samples, enough for the summary (>= 32 after discard)
#: the 2-rank long run computes at least this long (s, at one rank's speed): mpiexec's launch
#: varies by a second or more on shared cores, and the long-minus-short difference must beat it
MPI_MIN_RUN_S = 10.0
#: the 2-rank speed-up is measured at the calibrated N from this size up (a few hundred atoms per
#: rank say nothing about the paper's N)
MPI_MIN_N = 1024


#: the most atom-steps of one long calibration run (about an hour at the plugin's speed)
ATOM_STEPS_MAX = 1e11


def check(sizes, atom_steps: float) -> None:
    """Refuse, naming the option, calibration sizes that are no valid N or atom steps out of
    range, before anything is measured."""
    if not sizes:
        raise ParameterError("sizes", list(sizes), "a comma list of at least one N")
    for n in sizes:
        Params(N=n, phi=CAL_PHI, rate=CAL_RATE)  # names N and its range
    ok = isinstance(atom_steps, (int, float)) and 1e4 <= atom_steps <= ATOM_STEPS_MAX
    if not ok:
        raise ParameterError(
            "atom_steps", atom_steps, f"1e4 <= atom_steps <= {ATOM_STEPS_MAX:g} per long run"
        )


def measure_process_overhead(repeats: int = 2) -> float:
    """Seconds for a fresh interpreter to import the package and start one LAMMPS (min of
    ``repeats``): what every sweep (and every spawned worker) pays once."""
    code = (
        "import bagnoldwf.engine.runner, bagnoldwf.campaign.sweep, bagnoldwf.store\n"
        "from bagnoldwf.engine.mpi import ensure_libmpi\n"
        "ensure_libmpi()\n"
        "from lammps import lammps\n"
        "lammps(cmdargs=['-log', 'none', '-screen', 'none', '-nocite']).close()\n"
    )
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


def calibrate(
    sizes=DEFAULT_SIZES,
    pair: str = "auto",
    atom_steps: float = DEFAULT_ATOM_STEPS,
    short_steps: int = SHORT_STEPS,
    seed: int = 1,
    stream=None,
    repeats: int = 2,
    mpi: bool = True,
) -> tuple[str, PairCost, float]:
    """Measure (pair path, PairCost, process overhead s) on this machine; see this module's docstring.

    atom_steps: atom-steps of the long run per N (its length sets the precision of R(N));
    short_steps: steps of the short runs; repeats: each run is repeated and the fastest kept. Wall clock (perf_counter) around ``runner.run``, so
    a second process sharing the cores inflates the numbers: calibrate on an idle machine.
    mpi: also time each N with 2 ranks and fit the strong-scaling model (needs 2 cores).
    """
    stream = stream if stream is not None else sys.stderr
    resolved = runner.resolve_pair(pair)
    sizes = sorted({int(n) for n in sizes})
    thr, ovr, ovc = [], [], []
    with tempfile.TemporaryDirectory(prefix="bagnoldwf-cal-") as tmp:
        _timed(_cal_params(sizes[0], short_steps, seed), resolved, tmp)  # warm-up: LAMMPS, cache
        for N in sizes:
            r, o_random, o_config = _measure_size(
                N, atom_steps, short_steps, seed, repeats, resolved, tmp
            )
            thr.append(r)
            ovr.append(o_random)
            ovc.append(o_config)
            print(
                f"  {resolved:8s} N={N:6d}: {r / 1e6:6.3g} M atom-steps/s, overhead "
                f"{ovr[-1]:.3g} s (random start) / {ovc[-1]:.3g} s (from a configuration)",
                file=stream,
            )
        scaling = None
        if mpi and (os.cpu_count() or 1) < 2:
            print("  (one core: no 2-rank measurement, runs are priced at one rank)", file=stream)
        elif mpi:
            scaling = _measure_mpi(
                sizes, thr, ovr, atom_steps, short_steps, seed, repeats, resolved, tmp
            )
            for N, s2 in zip(scaling.N, scaling.speedup_2, strict=True):
                print(f"  {resolved:8s} N={N:6d}: 2-rank speed-up {s2:.3g}", file=stream)
            print(f"  {describe_scaling(scaling)}", file=stream)
    po = measure_process_overhead()
    now = time.strftime("%Y-%m-%dT%H:%M:%S")
    entry = PairCost(
        N=tuple(sizes),
        atom_steps_per_s=tuple(thr),
        overhead_random_s=tuple(ovr),
        overhead_config_s=tuple(ovc),
        measured=now,
        mpi=scaling,
        build=plugin.build_key() if resolved == "plugin" else "",
    )
    return resolved, entry, po


def busy(ranks: int = 2, own: float = 0.0) -> bool:
    """Whether other processes leave fewer free cores than ``ranks`` (the 1-minute load
    average less ``own``, what this process's own runs added to it, against the cores, with half
    a core of slack for the machine's own noise): a speed-up measured then is the load's, not
    MPI's."""
    try:
        load1 = os.getloadavg()[0]
    except OSError:
        return False
    return (os.cpu_count() or 1) - (load1 - own) < ranks - 0.5


#: (start, end, processes) of this process's own timed runs (monotonic clock), for own_load
_OWN_RUNS: list[tuple[float, float, int]] = []


def own_load(now: float | None = None, runs=None) -> float:
    """What this process's own timed runs (``runs``, default every one so far: 1 process at 1
    rank, R at R ranks) add to the 1-minute load average at ``now``: the load average is an
    exponential average of the runnable processes with a 60 s time constant, so a run of k
    processes from t0 to t1 adds k (exp(-(now - t1)/60) - exp(-(now - t0)/60))."""
    now = time.monotonic() if now is None else now
    runs = _OWN_RUNS if runs is None else runs
    tau = 60.0
    return sum(
        k * (math.exp(-max(now - t1, 0.0) / tau) - math.exp(-max(now - t0, 0.0) / tau))
        for t0, t1, k in runs
    )


def keep_quieter(new: PairCost, old: PairCost | None) -> tuple[PairCost, str | None]:
    """The entry to store: ``new``, except that a 2-rank scaling measured under load does not
    replace an earlier one of the same build measured without (then the earlier scaling is
    kept, and a note says so)."""
    if new.mpi is None or not new.mpi.loaded or old is None or old.mpi is None or old.mpi.loaded:
        return new, None
    if old.build != new.build:  # another kernel's scaling is not this one's
        return new, None
    note = (
        f"the 2-rank speed-up measured now ({new.mpi.load}) was under load: kept the quieter "
        f"measurement of {old.mpi.measured} ({old.mpi.load})"
    )
    return dataclasses.replace(new, mpi=old.mpi), note


def _load() -> str:
    """The machine's load while measuring (1, 5, 15 min load averages on so many cores)."""
    try:
        la = os.getloadavg()
    except OSError:
        return f"load unknown, {os.cpu_count()} cores"
    return f"load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} on {os.cpu_count()} cores"


def _measure_mpi(sizes, thr, ovr, atom_steps, short_steps, seed, repeats, pair, tmp) -> MpiScaling:
    """Per N the step time with 2 ranks (long against short run, as for one rank) and the
    extra launch cost of mpiexec; the scaling model fitted to them (cost model's docstring (campaign/costmodel.py))."""
    # before and after: the load less what this calibration's own runs added to it (its 1-rank
    # runs just before, its 2-rank runs: on 2 cores they alone would count as load)
    load0, loaded = _load(), busy(2, own=own_load())
    t1, t2, launch, used = [], [], [], []
    keep = [k for k, N in enumerate(sizes) if N >= MPI_MIN_N] or [len(sizes) - 1]
    for N, r, o1 in ((sizes[k], thr[k], ovr[k]) for k in keep):
        used.append(N)
        n_long = max(5 * short_steps, round(atom_steps / N), round(MPI_MIN_RUN_S * r / N))
        t_a = t_b = float("inf")
        for _ in range(repeats):
            t_a = min(t_a, _timed(_cal_params(N, short_steps, seed), pair, tmp, ranks=2)[0])
            t_b = min(t_b, _timed(_cal_params(N, n_long, seed), pair, tmp, ranks=2)[0])
        step2 = max(t_b - t_a, 1e-9) / (n_long - short_steps)
        t1.append(N / r)
        t2.append(step2)
        launch.append(t_a - short_steps * step2 - o1)
    # the launch cost of mpiexec beyond an embedded run's overhead: the median over N
    extra = sorted(launch)[len(launch) // 2]
    scaling = fit_scaling(
        used,
        t1,
        t2,
        launch_s=extra,
        load=f"{load0} (before), {_load()} (after)",
        measured=time.strftime("%Y-%m-%dT%H:%M:%S"),
    )
    return dataclasses.replace(scaling, loaded=loaded or busy(2, own=own_load()))


def _cal_params(N: int, steps: int, seed: int, dt: float = 0.1):
    """The calibration state point (CAL_PHI, CAL_RATE) run for ``steps`` steps."""
    strain = steps * CAL_RATE * dt
    sampling = min(CAL_SAMPLE_STRAIN, strain / 10)
    return Params(N, CAL_PHI, CAL_RATE, strain, dt=dt, seed=seed, sample_strain=sampling)


def _timed(p, pair: str, tmp, start=None, ranks: int = 1):
    """(wall seconds, Result) of one run as a sweep worker runs it, its run file written."""
    t0, m0 = time.perf_counter(), time.monotonic()
    try:
        res = runner.run(p, start, pair=pair, ranks=ranks)
    finally:
        _OWN_RUNS.append((m0, time.monotonic(), ranks))
    store.write_result(Path(tmp) / f"{p.name}.h5", res)
    return time.perf_counter() - t0, res


def _measure_size(
    N, atom_steps, short_steps, seed, repeats, pair, tmp
) -> tuple[float, float, float]:
    """(atom-steps/s, overhead of a random start s, of a start from a configuration s) at N: a
    long run against a short one, and a short one from the long one's end state."""
    n_long = max(5 * short_steps, round(atom_steps / N))
    # the minimum over repeats: a process sharing the cores only ever adds time
    t_a = t_b = t_c = float("inf")
    for _ in range(repeats):
        t_a = min(t_a, _timed(_cal_params(N, short_steps, seed), pair, tmp)[0])
        t, res_b = _timed(_cal_params(N, n_long, seed), pair, tmp)
        t_b = min(t_b, t)
        t_c = min(t_c, _timed(_cal_params(N, short_steps, seed), pair, tmp, res_b.final)[0])
    r = N * (n_long - short_steps) / max(t_b - t_a, 1e-9)
    return r, max(0.0, t_a - N * short_steps / r), max(0.0, t_c - N * short_steps / r)


def measure(
    sizes=DEFAULT_SIZES,
    pairs=("auto",),
    atom_steps: float = DEFAULT_ATOM_STEPS,
    short_steps: int = SHORT_STEPS,
    where: str | Path | None = None,
    stream=None,
    repeats: int = 2,
    mpi: bool = True,
) -> tuple[CostModel, Path]:
    """Calibrate each pair path and store the result (merged with the file's other entries)."""
    check(sizes, atom_steps)
    entries, po = {}, 0.0
    stream = stream if stream is not None else sys.stderr
    before = load(where, stream=io.StringIO())
    for pr in pairs:
        name, e, po = calibrate(
            sizes, pr, atom_steps, short_steps, stream=stream, repeats=repeats, mpi=mpi
        )
        old = before.pairs.get(name) if before is not None else None
        entries[name], note = keep_quieter(e, old)
        if note:
            print(f"  {name}: {note}", file=stream)
    m = CostModel(entries, po, socket.gethostname(), runner.lammps_version())
    return m, save(m, where)
