"""Ranks per run and the schedule of a campaign on C cores: total CPU, critical path, makespan.

A campaign is a set of chains (plan.Plan.chains): the runs of a chain run one after the other
(each starts from the end state of the one before), chains are independent. A run on R MPI ranks
takes t(R) wall seconds (costmodel.CostModel.run_seconds, with its strong-scaling model) and holds
R cores while it runs, so it costs R t(R) CPU seconds. Of a schedule on C cores:

- total CPU: the sum over runs of R t(R);
- critical path: the longest chain, the sum of its t(R): no number of cores finishes sooner;
- makespan: when the last run ends under the list scheduler below.

The list scheduler (:class:`Dispatcher`) is the one the prediction (:func:`simulate`, on predicted
times) and the real sweep (:func:`drive`, on the runs' completions) share. Whenever cores free up
it starts the ready runs (a chain's first unfinished run, or the next after a finished one) in
order of their chain's remaining time (its runs from this one on), each once its R cores are free.
When the first in that order does not fit, a run behind it may start only if it fits now and ends,
by the prediction, before the waiting run can start, or uses cores the waiting run will not need
(EASY backfilling): a large run on the critical path is never starved by small ones.

Rank assignment "auto" (:func:`assign`): every run starts at one rank; then, one step at a time,
the run of the longest chain that gains the most wall time per CPU second added has its ranks
doubled, while that chain is the makespan's larger lower bound (longer than total CPU / C) and a
doubling still shortens it; each step is simulated and the assignment of least makespan kept,
unless the same ranks for every run (2, 4, ... max_ranks) simulate shorter still.
Ranks are powers of two up to ``max_ranks`` (DEFAULT_MAX_RANKS: a run's LAMMPS inside one node). The
large-N, low-rate runs of the longest chains get the ranks; the cheap runs stay at one rank, where
every core does the most work.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

YEAR_S = 365.25 * 86400.0
#: the most ranks "auto" gives a run unless told: one node of a cluster (the strong-scaling model
#: knows nothing of the network between nodes)
DEFAULT_MAX_RANKS = 64


@dataclass(frozen=True)
class Job:
    """One run of a campaign: its name, its chain (index) and its place in the chain."""

    name: str
    chain: int
    index: int
    payload: object = field(default=None, compare=False)  #: what the executor needs (a RunSpec)


@dataclass(frozen=True)
class Schedule:
    """Ranks per run, and what the list scheduler predicts of them on ``cores`` cores."""

    cores: int
    ranks: dict[str, int]
    seconds: dict[str, float]  #: predicted wall seconds per run at its ranks
    start: dict[str, float]
    end: dict[str, float]
    total_cpu_s: float
    critical_path_s: float
    makespan_s: float
    critical_chain: int
    how: str = ""  #: how the ranks were chosen ("1", "64", "auto")

    @property
    def utilisation(self) -> float:
        """Total CPU / (cores x makespan): the fraction of the cores kept busy."""
        return self.total_cpu_s / (self.cores * self.makespan_s) if self.makespan_s > 0 else 0.0

    def summary(self, jobs: list[list[Job]] | None = None) -> str:
        """Lines: total CPU, critical path, makespan, rank histogram, the critical chain."""
        hist: dict[int, int] = {}
        for r in self.ranks.values():
            hist[r] = hist.get(r, 0) + 1
        lines = [
            f"schedule on {self.cores} cores (ranks {self.how}): total CPU {_dur(self.total_cpu_s)}"
            f" ({self.total_cpu_s / YEAR_S:.3g} CPU-years), critical path "
            f"{_dur(self.critical_path_s)}, makespan {_dur(self.makespan_s)} "
            f"({self.makespan_s / 86400:.3g} days; {100 * self.utilisation:.0f} % of the cores busy)",
            "  runs per rank count: " + ", ".join(f"{n} at {r}" for r, n in sorted(hist.items())),
        ]
        if jobs is not None and self.ranks:
            ch = [j for j in jobs[self.critical_chain] if j.name in self.ranks]
            tail = sorted(ch, key=lambda j: -self.seconds[j.name])[:3]
            lines.append(
                f"  critical chain {self.critical_chain}: "
                + "; ".join(
                    f"{j.name} {self.ranks[j.name]} ranks {_dur(self.seconds[j.name])}"
                    for j in tail
                )
            )
        return "\n".join(lines)


def _dur(s: float) -> str:
    if s >= 86400 * 2:
        return f"{s:.3g} s ({s / 86400:.3g} d)"
    if s >= 7200:
        return f"{s:.3g} s ({s / 3600:.3g} h)"
    return f"{s:.3g} s"


class Dispatcher:
    """The list scheduler of the module docstring, without a clock of its own: :meth:`pick` says
    which runs to start at time ``now``, :meth:`finished` frees a run's cores (and, if it is done,
    readies the next run of its chain; if not, stops the chain)."""

    def __init__(
        self, chains: list[list[Job]], ranks: dict[str, int], seconds, cores: int, sticky=False
    ):
        self.chains, self.ranks, self.cores, self.sticky = chains, ranks, cores, sticky
        self.seconds = seconds  #: name -> predicted wall seconds at its ranks
        for ch in chains:
            for j in ch:
                if not 1 <= ranks[j.name] <= cores:
                    raise ValueError(
                        f"run {j.name} has {ranks[j.name]} ranks: allowed 1..{cores} (the cores)"
                    )
        self.next = [0] * len(chains)
        self.busy = [False] * len(chains)
        self.stopped = [False] * len(chains)
        self.free = cores
        self.running: dict[str, tuple[int, float]] = {}  # name -> (ranks, predicted end)
        # each chain's cost from its k-th run on, summed once (in the order remaining() sums)
        self._rest = [
            [sum(seconds[j.name] for j in ch[k:]) for k in range(len(ch) + 1)] for ch in chains
        ]
        # the ready chains (not running, not stopped, runs left), longest remaining first
        self._heap = [(-self.remaining(c), c) for c, ch in enumerate(chains) if ch]
        heapq.heapify(self._heap)

    def remaining(self, c: int) -> float:
        """Predicted seconds of chain c's runs not yet started."""
        return self._rest[c][self.next[c]]

    def pick(self, now: float) -> list[Job]:
        """The runs to start now (their cores are taken)."""
        started = []
        shadow, spare = None, 0
        # longest remaining chain first, popped from the heap of ready chains only while cores
        # are free (a run needs one at least): a large plan costs log(chains) per started run
        skipped = []
        while self._heap and self.free > 0:
            key = heapq.heappop(self._heap)
            skipped.append(key)
            c = key[1]
            j = self.chains[c][self.next[c]]
            r, t = self.ranks[j.name], self.seconds[j.name]
            if shadow is None:
                if r <= self.free:
                    self._start(j, c, r, now + t)
                    started.append(j)
                    continue
                shadow, spare = self._shadow(r, now)
            elif r <= self.free and (now + t <= shadow or r <= spare):
                if now + t > shadow:
                    spare -= r
                self._start(j, c, r, now + t)
                started.append(j)
        for key in skipped:
            if not self.busy[key[1]]:  # examined, not started: still ready
                heapq.heappush(self._heap, key)
        return started

    def _shadow(self, r: int, now: float) -> tuple[float, int]:
        """When ``r`` cores will be free (by the predicted ends), and how many beyond r then."""
        avail = self.free
        for end, rr in sorted((max(e, now), rr) for rr, e in self.running.values()):
            avail += rr
            if avail >= r:
                return end, avail - r
        return math.inf, 0

    def _start(self, j: Job, c: int, r: int, end: float) -> None:
        self.free -= r
        self.busy[c] = True
        self.running[j.name] = (r, end)

    def finished(self, job: Job, ok: bool, now: float = 0.0) -> list[Job]:
        """Free the run's cores; with ``sticky`` (a worker runs a whole chain: the chain
        executors of sweep.py) the chain's next run takes them over at once, and is returned."""
        r, _ = self.running.pop(job.name)
        self.free += r
        self.busy[job.chain] = False
        if not ok:
            self.stopped[job.chain] = True
            return []
        c = job.chain
        self.next[c] += 1
        if self.next[c] >= len(self.chains[c]):
            return []
        if self.sticky:
            j = self.chains[c][self.next[c]]
            if self.ranks[j.name] <= self.free:
                self._start(j, c, self.ranks[j.name], now + self.seconds[j.name])
                return [j]
        heapq.heappush(self._heap, (-self.remaining(c), c))
        return []

    def idle(self) -> bool:
        return not self.running


