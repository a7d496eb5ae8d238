"""A real multi-process Dask cluster on loopback (issue 17, items 4-6): a `dask scheduler` and
`dask worker` processes of their own, a sweep through --scheduler from a process of its own; a
worker SIGKILLed in the middle of a run, the scheduler killed, TLS with certificates made here,
and two sweeps on one store. Every process is started in a session of its own and killed by the
fixture's finaliser; ports are chosen free at runtime; waits poll the store or the scheduler with
generous deadlines and never assert on a duration."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from bagnoldwf import store  # noqa: E402
from bagnoldwf.campaign import plan as P  # noqa: E402
from bagnoldwf.campaign import protocol, slurm, sweep  # noqa: E402
from bagnoldwf.campaign import table as campaign_table  # noqa: E402
from bagnoldwf.engine import runner  # noqa: E402

BIN = Path(sys.executable).parent
DEADLINE = 240.0  #: s: generous, for a loaded machine; no assertion is about time

#: two chains: a short run at 1e-2, then one at 1e-3 (6000 steps of N = 64, a checkpoint every
#: 1000) that a kill lands in the middle of. Not longer: the chaotic dynamics amplifies the
#: round-off of a resume (the atom order after a restart) by about e per 600 steps at
#: phi = 0.86 (seen: 3e-3 on p after 17000 steps), and the checkpoint tolerance below holds for
#: the few thousand steps a resume is followed by here
PLAN = """
[campaign]
out = "{out}"
N = 64
seeds = [1]
sample_strain = 0.01
checkpoint_strain = 0.1

[grid]
phi = [0.82, 0.86]
rates = [1e-2, 1e-3]

[strain]
"1e-2" = 1.0
"1e-3" = {long}
"""
#: a resumed run continues bit-for-bit up to round-off in the force sums (atom order after the
#: restart): the same tolerance as tests/test_sweep.py's resume test
RESUME_RTOL = 1e-8


def write_plan(d: Path, out: Path, long: float = 0.6) -> Path:
    f = d / "plan.toml"
    f.write_text(PLAN.format(out=out, long=long))
    return f


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(pred, what: str, timeout: float = DEADLINE, every: float = 0.05):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        v = pred()
        if v:
            return v
        time.sleep(every)
    raise AssertionError(f"timed out waiting for {what}")


class Procs:
    """Processes started by a test, each in its own session; all killed at the end."""

    def __init__(self, tmp: Path):
        self.tmp, self.procs = tmp, []

    def start(self, name: str, *cmd, env=None) -> subprocess.Popen:
        log = open(self.tmp / f"{name}.log", "w")  # noqa: SIM115 (closed with the process)
        p = subprocess.Popen(
            [str(c) for c in cmd],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env={**os.environ, **(env or {})},
        )
        p.log, p.name = log, name
        self.procs.append(p)
        return p

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def kill(self, p: subprocess.Popen, sig=signal.SIGKILL) -> None:
        if p.poll() is None:
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                pass
        p.wait(timeout=60)

    def close(self) -> None:
        for p in self.procs:
            self.kill(p)
            p.log.close()


@pytest.fixture
def procs(tmp_path):
    ps = Procs(tmp_path)
    yield ps
    ps.close()


def start_cluster(procs: Procs, n_workers: int, tag: str = "", tls: dict | None = None, extra=()):
    """A `dask scheduler` and ``n_workers`` `dask worker` (no nanny: a killed worker stays dead)
    on 127.0.0.1; returns (address, scheduler, workers) once every worker has registered."""
    port = free_port()
    proto = "tls" if tls else "tcp"
    addr = f"{proto}://127.0.0.1:{port}"
    sec = []
    if tls:
        sec = ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"]]
    sched = procs.start(
        f"scheduler{tag}",
        BIN / "dask",
        "scheduler",
        "--host",
        "127.0.0.1",
        "--port",
        port,
        "--protocol",
        proto,
        "--no-dashboard",
        *sec,
    )
    workers = [
        procs.start(
            f"worker{tag}{k}",
            BIN / "dask",
            "worker",
            addr,
            "--nthreads",
            1 if not extra else extra[0],
            "--no-nanny",
            "--host",
            "127.0.0.1",
            "--no-dashboard",
            "--name",
            f"w{tag}{k}",
            "--death-timeout",
            60,
            *extra[1:],
            *sec,
        )
        for k in range(n_workers)
    ]
    wait_for(lambda: _registered(procs, tag, n_workers), "the workers to register")
    return addr, sched, workers


def _registered(procs: Procs, tag: str, n: int) -> bool:
    """Every worker's log says it registered with the scheduler."""
    return all("Registered to" in procs.log(f"worker{tag}{k}") for k in range(n))


