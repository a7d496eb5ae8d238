"""The campaign store's layout and states, and the one atomic write (no LAMMPS)."""

import json
import os

import pytest

from bagnoldwf import store


def test_atomic_write_replaces_whole_files_and_leaves_no_temp(tmp_path):
    f = tmp_path / "a.json"
    store.atomic_write(f, "one")
    store.atomic_write(f, b"two")
    assert f.read_text() == "two"

    def broken(tmp):
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        store.atomic_write(f, writer=broken)
    assert f.read_text() == "two" and sorted(os.listdir(tmp_path)) == ["a.json"]


def test_campaign_states_follow_the_layout(tmp_path):
    camp = store.Campaign(tmp_path / "c")
    assert not camp.is_store()
    camp.prepare()
    assert camp.is_store() and camp.status("x")["state"] == "pending"
    assert camp.take_lock("x")
    assert camp.status("x")["state"] == "running"  # this process holds it
    camp.release_lock("x")
    assert camp.status("x")["state"] == "interrupted"  # a work folder without a lock
    camp.record_failure("y", "run failed (overlap)", "overlap", 12, "log " * 2000)
    st = camp.status("y")
    assert st["state"] == "failed" and st["check"] == "overlap"
    assert len(json.loads(camp.failure_file("y").read_text())["log_tail"]) == 3000
    camp.clear_failure("y")
    assert camp.status("y")["state"] == "pending"
    camp.run_file("z").write_bytes(b"not hdf5")
    assert camp.status("z")["state"] == "failed"  # an unreadable run file is never data
    dest = camp.supersede("z")
    assert dest.parent.name == "superseded" and not camp.run_file("z").exists()


def test_campaign_record_round_trips_and_a_non_store_says_so(tmp_path):
    camp = store.Campaign(tmp_path)
    with pytest.raises(store.StoreError, match="not a campaign store"):
        camp.read_record()
    camp.write_record({"format": "x", "plan": {}})
    assert camp.read_record() == {"format": "x", "plan": {}}


def test_clear_orphans_removes_only_this_runs_killed_temp_files(tmp_path):
    from bagnoldwf import store as S

    camp = S.Campaign(tmp_path / "store")
    runs = tmp_path / "store" / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    mine = runs / ".N64_phi0.820000_rate5.0000e-03_Q1_a2_seed1.h5.ab12cd.tmp"
    other = runs / ".N64_phi0.860000_rate5.0000e-03_Q1_a2_seed1.h5.ef34gh.tmp"
    for f in (mine, other):
        f.write_bytes(b"half")
    assert camp.clear_orphans("N64_phi0.820000_rate5.0000e-03_Q1_a2_seed1") == 1
    assert not mine.exists() and other.exists()