def simulate(
    chains: list[list[Job]],
    ranks: dict[str, int],
    cost: Callable[[Job, int], float],
    cores: int,
    sticky: bool = False,
) -> Schedule:
    """The list scheduler on predicted times: start and end of every run, and the totals.
    sticky: a chain keeps its cores from one run to the next (one worker per chain)."""
    seconds = {j.name: float(cost(j, ranks[j.name])) for ch in chains for j in ch}
    d = Dispatcher(chains, ranks, seconds, cores, sticky)
    start, end, heap = {}, {}, []
    now = 0.0

    def launch(js):
        for j in js:
            start[j.name] = now
            heapq.heappush(heap, (now + seconds[j.name], j.index, j.chain, j))

    launch(d.pick(now))
    while heap:
        now, _, _, j = heapq.heappop(heap)
        end[j.name] = now
        launch(d.finished(j, True, now))
        launch(d.pick(now))
    lengths = [sum(seconds[j.name] for j in ch) for ch in chains]
    crit = max(range(len(chains)), key=lambda c: lengths[c]) if chains else 0
    return Schedule(
        cores=cores,
        ranks=dict(ranks),
        seconds=seconds,
        start=start,
        end=end,
        total_cpu_s=sum(ranks[n] * t for n, t in seconds.items()),
        critical_path_s=max(lengths, default=0.0),
        makespan_s=max(end.values(), default=0.0),
        critical_chain=crit,
    )


