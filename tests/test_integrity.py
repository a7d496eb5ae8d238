"""Checksums that are checked (issue 41, item 2): garbage written inside a finished run's
datasets makes the run damaged (status, table, pack and a continuation say so by name; a sweep
with --retry-failed runs it again), a file of before the checksums is verified by its recorded
hashes or marked unverified, and a start state outside its box never reaches LAMMPS. Real run
files from real (tiny) LAMMPS runs."""

import dataclasses
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from bagnoldwf import store
from bagnoldwf.campaign import plan as P
from bagnoldwf.campaign import protocol, sweep
from bagnoldwf.engine import runner

BIN = Path(sys.executable).parent / "bagnoldwf"
PLAN = """
[campaign]
out = "{out}"
N = 64
seeds = [1]
sample_strain = 0.005

[grid]
phi = [0.86]
rates = [1e-2, 5e-3]

[strain]
"1e-2" = 0.4
"5e-3" = 0.2
"""


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A store of one finished two-rate chain (the plan's file, the store)."""
    d = tmp_path_factory.mktemp("chain")
    planf = d / "plan.toml"
    planf.write_text(PLAN.format(out=d / "store"))
    recs = sweep.sweep(P.load(planf), progress=False)
    assert [r["state"] for r in recs] == ["done", "done"]
    return planf, d / "store"


def _copy(finished, tmp_path) -> tuple[Path, Path, list[Path]]:
    planf, src = finished
    out = tmp_path / "store"
    shutil.copytree(src, out)
    f = tmp_path / "plan.toml"
    f.write_text(PLAN.format(out=out))
    return f, out, sorted((out / "runs").glob("*.h5"), key=lambda h: -store.read_params(h).rate)


def _garbage(h5: Path, dataset: str) -> None:
    """Overwrite the first values of a dataset in place, in the file's bytes (as a bad disk or a
    stray writer would): 3e307 where the data were."""
    with h5py.File(h5, "r") as f:
        d = f[dataset]
        off = d.id.get_chunk_info(0).byte_offset if d.chunks else d.id.get_offset()
    with open(h5, "r+b") as fh:
        fh.seek(off)
        fh.write(np.full(4, 3e307).tobytes())


def cli(*args):
    return subprocess.run([str(BIN), *map(str, args)], capture_output=True, text=True)


@pytest.mark.parametrize("dataset", ["final/pos", "series/pxy_el"])
def test_garbage_in_a_dataset_makes_the_run_damaged_everywhere(finished, tmp_path, dataset):
    planf, out, (first, second) = _copy(finished, tmp_path)
    assert store.verify(first) is True  # a new file carries its checksums
    _garbage(first, dataset)
    with pytest.raises(store.DamagedError, match=dataset.split("/")[1]):
        store.verify(first)
    read = store.read_final if dataset.startswith("final") else store.read_series
    with pytest.raises(store.DamagedError, match="Fletcher32"):
        read(first)
    st = store.Campaign(out).status(first.stem)
    assert st["state"] == "damaged" and dataset.split("/")[1] in st["reason"]
    r = cli("status", out)
    assert r.returncode == 0 and "damaged" in r.stdout and "retry-failed" in r.stdout, r.stdout
    _garbage(second, "series/pxy_el")  # two damaged files: table and pack name both
    for args in (("table", out), ("pack", out, tmp_path / "packed")):
        r = cli(*args)
        assert r.returncode == 2 and first.name in r.stderr and second.name in r.stderr, r.stderr
        assert "Traceback" not in r.stderr
    assert not (tmp_path / "packed").exists()


def test_a_broken_deck_reference_makes_the_run_damaged_not_a_crash(finished, tmp_path):
    """The deck is a string whose bytes live in the file's global heap: a garbled reference to
    them was an h5py error that ended `status` (found by hand, issue 41)."""
    planf, out, (first, _) = _copy(finished, tmp_path)
    with h5py.File(first, "r") as f:
        off = f["deck"].id.get_offset()
    with open(first, "r+b") as fh:
        fh.seek(off + 4)
        fh.write(b"XXXX")
    with pytest.raises(store.DamagedError, match="deck"):
        store.verify(first)
    r = cli("status", out)
    assert r.returncode == 0 and "damaged" in r.stdout and "deck" in r.stdout, (r.stdout, r.stderr)


def test_a_damaged_run_is_rerun_with_retry_failed_and_its_file_set_aside(finished, tmp_path):
    planf, out, (first, second) = _copy(finished, tmp_path)
    _garbage(first, "final/pos")
    r = cli("sweep", planf, "--no-progress")  # without --retry-failed: left, and said so
    assert r.returncode == 1 and first.stem in r.stderr and "--retry-failed" in r.stderr, r.stderr
    assert store.Campaign(out).status(first.stem)["state"] == "damaged"
    r = cli("sweep", planf, "--no-progress", "--retry-failed")
    assert r.returncode == 0, r.stderr
    assert [x["state"] for x in protocol.status(out)] == ["done", "done"]
    assert store.verify(first) and len(list((out / "damaged").glob("*.h5"))) == 1


def test_a_continuation_refuses_a_damaged_end_state(finished, tmp_path):
    planf, out, (first, second) = _copy(finished, tmp_path)
    second.unlink()  # the smaller rate to run again, from the damaged end state of the first
    _garbage(first, "final/vel")
    camp = store.Campaign(out)
    p2 = P.load(planf).chains()[0][1]
    rec = protocol.run_one(p2.params.as_dict(), p2.after, str(out), {}, retry_failed=False)
    assert rec["state"] == "blocked" and first.stem in rec["reason"], rec
    assert camp.status(second.stem)["state"] in ("pending", "interrupted")
    assert not camp.work(second.stem).joinpath("lock.json").exists()


def _without_checksums(src: Path, dst: Path, final: bool = True) -> Path:
    """A copy of a run file as the code before the checksums wrote it (contiguous datasets)."""
    with h5py.File(src, "r") as a, h5py.File(dst, "w") as b:
        for k, v in a.attrs.items():
            b.attrs[k] = v
        b.create_dataset("deck", data=a["deck"][()], dtype=h5py.string_dtype("utf-8"))
        for grp in ("series", "final") if final else ("series",):
            g = b.create_group(grp)
            for k, v in a[grp].attrs.items():
                g.attrs[k] = v
            for name, d in a[grp].items():
                g.create_dataset(name, data=d[()])
        if not final:
            b.attrs["final_dropped"] = "packed without it"
    return dst


def test_a_file_of_before_the_checksums_is_verified_by_its_hashes_or_unverified(finished, tmp_path):
    _, _, (first, _) = _copy(finished, tmp_path)
    old = _without_checksums(first, tmp_path / "old.h5")
    assert store.verify(old) is True  # by its recorded final_sha256
    np.testing.assert_array_equal(store.read_final(old).pos, store.read_final(first).pos)
    packed = _without_checksums(first, tmp_path / "packed.h5", final=False)
    assert store.verify(packed) is False  # nothing to check it against: unverified
    _garbage(old, "final/pos")
    with pytest.raises(store.DamagedError, match="final_sha256"):
        store.read_final(old)


def test_a_start_state_outside_its_box_is_refused_before_lammps(finished, tmp_path):
    _, _, (first, _) = _copy(finished, tmp_path)
    start = store.read_final(first)
    p = store.read_params(first)
    runner.check_start(p, start)  # the stored end state is inside its box
    pos = start.pos.copy()
    pos[3] = [3e307, -3e307]
    bad = dataclasses.replace(start, pos=pos)
    with pytest.raises(ValueError, match="outside its box"):
        runner.run(dataclasses.replace(p, rate=5e-3), bad, workdir=tmp_path / "w")
    assert not (tmp_path / "w").exists()  # refused before a work folder, a deck or LAMMPS


#: a process that holds one run's lock (as a live sweep would) until it is killed
HOLDER = """
import sys, time
from bagnoldwf import store
assert store.Campaign(sys.argv[1]).take_lock(sys.argv[2])
print("held", flush=True)
time.sleep(600)
"""


def test_a_sweep_names_the_run_a_live_process_holds(finished, tmp_path):
    planf, out, (first, second) = _copy(finished, tmp_path)
    second.unlink()
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out), second.stem],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        r = cli("sweep", planf, "--no-progress")
        # held by a live process: named with its holder, not an error of this sweep
        assert r.returncode == 0, r.stderr
        assert second.stem in r.stderr and f"pid {holder.pid}" in r.stderr, r.stderr
        assert "running 1" in r.stdout
    finally:
        holder.kill()
        holder.wait()
    r = cli("sweep", planf, "--no-progress")  # its holder gone: the run is taken and done
    assert r.returncode == 0 and r.stdout.strip() == "done 2", (r.stdout, r.stderr)


