"""The paper's plan (examples/paper.toml) and the real sweep on the schedule's rank assignment."""

import dataclasses
import math
import socket
from pathlib import Path

import pytest

from bagnoldwf import store
from bagnoldwf.campaign import costmodel as C
from bagnoldwf.campaign import paperplan, pretend, sweep
from bagnoldwf.campaign import plan as P
from bagnoldwf.engine import plugin, runner

ROOT = Path(__file__).resolve().parents[1]


def test_the_shipped_paper_plan_is_what_paperplan_makes():
    text = (ROOT / "examples" / "paper.toml").read_text()
    assert text == P.to_toml(paperplan.make(), paperplan.HEADER)


def test_the_paper_plan_follows_sec_ii_and_fig_1():
    pl = P.load(ROOT / "examples" / "paper.toml")
    assert pl.N == 262144 and pl.params["dt"] == 0.1 and pl.params["Q"] == 1.0
    runs = [s for ch in pl.chains() for s in ch]
    assert {s.params.rate for s in runs} == set(paperplan.RATES)
    assert max(paperplan.RATES) == 1e-4 and min(paperplan.RATES) == 2e-8
    for ch in pl.chains():
        # a chain per phi from 1e-4 down, each run from the end of the one before
        assert ch[0].params.rate == 1e-4 and ch[0].after is None
        assert [s.after for s in ch[1:]] == [s.params.name for s in ch[:-1]]
        assert [s.params.rate for s in ch] == list(paperplan.RATES[: len(ch)])
    for s in runs:
        p = s.params
        x = (p.phi - 0.84335) / p.rate**0.32
        assert abs(x) <= 0.4 + 1e-9 and abs(p.phi - 0.84335) <= 0.01 * 0.84335
        lo, hi = {1e-6: (2, 10), 1e-7: (0.5, 2), 2e-8: (0.5, 0.8)}.get(
            p.rate, (10, 30) if p.rate >= 1e-5 else (0.5, 30)
        )
        assert lo <= p.strain <= hi, (p.rate, p.strain)
    # the window shrinks with the rate, and nearer phi_J the runs are longer
    width = {
        r: max(abs(s.params.phi - 0.84335) for s in runs if s.params.rate == r)
        for r in paperplan.RATES
    }
    assert all(
        width[a] >= width[b] for a, b in zip(paperplan.RATES, paperplan.RATES[1:], strict=False)
    )
    at = sorted(
        (abs(s.params.phi - 0.84335), s.params.strain) for s in runs if s.params.rate == 2e-8
    )
    assert at[0][1] > at[-1][1] and len(at) >= 3
    assert not math.isnan(sum(s.params.nsteps for s in runs))


PLAN = """
[campaign]
out = "{out}"
N = 32
seeds = [1]
sample_strain = 0.005
checkpoint_strain = 0.5

[grid]
phi = {phi}
rates = [1e-2, 2e-3]

[strain]
"1e-2" = 0.1
"2e-3" = {long}
"""


@pytest.fixture(autouse=True)
def _own_cost_model(tmp_path, monkeypatch):
    monkeypatch.setenv("BAGNOLDWF_COSTMODEL", str(tmp_path / "costmodel.json"))


def _model(pair: str) -> C.CostModel:
    """A stored model of a slow machine, on which the 1000 steps at 2e-3 gain from 2 ranks more
    than the launch costs (0.3 s) and the 100 steps at 1e-2 do not: one run of the chain at 2
    ranks, one at 1 (one mpiexec per test: two ranks on a loaded machine are slow)."""
    e = C.PairCost(
        N=(32, 64),
        atom_steps_per_s=(1e4, 1e4),
        overhead_random_s=(0.1, 0.1),
        overhead_config_s=(0.01, 0.01),
        mpi=C.fit_scaling((32, 64), (3.2e-3, 6.4e-3), (1.7e-3, 3.3e-3), launch_s=0.3),
        build=plugin.build_key() if pair == "plugin" else "",  # measured with this kernel
    )
    return C.CostModel({pair: e}, 0.1, socket.gethostname())


