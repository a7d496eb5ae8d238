"""Hostile and unusual input (issue 15, item 2): what is not a run file says what it is; progress
in a log is whole lines; the supported Python versions agree. No LAMMPS here."""

import io
import json
import os
import re
import resource
import select
import socket
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import pytest

from bagnoldwf import resources, samples, store
from bagnoldwf.campaign import monitor, sweep
from bagnoldwf.campaign import plan as P
from bagnoldwf.campaign import table as campaign_table
from bagnoldwf.engine import runner
from bagnoldwf.model import Params

BIN = Path(sys.executable).parent / "bagnoldwf"
ROOT = Path(__file__).resolve().parents[1]
RUN = ["run", "--N", "64", "--phi", "0.85", "--rate", "1e-2", "--strain", "0.1"]


def _bounded():
    # 8 GiB of address space: a refusal that went missing fails its test (LAMMPS cannot allocate)
    # instead of exhausting the machine the tests run on
    resource.setrlimit(resource.RLIMIT_AS, (8 << 30, 8 << 30))


def cli(*args, **kw):
    return subprocess.run(
        [str(BIN), *args], capture_output=True, text=True, timeout=120, preexec_fn=_bounded, **kw
    )


# --- --from something that is not a run file: say what it is --------------------------------


def _fifo(tmp: Path) -> Path:
    f = tmp / "a fifo.h5"
    os.mkfifo(f)
    return f


def _socket(tmp: Path) -> Path:
    f = tmp / "sock.h5"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(f))
    s.close()
    return f


def _dangling(tmp: Path) -> Path:
    f = tmp / "link.h5"
    f.symlink_to(tmp / "gone.h5")
    return f


