"""The closed loop with real LAMMPS on tiny systems: propose, --write, chains, floor, kill/resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from bagnoldwf import store
from bagnoldwf.campaign import loop, plan, protocol, sweep
from bagnoldwf.campaign import propose as P
from bagnoldwf.campaign import table as campaign_table

BIN = Path(sys.executable).with_name("bagnoldwf")
PHI_J, INV_ZNU = 0.845, 0.3  #: given, so the loop needs no fit of a tiny table
BASE = """
[campaign]
out = "{out}"
N = 32
seeds = [1]
sample_strain = 0.005
checkpoint_strain = 0.4

[grid]
phi = [0.83, 0.85]
rates = [2e-2, 1e-2]

[strain]
"2e-2" = 2.0
"1e-2" = 2.0
"""


@pytest.fixture(scope="module")
def base_store(tmp_path_factory):
    """A tiny finished store: 2 phi x 2 rates."""
    d = tmp_path_factory.mktemp("adaptive")
    planf = d / "base.toml"
    planf.write_text(BASE.format(out=d / "store"))
    recs = sweep.sweep(plan.load(planf), progress=False)
    assert all(r["state"] == "done" for r in recs)
    return d / "store", planf


def _settings(**kw):
    """The loop's settings for a tiny store: N = 32 kept (min_l_over_xi 0), so that every run
    stays a fraction of a second; the choice of N is tested in test_propose.py."""
    return P.Settings(**{"x_max": 0.5, "dx": 0.25, "strain_min": 1.0, "strain_max": 2.0,
                         "min_l_over_xi": 0.0, "seed_points": 0, **kw})  # fmt: skip


def test_proposal_keeps_its_points_in_the_window_it_reports(base_store, tmp_path):
    out, _ = base_store
    fit = loop.fit_for(campaign_table.table(out), 0.5, PHI_J, INV_ZNU)
    prop, pl = loop.propose_from_store(out, 5e-3, _settings(), fit)
    half = 0.5 + prop.fit.phi_J_err / 5e-3**prop.fit.inv_znu
    window = [r for r in prop.runs if r.role == "window"]
    assert window and prop.fit.phi_J == PHI_J
    for r in window:
        assert abs((r.phi - prop.fit.phi_J) / r.rate**prop.fit.inv_znu) <= half + 1e-6
    # --write: the plan reads back, and sweep --pretend shows exactly the proposal's runs
    f = tmp_path / "next.toml"
    r = subprocess.run(
        [str(BIN), "propose", str(out), "--rate", "5e-3", "--phi-J", str(PHI_J), "--inv-znu",
         str(INV_ZNU), "--dx", "0.25", "--strain-max", "2", "--strain-min", "1",
         "--min-l-over-xi", "0", "--seed-points", "0", "--write",
         str(f), "--json"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    assert {"fit", "runs", "cpu_s"} <= set(got)
    assert {"phi", "rate", "strain", "start", "cpu_s"} <= set(got["runs"][0])
    assert plan.load(f) == dataclasses_replace_out(pl, plan.load(f).out)
    r = subprocess.run([str(BIN), "sweep", str(f), "--pretend"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("pending") == len(got["runs"])


def dataclasses_replace_out(pl, out):
    import dataclasses

    return dataclasses.replace(pl, out=out)


def _linked(out: Path) -> None:
    """Every run but a chain's first starts from the end state of the next larger rate."""
    files = {f.stem: store.read_attrs(f) for f in store.Campaign(out).run_files()}
    by_phi: dict[float, list] = {}
    for a in files.values():
        by_phi.setdefault(round(a["param_phi"], 6), []).append(a)
    for runs in by_phi.values():
        runs.sort(key=lambda a: -a["param_rate"])
        assert runs[0]["start_sha256"] == ""  # random start at the largest rate
        for up, down in zip(runs, runs[1:], strict=False):
            assert down["start_sha256"] == up["final_sha256"]


