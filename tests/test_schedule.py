"""schedule.py: the list scheduler, its totals, EASY backfilling, rank assignment (pure)."""

import random

import pytest

from bagnoldwf.campaign import schedule as S


def chains_of(spec):
    """[[(name, work), ...], ...] -> Job chains and a cost table name -> work (s at one rank)."""
    jobs, work = [], {}
    for c, ch in enumerate(spec):
        jobs.append([S.Job(n, c, k) for k, (n, _) in enumerate(ch)])
        work.update(dict(ch))
    return jobs, work


def test_totals_critical_path_and_makespan():
    jobs, w = chains_of([[("a", 10), ("b", 5)], [("c", 3)]])

    def cost(j, r):
        return w[j.name]

    one = S.fixed(jobs, cost, cores=1)
    assert (one.total_cpu_s, one.critical_path_s, one.makespan_s) == (18, 15, 18)
    two = S.fixed(jobs, cost, cores=2)
    assert (two.total_cpu_s, two.critical_path_s, two.makespan_s) == (18, 15, 15)
    assert two.start["b"] == 10 and two.end["c"] == 3 and two.critical_chain == 0
    assert "total CPU 18 s" in two.summary(jobs) and "makespan 15 s" in two.summary(jobs)


def test_a_waiting_large_run_is_not_starved_but_short_ones_backfill():
    # x2 needs both cores from t = 4; y2 holds one until 6. A 3 s run started at 4 would end at
    # 7, after x2 could start (6): it waits. A 1 s run (ends at 5) backfills.
    spec = [[("x1", 4), ("x2", 10)], [("y1", 3), ("y2", 3)], [("y3", 3)], [("z", 1)]]
    jobs, w = chains_of(spec)
    ranks = {n: 1 for n in w} | {"x2": 2}
    s = S.simulate(jobs, ranks, lambda j, r: w[j.name], cores=2)
    assert s.start["x1"] == 0 and s.start["y1"] == 0 and s.start["y2"] == 3
    assert s.start["z"] == 4  # backfilled: it ends (5) before x2 can start
    assert s.start["x2"] == 6, s.start  # as soon as y2 frees its core
    assert s.start["y3"] == 16, s.start  # it would have delayed x2: after it
    assert s.makespan_s == max(s.end.values())


def test_ranks_beyond_the_cores_are_refused():
    jobs, w = chains_of([[("a", 1)]])
    with pytest.raises(ValueError, match="allowed 1..4"):
        S.simulate(jobs, {"a": 8}, lambda j, r: 1.0, cores=4)


def amdahl(w):
    """t(R) = w (0.05 + 0.95 / R): a serial part of 5 %."""
    return lambda j, r: w[j.name] * (0.05 + 0.95 / r)


def test_auto_gives_the_ranks_to_the_long_chain_and_beats_fixed_ranks():
    rng = random.Random(3)
    spec = [[(f"c{c}r{k}", rng.uniform(1, 5) * 4**k) for k in range(4)] for c in range(6)]
    spec.append([(f"long{k}", 50.0 * 4**k) for k in range(5)])  # one chain far longer
    jobs, w = chains_of(spec)
    cost = amdahl(w)
    auto = S.assign(jobs, cost, cores=64)
    fixed = {r: S.fixed(jobs, cost, 64, r).makespan_s for r in (1, 2, 4, 8, 16, 32, 64)}
    assert auto.makespan_s <= min(fixed.values()) * (1 + 1e-9), (auto.makespan_s, fixed)
    assert auto.makespan_s < fixed[1] / 4
    # the long chain's last (largest) run has the most ranks; cheap first runs stay at one
    assert auto.ranks["long4"] == max(auto.ranks.values()) > 1
    assert all(auto.ranks[f"c{c}r0"] == 1 for c in range(6))
    # the makespan never beats its two lower bounds
    assert auto.makespan_s >= auto.critical_path_s - 1e-9
    assert auto.makespan_s >= auto.total_cpu_s / 64 - 1e-9


def test_auto_respects_max_ranks_and_perfect_scaling_fills_the_cores():
    jobs, w = chains_of([[("a", 100.0), ("b", 400.0)]])
    s = S.assign(jobs, lambda j, r: w[j.name] / r, cores=16, max_ranks=8)
    assert max(s.ranks.values()) == 8 and s.makespan_s == pytest.approx(500 / 8)


def test_drive_stops_a_chain_at_a_run_that_is_not_done():
    jobs, w = chains_of([[("a", 1), ("b", 1)], [("c", 1), ("d", 1)]])
    d = S.Dispatcher(jobs, {n: 1 for n in w}, w, cores=2)

    class Done:
        def __init__(self, j):
            self.j = j

        def result(self):
            return {"name": self.j.name, "state": "failed" if self.j.name == "a" else "done"}

    submitted = []

    def submit(j, r):
        submitted.append(j.name)
        return Done(j)

    recs = list(S.drive(d, submit, lambda hs: hs[:1]))
    assert "b" not in submitted and submitted.count("a") == 1
    assert [r["name"] for r in recs if r["state"] == "done"] == ["c", "d"]


def test_jobs_of_leaves_out_what_is_done():
    class Spec:
        def __init__(self, name):
            self.params = type("P", (), {"name": name})()

    chains = [[Spec("a"), Spec("b")], [Spec("c")]]
    jobs = S.jobs_of(chains, lambda s: s.params.name in ("a", "c"))
    assert [[j.name for j in ch] for ch in jobs] == [["b"], []]