def sweep_cmd(planf: Path, *extra) -> list:
    return [BIN / "bagnoldwf", "sweep", planf, "--no-progress", *extra]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted table of the plan, from a local sweep in this process."""
    d = tmp_path_factory.mktemp("ref")
    pl = P.load(write_plan(d, d / "store"))
    recs = sweep.sweep(pl, workers=2, progress=False)
    assert [r["state"] for r in recs] == ["done"] * 4
    return campaign_table.table(d / "store")


def running_with_checkpoint(out: Path, rate: str = "rate1.0000e-03"):
    """(name, pid) of a run at ``rate`` whose lock is held and which has written a checkpoint."""
    for w in (out / "work").glob(f"*{rate}*") if (out / "work").exists() else ():
        lock, ck = w / "lock.json", w / "ckpt.log"
        try:
            if ck.exists() and "checkpoint" in ck.read_text():
                return w.name, json.loads(lock.read_text())["pid"]
        except (OSError, ValueError, KeyError):
            continue  # the lock is being written or removed: look again
    return None


def test_a_killed_worker_run_resumes_on_the_other(procs, tmp_path, reference):
    addr, _, workers = start_cluster(procs, 2)
    out = tmp_path / "store"
    planf = write_plan(tmp_path, out)
    sw = procs.start("sweep", *sweep_cmd(planf, "--scheduler", addr))
    name, pid = wait_for(
        lambda: running_with_checkpoint(out), "a run with a checkpoint", every=0.002
    )
    victim = next(w for w in workers if w.pid == pid)  # the worker that holds the run's lock
    done_before = {f.name: f.stat().st_mtime_ns for f in (out / "runs").glob("*.h5")}
    procs.kill(victim)
    assert wait_for(lambda: sw.poll() is not None, "the sweep to finish") is True
    assert sw.returncode == 0, procs.log("sweep")
    got = campaign_table.table(out)
    assert len(got) == 4
    for c in ("p", "sigma", "mu", "p_err", "sigma_err"):
        np.testing.assert_allclose(got[c], reference[c], rtol=RESUME_RTOL)
    # the interrupted run resumed from its checkpoint (on the surviving worker) ...
    a = store.read_attrs(out / "runs" / f"{name}.h5")
    assert json.loads(a["resumed_at_steps"]), "the killed run should have resumed, not restarted"
    # ... and nothing finished was lost or run again: the run files of before are untouched
    for f, mtime in done_before.items():
        assert (out / "runs" / f).stat().st_mtime_ns == mtime
    assert not list((out / "superseded").glob("*")) if (out / "superseded").exists() else True
    assert [r["state"] for r in protocol.status(out)] == ["done"] * 4


def test_killing_the_scheduler_ends_the_sweep_and_a_rerun_resumes(procs, tmp_path, reference):
    addr, sched, workers = start_cluster(procs, 2)
    out = tmp_path / "store"
    planf = write_plan(tmp_path, out)
    sw = procs.start("sweep", *sweep_cmd(planf, "--scheduler", addr))

    def frozen_mid_run():
        """A run past a checkpoint with the workers stopped (SIGSTOP) before it could finish: the
        rest of the run is a few thousand steps of N = 64, which on a loaded machine may end
        between a look at the store and the kill (seen: 2 in 20)."""
        found = running_with_checkpoint(out)
        if found is None:
            return None
        for w in workers:
            os.killpg(w.pid, signal.SIGSTOP)
        if running_with_checkpoint(out) == found and not (out / "runs" / f"{found[0]}.h5").exists():
            return found
        for w in workers:
            os.killpg(w.pid, signal.SIGCONT)
        return None

    name, _ = wait_for(frozen_mid_run, "a run with a checkpoint", every=0.002)
    # the cluster goes away whole (its allocation ended): a worker left alone would finish the
    # task it holds, so the workers go first, then the scheduler
    for w in workers:
        procs.kill(w)
    procs.kill(sched)
    wait_for(lambda: sw.poll() is not None, "the sweep to stop")
    log = procs.log("sweep")
    assert sw.returncode == 2, log
    # the last line says what happened and what to do (distributed's own log lines come before)
    last = log.strip().splitlines()[-1]
    assert last.startswith(f"bagnoldwf: error: lost the Dask scheduler at {addr}"), log
    assert "rerun the same command" in last, log
    assert store.Campaign(out).status(name)["state"] == "interrupted"
    addr2, _, _ = start_cluster(procs, 2, tag="b")
    r = subprocess.run(sweep_cmd(planf, "--scheduler", addr2), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    got = campaign_table.table(out)
    for c in ("p", "sigma", "mu"):
        np.testing.assert_allclose(got[c], reference[c], rtol=RESUME_RTOL)
    assert [r["state"] for r in protocol.status(out)] == ["done"] * 4
    assert json.loads(store.read_attrs(out / "runs" / f"{name}.h5")["resumed_at_steps"])


def make_certs(d: Path) -> dict:
    """A self-signed CA and a certificate it signs for 127.0.0.1 (PEM files in ``d``)."""
    crypto = pytest.importorskip("cryptography")
    del crypto
    import datetime
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.timezone.utc)  # noqa: UP017 (Python 3.10)
    span = (now - datetime.timedelta(hours=1), now + datetime.timedelta(days=1))

    def name(cn):
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    def build(subject, issuer, key, sign_key, ca: bool):
        b = (
            x509.CertificateBuilder()
            .subject_name(name(subject))
            .issuer_name(name(issuer))
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(span[0])
            .not_valid_after(span[1])
            .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True)
        )
        if not ca:
            san = [x509.IPAddress(ipaddress.ip_address("127.0.0.1")), x509.DNSName("localhost")]
            b = b.add_extension(x509.SubjectAlternativeName(san), critical=False)
        return b.sign(sign_key, hashes.SHA256())

    ca_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    ca = build("bagnoldwf test CA", "bagnoldwf test CA", ca_key, ca_key, True)
    cert = build("127.0.0.1", "bagnoldwf test CA", key, ca_key, False)
    files = {"ca": d / "ca.pem", "cert": d / "cert.pem", "key": d / "key.pem"}
    files["ca"].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    files["cert"].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    files["key"].write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    return files


def tls_env(c: dict) -> dict:
    """Dask's configuration, as environment variables, of a TLS client (README)."""
    return {
        "DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION": "True",
        "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(c["ca"]),
        "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(c["cert"]),
        "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(c["key"]),
    }


