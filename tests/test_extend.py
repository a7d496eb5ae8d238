"""Runs continued in parts (model.Params.part, campaign/extend.py) with real LAMMPS on tiny
systems: the next part starts from the end state of the one before, the table makes one row of
a state point's parts, the planner prices and cuts them and names the rows it cannot continue."""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import test_campaign_loop as closed_loop  # tests/ is on the path (conftest.py)

from bagnoldwf import samples, store
from bagnoldwf.campaign import extend, facts, plan, sweep
from bagnoldwf.campaign import table as campaign_table
from bagnoldwf.campaign.propose import CONVERGED_MARGIN
from bagnoldwf.cli import main
from bagnoldwf.model import ParameterError, Params
from bagnoldwf.stats import TAU_RESOLVED
from bagnoldwf.store import pack

#: test_campaign_loop's tiny plan at one phi: a chain of two rates, strain 2 each
BASE = closed_loop.BASE.replace("phi = [0.83, 0.85]", "phi = [0.85]")
assert BASE != closed_loop.BASE
#: a target no 2-strain run of 32 disks reaches: every row gets a part
TARGET = 0.02


@pytest.fixture(scope="module")
def short_store(tmp_path_factory):
    """A tiny finished chain: phi 0.85 at 2e-2 then 1e-2, strain 2 each."""
    d = tmp_path_factory.mktemp("extend")
    (d / "base.toml").write_text(BASE.format(out=d / "store"))
    recs = sweep.sweep(plan.load(d / "base.toml"), progress=False)
    assert all(r["state"] == "done" for r in recs)
    return d / "store"


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _run(pl, out: Path) -> list[dict]:
    return sweep.sweep(dataclasses.replace(pl, out=str(out)), progress=False)


def test_a_part_continues_the_end_state_and_the_table_makes_one_row(short_store, tmp_path):
    out = _copy(short_store, tmp_path / "store")
    before = campaign_table.table(out)
    ext, pl = extend.propose(out, extend.Settings(target_err=TARGET, strain_max=6.0))
    assert [p.part for p in ext.parts] == [2, 2] and not ext.skipped and not ext.cut
    for p in ext.parts:
        assert p.start == p.name.removesuffix("_part2")  # the state point's own run
        assert 0 < p.strain <= 4.0 and p.cpu_s > 0 and p.err > TARGET
        assert p.err_after == pytest.approx(p.err * math.sqrt(1.6 / (1.6 + p.strain)))
    recs = _run(pl, out)
    assert sorted(r["state"] for r in recs) == ["done", "done"]
    camp = store.Campaign(out)
    after = campaign_table.table(out)
    assert len(after) == len(before) == 2 and list(after["parts"]) == [2, 2]
    for p, row in zip(sorted(ext.parts, key=lambda p: p.rate), after.itertuples(), strict=True):
        one, two = camp.run_file(p.start), camp.run_file(p.name)
        # the part started from the end state of the one before, with its velocities as they were
        assert store.read_attrs(two)["start_sha256"] == store.read_final(one).sha256()
        assert store.read_attrs(two)["start_velocity_scale"] == 1.0
        s1, s2 = store.read_summary(one), store.read_summary(two)
        assert s2["strain_start"] == pytest.approx(s1["strain_end"], abs=0.01)
        q1, q2 = store.read_params(one), store.read_params(two)
        assert q2.discard == 0.0 and q2.part == 2 and q2.strain == pytest.approx(p.strain)
        w1, w2 = q1.strain * (1 - q1.discard), q2.strain
        assert row.p == pytest.approx((w1 * s1["p"] + w2 * s2["p"]) / (w1 + w2), rel=1e-12)
        assert row.strain == pytest.approx(q1.strain + q2.strain)
        assert row.n_samples == s1["n_samples"] + s2["n_samples"]
        assert row.p_err < s1["p_err"]  # more of the same trajectory
        # one steady state: the two parts' means agree within their errors
        for k in ("p", "sigma"):
            assert abs(s1[k] - s2[k]) < 4 * math.hypot(s1[f"{k}_err"], s2[f"{k}_err"])
    assert all(r.get("skipped") for r in _run(pl, out))  # the same plan again: nothing to run
    # the campaign's facts count the parts apart from the grid, the loop and other plans
    doc = facts.campaign_facts(out, with_paper=False)
    assert (doc["runs"], doc["grid_runs"], doc["continued_runs"], doc["other_runs"]) == (4, 2, 2, 0)
    spent = sum(store.run_cpu_seconds(camp.run_file(p.name))[0] for p in ext.parts)
    assert doc["continued_cpu_s"] == pytest.approx(spent)
    assert "2 continuations" in facts.flat(doc)["notes"]
    # a tighter target continues the last part: part 3 from part 2's end state, three in a row
    ext3, pl3 = extend.propose(out, extend.Settings(target_err=TARGET / 2, strain_max=10.0))
    assert ext3.parts and {(p.part, p.start) for p in ext3.parts} == {
        (3, p.name) for p in ext.parts
    }
    _run(pl3, out)
    third = camp.run_file(ext3.parts[0].name)
    assert (
        store.read_attrs(third)["start_sha256"]
        == store.read_final(camp.run_file(ext3.parts[0].start)).sha256()
    )
    assert list(campaign_table.table(out)["parts"]) == [3, 3]


