"""``sweep --pretend``: what a plan would run, in order, with its price and the schedule's summary."""

from __future__ import annotations

import sys
from pathlib import Path

from .. import store
from . import executors, schedule
from .plan import Plan, RunSpec
from .pricing import pricer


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

    The price of a run is pricing.pricer's (``atom_steps_per_s`` when given; the stored cost
    model, which ``cost_model`` may also give or skip with None; the store's measured
    throughput; the default for one core). The line at the end names the source used.
    """
    stream = stream or sys.stdout
    executors.check_counts(workers, None, cores, ranks, max_ranks)
    out = Path(plan.out)
    price = pricer(
        plan.options.pair, out, atom_steps_per_s=atom_steps_per_s, cost_model=cost_model,
        stream=stream,
    )  # fmt: skip
    desc, overhead = price.describe(plan.N), price.process_overhead_s
    chains = plan.chains()
    jobs, sched = plan_schedule(plan, chains, price.run, workers, ranks, cores, max_ranks)
    per_chain = [print_chain(ci, ch, out, sched, stream) for ci, ch in enumerate(chains)]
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


def print_chain(ci: int, chain: list[RunSpec], out: Path, sched, stream) -> float:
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