def test_a_sweep_through_a_tls_scheduler(procs, tmp_path, reference):
    certs = make_certs(tmp_path)
    addr, _, _ = start_cluster(procs, 2, tls=certs)
    assert addr.startswith("tls://127.0.0.1:")
    out = tmp_path / "store"
    planf = write_plan(tmp_path, out)
    r = subprocess.run(
        sweep_cmd(planf, "--scheduler", addr),
        capture_output=True,
        text=True,
        env={**os.environ, **tls_env(certs)},
    )
    assert r.returncode == 0, r.stderr
    got = campaign_table.table(out)
    for c in ("p", "sigma", "mu"):
        np.testing.assert_allclose(got[c], reference[c], rtol=RESUME_RTOL)
    # the scheduler speaks TLS only: a plain TCP client gets nowhere
    from distributed import Client

    with pytest.raises((OSError, TimeoutError)):
        Client(addr.replace("tls://", "tcp://"), timeout="3s")


def test_the_slurm_job_script_of_the_recipe():
    pytest.importorskip("dask_jobqueue")

    rec = slurm.SlurmRecipe(
        cores=64,
        memory="128GB",
        walltime="24:00:00",
        account="proj",
        prologue=("source $HOME/venv/bin/activate",),
    )
    script = slurm.job_script(rec)
    lines = script.splitlines()
    assert lines[0] == "#!/usr/bin/env bash"
    for directive in (
        "#SBATCH --nodes=1",
        "#SBATCH --exclusive",
        "#SBATCH -n 1",
        "#SBATCH --cpus-per-task=64",
        "#SBATCH -t 24:00:00",
        "#SBATCH -A proj",
    ):
        assert directive in lines, (directive, script)
    assert any(ln.startswith("#SBATCH --mem=") for ln in lines)
    assert "source $HOME/venv/bin/activate" in lines
    worker = next(ln for ln in lines if "distributed.cli.dask_worker" in ln)
    # one worker per node, the node's cores as its "cores" resource (a run at R ranks holds R)
    assert "tcp://127.0.0.1:" in worker and "--nthreads 64" in worker
    assert "--resources cores=64" in worker and "--nworkers" not in worker  # one process
    assert lines.index("source $HOME/venv/bin/activate") < lines.index(worker)


#: a sweep in a process of its own, optionally playing another machine on the shared store
TWO_SWEEPS = """
import json, socket, sys
if sys.argv[3] != "-":
    socket.gethostname = lambda: sys.argv[3]
from bagnoldwf.campaign import plan as P, sweep
recs = sweep.sweep(P.load(sys.argv[1]), progress=False)
open(sys.argv[2], "w").write(json.dumps(recs))
"""


