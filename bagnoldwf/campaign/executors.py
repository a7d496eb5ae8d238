"""Where the runs execute: a pool of spawned processes, a Dask cluster, runs at assigned ranks.

- :func:`on_pool`, :func:`on_dask`: whole rate chains (protocol.run_chain), one LAMMPS per
  process, on a local pool (:func:`spawned_pool`) or on a Dask cluster (:func:`local_cluster`
  for a loopback one); :func:`poll` refreshes a progress monitor while they run.

- :func:`run_assigned`: the runs of a plan, each at the ranks a schedule.Schedule gave it, started
  in the order of schedule.Dispatcher (the list scheduler that ``sweep --pretend`` simulates) on
  ``cores`` cores: on a local pool of processes (a run at R > 1 ranks starts ``mpiexec -n R``
  from its process), or on a Dask cluster, where each run is one task. Dask workers that
  advertise a ``cores`` resource (``dask worker --resources cores=64``) get each task with
  ``resources={"cores": R}``, so that the runs on one node never need more cores than it has.
- :class:`SchedulerLost`: what a sweep raises when its Dask scheduler goes away; finished runs
  are in the store, and the same command resumes the rest (the interrupted runs from their
  checkpoints) once a scheduler is back.
- the SLURM recipe (dask-jobqueue) is slurm.py.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import dataclasses
import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import threading
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from .. import store
from ..model import ParameterError, Params
from ..options import RANKS_MAX
from . import schedule
from .protocol import run_chain, run_one

#: the most local processes, loopback Dask workers or cores a sweep takes (a sanity bound)
COUNT_MAX = 1_000_000


def check_counts(workers=1, dask_local=None, cores=None, ranks=None, max_ranks=None) -> None:
    """Refuse, naming the option, a count of processes, Dask workers, cores or ranks that is not
    a positive integer (``ranks`` may also be "auto"; None: not given)."""
    for name, v in (("workers", workers), ("dask_local", dask_local), ("cores", cores),
                    ("max_ranks", max_ranks)):  # fmt: skip
        if v is None and name != "workers":
            continue
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= COUNT_MAX:
            raise ParameterError(name, v, f"an integer 1..{COUNT_MAX}")
    if ranks is not None and ranks != "auto":
        if isinstance(ranks, bool) or not isinstance(ranks, int) or not 1 <= ranks <= RANKS_MAX:
            raise ParameterError("ranks", ranks, f"'auto' or an integer 1..{RANKS_MAX}")


class SchedulerLost(OSError):
    """The Dask scheduler went away in the middle of a sweep."""

    def __init__(self, address, cause: BaseException | None = None):
        first = str(cause).strip().splitlines()[0] if cause is not None and str(cause) else ""
        why = f" ({type(cause).__name__}: {first})" if cause is not None else ""
        super().__init__(
            f"lost the Dask scheduler at {address}{why}: the runs finished so far are in the "
            "store; start a scheduler and workers again and rerun the same command to resume "
            "the rest (interrupted runs continue from their checkpoints)"
        )


def lost(client, e: BaseException) -> bool:
    """Whether ``e`` (raised while waiting on ``client``'s futures) means the scheduler is gone:
    the futures cancelled for a lost connection, a closed comm, or a connection error while the
    client is no longer connected (an OSError a run raised is the run's own)."""
    from distributed.comm.core import CommClosedError

    if isinstance(e, cf.CancelledError | CommClosedError):
        return True
    return isinstance(e, OSError | TimeoutError) and getattr(client, "status", "") != "running"


def run_assigned(
    jobs, sched: schedule.Schedule, out: str, options, retry_failed, client=None, mon=None
) -> list[dict]:
    """Run ``jobs`` (schedule.Job lists, payload a plan.RunSpec) at the ranks of ``sched`` on
    its cores, locally (``client`` None) or on a Dask client; the status records."""
    d = schedule.Dispatcher(jobs, sched.ranks, sched.seconds, sched.cores)

    def args(job, r):
        o = dataclasses.replace(options, ranks=r).as_dict()
        return (job.payload.params.as_dict(), job.payload.after, out, o, retry_failed)

    if client is None:
        slots = max(1, min(sched.cores, sum(1 for ch in jobs if ch)))

        def wait_any(hs):
            return {h for h in hs if h.fut in cf.wait([h.fut for h in hs],
                                                      return_when=cf.FIRST_COMPLETED).done}  # fmt: skip

        with renewing_pool(slots, out) as pool:
            gen = schedule.drive(d, lambda j, r: pool.submit(args(j, r)), wait_any)
            return list(poll(gen, mon))
    from distributed import wait

    resources = any("cores" in (w.get("resources") or {}) for w in _workers(client))

    def submit(job, r):
        kw = {"resources": {"cores": r}} if resources else {}
        return client.submit(run_on_worker, *args(job, r), pure=False, key=f"run-{job.name}", **kw)

    def wait_any(hs):
        return wait(hs, return_when="FIRST_COMPLETED").done

    return list(poll(schedule.drive(d, submit, wait_any), mon))


def run_on_worker(*args) -> dict:
    """sweep.run_one on a Dask worker: in the worker itself when it has one thread; in a process
    of its own when it has several (a node's worker starts many runs at once, and an embedded
    LAMMPS is one per process)."""
    try:
        from distributed import get_worker

        nthreads = get_worker().state.nthreads
    except (ImportError, ValueError, AttributeError):
        nthreads = 1
    if nthreads <= 1:
        return run_one(*args)
    code = (
        "import json, os, sys\n"
        "from bagnoldwf.campaign.executors import die_with_parent\n"
        "die_with_parent(int(sys.argv[1]))\n"
        "from bagnoldwf.campaign.protocol import run_one\n"
        "print(json.dumps(run_one(*json.loads(sys.stdin.read()))))\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, str(os.getpid())],
        input=json.dumps(args),
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise RuntimeError(f"run process exited {r.returncode}: {r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def die_with_parent(parent: int) -> None:
    """In a run's own process: be SIGKILLed when the worker that started it dies (Linux prctl
    PR_SET_PDEATHSIG), so that a killed worker leaves no run holding its lock; exit at once if
    it is gone already."""
    try:
        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:
        os._exit(1)


def _workers(client) -> list[dict]:
    return list(client.scheduler_info().get("workers", {}).values())


def on_dask(chains, args, scheduler, dask_local, mon) -> list[dict]:
    """The chains on a Dask cluster: the one at ``scheduler``, or a loopback one of dask_local."""
    from distributed import Client
    from distributed import as_completed as dask_completed

    cluster = local_cluster(dask_local) if dask_local is not None else None
    client = Client(cluster if cluster is not None else scheduler)
    records: list[dict] = []
    try:
        futs = [client.submit(run_chain, ch, *args, pure=False) for ch in chains]
        for f in poll(dask_completed(futs), mon):
            records += f.result()
    except Exception as e:
        if lost(client, e):
            raise SchedulerLost(scheduler or "the local cluster", e) from e
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return records


@contextlib.contextmanager
def spawned_pool(workers: int):
    """A pool of ``workers`` spawned processes, one LAMMPS each. On SIGINT/SIGTERM (any exception
    out of the block) it cancels what has not started and stops the workers now (their
    checkpoints stay; the next sweep resumes them) instead of waiting for every run."""
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
    try:
        yield ex
    except BaseException:
        procs = list(getattr(ex, "_processes", {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        for pr in procs:
            pr.terminate()
        raise
    ex.shutdown(wait=True)


class _Renewing:
    """A pool of spawned processes for single runs (run_one) that a dead worker does not end: a
    broken pool is replaced by a new one, the run whose lock names the dead worker is its
    failure (_dead_runs), and a run the break cut off is run again in the new pool."""

    def __init__(self, slots: int, out: str):
        self.slots, self.out = slots, out
        self.ex = self._new()
        self.dead: dict[int, dict[int, int | None]] = {}  # id(executor) -> its dead workers

    def _new(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self.slots, mp_context=mp.get_context("spawn"))

    def renew(self, ex: ProcessPoolExecutor) -> dict[int, int | None]:
        """The dead workers (pid -> exit code) of the broken ``ex``, replaced if it is current."""
        if ex is self.ex:
            procs = list(getattr(ex, "_processes", {}).values())
            ex.shutdown(wait=True)  # joined: their exit codes known
            self.dead[id(ex)] = {p.pid: p.exitcode for p in procs
                                 if p.exitcode not in (0, -signal.SIGTERM)}  # fmt: skip
            self.ex = self._new()
        return self.dead.get(id(ex), {})

    def submit(self, args: tuple) -> _Run:
        try:
            return _Run(self, self.ex, self.ex.submit(run_one, *args), args)
        except BrokenProcessPool:
            self.renew(self.ex)
            return _Run(self, self.ex, self.ex.submit(run_one, *args), args)


class _Run:
    """A handle of schedule.drive: one run on a _Renewing pool; its result a status record."""

    def __init__(self, pool: _Renewing, ex, fut, args: tuple):
        self.pool, self.ex, self.fut, self.args = pool, ex, fut, args

    def result(self) -> dict:
        while True:
            try:
                return self.fut.result()
            except BrokenProcessPool:
                dead = self.pool.renew(self.ex)
                failed = _dead_runs([[(self.args[0], self.args[1])]], self.pool.out, dead)
                if failed:
                    return failed[0]
                self.ex = self.pool.ex  # cut off by another's death: run it again, to the end
                self.fut = self.ex.submit(run_one, *self.args)


@contextlib.contextmanager
def renewing_pool(slots: int, out: str):
    """A _Renewing pool, stopped like spawned_pool's on an exception out of the block."""
    pool = _Renewing(slots, out)
    try:
        yield pool
    except BaseException:
        procs = list(getattr(pool.ex, "_processes", {}).values())
        pool.ex.shutdown(wait=False, cancel_futures=True)
        for pr in procs:
            pr.terminate()
        raise
    pool.ex.shutdown(wait=True)


def on_pool(chains, args, workers: int, mon) -> list[dict]:
    """The chains on a local pool of spawned processes, one LAMMPS each. A worker that dies (a
    SIGKILL, the OOM killer) breaks the pool: its run is recorded as failed (:func:`_dead_runs`),
    and the other chains the break cut off go on in a new pool, from their checkpoints."""
    records: list[dict] = []
    todo = list(chains)
    while todo:
        broken, procs = [], []
        with spawned_pool(workers) as ex:
            futs = {ex.submit(run_chain, ch, *args): ch for ch in todo}
            for f in poll(as_completed(futs), mon):
                try:
                    records += f.result()
                except BrokenProcessPool:
                    procs = procs or list(getattr(ex, "_processes", {}).values())
                    broken.append(futs[f])
        # the pool is shut down: its processes joined, their exit codes known
        dead = {p.pid: p.exitcode for p in procs if p.exitcode not in (0, -signal.SIGTERM)}
        failed = _dead_runs(broken, args[0], dead)
        records += failed
        names = {r["name"] for r in failed}
        todo = [ch for ch in broken if not names & {Params.from_dict(d).name for d, _ in ch}]
        if broken and not failed:  # a break no run's lock accounts for: never loop on it
            raise BrokenProcessPool(f"a pool worker died (exit codes {dead}) holding no run")
    return records


def _dead_runs(chains, out: str, dead: dict[int, int | None]) -> list[dict]:
    """The runs of ``chains`` whose lock names a worker in ``dead`` (pid -> exit code), each
    recorded as failed in the store (its checkpoints kept: --retry-failed resumes it)."""
    camp = store.Campaign(out)
    recs = []
    for ch in chains:
        for params, _ in ch:
            name = Params.from_dict(params).name
            lock = camp.work(name) / "lock.json"
            try:
                pid = json.loads(lock.read_text()).get("pid")
            except (OSError, ValueError):
                continue
            if pid not in dead:
                continue
            code = dead[pid]
            how = f"signal {signal.Signals(-code).name}" if code and code < 0 else f"exit {code}"
            reason = f"its worker process (pid {pid}) died ({how}) in the middle of the run"
            camp.record_failure(name, reason, "worker-died", None, "")
            camp.release_lock(name)  # the kernel let its flock go; the record goes with it
            recs.append({"name": name, "state": "failed", "reason": reason})
    return recs


def local_cluster(n_workers: int):
    """A Dask LocalCluster on loopback only (scheduler and workers listen on 127.0.0.1, no
    dashboard): nothing outside this machine can reach it. One process and one thread per worker,
    so each worker runs one LAMMPS at a time."""
    from distributed import LocalCluster

    if not (isinstance(n_workers, int) and 1 <= n_workers <= 1024):
        raise ValueError(f"dask_local={n_workers!r} out of range: allowed 1..1024 workers")
    return LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )


def _poll_loop(mon, stop) -> None:
    while not stop.wait(2.0):
        mon.poll()


def poll(iterator, mon):
    """Yield finished futures while the monitor refreshes in a thread."""
    stop = threading.Event()
    th = threading.Thread(target=_poll_loop, args=(mon, stop), daemon=True) if mon else None
    if th:
        th.start()
    try:
        yield from iterator
    finally:
        stop.set()
        if th:
            th.join()