def test_combine_parts_weighs_by_kept_strain_and_rescales_to_one_tau():
    p1 = Params(N=32, phi=0.85, rate=1e-2, strain=2.0, sample_strain=0.005)
    p2 = dataclasses.replace(p1, strain=6.0, discard=0.0, part=2)
    s1 = {"p": 1.0, "p_err": 0.1, "sigma": 0.5, "sigma_err": 0.05, "mu": 0.5, "mu_err": 0.02,
          "tau_p": 0.1, "tau_sigma": 0.05, "n_samples": 320, "strain_start": 0.0,
          "strain_end": 2.0, "errors_converged": False}  # fmt: skip
    s2 = {**s1, "p": 2.0, "p_err": 0.05, "tau_p": 0.3, "n_samples": 1200, "strain_start": 2.0,
          "strain_end": 8.0, "errors_converged": True}  # fmt: skip
    c = samples.combine_parts([(s1, p1), (s2, p2)])
    w = np.array([1.6, 6.0])
    tau = (1.6 * 0.1 + 6.0 * 0.3) / 7.6
    assert c["p"] == pytest.approx((1.6 * 1.0 + 6.0 * 2.0) / 7.6)
    assert c["tau_p"] == pytest.approx(tau)
    want = math.sqrt((w[0] * 0.1) ** 2 * tau / 0.1 + (w[1] * 0.05) ** 2 * tau / 0.3) / 7.6
    assert c["p_err"] == pytest.approx(want)
    assert c["B_p"] == pytest.approx(c["p"] / 1e-4) and c["B_p_err"] == pytest.approx(want / 1e-4)
    assert c["strain"] == 8.0 and c["n_samples"] == 1520 and c["parts"] == 2
    assert c["strain_start"] == 0.0 and c["strain_end"] == 8.0
    assert c["errors_converged"] is (7.6 >= 50 * tau)
    with pytest.raises(ValueError, match="without a gap"):
        samples.combine_parts([(s1, p1), (s2, dataclasses.replace(p2, part=3))])
    assert samples.combine_parts([(s1, p1)]) is s1