def fixed(chains, cost, cores: int, ranks: int = 1, sticky: bool = False) -> Schedule:
    """Every run at ``ranks`` ranks (sticky: see :func:`simulate`)."""
    s = simulate(chains, {j.name: ranks for ch in chains for j in ch}, cost, cores, sticky)
    return _how(s, str(ranks))


def _how(s: Schedule, how: str) -> Schedule:
    return Schedule(**{**s.__dict__, "how": how})


def assign(chains, cost, cores: int, max_ranks: int | None = None, max_steps: int = 5000):
    """Ranks per run that minimise the simulated makespan (module docstring); a Schedule."""
    max_ranks = min(cores, max_ranks or DEFAULT_MAX_RANKS)
    ranks = {j.name: 1 for ch in chains for j in ch}
    memo: dict[tuple[str, int], float] = {}

    def t(j: Job, r: int) -> float:
        k = (j.name, r)
        if k not in memo:
            memo[k] = float(cost(j, r))
        return memo[k]

    best = simulate(chains, ranks, t, cores)
    for _ in range(max_steps):
        lengths = [sum(t(j, ranks[j.name]) for j in ch) for ch in chains]
        c = max(range(len(chains)), key=lambda k: lengths[k])
        cpu = sum(ranks[j.name] * t(j, ranks[j.name]) for ch in chains for j in ch)
        if lengths[c] <= cpu / cores:
            break
        cand = []
        for j in chains[c]:
            r = ranks[j.name]
            if 2 * r > max_ranks:
                continue
            saved = t(j, r) - t(j, 2 * r)
            if saved <= 0:
                continue
            added = max(2 * r * t(j, 2 * r) - r * t(j, r), 1e-12)
            cand.append((saved / added, saved, j))
        if not cand:
            break
        _, _, j = max(cand, key=lambda x: (x[0], x[1]))
        ranks[j.name] *= 2
        s = simulate(chains, ranks, t, cores)
        if s.makespan_s < best.makespan_s:
            best = s
    # the greedy steps only ever add ranks to the longest chain; where every chain is long
    # alike, the same ranks for all may do better: auto is never worse than any of them
    r = 2
    while r <= max_ranks:
        s = simulate(chains, {j.name: r for ch in chains for j in ch}, t, cores)
        if s.makespan_s < best.makespan_s:
            best = s
        r *= 2
    return _how(best, "auto")


def jobs_of(chains, skip: Callable[[object], bool] = lambda spec: False) -> list[list[Job]]:
    """Jobs from plan chains (lists of RunSpec), leaving out the runs ``skip`` says are done."""
    out = []
    for c, ch in enumerate(chains):
        rest = [s for s in ch if not skip(s)]
        out.append([Job(s.params.name, c, k, s) for k, s in enumerate(rest)])
    return out


def drive(d: Dispatcher, submit, wait_any, on_record=None):
    """Run a Dispatcher for real: ``submit(job, ranks)`` starts a run and returns a handle,
    ``wait_any(handles)`` returns the handles that have finished (blocking until one has), and
    ``handle.result()`` its status record. Yields the records as they come."""
    live = {}
    t0 = time.monotonic()

    def launch():
        for j in d.pick(time.monotonic() - t0):
            live[submit(j, d.ranks[j.name])] = j

    launch()
    while live:
        for h in wait_any(list(live)):
            j = live.pop(h)
            rec = h.result()
            d.finished(j, rec.get("state") == "done")  # not sticky: nothing starts here
            if on_record is not None:
                on_record(rec)
            yield rec
        launch()