def test_the_real_sweep_runs_each_run_at_the_ranks_pretend_gave(tmp_path, capsys):
    # one chain on two cores: its long run is best at 2 ranks, its short one at 1
    pl = P.from_dict(P.tomllib.loads(PLAN.format(out=tmp_path / "s", long=0.2, phi=[0.84])))
    pair = runner.resolve_pair(pl.options.pair)
    C.save(_model(pair))
    pretend.pretend(pl, ranks="auto", cores=2)
    out = capsys.readouterr().out
    assert "(ranks auto)" in out and "2 ranks" in out
    chains = pl.chains()
    cm = C.load()

    def cost(s, r):
        return cm.run_seconds(s.params.N, s.params.nsteps, pair, s.after is None, ranks=r)

    _, sched = pretend.plan_schedule(pl, chains, cost, ranks="auto", cores=2)
    assert [sched.ranks[s.params.name] for s in chains[0]] == [1, 2]
    # two chains alike on two cores: one rank each, side by side
    two = dataclasses.replace(pl, phis=(0.80, 0.84))
    _, sched2 = pretend.plan_schedule(two, two.chains(), cost, ranks="auto", cores=2)
    assert set(sched2.ranks.values()) == {1}
    recs = sweep.sweep(pl, ranks="auto", cores=2, progress=False)
    assert sorted(r["state"] for r in recs) == ["done"] * 2
    camp = store.Campaign(tmp_path / "s")
    for name, r in sched.ranks.items():
        assert store.read_attrs(camp.run_file(name))["ranks"] == r, name
    # and the chains stay linked through the 2-rank runs
    for ch in chains:
        for a, b in zip(ch, ch[1:], strict=False):
            assert (
                store.read_attrs(camp.run_file(b.params.name))["start_sha256"]
                == store.read_attrs(camp.run_file(a.params.name))["final_sha256"]
            )
    # a rerun has nothing left to do
    again = sweep.sweep(dataclasses.replace(pl), ranks="auto", cores=2, progress=False)
    assert again == [] or all(r.get("skipped") for r in again)


def test_ranks_auto_needs_a_stored_model(tmp_path):
    pl = P.from_dict(P.tomllib.loads(PLAN.format(out=tmp_path / "s", long=1.0, phi=[0.84])))
    with pytest.raises(ValueError, match="bagnoldwf costmodel"):
        sweep.sweep(pl, ranks="auto", cores=2, progress=False)


def test_the_command_line_takes_ranks_auto_and_cores(tmp_path, capsys):
    from bagnoldwf.cli import main

    pl = P.from_dict(P.tomllib.loads(PLAN.format(out=tmp_path / "s", long=0.2, phi=[0.8, 0.84])))
    C.save(_model(runner.resolve_pair(pl.options.pair)))
    f = tmp_path / "plan.toml"
    f.write_text(P.to_toml(pl))
    assert main(["sweep", str(f), "--pretend", "--ranks", "auto", "--cores", "4"]) == 0
    out = capsys.readouterr().out
    assert "schedule on 4 cores (ranks auto)" in out and "makespan" in out
    assert main(["sweep", str(f), "--pretend", "--ranks", "2", "--workers", "2"]) == 0
    assert "schedule on 4 cores (ranks 2)" in capsys.readouterr().out
    # without a plan file: --ranks auto is the schedule's, never a plan key
    args = ["--phi", "0.84", "--rates", "1e-2,2e-3", "--strain", "0.2", "--N", "32"]
    rc = main(["sweep", "--out", str(tmp_path / "t"), *args, "--pretend", "--ranks", "auto",
               "--cores", "2"])  # fmt: skip
    assert rc == 0 and "(ranks auto)" in capsys.readouterr().out
    assert not (tmp_path / "t").exists()  # pretend writes nothing
