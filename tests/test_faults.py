"""Faults end with a clear message and a non-zero exit; earlier results are untouched."""

import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bagnoldwf import store

BIN = Path(sys.executable).parent / "bagnoldwf"
OPTS = ["--N", "256", "--phi", "0.85", "--rate", "1e-3", "--sample-strain", "0.001", "--seed", "2"]


@pytest.fixture(scope="module")
def earlier(tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    r = subprocess.run(
        [
            str(BIN),
            "run",
            "--N",
            "64",
            "--phi",
            "0.85",
            "--rate",
            "1e-2",
            "--strain",
            "0.5",
            "--sample-strain",
            "0.005",
            "--out",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    (h5,) = (out / "runs").glob("*.h5")
    return out, h5, h5.read_bytes()


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_during_a_run_then_resume(earlier, sig, code, tmp_path):
    # each case in its own copy of the store: a work folder left by the other case would hold a
    # checkpoint before this case's run has begun, and the wait below would signal at once
    src, h5_src, before = earlier
    out = tmp_path / "out"
    shutil.copytree(src, out)
    h5 = out / "runs" / h5_src.name
    args = [
        str(BIN),
        "run",
        *OPTS,
        "--strain",
        "8.0",  # long beside the poll below: a starved poll (nice, a loaded machine) saw the run end
        "--checkpoint-strain",
        "0.2",
        "--out",
        str(out),
    ]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    work = out / "work"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # wait for a checkpoint, then signal mid-run
        logs = list(work.glob("*/ckpt.log")) if work.exists() else []
        if logs and logs[0].read_text().count("checkpoint") >= 1:
            break
        time.sleep(0.02)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code
    assert ("SIGTERM" if sig == signal.SIGTERM else "SIGINT") in err and "resumes" in err
    assert h5.read_bytes() == before  # the earlier result is untouched
    assert len(list((out / "runs").glob("*.h5"))) == 1  # nothing half-written as a result
    # the same command resumes from the checkpoint
    r = subprocess.run(args + ["--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    new = [f for f in (out / "runs").glob("*.h5") if f != h5]
    assert len(new) == 1
    assert store.read_attrs(new[0])["resumed_at_steps"] != "[]"
    new[0].unlink()


def test_a_second_sigterm_during_the_shutdown_is_ignored():
    """`timeout` and batch systems send SIGTERM to the command and then to its process group: a
    second signal raised inside the shutdown of the first (seen on a sweep: its message
    interrupted by a traceback) must be ignored."""
    from bagnoldwf import cli

    old = signal.signal(signal.SIGTERM, cli._terminated)
    try:
        with pytest.raises(cli.Terminated):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # the handler runs before this ends
        os.kill(os.getpid(), signal.SIGTERM)  # the group's copy: ignored, nothing raised
        time.sleep(0.05)
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, old)


def test_full_disk_is_an_error_not_data(earlier, tmp_path):
    out, h5, before = earlier

    def limit():  # a file-size limit: writes past 4 MB fail with EFBIG (the CLI ignores SIGXFSZ)
        resource.setrlimit(resource.RLIMIT_FSIZE, (4_000_000, 4_000_000))

    target = tmp_path / "o"
    # 30000 samples of ~200 bytes: the sample file outgrows the limit before the run ends (below
    # about 3 MB, MPICH's own shared-memory start-up fails first, with its own message)
    r = subprocess.run(
        [str(BIN), "run", *OPTS, "--strain", "30.0", "--out", str(target), "--no-progress"],
        capture_output=True,
        text=True,
        preexec_fn=limit,
    )
    assert r.returncode == 1, r.stderr
    assert "samples-incomplete" in r.stderr and "file-size limit" in r.stderr
    assert "Traceback" not in r.stderr
    assert not list(target.glob("**/*.h5"))
    assert h5.read_bytes() == before


def test_unwritable_output_folder(tmp_path):
    f = tmp_path / "file"
    f.write_text("")
    r = subprocess.run(
        [str(BIN), "run", *OPTS, "--strain", "0.1", "--out", str(f / "sub")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "error" in r.stderr and "Traceback" not in r.stderr
