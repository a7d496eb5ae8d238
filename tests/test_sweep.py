"""The sweep launcher with real LAMMPS on tiny systems: chaining, kill and resume, Dask, bad plans."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bagnoldwf import store
from bagnoldwf.campaign import plan as P
from bagnoldwf.campaign import pretend, protocol, sweep
from bagnoldwf.campaign import table as campaign_table

BIN = Path(sys.executable).parent / "bagnoldwf"

PLAN = """
[campaign]
out = "{out}"
N = 64
seeds = [1]
sample_strain = 0.002
checkpoint_strain = 0.25

[grid]
phi = [0.82, 0.86]
rates = [1e-2, 5e-3, 2e-3]

[strain]
"1e-2" = 1.0
"5e-3" = 0.6
"2e-3" = 0.4
"""


def write_plan(tmp_path, out, text=PLAN):
    f = tmp_path / "plan.toml"
    f.write_text(text.format(out=out))
    return f


@pytest.fixture(scope="module")
def reference_table(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    pl = P.load(write_plan(d, d / "store"))
    recs = sweep.sweep(pl, workers=2, progress=False)
    assert all(r["state"] == "done" for r in recs) and len(recs) == 6
    return d / "store", campaign_table.table(d / "store")


def test_chaining_links_every_run_to_the_previous_end_state(reference_table):
    out, df = reference_table
    assert len(df) == 6 and set(df.phi) == {0.82, 0.86}
    for phi in (0.82, 0.86):
        names = [f"N64_phi{phi:.6f}_rate{r:.4e}_Q1_a2_seed1" for r in (1e-2, 5e-3, 2e-3)]
        attrs = [store.read_attrs(out / "runs" / f"{n}.h5") for n in names]
        assert attrs[0]["start"] == "random"
        for prev, nxt, name in zip(attrs, attrs[1:], names, strict=False):
            assert nxt["start"] == "config"
            assert nxt["start_sha256"] == prev["final_sha256"], name
        # the velocities of each end state enter the next rate scaled by the rate ratio
        scales = [a["start_velocity_scale"] for a in attrs]
        assert scales == pytest.approx([1.0, 0.5, 0.4])
        # and the strain axis continues along the chain
        s = [store.read_series(out / "runs" / f"{n}.h5")["strain"] for n in names]
        assert s[1][0] == pytest.approx(1.0 + 0.002) and s[2][-1] == pytest.approx(2.0)
    rows = protocol.status(out)
    assert [r["state"] for r in rows] == ["done"] * 6
    assert list(df.columns[:10]) == [
        "phi",
        "rate",
        "p",
        "p_err",
        "sigma",
        "sigma_err",
        "N",
        "strain",
        "mu",
        "mu_err",
    ]


def test_a_finished_store_keeps_no_empty_work_folder(reference_table):
    """Issue 40: the work folder of each run goes with its end, and work/ with the last one."""
    out, _ = reference_table
    assert not (out / "work").exists(), list((out / "work").iterdir())


def test_status_labels_both_clocks(reference_table, capsys):
    """Issue 40: status printed one unlabelled time (the CPU seconds, where sweep says wall)."""
    from bagnoldwf.cli import main

    out, _ = reference_table
    assert main(["status", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:5] == ["state", "cpu", "[s]", "wall", "[s]"], lines[0]
    rows = protocol.status(out)
    for line, r in zip(lines[1:-1], rows, strict=True):
        cpu, wall = (float(x) for x in line.split()[1:3])
        assert cpu == pytest.approx(r["cpu_seconds"], abs=0.05)
        assert wall == pytest.approx(r["wall_seconds"], abs=0.05)
    assert lines[-1] == "done 6"


def test_a_reader_that_leaves_ends_status_quietly(reference_table):
    """`status | head -1`: the reader gone, no 'error: Broken pipe' (found by hand, issue 41)."""
    out, _ = reference_table
    p = subprocess.Popen([str(BIN), "status", str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)  # fmt: skip
    p.stdout.close()  # before it prints: its first write meets a closed pipe
    err = p.stderr.read()
    assert p.wait() == 141 and err == "", err


def test_rerun_skips_what_is_done(reference_table, tmp_path):
    out, df = reference_table
    pl = P.load(write_plan(tmp_path, out))
    t0 = time.monotonic()
    recs = sweep.sweep(pl, progress=False)
    assert all(r.get("skipped") for r in recs) and time.monotonic() - t0 < 5


def test_sigkill_and_resume_gives_the_same_table(reference_table, tmp_path):
    _, ref = reference_table
    out = tmp_path / "store"
    planf = write_plan(tmp_path, out)
    proc = subprocess.Popen(
        [str(BIN), "sweep", str(planf), "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )

    # kill once a run has finished and another has written a checkpoint (mid-run); the sweep runs
    # LAMMPS in its own process, so it is stopped (SIGSTOP) while the store is looked at: a run
    # cannot finish between the look and the kill
    def mid_run() -> bool:
        done = list((out / "runs").glob("*.h5")) if (out / "runs").exists() else []
        finished = {f.stem for f in done}  # a finished run's work folder keeps its ckpt.log
        work = (out / "work").glob("*/ckpt.log") if (out / "work").exists() else []
        return len(done) >= 1 and any(f.parent.name not in finished for f in work)

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if mid_run():
            os.kill(proc.pid, signal.SIGSTOP)
            if mid_run():
                break
            os.kill(proc.pid, signal.SIGCONT)
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    rows = protocol.status(out)
    states = [r["state"] for r in rows]
    assert "done" in states and ("interrupted" in states or "pending" in states)
    # every file in the store is readable: nothing half-written
    for h5 in (out / "runs").glob("*.h5"):
        store.read_summary(h5)
    # (a kill during a write leaves at most a *.h5.tmp, which is never read as a run)
    r = subprocess.run(
        [str(BIN), "sweep", str(planf), "--no-progress"], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    got = campaign_table.table(out)
    assert len(got) == 6
    assert not list((out / "runs").glob("*.tmp"))
    # a resumed run continues bit-for-bit up to round-off in the force sums (atom order after the
    # restart): over these short runs the results agree to far below their error bars
    for c in ("p", "sigma", "mu"):
        np.testing.assert_allclose(got[c], ref[c], rtol=1e-8)
    resumed = [store.read_attrs(h)["resumed_at_steps"] for h in (out / "runs").glob("*.h5")]
    assert any(json.loads(x) for x in resumed), "the kill should have hit a run after a checkpoint"


def test_dask_local_cluster_gives_the_same_table(reference_table, tmp_path):
    pytest.importorskip("distributed")
    _, ref = reference_table
    pl = P.load(write_plan(tmp_path, tmp_path / "store"))
    sweep.sweep(pl, dask_local=2, progress=False)
    got = campaign_table.table(tmp_path / "store")
    pd.testing.assert_frame_equal(got, ref)


@pytest.mark.parametrize(
    "edit,fragment",
    [
        (("N = 64", "N = 64\nbogus = 1"), "campaign.bogus"),
        (('"2e-3" = 0.4', '"2e-3" = 0.4\n"-1e-3" = 1.0'), "rate"),
        (("rates = [1e-2, 5e-3, 2e-3]", "rates = [1e-2, -5e-3]"), "rate=-0.005"),
        (("rates = [1e-2, 5e-3, 2e-3]", "rates = 1e-2"), "grid.rates"),
        (("rates = [1e-2, 5e-3, 2e-3]", "rates = [1e-2, 1e-2]"), "duplicated"),
        (("phi = [0.82, 0.86]", 'phi = ["0.82"]'), "grid.phi"),
        (("N = 64", "N = 63"), "N=63"),
        (("[strain]", "[strainz]"), "strainz"),
    ],
)
def test_bad_plans_fail_before_anything_runs(tmp_path, edit, fragment):
    text = PLAN.replace(*edit)
    out = tmp_path / "store"
    with pytest.raises(P.PlanError, match=None) as e:
        P.load(write_plan(tmp_path, out, text))
    assert fragment in str(e.value)
    r = subprocess.run(
        [str(BIN), "sweep", str(tmp_path / "plan.toml")], capture_output=True, text=True
    )
    assert r.returncode == 2 and fragment in r.stderr
    assert not out.exists()


def test_unknown_key_error_names_the_line(tmp_path):
    with pytest.raises(P.PlanError, match=r"campaign.bogus.*line 5"):
        P.load(write_plan(tmp_path, tmp_path / "s", PLAN.replace("N = 64", "N = 64\nbogus = 1")))


def test_unwritable_output_fails_before_running(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere (root)")
        pl = P.load(write_plan(tmp_path, ro / "store"))
        with pytest.raises(OSError, match="not writable"):
            sweep.sweep(pl, progress=False)
    finally:
        ro.chmod(0o700)


def test_unwritable_output_as_root(tmp_path):
    """Root can write anywhere; an output path under a regular file is unwritable for everyone."""
    f = tmp_path / "afile"
    f.write_text("")
    pl = P.load(write_plan(tmp_path, f / "store"))
    with pytest.raises(OSError, match="not writable"):
        sweep.sweep(pl, progress=False)


def test_pretend_prints_order_and_cost(tmp_path, capsys):
    pl = P.load(write_plan(tmp_path, tmp_path / "store"))
    wall = pretend.pretend(pl, workers=2)
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.startswith("chain")]
    assert (
        len(lines) == 6
        and "random start" in lines[0]
        and "from N64_phi0.820000_rate1.0000e-02" in lines[1]
    )
    assert wall > 0 and "CPU s" in out


def test_paper_strain_rule():
    assert P.paper_strain(0.80, 1e-4) == pytest.approx(10.0, rel=1e-3)
    assert P.paper_strain(0.8434, 1e-4) == pytest.approx(30.0)
    assert P.paper_strain(0.80, 1e-6) == pytest.approx(2.0, rel=1e-3)
    assert P.paper_strain(0.80, 1e-7) == pytest.approx(0.5, rel=1e-3)


def test_a_changed_state_point_is_rerun_and_the_old_result_kept(tmp_path):
    text = PLAN.replace("phi = [0.82, 0.86]", "phi = [0.82]").replace(
        "rates = [1e-2, 5e-3, 2e-3]", "rates = [1e-2]"
    )
    text = text.replace('"5e-3" = 0.6\n', "").replace('"2e-3" = 0.4\n', "")
    out = tmp_path / "s"
    sweep.sweep(P.load(write_plan(tmp_path, out, text)), progress=False)
    first = campaign_table.table(out)
    recs = sweep.sweep(
        P.load(write_plan(tmp_path, out, text.replace('"1e-2" = 1.0', '"1e-2" = 0.8'))),
        progress=False,
    )
    assert recs[0]["state"] == "done" and not recs[0].get("skipped")
    assert campaign_table.table(out).strain.tolist() == [0.8] and first.strain.tolist() == [1.0]
    assert len(list((out / "superseded").glob("*.h5"))) == 1


def test_the_run_lock_is_exclusive(tmp_path):
    camp = store.Campaign(tmp_path)
    assert camp.take_lock("x")
    assert not camp.take_lock("x")  # held by a live process (this one)
    camp.release_lock("x")
    lock = camp.work("x") / "lock.json"
    lock.write_text(json.dumps({"pid": 2**22 + 12345, "host": __import__("socket").gethostname()}))
    assert camp.take_lock("x")  # a dead holder's lock (its flock gone with it) is replaced
    camp.release_lock("x")


def test_table_of_a_non_store_is_an_error(tmp_path):
    with pytest.raises(store.StoreError, match="not a campaign store"):
        campaign_table.table(tmp_path)


def test_plan_out_with_a_space_is_accepted(tmp_path):
    # no deck holds the store's path (runner: file names relative to the work folder), so any
    # printable name is a store; the runs in such folders: tests/test_hostile.py
    assert P.load(write_plan(tmp_path, tmp_path / "my camp")).out == str(tmp_path / "my camp")
