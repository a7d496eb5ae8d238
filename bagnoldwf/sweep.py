"""The paper's protocol over a (phi, rate) grid: chains over a resumable campaign store, executors.

The store and its layout belong to store.Campaign. A run is done when its .h5 is readable; running
when its lock names a live process; interrupted when its work folder exists without one (the next
sweep resumes it from its newest checkpoint); failed; or pending. Chains at different (phi, seed)
are independent and run in parallel; within a chain each smaller rate starts from the end state of
the next larger one.

(About 600 lines: the protocol, its executors (pool, Dask, ranks per run), pretend and the progress
monitor all walk the same chains over the same store.)
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from . import plan as plan_
from . import resources, samples, store
from .errors import RunFailed
from .model import Params
from .options import RunOptions
from .plan import Plan, RunSpec

DEFAULT_ATOM_STEPS_PER_S = (
    7.0e6  #: one core of this machine, stock deck, N ~ 1e3 (benchmarks/overhead.py)
)


#: Params fields that change how a run is computed but not its trajectory's physics: a finished
#: run that differs from the plan only in these is done as planned (the neighbour skin decides when
#: lists are rebuilt, never which forces act)
EXECUTION_ONLY = ("skin",)


def as_planned(stored: Params, planned: Params) -> bool:
    """Whether a finished run's parameters are the plan's, up to EXECUTION_ONLY fields."""
    a, b = stored.as_dict(), planned.as_dict()
    return all(a[k] == b[k] for k in a if k not in EXECUTION_ONLY)


def run_one(
    spec_params: dict,
    after: str | None,
    out: str,
    options: dict,
    retry_failed: bool = False,
) -> dict:
    """Run (or resume) one state point into the store; returns its status record. Worker side."""
    camp = store.Campaign(out)
    p = Params.from_dict(spec_params)
    st = camp.status(p.name)
    if st["state"] == "done":
        if as_planned(store.read_params(camp.run_file(p.name)), p):
            return {"name": p.name, **st, "skipped": True}
        camp.supersede(p.name)  # the plan changed this state point (strain, sampling, ...)
    if st["state"] == "running":
        return {"name": p.name, **st, "skipped": True, "reason": "running in another sweep"}
    if st["state"] == "failed" and not retry_failed:
        return {"name": p.name, **st, "skipped": True}
    start = None
    if after is not None:
        if not camp.run_file(after).exists():
            return {"name": p.name, "state": "blocked", "reason": f"previous rate {after} not done"}
        start = store.read_final(camp.run_file(after))
    if not camp.take_lock(p.name):
        return {"name": p.name, "state": "running", "skipped": True}
    try:
        res = run_in(camp, p, start, RunOptions.from_dict(options))
    except RunFailed as e:
        return {"name": p.name, "state": "failed", "reason": str(e)}
    return {
        "name": p.name,
        "state": "done",
        "cpu_seconds": res.meta["cpu_seconds"],
        "wall_seconds": res.meta["wall_seconds"],
        "p": res.summary["p"],
        "sigma": res.summary["sigma"],
    }


def run_in(camp: store.Campaign, p: Params, start, options: RunOptions, progress=False):
    """Run one state point in its work folder of a campaign (the caller holds its lock), resuming
    from its newest checkpoint; the result goes to runs/, a failure to failed/. The lock is
    released either way; an interruption keeps the checkpoints for a resume."""
    from . import runner

    name = p.name
    camp.clear_failure(name)
    camp.clear_orphans(name)  # the lock is ours: a temp file of this run is a killed writer's
    try:
        with camp.heartbeat(name):  # another host's sweep sees the lock is held (store.py)
            res = runner.run(
                p, start, options=options, workdir=camp.work(name), resume=True, progress=progress
            )
        res.path = store.write_result(camp.run_file(name), res)
        runner.copy_movie(store.WorkFolder(camp.work(name)), res.path)
        camp.remove_work(name)
        return res
    except RunFailed as e:
        camp.record_failure(name, str(e), e.check, e.step, e.log_tail)
        raise
    finally:
        camp.release_lock(name)


def run_chain(
    chain: list[tuple[dict, str | None]],
    out: str,
    options: dict,
    retry_failed: bool = False,
) -> list[dict]:
    """A whole rate chain, largest rate first; stops at the first run that fails."""
    recs = []
    for params, after in chain:
        r = run_one(params, after, out, options, retry_failed)
        recs.append(r)
        if r["state"] != "done":
            break
    return recs


def _chain_args(plan: Plan) -> list[list[tuple[dict, str | None]]]:
    return [[(s.params.as_dict(), s.after) for s in ch] for ch in plan.chains()]


def estimate_seconds(spec: RunSpec, atom_steps_per_s: float) -> float:
    p = spec.params
    return p.N * p.nsteps / atom_steps_per_s


def measured_throughput(out: Path) -> float | None:
    """Median atom-steps/s of the finished runs in a store (the cost model's own calibration)."""
    vals = []
    for h5 in store.Campaign(out).run_files():
        try:
            v = store.read_attrs(h5).get("atom_steps_per_second")
        except store.StoreError:
            continue
        if v and v == v:
            vals.append(float(v))
    return sorted(vals)[len(vals) // 2] if vals else None


def _resolve_pair(pair: str) -> str:
    """The pair path a run with this formulation name would use ("auto" -> plugin or harmonic)."""
    from . import runner

    return runner.choose_pair(pair)[0]


def _pricing(plan: Plan, out: Path, atom_steps_per_s, cost_model, stream):
    """(cost(spec, ranks) -> s, the cost model's description, per-process overhead s), from the
    sources in pretend's order of preference."""
    model, pair = (
        _stored_model(plan, cost_model, stream) if atom_steps_per_s is None else (None, None)
    )
    rate_src = "given"
    if atom_steps_per_s is None and model is None:
        atom_steps_per_s = measured_throughput(out) if out.exists() else None
        rate_src = "measured in this store"
        if atom_steps_per_s is None:
            atom_steps_per_s, rate_src = DEFAULT_ATOM_STEPS_PER_S, "default for one core"

    def cost(s: RunSpec, r: int = 1) -> float:
        if model is not None:
            return model.run_seconds(
                s.params.N, s.params.nsteps, pair, random_start=s.after is None, ranks=r
            )
        if r > 1:
            raise ValueError(
                f"pricing runs at {r} ranks needs the stored cost model with its MPI scaling "
                "(this one: " + rate_src + "): run `bagnoldwf costmodel`"
            )
        return estimate_seconds(s, atom_steps_per_s)

    if model is None:
        return cost, f"{atom_steps_per_s / 1e6:.3g} M atom-steps/s per worker ({rate_src})", 0.0
    e = model.entry(pair)
    desc = (
        f"stored cost model ({pair}, measured {e.measured} at N {min(e.N)}..{max(e.N)}: "
        f"{e.throughput(plan.N) / 1e6:.3g} M atom-steps/s at N={plan.N}, "
        f"{e.overhead(plan.N):.2g} s per random start, "
        f"{model.process_overhead_s:.2g} s per process)"
    )
    return cost, desc, model.process_overhead_s


def pretend(
    plan: Plan,
    workers: int = 1,
    atom_steps_per_s: float | None = None,
    stream=None,
    cost_model="stored",
    ranks: int | str | None = None,
    cores: int | None = None,
    max_ranks: int | None = None,
) -> float:
    """Print what would run, in order, with the estimated cost and the schedule's summary (total
    CPU, critical path, makespan: schedule.py); returns the wall estimate (s): the makespan plus
    the per-process overhead.

    ranks: MPI ranks per run (default the plan's), or "auto" (schedule.assign, needs ``cores``);
    cores: the cores the runs share (default ``workers`` x ranks); max_ranks: the most ranks a
    run may get with "auto" (one node's cores). Runs at more than one rank are priced by the
    stored cost model's MPI scaling (costmodel.MpiScaling).

    The cost model, in order of preference: ``atom_steps_per_s`` when given; the stored cost
    model of this machine (costmodel.py: per-process and per-run overheads plus atom-steps/s per
    N and pair path; ``cost_model`` may also be a CostModel, or None to skip it); the median
    throughput of the runs already in the store; the default for one core. The line at the end
    names the source used.
    """
    stream = stream or sys.stdout
    out = Path(plan.out)
    cost, desc, overhead = _pricing(plan, out, atom_steps_per_s, cost_model, stream)
    chains = plan.chains()
    jobs, sched = plan_schedule(plan, chains, cost, workers, ranks, cores, max_ranks)
    per_chain = [_print_chain(ci, ch, out, sched, stream) for ci, ch in enumerate(chains)]
    total = sum(per_chain)
    # every process (the sweep itself, or each spawned worker, in parallel) imports once
    wall = sched.makespan_s + overhead
    print(
        f"{sum(len(c) for c in chains)} runs in {len(chains)} chains; cost model {desc}: "
        f"{sched.total_cpu_s:.1f} CPU s ({total:.1f} s of runs in sequence), "
        f"~{wall:.1f} s wall on {sched.cores} core(s)",
        file=stream,
    )
    print(sched.summary(jobs), file=stream)
    return wall


def plan_schedule(plan: Plan, chains, cost, workers=1, ranks=None, cores=None, max_ranks=None):
    """(jobs, schedule.Schedule) of the runs of ``chains`` not yet done in the plan's store:
    every run at ``ranks`` (default the plan's) on ``cores`` (default workers x ranks) cores, or
    ranks "auto" (needs cores). ``cost(spec, ranks)`` prices a run (s)."""
    from . import schedule

    out = Path(plan.out)
    camp = store.Campaign(out)
    done = (lambda s: camp.status(s.params.name)["state"] == "done") if out.exists() else None
    jobs = schedule.jobs_of(chains, done or (lambda s: False))

    def t(job, r):
        return cost(job.payload, r)

    if ranks == "auto":
        if not cores:
            raise ValueError("--ranks auto needs --cores: the cores the runs share")
        return jobs, schedule.assign(jobs, t, cores, max_ranks)
    r = plan.options.ranks if ranks is None else int(ranks)
    # without cores, the chain executors run: each worker keeps a chain to its end (sticky)
    return jobs, schedule.fixed(jobs, t, cores or max(1, workers) * r, r, sticky=cores is None)


def _stored_model(plan: Plan, cost_model, stream):
    """(cost model, pair path) for pretend: the stored one (or the one given) if it has an entry
    for the plan's pair path, else (None, None)."""
    if cost_model is None:
        return None, None
    from . import costmodel

    model = costmodel.load() if cost_model == "stored" else cost_model
    if model is None:
        return None, None
    pair = _resolve_pair(plan.options.pair)
    if pair not in model.pairs:
        print(
            f"note: the stored cost model has no entry for pair path {pair!r}; "
            f"run `bagnoldwf costmodel --pair {pair}`",
            file=stream,
        )
        return None, None
    return model, pair


def _print_chain(ci: int, chain: list[RunSpec], out: Path, sched, stream) -> float:
    """One line per run of a chain (state, ranks, cost, start); returns the chain's cost (s)."""
    camp = store.Campaign(out)
    t = 0.0
    for s in chain:
        st = camp.status(s.params.name)["state"] if out.exists() else "pending"
        est = sched.seconds.get(s.params.name, 0.0)
        t += est
        start = "random start" if s.after is None else f"from {s.after}"
        r = sched.ranks.get(s.params.name)
        print(
            f"chain {ci:3d}  {st:11s}  {s.params.name}  strain {s.params.strain:g}  "
            f"{s.params.nsteps} steps  {f'{r} ranks  ' if r and r > 1 else ''}"
            f"~{est:9.1f} s  ({start})",
            file=stream,
        )
    return t


class _Monitor:
    """The overall progress bar (runs done, strain done, time left) and a line per finished run,
    from the store itself: works the same for the local pool and for Dask workers."""

    #: seconds between the status lines written to a file or a pipe (a terminal: a live line)
    LOG_EVERY = 30.0

    def __init__(self, plan: Plan, stream=None, every: float | None = None):
        from .runner import is_terminal

        self.plan, self.stream = plan, stream or sys.stderr
        self.tty = is_terminal(self.stream)
        self.every = self.LOG_EVERY if every is None else every
        self.last_line, self.width = -float("inf"), 0
        self.specs = [s for ch in plan.chains() for s in ch]
        # absolute: an embedded LAMMPS runs in its work folder (runner._in_folder)
        self.camp = store.Campaign(Path(plan.out).resolve())
        # runs that are done with the plan's own parameters (a sweep skips exactly these)
        self.seen = {s.params.name for s in self.specs if self._done_as_planned(s)}
        self.t0 = time.monotonic()
        self.strain_total = sum(s.params.strain for s in self.specs)
        self.strain_done0 = sum(s.params.strain for s in self.specs if s.params.name in self.seen)

    def _write(self, line: str, status: bool) -> None:
        """A terminal: finished-run lines above one live status line (\\r); a file or a pipe:
        whole lines only, the status at most every ``every`` seconds."""
        if self.tty:
            text = "\r" + line.ljust(self.width)
            self.width = len(line) if status else 0
            self.stream.write(text if status else text + "\n")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def poll(self, final: bool = False) -> None:
        done_strain = 0.0
        ndone = 0
        for s in self.specs:
            name = s.params.name
            if name in self.seen:  # done stays done: no need to open its run file again
                ndone += 1
                done_strain += s.params.strain
                continue
            st = self.camp.status(name)
            if st["state"] == "done":
                ndone += 1
                done_strain += s.params.strain
                if name not in self.seen:
                    self.seen.add(name)
                    self._write(f"done    {name}  ({st.get('wall_seconds') or 0:.1f} s)", False)
            elif st["state"] in ("running", "interrupted"):
                last = samples.last_strain(self.camp.work(name) / "samples.txt")
                if last is not None:
                    done_strain += min(s.params.strain, last - self._strain0(s))
        el = time.monotonic() - self.t0
        new = done_strain - self.strain_done0
        left_strain = self.strain_total - done_strain
        eta = left_strain * el / new if new > 0 else float("inf")
        eta_s = time.strftime("%H:%M:%S", time.gmtime(eta)) if eta != float("inf") else "--:--:--"
        now = time.monotonic()
        if self.tty or final or now - self.last_line >= self.every:
            self.last_line = now
            self._write(
                f"[{ndone}/{len(self.specs)} runs] strain {done_strain:.3g}/{self.strain_total:.3g}"
                f"  elapsed {el:6.0f} s  left ~{eta_s}",
                True,
            )

    def close(self) -> None:
        """The last status line (and the end of a terminal's live line)."""
        self.poll(final=True)
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()

    def _done_as_planned(self, spec: RunSpec) -> bool:
        if self.camp.status(spec.params.name)["state"] != "done":
            return False
        try:
            return as_planned(store.read_params(self.camp.run_file(spec.params.name)), spec.params)
        except store.StoreError:
            return False

    def _strain0(self, spec: RunSpec) -> float:
        if spec.after is None:
            return 0.0
        prev = next((s for s in self.specs if s.params.name == spec.after), None)
        return self._strain0(prev) + prev.params.strain if prev else 0.0


def sweep(
    plan: Plan,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    dask_local: int | None = None,
    ranks: int | str | None = None,
    cores: int | None = None,
    max_ranks: int | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    stream=None,
) -> list[dict]:
    """Run every chain of the plan not yet done; returns the records of all runs attempted.
    ranks: MPI ranks per run, overriding the plan's options.ranks when given, or "auto": the
    ranks and order of pretend's schedule on ``cores`` cores (cluster.run_assigned, with the
    stored cost model); ``cores`` alone: every run at ``ranks``, at most ``cores`` in use."""
    stream = stream or sys.stderr
    out = Path(plan.out).resolve()  # absolute: workers (mpiexec, remote Dask) see the same path
    if scheduler is not None and dask_local is not None:
        raise ValueError("give either --scheduler or --dask-local, not both")
    if scheduler is None:  # a remote cluster's workers check their own memory (runner.run)
        r = ranks if isinstance(ranks, int) else plan.options.ranks
        at_once = resources.runs_at_once(workers, dask_local, cores, r if ranks != "auto" else 1)
        why = resources.plan_refusal(plan, at_once, ranks if isinstance(ranks, int) else None)
        if why is not None:  # before the store is created: nothing is written
            raise plan_.PlanError(why)
    camp = store.Campaign(out)
    camp.prepare()
    camp.write_record(plan_.record(plan, camp.read_record() if camp.has_record() else None))
    chains = _chain_args(plan)
    fixed = ranks is None or ranks == "auto"
    opts = plan.options if fixed else dataclasses.replace(plan.options, ranks=int(ranks))
    args = (str(out), opts.as_dict(), retry_failed)
    mon = _Monitor(plan, stream) if progress else None
    if cores is not None or ranks == "auto":
        records = _assigned(plan, out, opts, ranks, cores, max_ranks, args, scheduler, dask_local)
        records = records(mon)
    elif scheduler is not None or dask_local is not None:
        records = _on_dask(chains, args, scheduler, dask_local, mon)
    elif workers <= 1:
        records = [r for ch in _poll(iter(chains), mon) for r in run_chain(ch, *args)]
    else:
        records = _on_pool(chains, args, workers, mon)
    if mon:
        mon.close()
    return records


def _assigned(plan, out, opts, ranks, cores, max_ranks, args, scheduler, dask_local):
    """The runs at the ranks of pretend's schedule (cluster.run_assigned), as a function of the
    monitor; the schedule's summary is printed first."""
    from . import cluster, costmodel

    model = costmodel.load()
    pair = _resolve_pair(opts.pair)
    if model is None or pair not in model.pairs:
        if ranks == "auto":
            raise ValueError("--ranks auto needs the stored cost model: run `bagnoldwf costmodel`")
        model = None

    def cost(s, r):
        if model is None:
            return estimate_seconds(s, DEFAULT_ATOM_STEPS_PER_S)
        return model.run_seconds(s.params.N, s.params.nsteps, pair, s.after is None, ranks=r)

    pl = dataclasses.replace(plan, out=str(out))
    jobs, sched = plan_schedule(pl, pl.chains(), cost, 1, ranks, cores, max_ranks)
    print(sched.summary(jobs), file=sys.stderr)

    def run(mon):
        if scheduler is None and dask_local is None:
            return cluster.run_assigned(jobs, sched, str(out), opts, args[2], None, mon)
        from distributed import Client

        lc = local_cluster(dask_local) if dask_local is not None else None
        client = Client(lc if lc is not None else scheduler)
        try:
            return cluster.run_assigned(jobs, sched, str(out), opts, args[2], client, mon)
        except Exception as e:
            if cluster.lost(client, e):
                raise cluster.SchedulerLost(scheduler or "the local cluster", e) from e
            raise
        finally:
            client.close()
            if lc is not None:
                lc.close()

    return run


def _on_dask(chains, args, scheduler, dask_local, mon) -> list[dict]:
    """The chains on a Dask cluster: the one at ``scheduler``, or a loopback one of dask_local."""
    from distributed import Client
    from distributed import as_completed as dask_completed

    cluster = local_cluster(dask_local) if dask_local is not None else None
    client = Client(cluster if cluster is not None else scheduler)
    records: list[dict] = []
    try:
        futs = [client.submit(run_chain, ch, *args, pure=False) for ch in chains]
        for f in _poll(dask_completed(futs), mon):
            records += f.result()
    except Exception as e:
        from .cluster import SchedulerLost, lost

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
    import multiprocessing as mp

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


def _on_pool(chains, args, workers: int, mon) -> list[dict]:
    """The chains on a local pool of spawned processes, one LAMMPS each."""
    records: list[dict] = []
    with spawned_pool(workers) as ex:
        futs = [ex.submit(run_chain, ch, *args) for ch in chains]
        for f in _poll(as_completed(futs), mon):
            records += f.result()
    return records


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


def _poll(iterator, mon):
    """Yield finished futures while the monitor refreshes in a thread."""
    import threading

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


def status(out: str | Path) -> list[dict]:
    """Per state point of the campaign in ``out``: name, phi, rate, seed, state, times, reason."""
    camp = store.Campaign(out)
    rows: dict[str, dict] = {}  # by name: a later plan's state point replaces an earlier one's
    for pl in plan_.plans_of(camp.read_record()):
        for ch in dataclasses.replace(pl, out=str(out)).chains():
            for s in ch:
                p = s.params
                row = {"name": p.name, "phi": p.phi, "rate": p.rate, "seed": p.seed}
                rows[p.name] = {**row, **camp.status(p.name)}
    return list(rows.values())


#: the analysis table: the columns of MODEL.md first
TABLE_COLUMNS = """
phi rate p p_err sigma sigma_err N strain mu mu_err
n_samples tau_p tau_sigma seed B_p B_p_err z z_err errors_converged
""".split()
#: the constant-pressure ensemble's columns (samples._ensemble), in a table only when a run has them:
#: phi is then the measured mean, phi_err its error (analysis.pressure_route reads them)
PRESSURE_COLUMNS = ["phi_err", "phi_start", "pressure_target", "p_yy", "p_yy_err"]


def table(out: str | Path):
    """The analysis table (MODEL.md columns first) of every finished run, as a DataFrame."""
    import pandas as pd

    camp = store.Campaign(out)
    if not camp.is_store():
        raise store.StoreError(f"{out} is not a campaign store (no campaign.json, no runs/)")
    rows, cols = [], list(TABLE_COLUMNS)
    for h5 in camp.run_files():
        s = store.read_summary(h5)
        if "phi_err" in s and cols == TABLE_COLUMNS:
            cols += PRESSURE_COLUMNS
        rows.append(s)
    df = pd.DataFrame([{k: s.get(k) for k in cols} for s in rows], columns=cols)
    return df.sort_values(["phi", "rate", "seed"], ignore_index=True)
