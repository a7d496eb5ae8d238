"""A sweep: the paper's protocol over every chain of a plan not yet done, on an executor.

Chains at different (phi, seed) are independent and run in parallel; within a chain each smaller
rate starts from the end state of the next larger one (protocol.py). The store is prepared and
the plan recorded before the first run; the memory check comes before anything is written.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from .. import resources, store
from . import executors, protocol
from . import plan as plan_
from .monitor import Monitor
from .plan import Plan
from .pretend import plan_schedule
from .pricing import pricer
from .protocol import chain_args, run_chain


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
    executors.check_counts(workers, dask_local, cores, ranks, max_ranks)
    out = Path(plan.out).resolve()  # absolute: workers (mpiexec, remote Dask) see the same path
    if scheduler is not None and dask_local is not None:
        raise ValueError("give either --scheduler or --dask-local, not both")
    if scheduler is None:  # a remote cluster's workers check their own memory (runner.run)
        why = resources.sweep_refusal(plan, workers, dask_local, cores, ranks)
        if why is not None:  # before the store is created: nothing is written
            raise plan_.PlanError(why)
    camp = store.Campaign(out)
    camp.prepare()
    camp.write_record(plan_.record(plan, camp.read_record() if camp.has_record() else None))
    chains = chain_args(plan)
    fixed = ranks is None or ranks == "auto"
    opts = plan.options if fixed else dataclasses.replace(plan.options, ranks=int(ranks))
    args = (str(out), opts.as_dict(), retry_failed)
    mon = Monitor(plan, stream) if progress else None
    if cores is not None or ranks == "auto":
        records = _assigned(plan, out, opts, ranks, cores, max_ranks, args, scheduler, dask_local)
        records = records(mon)
    elif scheduler is not None or dask_local is not None:
        records = executors.on_dask(chains, args, scheduler, dask_local, mon)
    elif workers <= 1:
        records = [r for ch in executors.poll(iter(chains), mon) for r in run_chain(ch, *args)]
    else:
        records = executors.on_pool(chains, args, workers, mon)
    if mon:
        mon.close()
    return records


def _assigned(plan, out, opts, ranks, cores, max_ranks, args, scheduler, dask_local):
    """The runs at the ranks of pretend's schedule (cluster.run_assigned), as a function of the
    monitor; the schedule's summary is printed first."""
    price = pricer(opts.pair, out)
    if ranks == "auto" and price.model is None:
        raise ValueError("--ranks auto needs the stored cost model: run `bagnoldwf costmodel`")

    pl = dataclasses.replace(plan, out=str(out))
    jobs, sched = plan_schedule(pl, pl.chains(), price.run, 1, ranks, cores, max_ranks)
    print(sched.summary(jobs), file=sys.stderr)

    def run(mon):
        if scheduler is None and dask_local is None:
            return executors.run_assigned(jobs, sched, str(out), opts, args[2], None, mon)
        from distributed import Client  # the dask extra: imported where a sweep uses it

        lc = executors.local_cluster(dask_local) if dask_local is not None else None
        client = Client(lc if lc is not None else scheduler)
        try:
            return executors.run_assigned(jobs, sched, str(out), opts, args[2], client, mon)
        except Exception as e:
            if executors.lost(client, e):
                raise executors.SchedulerLost(scheduler or "the local cluster", e) from e
            raise
        finally:
            client.close()
            if lc is not None:
                lc.close()

    return run


#: what a state that is not done means after a sweep, and what to do about it
_LEFT = {
    "running": "held by another live sweep ({holder}): it finishes it; rerun this command after "
    "it to see the plan complete",
    "interrupted": "interrupted and held by no live sweep: rerun the same command to resume it "
    "from its checkpoints",
    "pending": "not started (its chain stopped before it): rerun the same command",
    "failed": "failed ({reason}): `bagnoldwf sweep --retry-failed` runs it again",
    "damaged": "damaged ({reason})",
}


def left_undone(out: str | Path) -> tuple[list[str], bool]:
    """After a sweep: one line per state point of the store's plans that is not done (held by
    another live sweep, interrupted, pending, failed, damaged), naming it and saying what to do;
    and whether the plan is incomplete for a reason other than a live sweep still running it
    (the sweep then exits non-zero)."""
    lines, stuck = [], False
    for r in protocol.status(out):
        if r["state"] == "done":
            continue
        stuck |= r["state"] != "running"
        why = _LEFT.get(r["state"], r["state"]).format(
            holder=r.get("holder", "?"), reason=r.get("reason") or "see failed/"
        )
        lines.append(f"{r['state']:11s} {r['name']}: {why}")
    return lines, stuck