def test_loop_runs_to_the_floor_with_linked_chains(base_store, tmp_path):
    out0, planf = base_store
    out = tmp_path / "loop"
    import shutil

    shutil.copytree(out0, out)
    pl = loop.base_plan(out)
    limits = loop.LoopLimits(rate_floor=2.5e-3)
    steps = loop.closed_loop(pl, limits, _settings(), (PHI_J, INV_ZNU), progress=False)
    rates = sorted({float(r) for r in campaign_table.table(out)["rate"]})
    # ladder factor 2: 1e-2 -> 5e-3 -> 2.5e-3, then 1.25e-3 is below the floor
    assert rates[:2] == [2.5e-3, 5e-3]
    assert "below the floor" in steps[-1]["stop"]
    assert len(store.Campaign(out).steps()) == 2
    _linked(out)
    # new phi values got their whole chains (ancestors at 2e-2 and 1e-2)
    t = campaign_table.table(out)
    for phi in t.loc[np.isclose(t["rate"], 2.5e-3), "phi"]:
        assert set(np.round(t.loc[np.isclose(t["phi"], phi), "rate"], 12)) >= {2e-2, 1e-2}
    # status knows every plan's points: nothing pending
    assert {r["state"] for r in protocol.status(out)} == {"done"}


def test_killed_loop_resumes_without_rerunning(base_store, tmp_path):
    out0, _ = base_store
    out = tmp_path / "kill"
    import shutil

    shutil.copytree(out0, out)
    planf = tmp_path / "p.toml"
    planf.write_text(BASE.format(out=out).replace('"1e-2" = 2.0', '"1e-2" = 2.0\n'))
    cmd = [str(BIN), "sweep", str(planf), "--adaptive", "--rate-floor", "5e-3", "--phi-J",
           str(PHI_J), "--inv-znu", str(INV_ZNU), "--dx", "0.25", "--strain-min", "1",
           "--strain-max", "2", "--min-l-over-xi", "0", "--seed-points", "0", "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # kill once the step is recorded and a run of it works
        if (out / "loop").exists() and list((out / "work").glob("*/samples.txt")):
            break
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(store.Campaign(out).steps()) == 1
    before = {f.name: f.stat().st_mtime_ns for f in store.Campaign(out).run_files()}
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "below the floor" in r.stderr
    # the recorded step was finished, not proposed again; finished runs were not rerun
    assert len(store.Campaign(out).steps()) == 1
    after = {f.name: f.stat().st_mtime_ns for f in store.Campaign(out).run_files()}
    assert all(after[k] == v for k, v in before.items())
    step = store.Campaign(out).steps()[0]
    names = loop.step_run_names(step)
    assert names <= {Path(k).stem for k in after}
    _linked(out)


def test_the_next_rate_waits_for_a_step_running_in_another_sweep(base_store, tmp_path):
    """Two sweeps on one store: a recorded step whose runs another sweep holds is not finished,
    and the loop must not propose the next rate from a table without them (it would place that
    step's rate again, or the next one from half a step). It stops, saying why; once they are
    free, the same loop finishes the step and goes on."""
    import dataclasses
    import shutil

    out = tmp_path / "two"
    shutil.copytree(base_store[0], out)
    fit = loop.fit_for(campaign_table.table(out), 0.5, PHI_J, INV_ZNU)
    prop, step_plan = loop.propose_from_store(out, 5e-3, _settings(), fit)
    camp = store.Campaign(out)
    camp.write_step({"rate": 5e-3, "fit": dataclasses.asdict(fit), "proposal": prop.as_dict(),
                     "plan": step_plan.as_dict()})  # fmt: skip
    names = loop.step_run_names(camp.steps()[0])
    assert all(camp.take_lock(n) for n in names)  # held by this (live) process
    limits = loop.LoopLimits(rate_floor=2.5e-3)
    steps = loop.closed_loop(loop.base_plan(out), limits, _settings(), (PHI_J, INV_ZNU),
                             progress=False)  # fmt: skip
    assert "not done" in steps[-1]["stop"] and "running" in steps[-1]["stop"]
    assert len(camp.steps()) == 1 and not any(camp.run_file(n).exists() for n in names)
    for n in names:
        camp.release_lock(n)
    steps = loop.closed_loop(loop.base_plan(out), limits, _settings(), (PHI_J, INV_ZNU),
                             progress=False)  # fmt: skip
    assert "below the floor" in steps[-1]["stop"] and len(camp.steps()) == 2
    assert all(camp.run_file(n).exists() for n in names)


def test_a_step_runs_its_chains_nearest_phi_J_first(tmp_path, monkeypatch):
    """The loop sweeps a step (new or resumed) with its chains in order of |phi - phi_J|, each
    chain's runs by descending rate, so a step cut short has its most informative points done;
    the recorded plan keeps its order."""
    runs = [{"phi": phi, "rate": r, "strain": 1.0, "seed": sd}
            for phi in (0.838, 0.840, 0.843, 0.844, 0.846) for sd in (1, 2) for r in (1e-2, 1e-3)]  # fmt: skip
    d = {"campaign": {"out": str(tmp_path / "s"), "N": 16}, "run": runs}
    step_plan = plan.from_dict(d)
    ordered = loop.nearest_first(step_plan, 0.8438)
    firsts = [(ch[0].params.phi, ch[0].params.seed) for ch in ordered.chains()]
    assert firsts == [(0.844, 1), (0.844, 2), (0.843, 1), (0.843, 2), (0.846, 1), (0.846, 2),
                      (0.840, 1), (0.840, 2), (0.838, 1), (0.838, 2)]  # fmt: skip
    assert all([e.params.rate for e in ch] == [1e-2, 1e-3] for ch in ordered.chains())
    assert [e.phi for e in step_plan.runs][:2] == [0.838, 0.838]  # the recorded order
    # to the store's record the reordered plan is the same plan: it replaces it in the history
    rec = plan.record(ordered, plan.record(step_plan, plan.record(plan.from_dict(d))))
    assert rec["history"] == [] and rec["plan"] == ordered.as_dict()
    # the closed loop's resume sweeps each recorded step in this order
    swept = []
    monkeypatch.setattr(loop, "sweep", lambda pl, **kw: swept.append(pl))
    camp = store.Campaign(tmp_path / "s")
    camp.prepare()
    camp.write_step(
        {"rate": 1e-3, "fit": {"phi_J": 0.8438}, "proposal": {}, "plan": step_plan.as_dict()}
    )
    monkeypatch.setattr(loop, "_not_done", lambda camp, st: ["x"])  # then stop: a run not done
    loop.closed_loop(plan.from_dict(d), loop.LoopLimits(1e-4), P.Settings(), stream=sys.stderr)
    assert [e.phi for e in swept[1].runs] == [e.phi for e in ordered.runs]


def test_a_resumed_step_is_cut_to_the_budget_left_farthest_from_phi_J_first(tmp_path, monkeypatch):
    """A step recorded before is swept again on resume; with --budget-cpu its chains are taken
    nearest phi_J first while the price of their runs not done fits the budget left, a chain
    already done costs nothing and stays, and the loop stops saying which chains were cut."""
    from bagnoldwf.campaign.pricing import Pricer

    runs = [{"phi": phi, "rate": r, "strain": 1.0, "seed": 1}
            for phi in (0.838, 0.843, 0.844, 0.846) for r in (1e-2, 1e-3)]  # fmt: skip
    d = {"campaign": {"out": str(tmp_path / "s"), "N": 16}, "run": runs}
    step_plan = loop.nearest_first(plan.from_dict(d), 0.8438)  # 0.844, 0.843, 0.846, 0.838
    price = Pricer("harmonic", "given", atom_steps_per_s=1e6)
    chains = step_plan.chains()
    costs = [sum(price.run(s) for s in ch) for ch in chains]
    done = {s.params.name for s in chains[3]}  # the farthest chain is done already

    class Camp:
        def status(self, name):
            return {"state": "done" if name in done else "pending"}

    left = costs[0] + costs[1] + 0.5 * costs[2]
    cut, dropped = loop.within_budget(step_plan, Camp(), left, price)
    assert dropped == [(0.846, 1)]
    assert [e.phi for e in cut.runs] == [0.844, 0.844, 0.843, 0.843, 0.838, 0.838]
    everything, none = loop.within_budget(step_plan, Camp(), sum(costs), price)
    assert none == [] and everything.runs == step_plan.runs
    _, all_ = loop.within_budget(step_plan, Camp(), -1.0, price)  # spent: only the done one kept
    assert all_ == [(0.844, 1), (0.843, 1), (0.846, 1)]
    # the loop's resume: the cut plan is swept and the loop stops, naming the budget
    swept = []
    monkeypatch.setattr(loop, "sweep", lambda pl, **kw: swept.append(pl))
    monkeypatch.setattr(loop, "pricer", lambda pair, out: price)
    monkeypatch.setattr(loop, "_spent", lambda out: 1000.0)
    camp = store.Campaign(tmp_path / "s")
    camp.prepare()
    camp.write_step(
        {"rate": 1e-3, "fit": {"phi_J": 0.8438}, "proposal": {}, "plan": step_plan.as_dict()}
    )
    limits = loop.LoopLimits(1e-4, budget_cpu=1000.0 + costs[0] + 0.5 * costs[1])
    steps = loop.closed_loop(plan.from_dict(d), limits, P.Settings(), stream=sys.stderr)
    assert [e.phi for e in swept[1].runs] == [0.844, 0.844]
    assert "CPU budget" in steps[-1]["stop"] and "0.843/1" in steps[-1]["stop"]


def test_pack_copies_runs_and_continues(base_store, tmp_path):
    out, planf = base_store
    from bagnoldwf.store import pack

    dst = tmp_path / "packed"
    recs = pack.pack(out, dst, thin=0.5)
    assert not (dst / "work").exists() or not any((dst / "work").iterdir())
    a, b = campaign_table.table(out), campaign_table.table(dst)
    assert len(a) == len(b) == len(recs)
    for o in ("p", "sigma"):
        assert np.all(np.abs(b[f"{o}_err"] / a[f"{o}_err"] - 1) < 0.05)
    # without thinning the copy is the same data, its series and end states compressed
    whole = tmp_path / "whole"
    pack.pack(out, whole)
    for f in store.Campaign(out).run_files():
        g = store.Campaign(whole).run_file(f.stem)
        fa, fb = store.read_final(f).__dict__, store.read_final(g).__dict__
        assert all(np.array_equal(fa[k], fb[k]) for k in fa) and fa.keys() == fb.keys()
        assert all(np.array_equal(u, v) for u, v in
                   zip(store.read_series(f).values(), store.read_series(g).values(), strict=True))  # fmt: skip
        with h5py.File(g) as h:
            assert h["final/pos"].compression == "gzip" and h["series/strain"].compression == "gzip"
    # the same plan on the packed store sees every run as done
    pl = dataclasses_replace_out(plan.load(planf), str(dst))
    recs = sweep.sweep(pl, progress=False)
    assert all(r.get("skipped") for r in recs)


def test_an_interrupted_pack_leaves_no_store_and_a_full_folder_is_refused(
    base_store, tmp_path, monkeypatch
):
    """pack writes into a hidden sibling and renames it at the end: killed after its first run
    (an exception from the second run's write), it leaves neither DIR nor the sibling; a DIR that
    exists and holds anything is refused by name, an empty one is filled."""
    from bagnoldwf.store import files, pack

    out, _ = base_store
    n = len(store.Campaign(out).run_files())
    assert n >= 2
    real, calls = files.write_run, []

    def dies_at_the_second(*args, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*args, **kw)

    monkeypatch.setattr(files, "write_run", dies_at_the_second)
    dst = tmp_path / "packed"
    with pytest.raises(KeyboardInterrupt):
        pack.pack(out, dst)
    assert not dst.exists() and list(tmp_path.iterdir()) == []
    monkeypatch.setattr(files, "write_run", real)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # a pid that is gone: its pack's sibling is a leftover
    (tmp_path / f".packed.packing-{dead.pid}").mkdir()
    dst.mkdir()  # an empty folder is taken
    assert len(pack.pack(out, dst)) == n == len(store.Campaign(dst).run_files())
    assert sorted(f.name for f in tmp_path.iterdir()) == ["packed"]  # the leftover is gone
    with pytest.raises(FileExistsError, match=f"{dst}.*not an empty folder"):
        pack.pack(out, dst)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(FileExistsError, match="afile"):
        pack.pack(out, tmp_path / "afile")


def test_pack_with_chain_ends_keeps_the_end_states_a_smaller_rate_continues(base_store, tmp_path):
    """`pack --end-states chain-ends`: each chain's last run keeps its end state (bit for bit),
    the others keep series and summary and refuse read_final by name; the table is the same; a
    smaller rate continues the chains from the packed store; a repack keeps the drop."""
    from bagnoldwf.store import pack

    out, planf = base_store
    ends = pack.chain_ends(store.Campaign(out).run_files())
    assert sorted(v is None for v in ends.values()) == [False, False, True, True]  # 2 chains of 2
    dst = tmp_path / "ends"
    recs = pack.pack(out, dst, end_states="chain-ends")
    whole = pack.pack(out, tmp_path / "whole")
    assert sum(r["bytes"] for r in recs) < sum(r["bytes"] for r in whole)
    for f in store.Campaign(out).run_files():
        g = store.Campaign(dst).run_file(f.stem)
        assert store.read_series(g).keys() == store.read_series(f).keys()
        if ends[f.stem] is None:
            fa, fb = store.read_final(f).__dict__, store.read_final(g).__dict__
            assert all(np.array_equal(fa[k], fb[k]) for k in fa)
        else:
            with pytest.raises(store.StoreError, match=f"not kept.*{ends[f.stem]}"):
                store.read_final(g)
    a, b = campaign_table.table(out), campaign_table.table(dst)
    assert a.equals(b)
    again = tmp_path / "again"
    pack.pack(dst, again)  # "all" of a store whose end states were dropped: they stay dropped
    assert pack.chain_ends(store.Campaign(again).run_files()) == ends
    with pytest.raises(store.StoreError, match="not kept"):
        store.read_final(store.Campaign(again).run_file(next(k for k, v in ends.items() if v)))
    with pytest.raises(ValueError, match="end_states"):
        pack.pack(out, tmp_path / "bad", end_states="some")
    # the next smaller rate continues each chain from its kept end state
    smaller = planf.read_text().replace(str(out), str(dst))
    smaller = smaller.replace("rates = [2e-2, 1e-2]", "rates = [2e-2, 1e-2, 5e-3]")
    (tmp_path / "smaller.toml").write_text(smaller + '"5e-3" = 1.0\n')
    recs = sweep.sweep(plan.load(tmp_path / "smaller.toml"), progress=False)
    assert sorted(r["state"] for r in recs if not r.get("skipped")) == ["done", "done"]
    _linked(dst)


def test_facts_base_plan_is_the_oldest_grid_not_a_pass_of_explicit_runs(tmp_path):
    """The record lists plans by their latest sweep: a pass of second seeds swept before the
    closed loop (grid.toml again) comes first, and must not be taken for the uniform grid."""
    from bagnoldwf.campaign import facts

    (tmp_path / "grid.toml").write_text(BASE.format(out=tmp_path))
    (tmp_path / "seeds.toml").write_text(
        f'[campaign]\nout = "{tmp_path}"\nN = 32\n\n[[run]]\nphi = 0.84\nrate = 2e-2\n'
        "strain = 1.0\nseed = 2\n"
    )
    grid, seeds = plan.load(tmp_path / "grid.toml"), plan.load(tmp_path / "seeds.toml")
    assert facts.base_plan([seeds, grid]) is grid
    assert facts.base_plan([seeds]) is seeds


def test_facts_count_the_store_and_the_loop_step_against_its_uniform_grid(base_store, tmp_path):
    """`bagnoldwf facts`: the runs and CPU of the store, one entry per loop step (what it placed,
    what it took, the uniform grid of the base plan's phi at that rate), the paper's campaign."""
    import shutil

    from bagnoldwf.campaign import facts, paperplan

    out0, _ = base_store
    out = tmp_path / "facts"
    shutil.copytree(out0, out)
    planf = tmp_path / "p.toml"
    planf.write_text(BASE.format(out=out))
    r = subprocess.run([str(BIN), "sweep", str(planf), "--closed-loop", "--rate-floor", "5e-3",
                        "--phi-J", str(PHI_J), "--inv-znu", str(INV_ZNU), "--dx", "0.25",
                        "--strain-min", "1", "--strain-max", "2", "--min-l-over-xi", "0",
                        "--seed-points", "1", "--no-progress"],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(BIN), "facts", str(out), "--json", str(tmp_path / "f.json")],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr
    got = json.loads((tmp_path / "f.json").read_text())
    files = store.Campaign(out).run_files()
    assert got["runs"] == len(files) == len(campaign_table.table(out))
    assert got["cpu_s"] >= got["cpu_s_recorded"] > 0
    assert loop._spent(out) == pytest.approx(got["cpu_s"])  # the budget counts what facts does
    assert sum(g["runs"] for g in got["by_seed"]) == got["runs"] and len(got["by_seed"]) == 2
    (step,) = got["loop_steps"]
    prop = store.Campaign(out).steps()[0]["proposal"]
    assert step["rate"] == 5e-3 and step["runs_done"] == step["runs_planned"] == len(prop["runs"])
    assert step["window_runs"] == sum(r["role"] == "window" for r in prop["runs"])
    assert step["seeds"] == [1, 2]  # the point nearest phi_J got a second seed
    # the uniform grid: the base plan's 2 phi at the new rate, continuing their chains
    assert step["uniform_runs"] == 2 and step["uniform_cpu_s"] > 0
    specs = [s for ch in paperplan.make().chains() for s in ch]
    assert got["paper_campaign"]["runs"] == len(specs)
    assert got == json.loads(json.dumps(facts.campaign_facts(out)))
    # the flat keys of bagnold-analysis report --facts
    fl = facts.flat(got)
    assert fl["n_runs"] == got["runs"] and fl["loop_steps"] == 1
    assert fl["loop_runs"] == step["runs_done"] and fl["uniform_equivalent_runs"] == 2
    assert fl["grid_runs"] == 4 and all(not isinstance(v, (dict, list)) for v in fl.values())