def test_a_part_is_refused_by_name_where_it_cannot_be_a_continuation():
    with pytest.raises(ParameterError, match="discard") as e:
        Params(N=32, part=2, discard=0.2)
    assert "0 for part 2" in str(e.value)
    for bad in (0, 100, 1.5, "2"):
        with pytest.raises(ParameterError, match="part"):
            Params(N=32, part=bad, discard=0.0)
    assert Params(N=32, part=3, discard=0.0).name.endswith("_seed1_part3")
    assert not Params(N=32).name.endswith("part1")  # the names of part 1 are the old names
    with pytest.raises(plan.PlanError, match=r"run\[0\]\.start' is missing"):
        plan.from_dict({"campaign": {"out": "x", "N": 32},
                        "run": [{"phi": 0.85, "rate": 1e-2, "strain": 1.0, "part": 2}]})  # fmt: skip
    for kw, name in (({"target_err": 1.5}, "target_err"), ({"rate_min": 2.0}, "rate_min"),
                     ({"strain_max": -1.0}, "strain_max"), ({"budget_cpu": 0.0}, "budget_cpu"),
                     ({"target_err": float("nan")}, "target_err")):  # fmt: skip
        with pytest.raises(ParameterError, match=name):
            extend.Settings(**kw)


def test_a_plan_with_parts_round_trips_through_its_file(short_store, tmp_path):
    _, pl = extend.propose(short_store, extend.Settings(target_err=TARGET))
    f = tmp_path / "ext.toml"
    f.write_text(plan.to_toml(pl))
    again = plan.load(f)
    assert again.runs == pl.runs and all(e.part == 2 for e in again.runs)
    chains = again.chains()
    assert all(len(ch) == 1 and ch[0].params.part == 2 for ch in chains)
    assert {ch[0].after for ch in chains} == {e.start for e in pl.runs}


def test_the_budget_cuts_and_a_dropped_end_state_is_named(short_store, tmp_path):
    ext, _ = extend.propose(short_store, extend.Settings(target_err=TARGET))
    cheap = min(p.cpu_s for p in ext.parts)
    cut, _ = extend.propose(short_store, extend.Settings(target_err=TARGET, budget_cpu=cheap))
    assert len(cut.parts) == 1 and len(cut.cut) == 1 and cut.cpu_s <= cheap
    text = extend.describe(cut)
    assert "cut by the budget" in text and cut.cut[0].name in text
    # a packed store keeps the end state of each chain's last run only: the rate 2e-2 row, whose
    # chain went on to 1e-2, cannot be continued, and says so
    packed = tmp_path / "packed"
    pack.pack(short_store, packed, end_states="chain-ends")
    ends, _ = extend.propose(packed, extend.Settings(target_err=TARGET))
    assert [p.rate for p in ends.parts] == [1e-2]
    assert len(ends.skipped) == 1 and "rate2.0000e-02" in ends.skipped[0][0]
    assert "end state is not in the store" in ends.skipped[0][1]
    # rows at their target get a part only where their errors are not converged (the fits leave
    # those rows out), long enough for CONVERGED_MARGIN x TAU_RESOLVED tau in all
    tab = campaign_table.table(short_store)
    loose, _ = extend.propose(short_store, extend.Settings(target_err=0.5))
    assert sorted(p.rate for p in loose.parts) == sorted(tab.rate[~tab.errors_converged])
    for p in loose.parts:
        tau = max(tab.set_index("rate").loc[p.rate, ["tau_p", "tau_sigma"]])
        assert 1.6 + p.strain >= CONVERGED_MARGIN * TAU_RESOLVED * tau - 1e-4  # strain: 4 digits
    low, _ = extend.propose(short_store, extend.Settings(target_err=TARGET, rate_max=1.5e-2))
    assert [p.rate for p in low.parts] == [1e-2]


def test_extend_command_writes_the_plan_the_sweep_runs(short_store, tmp_path, capsys):
    out = _copy(short_store, tmp_path / "store")
    f = tmp_path / "ext.toml"
    argv = ["extend", str(out), "--target-err", str(TARGET), "--rate-min", "1.5e-2",
            "--write", str(f)]  # fmt: skip
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "1 part(s)" in said and f"wrote {f}" in said
    assert [e.rate for e in plan.load(f).runs] == [2e-2]
    assert main(["extend", str(out), "--target-err", "3"]) == 2
    assert "target_err" in capsys.readouterr().err