@pytest.mark.parametrize(
    "make,says",
    [
        (lambda t: t, "is a directory, not a file"),
        (lambda t: Path("/dev/null"), "is a character device, not a file"),
        (_fifo, "is a fifo (named pipe), not a file"),
        (_socket, "is a socket, not a file"),
        (_dangling, "which does not exist"),
        (lambda t: t / "missing.h5", "does not exist"),
        (lambda t: (t / "f").write_text("") or t / "f" / "x.h5", "is a file, not a folder"),
    ],
)
def test_from_what_is_not_a_file_says_what_it_is(tmp_path, make, says):
    path = make(tmp_path)
    with pytest.raises(store.StoreError, match=re.escape(says)):
        store.read_final(path)
    r = cli(*RUN, "--from", str(path), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and says in r.stderr and str(path) in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()  # refused before anything is written


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_from_unreadable_file(tmp_path):
    f = tmp_path / "locked.h5"
    f.write_bytes(b"x")
    f.chmod(0)
    with pytest.raises(store.StoreError, match="not readable"):
        store.read_final(f)


# --- progress: a terminal gets a live line, a file or a pipe one whole line per update --------


def _samples(path: Path, strains) -> None:
    cols, k = len(samples.REQUIRED), samples.REQUIRED.index("strain")
    rows = []
    for i, s in enumerate(strains):
        r = ["1"] * cols
        r[0], r[k] = str(i + 1), repr(s)
        rows.append(" ".join(r) + "\n")
    path.write_text("# " + " ".join(["c"] * cols) + "\n" + "".join(rows))


def _drive_progress(path: Path, stream, every: float) -> None:
    p = Params(N=64, phi=0.85, rate=1e-2, strain=1.0, sample_strain=0.01)
    bar = runner._Progress(path, p, 0.0, stream=stream, every=every)
    bar.poll_s = 0.05  # look often, write as often as `every` allows
    bar.start()
    for n in range(1, 5):
        _samples(path, [0.1 * k for k in range(1, n + 1)])
        time.sleep(0.4)  # the bar looks every 0.05 s: it sees each state
    bar.stop.set()
    bar.join()


def _read_all(fd: int, timeout=2.0) -> bytes:
    """What a pipe's or a pty's reader gets until the writer closes (or `timeout` of silence)."""
    out = b""
    while select.select([fd], [], [], timeout)[0]:
        try:
            chunk = os.read(fd, 65536)
        except OSError:  # a pty's master reads EIO once the slave is closed
            break
        if not chunk:
            break
        out += chunk
    return out


def test_run_progress_to_a_pipe_is_whole_lines(tmp_path):
    r, w = os.pipe()
    with os.fdopen(w, "w") as stream:
        _drive_progress(tmp_path / "samples.txt", stream, every=0.0)
    text = _read_all(r).decode()
    os.close(r)
    assert "\r" not in text
    lines = text.splitlines()
    assert len(lines) >= 2 and all(
        re.fullmatch(r"  strain +[\d.]+/1 \(.*\).*left .*", ln) for ln in lines
    )
    assert "0.4000/1" in lines[-1]  # the last state is always written


def test_run_progress_to_a_log_waits_between_lines(tmp_path):
    log = (tmp_path / "log.txt").open("w")
    _drive_progress(tmp_path / "samples.txt", log, every=3600.0)
    log.close()
    lines = (tmp_path / "log.txt").read_text().splitlines()
    # the first update and the last, nothing in between: a long run's log stays short
    assert len(lines) == 2 and "0.4000/1" in lines[-1] and "\r" not in "".join(lines)


def test_run_progress_on_a_terminal_is_a_live_line(tmp_path):
    master, slave = os.openpty()
    stream = os.fdopen(slave, "w")
    assert stream.isatty()
    got = {}
    th = threading.Thread(target=lambda: got.setdefault("b", _read_all(master, 5.0)))
    th.start()
    _drive_progress(tmp_path / "samples.txt", stream, every=0.0)
    stream.close()
    th.join()
    os.close(master)
    text = got["b"].decode().replace("\r\n", "\n")  # the pty's own newline translation
    assert text.count("\r") >= 2 and text.endswith("\n") and text.count("\n") == 1


def _plan(out: Path) -> P.Plan:
    return P.from_dict(
        {
            "campaign": {"out": str(out), "N": 64, "seeds": [1]},
            "grid": {"phi": [0.84, 0.85], "rates": [1e-2]},
            "strain": {"1e-2": 0.5},
        }
    )


def _drive_monitor(tmp_path, stream, every: float) -> None:
    pl = _plan(tmp_path / "store")
    mon = monitor.Monitor(pl, stream, every=every)
    first = pl.chains()[0][0].params.name
    real = mon.camp.status
    mon.poll()
    mon.camp.status = lambda n: {"state": "done", "wall_seconds": 1.5} if n == first else real(n)
    mon.poll()
    mon.poll()
    mon.close()


def test_sweep_monitor_to_a_pipe_is_whole_lines(tmp_path):
    r, w = os.pipe()
    with os.fdopen(w, "w") as stream:
        _drive_monitor(tmp_path, stream, every=0.0)
    text = _read_all(r).decode()
    os.close(r)
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[0].startswith("[0/2 runs]") and lines[-1].startswith("[1/2 runs]")
    assert sum(ln.startswith("done    N64_phi0.840000") for ln in lines) == 1


def test_a_run_at_its_full_strain_without_its_run_file_is_finishing_not_done(tmp_path):
    """Issue 30: "[1/2 runs] strain 50/50" after both runs had finished: a run whose samples
    reached its strain while its run file was still being written counted its strain but not
    itself. It is now "finishing", and done once its file is there."""
    pl = _plan(tmp_path / "store")
    stream = io.StringIO()
    mon = monitor.Monitor(pl, stream, every=0.0)
    first, second = (ch[0].params for ch in pl.chains())
    work = store.WorkFolder(mon.camp.work(second.name))
    work.path.mkdir(parents=True)
    cols = " ".join(samples.REQUIRED)
    row = " ".join("0.5" if c == "strain" else "1" for c in samples.REQUIRED)
    work.samples.write_text(f"# {cols}\n{row}\n")
    real = mon.camp.status
    mon.camp.status = lambda n: (
        {"state": "done", "wall_seconds": 1.0} if n == first.name
        else {"state": "running"} if n == second.name else real(n)
    )  # fmt: skip
    mon.poll()
    assert stream.getvalue().splitlines()[-1].startswith("[1/2 runs, 1 finishing] strain 1/1")
    mon.camp.status = lambda n: {"state": "done", "wall_seconds": 1.0}
    mon.close()
    assert stream.getvalue().splitlines()[-1].startswith("[2/2 runs] strain 1/1")


def test_sweep_monitor_to_a_log_waits_between_status_lines(tmp_path):
    with (tmp_path / "log").open("w") as f:
        _drive_monitor(tmp_path, f, every=3600.0)
    lines = (tmp_path / "log").read_text().splitlines()
    assert [ln[:10] for ln in lines] == ["[0/2 runs]", "done    N6", "[1/2 runs]"]


def test_sweep_monitor_on_a_terminal_is_a_live_line(tmp_path):
    master, slave = os.openpty()
    stream = os.fdopen(slave, "w")
    got = {}
    th = threading.Thread(target=lambda: got.setdefault("b", _read_all(master, 5.0)))
    th.start()
    _drive_monitor(tmp_path, stream, every=3600.0)
    stream.close()
    th.join()
    os.close(master)
    text = got["b"].decode().replace("\r\n", "\n")
    # every status is a rewrite of the live line; the finished run gets a line of its own
    assert text.count("\r[") == 4 and "\rdone    N64_phi0.840000" in text
    assert text.count("\n") == 2 and text.endswith("\n")


# --- the supported Python versions agree ------------------------------------------------------


def test_requires_python_matches_ruff_target_and_this_interpreter():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    req = meta["project"]["requires-python"]
    m = re.fullmatch(r">=\s*3\.(\d+)", req)
    assert m, f"requires-python {req!r}: expected '>=3.X'"
    oldest = int(m.group(1))
    # tomllib (plan files) is in the standard library from 3.11 on
    assert oldest >= 11 or any("tomli" in d for d in meta["project"]["dependencies"])
    assert meta["tool"]["ruff"]["target-version"] == f"py3{oldest}"
    assert sys.version_info >= (3, oldest)


# --- any folder name a user has: the run works, and no deck ever holds the name ---------------

#: spaces, both quotes, non-ASCII, $, ${}, {}, #, a LAMMPS comment and a LAMMPS variable
HOSTILE = "we ird \"q\" 's' ünï $HOME {x} #c ${a} & ;"
TINY = [*RUN, "--sample-strain", "0.001", "--json", "--no-progress"]


def _no_path_in_deck(deck: str, *paths: Path) -> None:
    for p in paths:
        assert str(p) not in deck and HOSTILE not in deck
    for name in ("samples.txt", "final.data"):
        assert re.search(rf"\s{re.escape(name)}(\s|$)", deck), name


def test_run_out_and_from_in_hostile_folders(tmp_path):
    out, out2, cwd = tmp_path / HOSTILE, tmp_path / f"{HOSTILE} 2", tmp_path / "cwd"
    cwd.mkdir()
    r = cli(*TINY, "--out", str(out), cwd=cwd)
    assert r.returncode == 0, r.stderr
    (h5,) = (out / "runs").glob("*.h5")
    _no_path_in_deck(store.read_deck(h5), out)
    # --from a run file in a hostile folder, into another one: the rate chain
    r = cli(*TINY[:-2], "--rate", "5e-3", "--json", "--from", str(h5), "--out", str(out2), cwd=cwd)
    assert r.returncode == 0, r.stderr
    (h5b,) = (out2 / "runs").glob("*.h5")
    assert store.read_attrs(h5b)["start"] == "config"
    _no_path_in_deck(store.read_deck(h5b), out, out2)
    assert not list(cwd.iterdir())  # LAMMPS wrote nothing where it was started


def test_api_run_leaves_the_working_directory(tmp_path):
    here = os.getcwd()
    p = Params(N=64, phi=0.85, rate=1e-2, strain=0.1, sample_strain=0.001)
    res = runner.run(p, workdir=tmp_path / HOSTILE / "work")
    assert os.getcwd() == here
    _no_path_in_deck(res.deck, tmp_path)


def test_sweep_store_in_a_hostile_folder(tmp_path):
    out = tmp_path / HOSTILE
    plan = tmp_path / f"{HOSTILE}.toml"
    plan.write_text(
        f"[campaign]\nout = {json.dumps(str(out))}\nN = 64\nsample_strain = 0.001\n"
        '[grid]\nphi = [0.85]\nrates = [1e-2, 5e-3]\n[strain]\n"1e-2" = 0.1\n"5e-3" = 0.05\n'
    )
    pl = P.load(plan)
    assert pl.out == str(out)
    r = cli("sweep", str(plan), "--no-progress")
    assert r.returncode == 0, r.stderr
    runs = sorted((out / "runs").glob("*.h5"))
    assert len(runs) == 2
    for h5 in runs:
        _no_path_in_deck(store.read_deck(h5), out)
    assert len(campaign_table.table(out)) == 2
    # the same store named on the command line, not in a plan
    out2 = tmp_path / f"{HOSTILE} cli"
    r = cli(
        "sweep", "--phi", "0.85", "--rates", "1e-2", "--strain", "0.1", "--N", "64",
        "--sample-strain", "0.001", "--out", str(out2), "--no-progress",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert len(list((out2 / "runs").glob("*.h5"))) == 1


@pytest.mark.parametrize("bad", ["a\nshell touch x", "tab\there", "nul\x00", "bell\x07"])
def test_plan_out_with_control_characters_is_refused(bad):
    with pytest.raises(P.PlanError, match="campaign.out.*control characters"):
        P.from_dict(
            {
                "campaign": {"out": bad, "N": 64},
                "grid": {"phi": [0.85], "rates": [1e-2]},
                "strain": {"1e-2": 0.5},
            }
        )


# --- an N the machine cannot hold is refused before LAMMPS starts -----------------------------

HUGE = "2000000000"


def test_cli_run_refuses_an_N_beyond_memory_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    t0 = time.monotonic()
    r = cli("run", "--N", HUGE, "--phi", "0.84", "--out", str(out))
    assert r.returncode == 2, r.stderr
    for says in (f"N={HUGE}", "allowed N <= ", "would need about", "TiB", "this machine has"):
        assert says in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and "LAMMPS" not in r.stderr
    assert not out.exists() and time.monotonic() - t0 < 60


def test_api_run_refuses_an_N_beyond_memory(tmp_path):
    # in a bounded child process: a refusal gone missing must not exhaust the test machine
    work = tmp_path / "work"
    code = (
        "import sys; from bagnoldwf.engine import runner; from bagnoldwf.model import Params, "
        "ParameterError\n"
        "try:\n"
        f"    runner.run(Params(N={HUGE}, phi=0.84), workdir=sys.argv[1])\n"
        "except ParameterError as e:\n"
        "    print(e.name, e); sys.exit(3)\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, str(work)],
        capture_output=True, text=True, timeout=120, preexec_fn=_bounded,
    )  # fmt: skip
    assert r.returncode == 3 and r.stdout.startswith("N ") and "would need about" in r.stdout
    assert not work.exists()


@pytest.fixture
def one_GiB(monkeypatch):
    """A machine of 1 GiB."""
    monkeypatch.setattr(resources, "machine_memory", lambda: (float(2**30), "a test"))
    return 2**30


def test_the_largest_N_is_the_boundary(one_GiB):
    n = resources.max_N()
    assert n % 2 == 0 and resources.run_bytes(n) <= one_GiB < resources.run_bytes(n + 2)
    resources.check(n)
    with pytest.raises(ValueError, match=f"N={n + 2}.*allowed N <= {n} on this machine"):
        resources.check(n + 2)
    # ranks: an lmp process each; runs at once: each its own share
    assert (
        resources.max_N(ranks=4) < n and resources.run_bytes(resources.max_N(ranks=4), 4) <= one_GiB
    )
    assert abs(resources.max_N(at_once=2) - resources.max_N(memory=one_GiB / 2)) <= 2
    with pytest.raises(ValueError, match="3 runs at once of N=.* on 2 MPI ranks"):
        resources.check(n, ranks=2, at_once=3)
    # too many ranks for any N: the ranks are named, not "N <= 0"
    with pytest.raises(
        ValueError, match=r"ranks=4096 .* allowed ranks <= \d+ on this machine"
    ) as e:
        resources.check(64, ranks=4096)
    most = int(re.search(r"ranks <= (\d+)", str(e.value)).group(1))
    assert resources.run_bytes(64, most) <= one_GiB < resources.run_bytes(64, most + 1)


def test_a_dilute_box_is_refused_for_its_neighbour_bins(tmp_path, one_GiB):
    # the bins fill the box whatever its density: a gas of 64 disks can exhaust the memory
    p = Params(N=64, phi=1e-6)
    with pytest.raises(ValueError, match="phi=1e-06 .* allowed phi >= ") as e:
        resources.check(p.N, area=p.L**2, phi=p.phi)
    assert e.value.name == "phi"
    lo = float(re.search(r"phi >= (\S+) on this machine", str(e.value)).group(1))
    ok, bad = Params(N=64, phi=lo * 1.01), Params(N=64, phi=lo * 0.99)
    resources.check(ok.N, area=ok.L**2, phi=ok.phi)
    with pytest.raises(ValueError, match="allowed phi >="):
        resources.check(bad.N, area=bad.L**2, phi=bad.phi)
    assert resources.run_bytes(64, area=Params(N=64, phi=0.84).L ** 2) < 1.01 * resources.run_bytes(
        64
    )


def test_cli_run_refuses_a_box_beyond_memory(tmp_path):
    r = cli(*TINY, "--phi", "1e-12", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "parameter phi=1e-12" in r.stderr and "neighbour bins" in r.stderr
    assert "run failed" not in r.stderr and not (tmp_path / "o").exists()


def test_cli_run_refuses_more_ranks_than_memory_holds(tmp_path):
    r = cli(*TINY, "--ranks", "4096", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "parameter ranks=4096" in r.stderr and "MB per lmp" in r.stderr
    assert not (tmp_path / "o").exists()


def test_machine_memory_reads_meminfo_and_the_cgroup_limit(tmp_path, monkeypatch):
    total, src = resources.machine_memory()
    phys = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    assert 0 < total <= phys * 1.01 and src
    lim = tmp_path / "memory.max"
    monkeypatch.setattr(resources, "CGROUP_LIMITS", (str(tmp_path / "none"), str(lim)))
    monkeypatch.setattr(resources, "_own_cgroup_files", lambda: [])
    lim.write_text("max\n")  # cgroup v2's "no limit"
    assert resources.machine_memory()[0] == total
    lim.write_text(f"{2**30}\n")
    assert resources.machine_memory() == (2.0**30, f"the memory limit of this cgroup, {lim}")


def _big_plan(tmp_path: Path, N: str = HUGE) -> Path:
    f = tmp_path / "big.toml"
    f.write_text(
        f'[campaign]\nout = "{tmp_path / "store"}"\nN = {N}\n'
        '[grid]\nphi = [0.84, 0.85]\nrates = [1e-2]\n[strain]\n"1e-2" = 0.1\n'
    )
    return f


def test_sweep_and_pretend_refuse_a_plan_beyond_memory(tmp_path):
    plan = _big_plan(tmp_path)
    r = cli("sweep", str(plan))
    assert r.returncode == 2 and "plan key 'campaign.N'" in r.stderr and "would need" in r.stderr
    assert not (tmp_path / "store").exists()
    # pretend lists the plan, then says why a sweep here would refuse it (no traceback)
    r = cli("sweep", str(plan), "--pretend")
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    chains = [ln for ln in r.stdout.splitlines() if ln.startswith("chain ")]
    assert len(chains) == 2 and all(f"N{HUGE}_phi" in ln for ln in chains)
    assert "would refuse this plan: plan key 'campaign.N'" in r.stderr and "TiB" in r.stderr
    assert not (tmp_path / "store").exists()
    r = cli("sweep", "--phi", "0.84", "--rates", "1e-2", "--strain", "0.1", "--N", HUGE,
            "--out", str(tmp_path / "store"))  # fmt: skip
    assert r.returncode == 2 and "campaign.N" in r.stderr and not (tmp_path / "store").exists()


def test_sweep_counts_the_runs_at_once(tmp_path, monkeypatch):
    pl = P.load(_big_plan(tmp_path, "64"))
    monkeypatch.setattr(resources, "machine_memory", lambda: (1.5 * resources.run_bytes(64), "t"))
    assert resources.plan_refusal(pl, workers=1) is None
    assert "2 runs at once" in resources.plan_refusal(pl, workers=2)
    assert "2 runs at once" in resources.plan_refusal(pl, workers=8)  # one per chain at most
    with pytest.raises(P.PlanError, match="campaign.N.*2 runs at once"):
        sweep.sweep(pl, workers=2, progress=False)
    with pytest.raises(P.PlanError, match="2 runs at once"):
        sweep.sweep(pl, dask_local=2, progress=False)
    assert not (tmp_path / "store").exists()


def test_the_estimate_holds_a_real_run():
    """The estimate is not below the measured peak of a tiny run (benchmarks/memory.py measures
    larger N), nor far above it (a refusal of what fits would be as wrong)."""
    code = (
        "import resource, subprocess, sys; "
        "r = subprocess.run(sys.argv[1:], capture_output=True); assert r.returncode == 0, r.stderr; "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, str(BIN), *TINY[:-1]], capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    peak, est = int(r.stdout), resources.run_bytes(64)
    assert peak <= est <= 2 * peak, (peak, est)


# --- an --out that is not a folder says what it is --------------------------------------------


@pytest.mark.parametrize(
    "make,says",
    [
        (lambda t: (t / "f").write_text("") or t / "f", "is a file, not a folder"),
        (lambda t: Path("/dev/null"), "is a character device, not a folder"),
        (_fifo, "is a fifo (named pipe), not a folder"),
    ],
)
def test_out_that_is_not_a_folder_says_what_it_is(tmp_path, make, says):
    out = make(tmp_path)
    r = cli(*TINY, "--out", str(out))
    assert r.returncode == 2 and f"campaign folder {out} {says}" in r.stderr, r.stderr
    r = cli("sweep", "--phi", "0.85", "--rates", "1e-2", "--strain", "0.1", "--N", "64",
            "--out", str(out), "--no-progress")  # fmt: skip
    assert r.returncode == 2 and f"campaign folder {out} {says}" in r.stderr, r.stderr


def test_from_an_empty_name():
    r = cli(*TINY, "--from", "")
    assert r.returncode == 2 and "--from needs the name of a run file" in r.stderr


def test_cores_count_as_runs_at_once(tmp_path, monkeypatch):
    assert resources.runs_at_once(cores=16, ranks=4) == 4
    assert resources.runs_at_once(workers=2, cores=16, ranks="auto") == 16
    assert resources.runs_at_once(dask_local=3) == 3
    pl = P.load(_big_plan(tmp_path, "64"))
    monkeypatch.setattr(resources, "machine_memory", lambda: (1.5 * resources.run_bytes(64), "t"))
    with pytest.raises(P.PlanError, match="2 runs at once"):
        sweep.sweep(pl, cores=2, ranks=1, progress=False)
    assert not (tmp_path / "store").exists()


@pytest.mark.parametrize("opt,val", [("--dt", "5e-308"), ("--rate", "1e-320")])
def test_a_step_count_beyond_float_range_is_refused(opt, val):
    # strain / (rate dt) overflows to inf: refused by name, not an OverflowError (hypothesis found
    # dt = 5.1e-308 in a plan)
    r = cli(*TINY, opt, val)
    assert r.returncode == 2 and "allowed strain/(rate*dt) <= 1e13 steps (got inf" in r.stderr
    assert "Traceback" not in r.stderr
