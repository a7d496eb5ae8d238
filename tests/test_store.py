"""The campaign store's layout and states, and the one atomic write (no LAMMPS)."""

import json
import os
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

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


#: a process that takes a run's lock, says so and sleeps until it is killed
HOLDER = """
import sys, time
from bagnoldwf import store
assert store.Campaign(sys.argv[1]).take_lock(sys.argv[2])
print("held", flush=True)
time.sleep(600)
"""


def _state(pid: int) -> str:
    """The process state letter of /proc/PID/stat (Z: a zombie, dead but not reaped)."""
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]


def test_a_killed_holders_lock_is_free_at_once_though_its_parent_never_reaps_it(tmp_path):
    """The holder is SIGKILLed and left a zombie (this test is its parent and does not wait for
    it, as a container's init that never reaps): its pid still answers kill(pid, 0), but its
    flock died with it, so the run is interrupted and can be taken at once, every time."""
    camp = store.Campaign(tmp_path / "c")
    camp.prepare()
    zombies = []
    try:
        for _ in range(20):
            holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(camp.root), "r"],
                                      stdout=subprocess.PIPE, text=True)  # fmt: skip
            zombies.append(holder)
            assert holder.stdout.readline().strip() == "held"
            assert camp.status("r")["state"] == "running" and not camp.take_lock("r")
            os.kill(holder.pid, signal.SIGKILL)
            while _state(holder.pid) != "Z":
                time.sleep(0.001)
            os.kill(holder.pid, 0)  # the zombie's pid is still there
            assert camp.status("r")["state"] == "interrupted"
            assert camp.take_lock("r")
            camp.release_lock("r")
    finally:
        for z in zombies:
            z.kill()
            z.wait()


@pytest.mark.parametrize("pid", ["parent", "init"])
def test_a_dead_lock_naming_a_live_unrelated_pid_is_free(tmp_path, pid):
    """A lock record of this host whose pid is alive but unrelated (a reused pid; pid 1), its
    start a month ago, its heartbeat an hour ago, with no flock held: not running."""
    camp = store.Campaign(tmp_path)
    lock = camp.work("r") / "lock.json"
    lock.parent.mkdir(parents=True)
    rec = {"pid": os.getppid() if pid == "parent" else 1, "host": socket.gethostname(),
           "started": time.time() - 30 * 86400}  # fmt: skip
    lock.write_text(json.dumps(rec))
    hour_ago = time.time() - 3600
    os.utime(lock, (hour_ago, hour_ago))
    assert camp.status("r")["state"] == "interrupted"
    assert camp.take_lock("r") and json.loads(lock.read_text())["pid"] == os.getpid()
    assert camp.status("r")["state"] == "running"
    camp.release_lock("r")
    assert not lock.exists()


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_files_are_created_with_the_umask_and_keep_their_mode(tmp_path, umask):
    old = os.umask(umask)
    try:
        camp = store.Campaign(tmp_path / "c")
        camp.prepare()
        camp.write_record({"format": "x"})
        assert camp.take_lock("r")
        lock = camp.work("r") / "lock.json"
        assert (lock.stat().st_mode & 0o777) == 0o666 & ~umask
        camp.release_lock("r")
        f = store.atomic_write(tmp_path / "facts.json", "{}")
        assert (f.stat().st_mode & 0o777) == 0o666 & ~umask
        assert ((tmp_path / "c" / "campaign.json").stat().st_mode & 0o777) == 0o666 & ~umask
        os.chmod(f, 0o640)
        store.atomic_write(f, "[]")  # a replaced file keeps its mode
        assert (f.stat().st_mode & 0o777) == 0o640 and f.read_text() == "[]"
    finally:
        os.umask(old)


@pytest.mark.parametrize("what", ["device", "fifo", "directory"])
def test_atomic_write_refuses_what_is_not_a_regular_file_by_name(tmp_path, what):
    if what == "device":  # a node of its own (as root: /dev/full itself was destroyed)
        target = tmp_path / "full"
        try:
            os.mknod(target, stat.S_IFCHR | 0o666, os.makedev(1, 7))
        except PermissionError:  # not root: /dev/full, which such a user cannot replace anyway
            target = Path("/dev/full")
    elif what == "fifo":
        target = tmp_path / "pipe"
        os.mkfifo(target)
    else:
        target = tmp_path / "folder"
        target.mkdir()
    before = os.stat(target)
    with pytest.raises(OSError, match=f"--json {target} is a"):
        store.atomic_write(target, "{}", what="--json")
    after = os.stat(target)
    assert (after.st_mode, after.st_ino, after.st_rdev) == (before.st_mode, before.st_ino,
                                                            before.st_rdev)  # fmt: skip
    assert not list(target.parent.glob(f".{target.name}.*.tmp"))


def test_a_symlink_to_a_file_stays_a_link(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    store.atomic_write(link, "new")
    assert link.is_symlink() and real.read_text() == "new"