@pytest.mark.parametrize("host_b", ["-", "machine-b"], ids=["same-host", "two-hosts"])
def test_two_sweeps_on_one_store_keep_each_run_to_one_owner(procs, tmp_path, host_b):
    out = tmp_path / "store"
    planf = write_plan(tmp_path, out, long=4.0)
    a = procs.start("a", sys.executable, "-c", TWO_SWEEPS, planf, tmp_path / "a.json", "-")
    # sweep A holds the lock of a long run; frozen there, it cannot finish it while B sweeps
    held, _ = wait_for(lambda: running_with_checkpoint(out), "sweep A inside a long run")
    os.kill(a.pid, signal.SIGSTOP)
    b = subprocess.run(
        [sys.executable, "-c", TWO_SWEEPS, planf, tmp_path / "b.json", host_b],
        capture_output=True,
        text=True,
        timeout=DEADLINE,
    )
    assert b.returncode == 0, b.stderr
    os.kill(a.pid, signal.SIGCONT)
    assert wait_for(lambda: a.poll() is not None, "sweep A to finish") and a.returncode == 0
    recs_a = json.loads((tmp_path / "a.json").read_text())
    recs_b = json.loads((tmp_path / "b.json").read_text())
    # B found A's run running and left it alone ...
    skipped = [r for r in recs_b if r["name"] == held]
    assert skipped and skipped[0]["state"] == "running", recs_b
    assert "another sweep" in skipped[0].get("reason", "running in another sweep")
    # ... and every run was computed by exactly one of the two
    computed = [r["name"] for r in recs_a + recs_b if r["state"] == "done" and not r.get("skipped")]
    names = [s.params.name for ch in P.load(planf).chains() for s in ch]
    assert sorted(computed) == sorted(names), (recs_a, recs_b)
    assert [r["state"] for r in protocol.status(out)] == ["done"] * 4
    assert not (out / "superseded").exists()


def test_a_lock_of_another_host_is_held_while_it_beats(tmp_path, monkeypatch):
    camp = store.Campaign(tmp_path)
    lock = camp.work("r") / "lock.json"
    lock.parent.mkdir(parents=True)
    lock.write_text(json.dumps({"pid": 1, "host": "elsewhere", "started": 0}))
    assert not camp.take_lock("r") and camp.status("r")["state"] == "running"
    old = time.time() - store.Campaign.LOCK_STALE_S - 1
    os.utime(lock, (old, old))  # no heartbeat for longer than LOCK_STALE_S: its holder is gone
    assert camp.status("r")["state"] == "interrupted"
    # a takeover in progress elsewhere (its folder made with mkdir): not now
    (lock.parent / "lock.takeover").mkdir()
    assert not camp.take_lock("r")
    (lock.parent / "lock.takeover").rmdir()
    assert camp.take_lock("r") and json.loads(lock.read_text())["pid"] == os.getpid()
    assert not (lock.parent / "lock.takeover").exists()
    # the holder's heartbeat keeps the lock's mtime fresh
    monkeypatch.setattr(store.Campaign, "LOCK_HEARTBEAT_S", 0.01)
    os.utime(lock, (old, old))
    with camp.heartbeat("r"):
        wait_for(lambda: lock.stat().st_mtime > old + 1, "a heartbeat")


def test_ranks_auto_through_a_scheduler_whose_worker_holds_a_node(procs, tmp_path, monkeypatch):
    """One worker of 2 threads and the resource cores=2 (a node, as in the SLURM recipe): the
    chain's long run gets 2 ranks, its short one 1 (pretend's schedule), each run in a process
    of its own."""
    from test_schedule_sweep import PLAN as ONE_CHAIN
    from test_schedule_sweep import _model

    monkeypatch.setenv("BAGNOLDWF_COSTMODEL", str(tmp_path / "costmodel.json"))
    planf = tmp_path / "plan.toml"
    planf.write_text(ONE_CHAIN.format(out=tmp_path / "s", long=0.2, phi=[0.84]))
    pl = P.load(planf)
    from bagnoldwf.campaign import costmodel as C

    C.save(_model(runner.resolve_pair(pl.options.pair)))
    addr, _, _ = start_cluster(procs, 1, extra=(2, "--resources", "cores=2"))
    r = subprocess.run(
        [str(c) for c in sweep_cmd(planf, "--scheduler", addr, "--ranks", "auto", "--cores", 2)],
        capture_output=True,
        text=True,
        timeout=DEADLINE,
    )
    assert r.returncode == 0, r.stderr
    assert "runs per rank count: 1 at 1, 1 at 2" in r.stderr, r.stderr
    camp = store.Campaign(tmp_path / "s")
    ranks = [store.read_attrs(camp.run_file(s.params.name))["ranks"] for s in pl.chains()[0]]
    assert ranks == [1, 2]