@pytest.mark.parametrize("attempt", range(5))
def test_a_sweep_killed_under_a_parent_that_never_reaps_is_rerun_at_once(
    finished, tmp_path, attempt
):
    """The sweep is SIGKILLed mid-run and left a zombie (this test, its parent, does not wait):
    the rerun at once takes its run (its flock died with it) and completes the plan; five times
    (the issue's rerun skipped a dead run's chain in 4 of 8 tries)."""
    planf, out, (first, second) = _copy(finished, tmp_path)
    for h in (first, second):
        h.unlink()
    sw = subprocess.Popen([str(BIN), "sweep", str(planf), "--no-progress"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        lock = store.Campaign(out).work(first.stem) / "lock.json"
        while not (lock.exists() and lock.stat().st_size):  # the sweep holds the first run
            assert sw.poll() is None
        sw.send_signal(signal.SIGKILL)
        while Path(f"/proc/{sw.pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
            pass
        r = cli("sweep", planf, "--no-progress")
        assert r.returncode == 0 and r.stdout.strip() == "done 2", (r.stdout, r.stderr)
    finally:
        sw.wait()


def test_the_table_csv_is_replaced_not_rewritten_and_devices_are_refused(finished, tmp_path):
    _, out = finished
    csv = tmp_path / "table.csv"
    csv.write_text("the previous table\n")
    before = csv.stat().st_ino
    r = cli("table", out, "--csv", csv)
    assert r.returncode == 0, r.stderr
    assert csv.stat().st_ino != before and csv.read_text().startswith("phi,rate,")  # a new file
    assert not list(tmp_path.glob(".table.csv.*"))
    node = tmp_path / "full"
    try:
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 7))
    except PermissionError:
        node = Path("/dev/full")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for args, opt in ((("table", out, "--csv"), "--csv"), (("facts", out, "--json"), "--json")):
        for target in (node, fifo):
            r = cli(*args, target)
            assert r.returncode == 2 and f"{opt} {target} is a" in r.stderr, r.stderr
            assert not stat.S_ISREG(os.stat(target).st_mode)  # never replaced by a file


TWO_CHAINS = """
[campaign]
out = "{out}"
N = 64
seeds = [1]
sample_strain = 0.005
checkpoint_strain = 0.1

[grid]
phi = [0.82, 0.86]
rates = [1e-2]

[strain]
"1e-2" = 1.5
"""


@pytest.mark.parametrize("pool", [("--workers", "2"), ("--cores", "2")], ids=["chains", "runs"])
def test_a_killed_pool_worker_is_its_runs_failure_and_the_other_chain_goes_on(tmp_path, pool):
    """The pool of chains (--workers) and of single runs at assigned ranks (--cores)."""
    out = tmp_path / "store"
    planf = tmp_path / "plan.toml"
    planf.write_text(TWO_CHAINS.format(out=out))
    sw = subprocess.Popen([str(BIN), "sweep", str(planf), *pool, "--no-progress"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    victim = None
    while victim is None and sw.poll() is None:  # a worker inside a run, past a checkpoint
        for w in (out / "work").glob("*") if (out / "work").exists() else ():
            try:
                if "checkpoint" in (w / "ckpt.log").read_text():
                    victim = w.name, json.loads((w / "lock.json").read_text())["pid"]
                    break
            except (OSError, ValueError, KeyError):
                continue
    assert victim is not None, sw.communicate()
    name, pid = victim
    os.kill(pid, signal.SIGKILL)
    stdout, stderr = sw.communicate(timeout=600)
    assert sw.returncode == 1 and "Traceback" not in stderr, stderr
    assert name in stderr and "died" in stderr and "--retry-failed" in stderr, stderr
    camp = store.Campaign(out)
    assert camp.status(name)["state"] == "failed"
    (other,) = [r["name"] for r in protocol.status(out) if r["name"] != name]
    assert camp.status(other)["state"] == "done"  # the other chain went on
    r = cli("sweep", planf, "--no-progress", "--retry-failed")
    assert r.returncode == 0 and r.stdout.strip() == "done 2", (r.stdout, r.stderr)
    assert json.loads(store.read_attrs(camp.run_file(name))["resumed_at_steps"])


def test_pack_onto_what_is_not_a_folder_says_what_it_is(finished, tmp_path):
    _, out = finished
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    r = cli("pack", out, fifo)
    assert r.returncode == 2 and f"{fifo} is a fifo" in r.stderr, r.stderr
    assert "empty folder" not in r.stderr and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_status_shows_the_part_of_a_continuation_and_what_is_unverified():
    shipped = Path(__file__).parents[1] / "data" / "vot2016-n4096" / "store"
    r = cli("status", shipped)
    assert r.returncode == 0, r.stderr
    parts = [ln for ln in r.stdout.splitlines() if " part=2" in ln]
    assert parts and all(ln.startswith("done") for ln in parts)
    # a packed run without its end state has nothing to check its data against: said so
    assert "unverified" in r.stdout and r.stdout.splitlines()[-1] == "done 236"


@pytest.mark.parametrize("umask", [0o022, 0o027])
def test_run_files_and_records_are_created_with_the_umask(finished, tmp_path, umask):
    _, out = finished
    src = sorted((out / "runs").glob("*.h5"))[0]
    r = protocol.stored_result(src)
    old = os.umask(umask)
    try:
        h5 = store.write_result(tmp_path / "run.h5", r)
        camp = store.Campaign(tmp_path / "c")
        camp.prepare()
        camp.write_record({"format": "x"})
        camp.record_failure("r", "why", "check", 1, "")
    finally:
        os.umask(old)
    for f in (h5, camp.root / "campaign.json", camp.failure_file("r")):
        assert (f.stat().st_mode & 0o777) == 0o666 & ~umask, f
    assert store.verify(h5)
